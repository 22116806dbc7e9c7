"""EPG on several processes or machines (paper Algorithm 1: "in parallel in different computer nodes").

torchrun starts one process per rank; `Ranks` is all a rank needs to know of the others:

- rollouts are split round-robin by episode and every rank then holds every episode (`collect`), so fitness,
  selection and the crossover's state set are the same everywhere;
- each elite's PPO runs on one rank, and the improved parameter vectors are summed into place (`sum`);
- the value net, the elite classifier and the distilled child are trained data-parallel: every rank draws
  the same global minibatch, computes the loss on its share of the rows, and gradients are summed
  (`step`), which is the single-process gradient up to float rounding.

Everything goes through torch.distributed collectives on tensors (gloo for CPU tensors, NCCL for CUDA
ones): nothing is pickled between ranks. A single process is the same code with world size 1.
"""

import os
import re
import signal
import socket
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import timedelta

import numpy as np
import torch
import torch.distributed as dist

from epg_lerobot.envs.rollout import Episode, EpisodeJob, PolicyActor
from epg_lerobot.errors import RankLostError


@dataclass(frozen=True)
class Ranks:
    rank: int = 0
    world: int = 1
    nodes: tuple[str, ...] = ()  # per rank, where it runs: "node <torchrun's node rank> (<address>)"

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    def mine(self, n: int, rank: int | None = None) -> list[int]:
        """This rank's (or `rank`'s) share of n work items, round-robin: item i belongs to rank i % world."""
        return list(range(self.rank if rank is None else rank, n, self.world))

    def sum(self, tensor: torch.Tensor) -> torch.Tensor:
        """Sum over ranks, in place; every rank gets the same result."""
        if self.world > 1:
            self._collective("all_reduce", lambda: dist.all_reduce(tensor))
        return tensor

    def broadcast(self, tensor: torch.Tensor) -> torch.Tensor:
        """Rank 0's tensor on every rank, in place."""
        if self.world > 1:
            self._collective("broadcast", lambda: dist.broadcast(tensor, src=0))
        return tensor

    def step(
        self, module: torch.nn.Module, optimizer: torch.optim.Optimizer, idx: torch.Tensor, loss_of: Callable[[torch.Tensor], torch.Tensor]
    ) -> None:
        """One data-parallel optimizer step on the global minibatch `idx`.

        `loss_of(rows)` must return the loss summed over `rows` and divided by the size of the *global*
        minibatch, so that the gradients summed over ranks are those of the single-process mean loss.
        """
        optimizer.zero_grad()
        loss = loss_of(idx[self.rank :: self.world])
        loss.backward()
        if self.world > 1:
            grads = [p.grad if p.grad is not None else torch.zeros_like(p) for p in module.parameters()]
            flat = self.sum(torch.cat([g.reshape(-1) for g in grads]))
            for p, g in zip(module.parameters(), flat.split([g.numel() for g in grads]), strict=True):
                p.grad = g.view_as(p)
        optimizer.step()

    def collect(
        self, envs, jobs: Sequence[EpisodeJob], loaded, actor: PolicyActor, keep_observations: bool = True, on_episode=None
    ) -> list[Episode]:
        """Every rank runs its round-robin share of `jobs` (`EnvPool.collect`); all ranks return all
        episodes, in job order."""
        if self.world == 1:
            return envs.collect(jobs, loaded, actor, keep_observations, on_episode)
        mine = self.mine(len(jobs))
        local = envs.collect([jobs[i] for i in mine], loaded, actor.subset(mine), keep_observations, on_episode)
        return self._gather_episodes(local, jobs, envs, keep_observations)

    def _gather_episodes(self, local: list[Episode], jobs: Sequence[EpisodeJob], envs, keep_observations: bool) -> list[Episode]:
        """All-gather variable-length episodes as padded tensors: lengths and flags first, then each array."""
        owned = [self.mine(len(jobs), r) for r in range(self.world)]
        header = torch.zeros(max(1, len(owned[0])), 3, dtype=torch.int64)  # length, terminated, success
        for k, ep in enumerate(local):
            header[k] = torch.tensor([ep.length, ep.terminated, ep.success])
        headers = self._all_gather(header)
        totals = [int(h[:, 0].sum()) for h in headers]
        fields = {"action": (envs.single_action_space.shape, np.float32), "reward": ((), np.float32)}
        if keep_observations:
            fields.update({f"obs.{k}": (space.shape, space.dtype) for k, space in envs.single_observation_space.items()})
        gathered = {}
        for name, (shape, dtype) in fields.items():
            padded = np.zeros((max(1, *totals), *shape), dtype)
            if local:
                padded[: totals[self.rank]] = np.concatenate([_episode_array(ep, name) for ep in local])
            gathered[name] = [t.numpy() for t in self._all_gather(torch.from_numpy(padded))]
        episodes: list[Episode | None] = [None] * len(jobs)
        for r in range(self.world):
            start = 0
            for k, job_index in enumerate(owned[r]):
                length, terminated, success = (int(v) for v in headers[r][k])
                cut = {name: arrays[r][start : start + length] for name, arrays in gathered.items()}
                episodes[job_index] = Episode(
                    job=jobs[job_index],
                    observations={name[4:]: v for name, v in cut.items() if name.startswith("obs.")},
                    actions=cut["action"],
                    rewards=cut["reward"],
                    terminated=bool(terminated),
                    success=bool(success),
                )
                start += length
        return episodes

    def gather_strings(self, text: str, size: int = 96) -> tuple[str, ...]:
        """Every rank's `text` (UTF-8, at most `size` bytes), in rank order."""
        data = torch.zeros(size, dtype=torch.uint8)
        encoded = text.encode()[:size]
        data[: len(encoded)] = torch.tensor(list(encoded), dtype=torch.uint8)
        return tuple(bytes(t.tolist()).rstrip(b"\0").decode(errors="replace") for t in self._all_gather(data))

    def _all_gather(self, tensor: torch.Tensor) -> list[torch.Tensor]:
        out = [torch.empty_like(tensor) for _ in range(self.world)]
        self._collective("all_gather", lambda: dist.all_gather(out, tensor.contiguous()))
        return out

    def _collective(self, name: str, call: Callable) -> None:
        try:
            call()
        except RuntimeError as err:  # gloo reports a vanished peer as a connection error
            first_line = str(err).splitlines()[0][:200]
            raise RankLostError(
                f"{self.where(self.rank)}: lost {self.lost_peers(first_line)} during {name} ({err.__class__.__name__}: {first_line}). "
                "The run's last checkpoint is kept; rerun the same command with --resume true (on every node) to continue from it."
            ) from err

    def where(self, rank: int) -> str:
        return f"rank {rank}/{self.world}" + (f" on {self.nodes[rank]}" if self.nodes else "")

    def lost_peers(self, gloo_error: str) -> str:
        """The other ranks whose address the gloo error names (it says whose connection broke), else all others."""
        addresses = re.findall(r"\[([0-9A-Fa-f.:]+)\]:\d+", gloo_error)
        others = [r for r in range(self.world) if r != self.rank]
        named = [r for r in others if self.nodes and any(self.nodes[r].endswith(f"({a})") for a in addresses)]
        return ", ".join(self.where(r) for r in named or others)


