"""epg-record: record demonstrations of the door (or any Meta-World task, --task) into a LeRobotDataset (v3),
like lerobot-record for sim: Meta-World's scripted expert, or (--moved_demo) a recorded demo moved with each
episode's door (object).

epg-record                                   # datasets/door_demo: 1 demo + 9 noisy copies
epg-record --task drawer-open-v3             # datasets/drawer-open_demo
epg-record --episodes 5 --augment 4 --noise-std 0.2 --door-offset 0.05 --root /tmp/door5 --video true
epg-record --moved_demo datasets/door_demo --door-region workspace --episodes 44 --root datasets/door_workspace
"""

import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from epg_lerobot.cli import run_cli
from epg_lerobot.envs.task_names import task_folders
from epg_lerobot.envs.task_scenario import SceneFlags, scenario_from_dict
from epg_lerobot.errors import DatasetError
from epg_lerobot.progress import progress_bar
from epg_lerobot.run_dir import interrupts_deferred


@dataclass
class DemoScenario(SceneFlags):
    """The demo's scene: recorded exactly, without jitter, as in the paper. (A subclass, not a default_factory
    argument: draccus rebuilds a nested config from its class defaults as soon as one of its flags is given.)"""

    jitter: float = 0.0  # half-width in m of the per-episode noise on the door's (object's) position and the hand's start


@dataclass
class RecordConfig:
    """The scene (--task and every scenario flag, flat: --door-offset, --camera, ...) plus what and where to record."""

    scenario: DemoScenario = field(default_factory=DemoScenario)  # the scene the demo is recorded in
    repo_id: str | None = None  # the dataset's LeRobot repo id (none: the task's, epg-lerobot/door_demo for the door)
    root: str | None = None  # where the dataset is written (none: the task's, datasets/door_demo for the door)
    episodes: int = 1  # demos (each with its own door where the scene has a --door-region)
    moved_demo: str | None = None  # a dataset whose demo, moved with each episode's door, demonstrates instead of the scripted expert
    augment: int = 9  # noisy-action copies per demo
    noise_std: float = 0.1  # std of the Gaussian action noise of the copies
    seed: int = 0  # picks the demo and noise seeds
    video: bool = False  # store images as AV1 video instead of PNG frames
    overwrite: bool = False  # replace an existing dataset at --root
    resume: bool = False  # add the missing episodes to the dataset at --root
    skip_failed_demos: bool = False  # leave out a demo that fails its task and record the next seed's (else stop)

    def validate_flags(self) -> None:
        """Check every flag; fill in the task's default folder and repo id."""
        default_root, default_repo_id, _ = task_folders(self.scenario.plain().task)
        self.root, self.repo_id = self.root or default_root, self.repo_id or default_repo_id
        if self.episodes < 1:
            raise DatasetError(f"--episodes must be >= 1, got {self.episodes}")
        if self.augment < 0:
            raise DatasetError(f"--augment must be >= 0, got {self.augment}")
        if not 0.0 <= self.noise_std <= 1.0:
            raise DatasetError(f"--noise-std must be in [0, 1] (actions live in [-1, 1]), got {self.noise_std}")
        if self.overwrite and self.resume:
            raise DatasetError("--overwrite and --resume contradict each other; pass one")
        if self.moved_demo and Path(self.moved_demo).resolve() == Path(self.root).resolve():
            raise DatasetError(f"--moved_demo {self.moved_demo} is --root itself: record the moved demos into another folder")


