"""Behaviour cloning of the epg_gaussian policy on a LeRobotDataset (paper eq. 1): what `epg-train` runs.

Layout of the output dir, as lerobot-train: checkpoints/<step>/{pretrained_model,training_state}/,
checkpoints/last -> newest, and pretrained_model/ (the final policy), train_log.jsonl and loss.png.
"""

import dataclasses
import json
from pathlib import Path

import draccus
import torch

from epg_lerobot.configs.train import TrainConfig
from epg_lerobot.datasets.loading import check_policy_matches_dataset, load_all_frames, open_dataset
from epg_lerobot.plots import save_curve
from epg_lerobot.policies.loading import LoadedPolicy, load_policy, save_policy
from epg_lerobot.progress import progress_bar
from epg_lerobot.run_dir import check_resumed_config, clear_output_dir, output_dir_lock

BATCH_RNG_FILE = "batch_generator.safetensors"


def build_policy(cfg: TrainConfig, dataset) -> LoadedPolicy:
    if cfg.policy_path:
        loaded = load_policy(cfg.policy_path)
        check_policy_matches_dataset(loaded.policy.config, dataset.meta.features)
        loaded.policy.train()
        return loaded
    from lerobot.policies.factory import make_policy, make_pre_post_processors

    from epg_lerobot.policies.epg_gaussian.configuration_epg_gaussian import EPGGaussianConfig

    config = EPGGaussianConfig(**dataclasses.asdict(cfg.policy))
    policy = make_policy(config, ds_meta=dataset.meta)  # validates features before any training
    pre, post = make_pre_post_processors(config, dataset_stats=dataset.meta.stats)
    return LoadedPolicy(policy, pre, post)


TRAIN_CONFIG = "train_config.json"
RESUMABLE = {"steps", "save_freq", "log_freq", "resume", "overwrite", "output_dir"}
OUTPUT_MARKERS = ("pretrained_model", "checkpoints", TRAIN_CONFIG)  # what an epg-train run writes (its config first)


def check_output_dir(out: Path, cfg: TrainConfig) -> Path | None:
    """The checkpoint to resume from, if any (the same run: flags other than RESUMABLE unchanged), or None
    for a fresh run that may write there; nothing is written or deleted."""
    last = out / "checkpoints" / "last"
    if cfg.resume:
        if not last.exists():
            raise FileNotFoundError(f"--resume: no checkpoint at {last}")
        check_resumed_config(out / TRAIN_CONFIG, draccus.encode(cfg), RESUMABLE)
        return last.resolve()
    clear_output_dir(out, cfg.overwrite, OUTPUT_MARKERS, "an epg-train output", check_only=True)
    return None


def start_output_dir(out: Path, cfg: TrainConfig) -> None:
    """A fresh run's folder: what --overwrite replaces goes (never a folder that is not a training run)."""
    clear_output_dir(out, cfg.overwrite, OUTPUT_MARKERS, "an epg-train output")
    (out / TRAIN_CONFIG).write_text(json.dumps(draccus.encode(cfg), indent=2))


def save_checkpoint(out: Path, step: int, loaded: LoadedPolicy, optimizer, generator: torch.Generator, meta: dict) -> Path:
    from lerobot.optim.optimizers import save_optimizer_state
    from lerobot.utils.random_utils import save_rng_state
    from safetensors.torch import save_file

    ckpt = out / "checkpoints" / f"{step:06d}"
    save_policy(ckpt / "pretrained_model", loaded, **meta)
    state_dir = ckpt / "training_state"
    state_dir.mkdir(parents=True, exist_ok=True)
    save_optimizer_state(optimizer, state_dir)
    save_rng_state(state_dir)
    save_file({"state": generator.get_state()}, state_dir / BATCH_RNG_FILE)
    (state_dir / "training_step.json").write_text(json.dumps({"step": step}))
    last = out / "checkpoints" / "last"
    last.unlink(missing_ok=True)
    last.symlink_to(ckpt.name)
    return ckpt


def train_bc(cfg: TrainConfig) -> Path:
    """epg-train's run (flags already validated): refuse what does not fit before anything is written, then
    train under the output dir's lock, checkpointing every --save_freq steps and on Ctrl-C."""
    out = Path(cfg.output_dir)
    resume_from = check_output_dir(out, cfg)
    dataset = open_dataset(cfg.dataset.repo_id, cfg.dataset.root)
    torch.manual_seed(cfg.seed)
    if resume_from is not None:
        cfg.policy_path = str(resume_from / "pretrained_model")
    loaded = build_policy(cfg, dataset)  # a policy that does not fit the dataset is refused before anything is written
    with output_dir_lock(out, "epg-train run"):
        if resume_from is None:
            start_output_dir(out, cfg)
        return _train(cfg, out, dataset, loaded, resume_from)


def _train(cfg: TrainConfig, out: Path, dataset, loaded: LoadedPolicy, resume_from: Path | None) -> Path:
    policy = loaded.policy
    optimizer = torch.optim.Adam(policy.parameters(), lr=policy.config.optimizer_lr)
    start = 0
    generator = torch.Generator().manual_seed(cfg.seed)  # minibatches and shifts: resumable, unlike the global RNG
    if resume_from is not None:
        from lerobot.optim.optimizers import load_optimizer_state
        from lerobot.utils.random_utils import load_rng_state
        from safetensors.torch import load_file

        state_dir = resume_from / "training_state"
        optimizer = load_optimizer_state(optimizer, state_dir)
        load_rng_state(state_dir)
        generator.set_state(load_file(state_dir / BATCH_RNG_FILE)["state"])
        start = json.loads((state_dir / "training_step.json").read_text())["step"]
    frames = load_all_frames(dataset, loaded)
    meta = {"dataset": {"repo_id": cfg.dataset.repo_id, "root": str(cfg.dataset.root)}, "task": cfg.task, "trained_by": "epg-train"}
    log_path = out / "train_log.jsonl"
    out.mkdir(parents=True, exist_ok=True)
    policy.train()
    step = start
    bar = progress_bar(range(start, cfg.steps), desc="bc", initial=start, total=cfg.steps, unit="step")
    try:
        with log_path.open("a") as log:
            for step in bar:
                idx = torch.randint(0, len(frames["action"]), (cfg.batch_size,), generator=generator)
                batch = {k: v[idx] for k, v in frames.items()}
                loss, info = policy(batch, generator=generator)  # the image shifts draw from it too
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
                if (step + 1) % cfg.log_freq == 0:
                    bar.set_postfix(nll=f"{info['nll']:.3f}", std=f"{info['std']:.3f}")
                    log.write(json.dumps({"step": step + 1, **info}) + "\n")
                if (step + 1) % cfg.save_freq == 0:
                    save_checkpoint(out, step + 1, loaded, optimizer, generator, meta)
            step = cfg.steps
    except KeyboardInterrupt:
        save_checkpoint(out, step, loaded, optimizer, generator, meta)
        raise
    if resume_from is None or step > start:
        save_checkpoint(out, cfg.steps, loaded, optimizer, generator, meta)
    policy.eval()
    save_policy(out / "pretrained_model", loaded, **meta)
    rows = [json.loads(line) for line in log_path.read_text().splitlines()]
    save_curve(
        out / "loss.png", [r["step"] for r in rows], {"NLL of demo actions": [r["nll"] for r in rows]}, "step", "NLL", "behaviour cloning"
    )
    print(f"saved the BC policy to {(out / 'pretrained_model').resolve()}")
    return out / "pretrained_model"