def _episode_array(episode: Episode, name: str) -> np.ndarray:
    if name == "action":
        return episode.actions
    if name == "reward":
        return episode.rewards
    return episode.observations[name[4:]]


SINGLE = Ranks()


def _exit_on_sigterm(signum, frame) -> None:
    raise SystemExit(128 + signum)


def init_ranks() -> Ranks:
    """Join the process group torchrun set up (RANK/WORLD_SIZE in the environment); a plain run is SINGLE.

    SIGTERM (what torchrun sends the survivors when a rank dies) becomes SystemExit, so `finally` blocks run
    and rank 0's MCAP log is closed readable.
    """
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world == 1:
        return SINGLE
    if not dist.is_initialized():
        backend = "cpu:gloo,cuda:nccl" if torch.cuda.is_available() else "gloo"
        dist.init_process_group(backend=backend, timeout=timedelta(minutes=30))
    signal.signal(signal.SIGTERM, _exit_on_sigterm)
    ranks = Ranks(dist.get_rank(), dist.get_world_size())
    return Ranks(ranks.rank, ranks.world, ranks.gather_strings(this_node()))


def this_node() -> str:
    """Where this rank runs: torchrun's node rank and the address this machine reaches the rendezvous host by
    (a UDP socket's connect sends nothing; it only picks the route)."""
    host, port = os.environ.get("MASTER_ADDR", "127.0.0.1"), int(os.environ.get("MASTER_PORT", "29500"))
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.connect((host, port))
            address = probe.getsockname()[0]
    except OSError:
        address = socket.gethostname()
    return f"node {os.environ.get('GROUP_RANK', '0')} ({address})"


def close_ranks(ranks: Ranks) -> None:
    if ranks.world > 1 and dist.is_initialized():
        dist.destroy_process_group()
