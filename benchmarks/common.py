"""What the benchmarks share: where they write, the env-only yardstick, and the run epg-adapt would build."""

import os
import time
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from epg_lerobot.adapt import load_demo, training_threads  # noqa: E402
from epg_lerobot.cli import parse_config  # noqa: E402
from epg_lerobot.configs.adapt import AdaptConfig  # noqa: E402
from epg_lerobot.learning.context import AdaptContext  # noqa: E402
from epg_lerobot.policies.epg_gaussian.modeling_epg_gaussian import EPGValueNetwork  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "outputs" / "bench"


def env_only_rate(envs, steps: int) -> float:
    """Env steps per second with random actions on an EnvPool (every sub-env each step), no policy."""
    rng, everyone = np.random.default_rng(0), list(range(envs.num_envs))
    envs.reset(everyone, everyone)
    start = time.perf_counter()
    for _ in range(steps // envs.num_envs):
        actions = rng.uniform(-1, 1, (envs.num_envs, *envs.single_action_space.shape)).astype(np.float32)
        ended = [i for i, step in zip(everyone, envs.step(everyone, actions), strict=True) if step.terminated or step.truncated]
        envs.reset(ended, [int(rng.integers(1 << 30)) for _ in ended])
    return (steps // envs.num_envs) * envs.num_envs / (time.perf_counter() - start)


@dataclass
class Run:
    cfg: AdaptConfig
    task: object
    loaded: object
    envs: object
    ctx: AdaptContext


def build_run(flags: list[str]) -> Run:
    """The run epg-adapt would build from `flags` (one process; rollouts on one thread), before its first generation."""
    cfg = parse_config(AdaptConfig, flags)
    cfg.validate()
    task = cfg.task()
    torch.manual_seed(cfg.seed)
    loaded = task.load_policy()
    torch.set_num_threads(1)  # as the runner
    envs = task.make_envs(cfg.workers, cfg.envs)
    demo = load_demo(cfg, task, loaded)
    value_net = EPGValueNetwork(loaded.policy.config)
    ctx = AdaptContext(loaded, value_net, envs, cfg.seed, demo, return_bounds=task.return_bounds, train_threads=training_threads(cfg, task))
    return Run(cfg, task, loaded, envs, ctx)
