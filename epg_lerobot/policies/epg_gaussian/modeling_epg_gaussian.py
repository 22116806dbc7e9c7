"""The paper's Gaussian image policy and its PPO value network.

What EPG needs from a policy is kept as a small explicit API on EPGGaussianPolicy:
`distribution(batch)` (a torch Normal over actions: log_prob, entropy, KL to another policy's), `act(batch,
deterministic)`, and the parameters as one flat vector (`get_flat_params` / `set_flat_params`) for mutation
and for averaging the elites.
"""

import functools
import math

import torch
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION, OBS_STATE
from torch import Tensor, nn
from torch.distributions import Normal
from torch.nn import functional as F

from epg_lerobot.policies.epg_gaussian.configuration_epg_gaussian import EPGGaussianConfig


def random_shift(images: Tensor, pad: int, generator: torch.Generator | None = None) -> Tensor:
    """DrQ-style augmentation: replicate-pad and crop back at a random offset per image."""
    if pad == 0:
        return images
    n, _, h, w = images.shape
    padded = F.pad(images, (pad, pad, pad, pad), mode="replicate")
    dx, dy = (torch.randint(0, 2 * pad + 1, (2, n), generator=generator)).tolist()
    return torch.stack([padded[i, :, dy[i] : dy[i] + h, dx[i] : dx[i] + w] for i in range(n)])


class ConvMLP(nn.Module):
    """conv -> tanh -> conv -> tanh -> [flatten, state] -> FC -> tanh -> FC -> tanh -> linear (no conv without an image)."""

    def __init__(self, config: EPGGaussianConfig, out_dim: int) -> None:
        super().__init__()
        c1, c2 = config.conv_channels
        k, s = config.conv_kernel, config.conv_stride
        self.image_key = config.image_key
        image_dim = 0
        if self.image_key is not None:
            self.conv = nn.Sequential(nn.Conv2d(3, c1, k, s), nn.Tanh(), nn.Conv2d(c1, c2, k, s), nn.Tanh(), nn.Flatten())
            side = config.image_size
            for _ in range(2):
                side = (side - k) // s + 1
            image_dim = c2 * side * side
        state_dim = config.robot_state_feature.shape[0] if config.use_state else 0
        self.mlp = nn.Sequential(
            nn.Linear(image_dim + state_dim, config.hidden_dim),
            nn.Tanh(),
            nn.Linear(config.hidden_dim, config.hidden_dim),
            nn.Tanh(),
        )
        self.head = nn.Linear(config.hidden_dim, out_dim)
        nn.init.uniform_(self.head.weight, -1e-3, 1e-3)
        nn.init.zeros_(self.head.bias)
        self.use_state = config.use_state

    def forward(self, batch: dict[str, Tensor]) -> Tensor:
        parts = [self.conv(batch[self.image_key])] if self.image_key is not None else []
        if self.use_state:
            parts.append(batch[OBS_STATE])
        return self.head(self.mlp(torch.cat(parts, dim=-1)))

    @functools.cached_property
    def layout(self) -> tuple[list[str], list[torch.Size], list[int]]:
        """Names, shapes and sizes of the parameters, in the flat vector's order (read once: a state-space
        rollout's step is short enough that walking the module every step showed in its profile)."""
        named = list(self.named_parameters())
        return [n for n, _ in named], [p.shape for _, p in named], [p.numel() for _, p in named]

    def population_forward(self, flats: Tensor, batch: dict[str, Tensor]) -> Tensor:
        """forward() with row r of `batch` under parameter vector flats[r] (the layout of parameters()): one
        grouped convolution or batched matmul per layer for the whole population."""
        rows, (names, shapes, sizes) = flats.shape[0], self.layout
        w = {name: chunk.view(rows, *shape) for name, chunk, shape in zip(names, flats.split(sizes, dim=1), shapes, strict=True)}
        parts = []
        if self.image_key is not None:
            x = batch[self.image_key].reshape(1, -1, *batch[self.image_key].shape[2:])  # rows as groups of channels
            for i in (0, 2):
                conv = self.conv[i]
                weight, bias = w[f"conv.{i}.weight"], w[f"conv.{i}.bias"]
                x = torch.tanh(F.conv2d(x, weight.flatten(0, 1), bias.flatten(), conv.stride, groups=rows))
            parts.append(x.reshape(rows, -1))
        if self.use_state:
            parts.append(batch[OBS_STATE])
        x = torch.cat(parts, dim=-1)[:, None]
        for name, activation in (("mlp.0", torch.tanh), ("mlp.2", torch.tanh), ("head", None)):
            x = torch.baddbmm(w[f"{name}.bias"][:, None], x, w[f"{name}.weight"].transpose(1, 2))
            x = activation(x) if activation else x
        return x[:, 0]


