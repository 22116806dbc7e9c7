"""epg-adapt: adapt a BC policy to a shifted door with EPG (Cao et al. 2020), or with a baseline.

    epg-adapt --door-offset 0.05                      # EPG from policies/door_bc, sparse reward, 50k env steps
    epg-adapt --door-offset 0.05 --algo ppo           # BC + PPO ("BC + DPPO") at the same budget
    epg-adapt --door-offset 0.1 --algo es --seed 2 --output_dir outputs/es_0.1
    epg-adapt --output_dir outputs/adapt/epg_door0.05_seed0 --resume true   # continue an interrupted run

Writes output_dir/: pretrained_model/ (the adapted policy, LeRobot format), metrics.jsonl (a row per
generation), success.png, adapt_config.json, and checkpoint/ (the last generation: resumable).
"""

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from epg_lerobot.cli import run_cli
from epg_lerobot.envs.scenario import DoorScenario, Offset
from epg_lerobot.epg.generation import EPGConfig
from epg_lerobot.scripts.train import DatasetArgs


@dataclass
class AdaptConfig(DoorScenario):
    """Every DoorScenario flag (the *target* scene), the algorithm's knobs, and the run's bookkeeping."""

    door_offset: Offset = field(default_factory=lambda: Offset(0.05))
    algo: Literal["epg", "ppo", "es", "bc"] = "epg"
    env: str | None = None  # a Gymnasium id (Swimmer-v5, epg_lerobot/SparseSwimmer-v5, ...): state-space EPG, no demo
    policy_path: str = "policies/door_bc"
    dataset: DatasetArgs = field(default_factory=DatasetArgs)
    epg: EPGConfig = field(default_factory=EPGConfig)
    es_lr: float = 1e-4
    env_steps: int = 50_000  # learning budget; evaluation steps are counted apart
    generations: int | None = None  # stop earlier, after this many generations
    eval_episodes: int = 20
    seed: int = 0
    workers: int = 2
    output_dir: str | None = None  # default outputs/adapt/<algo>_door<offset>_seed<seed>
    log_mcap: bool = True  # output_dir/run.mcap, replayable with epg-view
    log_episodes: Literal["elites", "all", "eval", "none"] = "elites"  # which episodes go into the log
    resume: bool = False
    overwrite: bool = False

    def validate(self) -> None:
        if self.env is None:
            self.scenario().validate()
        elif self.algo == "bc":
            raise ValueError("--algo bc needs a BC policy: the state-space experiments start from scratch")
        if self.algo not in ("epg", "ppo", "es", "bc"):
            raise ValueError(f"--algo must be one of epg, ppo, es, bc; got {self.algo!r}")
        self.epg.validate()
        if self.env_steps < 1 or self.eval_episodes < 1:
            raise ValueError("--env_steps and --eval_episodes must be >= 1")
        if self.generations is not None and self.generations < 1:
            raise ValueError(f"--generations must be >= 1, got {self.generations}")
        if self.workers < 0:
            raise ValueError(f"--workers must be >= 0 (0 = in-process), got {self.workers}")
        if self.es_lr <= 0:
            raise ValueError(f"--es_lr must be > 0, got {self.es_lr}")
        if self.resume and self.overwrite:
            raise ValueError("--resume and --overwrite contradict each other; pass one")

    @property
    def out(self) -> Path:
        if self.output_dir:
            return Path(self.output_dir)
        if self.env is not None:
            return Path("outputs/adapt") / f"{self.algo}_{self.env.replace('/', '_')}_seed{self.seed}"
        dx, dy, dz = self.door_offset
        offset = f"{dx:g}" if dx == dy and dz == 0 else f"{dx:g}_{dy:g}_{dz:g}"
        return Path("outputs/adapt") / f"{self.algo}_door{offset}_seed{self.seed}"


def adapt(cfg: AdaptConfig) -> Path:
    from epg_lerobot.epg.run import run_adaptation

    cfg.validate()
    return run_adaptation(cfg)


def main(argv: list[str] | None = None) -> int:
    return run_cli(AdaptConfig, adapt, argv)


if __name__ == "__main__":
    raise SystemExit(main())