def record(cfg: RecordConfig) -> Path:
    cfg.validate_flags()
    scenario = cfg.scenario.plain().validate()
    if cfg.moved_demo:
        from epg_lerobot.sidecar import check_dataset_task

        check_dataset_task(Path(cfg.moved_demo), scenario.task)
    from epg_lerobot.datasets.moved_demo import demo_teacher, load_demo_path  # the envs: only once the flags are good
    from epg_lerobot.datasets.record import (
        EpisodeSpec,
        augment_episode,
        dataset_features,
        expert_teacher,
        next_episode,
        prepare_root,
        record_demo_episode,
        recorded_episodes,
        write_sidecar,
    )
    from epg_lerobot.envs.vector import make_scenario_env
    from epg_lerobot.sidecar import check_dataset_renderer

    root = Path(cfg.root)
    teacher = demo_teacher(load_demo_path(cfg.moved_demo)) if cfg.moved_demo else expert_teacher
    resuming = prepare_root(root, cfg.overwrite, cfg.resume)
    total = cfg.episodes * (cfg.augment + 1)

    from lerobot.datasets.lerobot_dataset import LeRobotDataset  # heavy import, only once flags are valid

    import datasets

    datasets.disable_progress_bars()  # one bar, ours, per episode

    env = make_scenario_env(scenario)
    recorded: list[EpisodeSpec] = []
    skipped: list[int] = []  # demo seeds whose demo failed its task
    if resuming:
        sidecar = check_dataset_renderer(root)
        recorded, skipped = recorded_episodes(sidecar), sidecar.get("skipped_demo_seeds", [])
        recorded_with = (scenario_from_dict(sidecar["scenario"]).to_dict(), sidecar["noise_std"], sidecar.get("moved_demo"))
        if recorded_with != (scenario.to_dict(), cfg.noise_std, cfg.moved_demo):
            raise DatasetError(
                f"--resume with other settings than {root} was recorded with "
                f"(scenario {sidecar['scenario']}, noise_std {sidecar['noise_std']}, moved_demo {sidecar.get('moved_demo')})"
            )
        dataset = LeRobotDataset.resume(cfg.repo_id, root=root, video_backend="pyav")  # torchcodec does not load here
    else:
        dataset = LeRobotDataset.create(
            cfg.repo_id,
            fps=env.fps,
            features=dataset_features(scenario.image_size, cfg.video),
            root=root,
            robot_type="sawyer",
            use_videos=cfg.video,
            video_backend="pyav",  # naming it spares LeRobot's torchcodec probe
        )
    while len(recorded) < dataset.meta.total_episodes:  # killed between saving an episode and listing it
        recorded.append(next_episode(recorded, cfg.augment, cfg.seed, skipped))
    if len(recorded) >= total:
        print(f"{root} already holds {len(recorded)} episodes of the {total} asked for: nothing to record")
    who = f"the demo of {cfg.moved_demo}, moved," if cfg.moved_demo else "the scripted expert"
    demo_seed, demo_frames = None, []
    bar = progress_bar(total=total, initial=len(recorded), desc="episodes", unit="ep")
    try:
        while len(recorded) < total:
            spec = next_episode(recorded, cfg.augment, cfg.seed, skipped)
            if spec.demo_seed != demo_seed:
                demo_seed, demo_frames = spec.demo_seed, record_demo_episode(env, spec.demo_seed, teacher)
                if not demo_frames[-1]["next.success"][0]:
                    failed = f"{who} {scenario.describe_failure(spec.demo_seed)}"
                    if not cfg.skip_failed_demos:
                        raise DatasetError(
                            f"{failed}: it may be beyond the robot's reach; pass another --seed or a smaller --door-region, "
                            "or --skip_failed_demos true (also with --resume true)"
                        )
                    skipped.append(spec.demo_seed)
                    if len(skipped) > cfg.episodes:
                        raise DatasetError(f"{len(skipped)} demos failed, more than the {cfg.episodes} asked for: is the scene in reach?")
                    bar.write(f"skipped: {failed}", file=sys.stderr)
                    write_sidecar(root, scenario, recorded, skipped, cfg.noise_std, cfg.moved_demo)
                    continue
            frames = demo_frames
            if spec.augmentation:
                frames = augment_episode(demo_frames, cfg.noise_std, np.random.default_rng([cfg.seed, spec.index]))
            for frame in frames:
                dataset.add_frame({**frame, "task": env.task_description})
            with interrupts_deferred():  # LeRobot writes data, info.json and stats.json one after another
                dataset.save_episode()
                recorded.append(spec)
                write_sidecar(root, scenario, recorded, skipped, cfg.noise_std, cfg.moved_demo)
            bar.update(1)
    finally:
        bar.close()
        dataset.clear_episode_buffer()  # an episode cut short is dropped; the saved ones stay
        dataset.finalize()
        env.close()
    skips = f", {len(skipped)} failed demos left out (seeds {skipped})" if skipped else ""
    print(f"recorded {len(recorded)} episodes ({dataset.meta.total_frames} frames){skips} into {root.resolve()} (repo_id {cfg.repo_id})")
    return root


def main(argv: list[str] | None = None) -> int:
    return run_cli(RecordConfig, record, argv)


if __name__ == "__main__":
    raise SystemExit(main())
