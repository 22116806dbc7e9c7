"""The registry of `epg-adapt --algo`: each name built from its own config section (--epg.*, --ppo.*, --es.*,
--moved_demo.*) and what it reads from disk, before the run writes anything. `--algo bc` has no entry: the
BC policy is only evaluated."""

from collections.abc import Callable

from epg_lerobot.baselines.es import ES
from epg_lerobot.baselines.moved_demo import MovedDemoBC
from epg_lerobot.baselines.ppo import BCPPO
from epg_lerobot.configs.adapt import AdaptConfig
from epg_lerobot.datasets.moved_demo import load_demo_path
from epg_lerobot.epg.generation import EPG
from epg_lerobot.learning.algorithm import Algorithm
from epg_lerobot.tasks import Task

ALGORITHMS: dict[str, Callable[[AdaptConfig, Task], Algorithm]] = {
    "epg": lambda cfg, task: EPG(cfg.epg),
    "ppo": lambda cfg, task: BCPPO(cfg.ppo),
    "es": lambda cfg, task: ES(cfg.es),
    "moved_demo": lambda cfg, task: MovedDemoBC(cfg.moved_demo, load_demo_path(cfg.dataset.root, cfg.dataset.repo_id), task.scenario),
}


def make_algorithm(cfg: AdaptConfig, task: Task) -> Algorithm | None:
    """`cfg.algo`'s algorithm, not yet set up; None for --algo bc."""
    return ALGORITHMS[cfg.algo](cfg, task) if cfg.algo in ALGORITHMS else None