class EPGGaussianPolicy(PreTrainedPolicy):
    config_class = EPGGaussianConfig
    name = "epg_gaussian"

    def __init__(self, config: EPGGaussianConfig, dataset_meta=None, **kwargs) -> None:
        super().__init__(config)
        config.validate_features()
        from epg_lerobot.sidecar import dataset_camera, dataset_renderer, default_bc_loss  # under stock lerobot-train, the dataset says

        if dataset_meta is not None and config.image_key is not None and config.renderer is None:
            config.renderer = dataset_renderer(dataset_meta.root)
        if dataset_meta is not None and config.image_key is not None and config.camera is None:
            config.camera = dataset_camera(dataset_meta.root)
        if config.bc_loss == "auto":  # resolved once, saved with the policy
            config.bc_loss = default_bc_loss(dataset_meta.root if dataset_meta is not None else None)
        self.config = config
        self.net = ConvMLP(config, 2 * config.action_dim)
        span = config.log_std_max - config.log_std_min
        fraction = (config.log_std_init - config.log_std_min) / span
        self.register_buffer("_log_std_offset", torch.tensor(math.log(fraction / (1 - fraction))), persistent=False)

    def get_optim_params(self):
        return self.parameters()

    def reset(self) -> None:
        """No action queue or history: every step is a fresh forward pass."""

    def distribution(self, batch: dict[str, Tensor]) -> Normal:
        """Diagonal Gaussian over actions; the log-std is squashed smoothly into [log_std_min, log_std_max]."""
        return Normal(*self._mean_and_std(self.net(batch)))

    def population_distribution(self, flats: Tensor, batch: dict[str, Tensor]) -> Normal:
        """The Gaussian of row r of `batch` under parameter vector flats[r] (one per row): a population's
        actions in one batched forward instead of loading each vector into the module in turn. The module's
        own parameters are left as they are. (All of the policy's parameters are its net's.)"""
        return Normal(*self._mean_and_std(self.net.population_forward(flats, batch)))

    def _mean_and_std(self, out: Tensor) -> tuple[Tensor, Tensor]:
        mean, raw_log_std = out.chunk(2, dim=-1)
        cfg = self.config
        log_std = cfg.log_std_min + (cfg.log_std_max - cfg.log_std_min) * torch.sigmoid(raw_log_std + self._log_std_offset)
        return mean, log_std.exp()

    def forward(self, batch: dict[str, Tensor], generator: torch.Generator | None = None) -> tuple[Tensor, dict]:
        """Behaviour cloning loss (config.bc_loss): the negative log-likelihood of the demo actions (paper eq. 1),
        or the squared error of the mean summed over action dims (what --algo moved_demo regresses; the std
        then stays near its initial value, moved only through the layers it shares with the mean). The NLL is
        reported either way. In training mode the images are first shifted by up to config.shift_augment
        pixels, here rather than in epg-train's loop so that lerobot-train's batches get them too (drawn from
        `generator`, else torch's global generator, which lerobot-train seeds and checkpoints)."""
        key = self.config.image_key
        if self.training and key is not None:
            batch = {**batch, key: random_shift(batch[key], self.config.shift_augment, generator)}
        dist = self.distribution(batch)
        nll = -dist.log_prob(batch[ACTION]).sum(-1).mean()
        info = {"nll": nll.item(), "std": dist.stddev.mean().item()}
        if self.config.bc_loss == "mse":
            mse = (dist.mean - batch[ACTION]).pow(2).sum(-1).mean()
            return mse, {**info, "mse": mse.item()}
        return nll, info

    def act(self, batch: dict[str, Tensor], deterministic: bool = True) -> Tensor:
        dist = self.distribution(batch)
        return dist.mean if deterministic else dist.sample()

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        return self.act(batch, deterministic=True)  # LeRobot's evaluator: the mean action, as epg-eval

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        return self.select_action(batch)[:, None]

    def get_flat_params(self) -> Tensor:
        return nn.utils.parameters_to_vector(self.parameters()).detach().clone()

    def set_flat_params(self, flat: Tensor) -> None:
        if flat.numel() != self.num_params:
            raise ValueError(f"flat parameter vector has {flat.numel()} entries, the policy has {self.num_params}")
        offset = 0
        with torch.no_grad():  # copy, do not alias: saved weights must own their storage
            for param in self.parameters():
                param.copy_(flat[offset : offset + param.numel()].view_as(param))
                offset += param.numel()

    @property
    def num_params(self) -> int:
        return sum(p.numel() for p in self.parameters())


class EPGValueNetwork(nn.Module):
    """State-value baseline for PPO's advantages, the same architecture as the policy with a scalar head."""

    def __init__(self, config: EPGGaussianConfig) -> None:
        super().__init__()
        self.net = ConvMLP(config, 1)

    def forward(self, batch: dict[str, Tensor]) -> Tensor:
        return self.net(batch).squeeze(-1)
