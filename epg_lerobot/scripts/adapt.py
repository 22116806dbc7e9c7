"""epg-adapt: adapt a BC policy to a shifted door with EPG (Cao et al. 2020), or with a baseline.

    epg-adapt --door-offset 0.05                      # EPG from policies/door_bc, sparse reward, 20k env steps
    epg-adapt --door-offset 0.05 --algo ppo           # BC + PPO ("BC + DPPO") at the same budget
    epg-adapt --door-offset 0.1 --algo es --seed 2 --output_dir outputs/es_0.1
    epg-adapt --output_dir outputs/adapt/epg_door0.05_seed0 --resume true   # continue an interrupted run
    epg-adapt --door-offset 0.05 --nproc 2 --workers 0   # the population split over 2 processes (torchrun)
    torchrun --nnodes 2 --nproc-per-node 1 --rdzv-backend c10d --rdzv-endpoint HOST:29400 -m epg_lerobot.scripts.adapt ...

Writes output_dir/: pretrained_model/ (the adapted policy, LeRobot format), metrics.jsonl (a row per
generation, validation seeds), test.json (the final policy on held-out test seeds), success.png,
adapt_config.json, and checkpoint/ (the last generation: resumable).
"""

import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from epg_lerobot.cli import normalize_flags, pop_flag, run_cli
from epg_lerobot.datasets.loading import DatasetArgs
from epg_lerobot.envs.scenario import DoorScenario, Offset
from epg_lerobot.epg.generation import EPGConfig
from epg_lerobot.seeds import check_run_seed

Algo = Literal["epg", "ppo", "es", "bc"]  # named: draccus shows a field's help only where its type is a plain name
LoggedEpisodes = Literal["elites", "all", "eval", "none"]  # named: draccus shows a field's help only where its type is a plain name


@dataclass
class AdaptConfig(DoorScenario):
    """Every DoorScenario flag (the *target* scene), the algorithm's knobs, and the run's bookkeeping."""

    door_offset: Offset = field(default_factory=lambda: Offset(0.05))  # door shift of the target scene in m: "0.05" (dx = dy) or "dx,dy,dz"
    algo: Algo = "epg"  # EPG, or a baseline: BC + PPO, ES, BC alone
    env: str | None = None  # a Gymnasium id (Swimmer-v5, epg_lerobot/SparseSwimmer-v5, ...): state-space EPG, no demo
    policy_path: str = "policies/door_bc"  # the BC policy to adapt (also --policy.path)
    dataset: DatasetArgs = field(default_factory=DatasetArgs)
    epg: EPGConfig = field(default_factory=EPGConfig)
    es_lr: float = 1e-4  # ES step size (--algo es)
    env_steps: int = 20_000  # learning budget; evaluation steps are counted apart
    generations: int | None = None  # stop earlier, after this many generations
    eval_episodes: int = 20  # validation episodes per generation (the learning curve)
    test_episodes: int = 100  # test episodes of the final policy (0: none), seeds never used for anything else
    seed: int = 0  # run seed in [0, 999]: every random draw and seed range derives from it
    workers: int = 2  # env worker processes per rank (0: step the envs in the rank's own process)
    nproc: int = 1  # ranks on this machine: >1 launches this command under torchrun --standalone
    output_dir: str | None = None  # default outputs/adapt/<algo>_door<offset>_seed<seed>
    log_mcap: bool = True  # output_dir/run.mcap, replayable with epg-view
    log_episodes: LoggedEpisodes = "elites"  # which episodes go into run.mcap
    resume: bool = False  # continue the run in --output_dir from its checkpoint
    overwrite: bool = False  # replace an existing run in --output_dir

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
        if self.test_episodes < 0:
            raise ValueError(f"--test_episodes must be >= 0, got {self.test_episodes}")
        check_run_seed(self.seed)
        if self.generations is not None and self.generations < 1:
            raise ValueError(f"--generations must be >= 1, got {self.generations}")
        if self.nproc < 1:
            raise ValueError(f"--nproc must be >= 1, got {self.nproc}")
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


def adapt(cfg: AdaptConfig, argv: list[str] = ()) -> Path:
    from epg_lerobot.epg.run import prepare_output, run_adaptation

    cfg.validate()
    if cfg.nproc > 1 and "WORLD_SIZE" not in os.environ:
        prepare_output(cfg.out, cfg, check_only=True)  # fail here, not in every rank
        return launch(cfg, argv)
    return run_adaptation(cfg)


def launch(cfg: AdaptConfig, argv: list[str]) -> Path:
    """`torchrun --standalone --nproc-per-node N -m epg_lerobot.scripts.adapt <the same flags>`."""
    from epg_lerobot.epg.run import CHECKPOINT

    _, flags = pop_flag(normalize_flags(argv), "nproc")  # torchrun would read --nproc as its own --nproc-per-node
    command = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        f"--nproc-per-node={cfg.nproc}",
        "-m",
        "epg_lerobot.scripts.adapt",
        *flags,
    ]
    process = subprocess.Popen(command)
    try:
        code = process.wait()
    except KeyboardInterrupt:  # torchrun got the same Ctrl-C and stops its ranks; wait for rank 0's log to close
        process.wait()
        raise
    if code != 0:
        raise RankFailedError(
            f"a rank of the {cfg.nproc}-process run stopped (exit code {code}; its error is above). "
            f"The last checkpoint in {cfg.out / CHECKPOINT} is kept: rerun with --resume true to continue."
        )
    return cfg.out


class RankFailedError(RuntimeError):
    """A rank of a multi-process run failed."""


def main(argv: list[str] | None = None) -> int:
    from epg_lerobot.distributed import RankLostError

    argv = sys.argv[1:] if argv is None else argv
    return run_cli(AdaptConfig, lambda cfg: adapt(cfg, argv), argv, errors=(RankLostError, RankFailedError))


if __name__ == "__main__":
    raise SystemExit(main())
