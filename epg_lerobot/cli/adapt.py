"""epg-adapt: adapt a BC policy to a shifted door with EPG (Cao et al. 2020), or with a baseline.

    epg-adapt --door-offset 0.05                      # EPG from policies/door_bc, sparse reward, 20k env steps
    epg-adapt --door-offset 0.05 --algo ppo           # BC + PPO ("BC + DPPO") at the same budget
    epg-adapt --door-offset 0.1 --algo es --seed 2 --output_dir outputs/es_0.1
    epg-adapt --output_dir outputs/adapt/epg_door0.05_seed0 --resume true   # continue an interrupted run
    epg-adapt --door-offset 0.05 --nproc 2 --workers 0   # the population split over 2 processes (torchrun)
    torchrun --nnodes 2 --nproc-per-node 1 --rdzv-backend c10d --rdzv-endpoint HOST:29400 -m epg_lerobot.cli.adapt ...

Writes output_dir/: pretrained_model/ (the adapted policy, LeRobot format), metrics.jsonl (a row per
generation, validation seeds), test.json (the final policy on held-out test seeds), success.png,
adapt_config.json, and checkpoint/ (the last generation: resumable).
"""

import os
import subprocess
import sys
from pathlib import Path

from epg_lerobot.cli import normalize_flags, pop_flag, run_cli
from epg_lerobot.configs.adapt import AdaptConfig
from epg_lerobot.envs.worker_server import start_early
from epg_lerobot.errors import RankLostError


def adapt(cfg: AdaptConfig, argv: list[str] = ()) -> Path:
    cfg.validate()
    if cfg.workers:
        start_early()  # the env workers' modules import on the other core while this process imports its own
    from epg_lerobot.adapt import prepare_output, run_adaptation  # torch and the envs: only once the flags are good

    if "WORLD_SIZE" not in os.environ:  # the output dir first, before a policy or dataset loads (and not in every rank)
        prepare_output(cfg.out, cfg, check_only=True)
    if cfg.nproc > 1 and "WORLD_SIZE" not in os.environ:
        return launch(cfg, argv)
    return run_adaptation(cfg)


def launch(cfg: AdaptConfig, argv: list[str]) -> Path:
    """`torchrun --standalone --nproc-per-node N -m epg_lerobot.cli.adapt <the same flags>`."""
    from epg_lerobot.checkpoint import CHECKPOINT

    _, flags = pop_flag(normalize_flags(argv), "nproc")  # torchrun would read --nproc as its own --nproc-per-node
    command = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        f"--nproc-per-node={cfg.nproc}",
        "-m",
        "epg_lerobot.cli.adapt",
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

    argv = sys.argv[1:] if argv is None else argv
    return run_cli(AdaptConfig, lambda cfg: adapt(cfg, argv), argv, errors=(RankLostError, RankFailedError))


if __name__ == "__main__":
    raise SystemExit(main())
