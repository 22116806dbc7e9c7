"""epg-train: behaviour cloning of the epg_gaussian image policy on a LeRobotDataset (paper eq. 1).

    epg-train                                            # datasets/door_demo -> policies/door_bc (--overwrite true to redo)
    epg-train --dataset.root /tmp/d --output_dir outputs/bc --steps 500 --policy.hidden_dim 64
    epg-train --output_dir outputs/bc --resume true      # continue from the last checkpoint
    epg-train --policy.path policies/door_bc --output_dir outputs/finetune --dataset.root /tmp/d

Layout of output_dir, as lerobot-train: checkpoints/<step>/{pretrained_model,training_state}/,
checkpoints/last -> newest, and pretrained_model/ (the final policy), train_log.jsonl and loss.png.
"""

from pathlib import Path

from epg_lerobot.cli import run_cli
from epg_lerobot.configs.train import TrainConfig
from epg_lerobot.envs.scenario import DOOR_TASK


def train(cfg: TrainConfig) -> Path:
    cfg.validate()
    fill_task_folders(cfg)
    from epg_lerobot.bc import train_bc  # torch and LeRobot: only once the flags are good

    return train_bc(cfg)


def fill_task_folders(cfg: TrainConfig) -> None:
    """The task is --task, or the dataset's own; its default dataset and policy folders where none was given."""
    from epg_lerobot.envs.task_names import check_task, task_folders
    from epg_lerobot.sidecar import check_dataset_task, dataset_task

    given = cfg.dataset.root and dataset_task(cfg.dataset.root)
    cfg.task = check_task(cfg.task) if cfg.task else given or DOOR_TASK
    cfg.dataset = cfg.dataset.for_task(cfg.task)
    cfg.output_dir = cfg.output_dir or task_folders(cfg.task)[2]
    check_dataset_task(cfg.dataset.root, cfg.task)


def main(argv: list[str] | None = None) -> int:
    return run_cli(TrainConfig, train, argv)


if __name__ == "__main__":
    raise SystemExit(main())
