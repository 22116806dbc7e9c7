"""The configuration of `epg-adapt` (`AdaptConfig`): the target scene, the algorithm's knobs and the run's
bookkeeping, one dataclass as LeRobot's CLIs have. It imports no torch, so --help and a bad flag answer at once."""

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal, get_args

from epg_lerobot.baselines.configuration_bc_ppo import BCPPOConfig
from epg_lerobot.baselines.configuration_es import ESConfig
from epg_lerobot.baselines.configuration_moved_demo import MovedDemoConfig
from epg_lerobot.configs.dataset import DatasetArgs
from epg_lerobot.curriculum import CurriculumConfig
from epg_lerobot.envs.scenario import MAX_STRATA, Offset, Reward
from epg_lerobot.envs.task_names import task_folders
from epg_lerobot.envs.task_scenario import SceneFlags
from epg_lerobot.epg.configuration_epg import EPGConfig
from epg_lerobot.seeds import check_run_seed

if TYPE_CHECKING:
    from epg_lerobot.tasks import Task

Algo = Literal["epg", "ppo", "es", "bc", "moved_demo"]  # named: draccus shows a field's help only where its type is a plain name
LoggedEpisodes = Literal["elites", "all", "eval", "none"]  # named: draccus shows a field's help only where its type is a plain name


@dataclass
class TargetScenario(SceneFlags):
    """The scene to adapt to: by default the task's object (the door) 5 cm off the demo's. (A subclass, not a default_factory
    argument: draccus rebuilds a nested config from its class defaults as soon as one of its flags is given.)"""

    door_offset: Offset = field(default_factory=lambda: Offset(0.05))  # door's (task object's) shift in m: "0.05" or "dx,dy,dz"
    reward: Reward | None = None  # sparse: 1 on success; dense: Meta-World's; progress: else half the way (none: door sparse, a task's)


@dataclass
class AdaptConfig:
    """The target scene (--task and every scenario flag, flat: --door-offset 0.05), the algorithm's knobs, and
    the run's bookkeeping."""

    scenario: TargetScenario = field(default_factory=TargetScenario)  # the target scene
    algo: Algo = "epg"  # EPG, a baseline (BC + PPO, ES, BC alone), or BC on the demo moved to each door (moved_demo)
    env: str | None = None  # a Gymnasium id (Swimmer-v5, epg_lerobot/SparseSwimmer-v5, ...): state-space EPG, no demo
    policy_path: str | None = None  # the BC policy to adapt (also --policy.path; none: the task's, policies/door_bc for the door)
    dataset: DatasetArgs = field(default_factory=DatasetArgs)
    epg: EPGConfig = field(default_factory=EPGConfig)  # --algo epg
    ppo: BCPPOConfig = field(default_factory=BCPPOConfig)  # --algo ppo
    es: ESConfig = field(default_factory=ESConfig)  # --algo es
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)  # with --door-region: start near the demo's door, widen
    moved_demo: MovedDemoConfig = field(default_factory=MovedDemoConfig)  # --algo moved_demo
    env_steps: int = 20_000  # learning budget; evaluation steps are counted apart
    generations: int | None = None  # stop earlier, after this many generations
    eval_episodes: int = 20  # validation episodes per generation (the learning curve)
    eval_strata: int = 0  # with a region: validation doors over its N x N cells in turn, as many in each (0: uniform draws)
    eval_every: int = 1  # validate every k-th generation's child, and always the last; nothing learnt depends on it
    test_episodes: int = 100  # test episodes of the final policy (0: none), seeds never used for anything else
    # return the best-validated policy at the target (the start included; ties: the later), not the last; default: on for one
    # scene of a task, off over a region (20 validation episodes cannot see its weak cells) and for --env (not measured)
    keep_best: bool | None = None
    stop_at_success: float | None = None  # end the run once validation at the target holds this rate (0-1), then test
    stop_generations: int = 2  # validated generations in a row --stop_at_success must hold
    seed: int = 0  # run seed in [0, 999]: every random draw and seed range derives from it
    workers: int = 2  # env worker processes per rank (0: step the envs in the rank's own process)
    envs: int = 1  # sub-envs per rank, at least one per worker, spread over them (several busy ones share each forward pass)
    nproc: int = 1  # ranks on this machine: >1 launches this command under torchrun --standalone
    train_threads: int = 0  # torch threads of the training passes (the env workers wait); 0: cores per rank (image), 1 (MLP)
    output_dir: str | None = None  # default outputs/adapt/<algo>_door<offset>_seed<seed>
    log_mcap: bool = True  # output_dir/run.mcap, replayable with epg-view
    log_episodes: LoggedEpisodes = "elites"  # which episodes go into run.mcap
    resume: bool = False  # continue the run in --output_dir from its checkpoint
    overwrite: bool = False  # replace an existing run in --output_dir

    def validate(self) -> None:
        """Check every flag; fill in the task's default policy and dataset folders."""
        if self.env is None:
            task = self.scenario.validate().plain().task
            self.policy_path = self.policy_path or task_folders(task)[2]
            self.dataset = self.dataset.for_task(task)
        elif self.algo == "bc":
            raise ValueError("--algo bc needs a BC policy: the state-space experiments start from scratch")
        if self.algo not in get_args(Algo):
            raise ValueError(f"--algo must be one of {', '.join(get_args(Algo))}; got {self.algo!r}")
        self.epg.validate()
        self.ppo.validate()
        self.es.validate()
        self.curriculum.validate()
        self.moved_demo.validate()
        scene = self.scenario.plain() if self.env is None else None
        if self.algo == "moved_demo" and (self.env is not None or self.nproc > 1 or self.curriculum.enabled):
            raise ValueError("--algo moved_demo runs the door demo in one process: drop --env, --nproc, --curriculum.start")
        if self.algo == "epg" and self.epg.accept_strata and (scene is None or scene.region_spec is None):
            raise ValueError("--epg.accept_strata draws acceptance doors from a region's cells: it needs --door-region / --object-region")
        if self.algo == "epg" and self.epg.focus_failed:
            if scene is None or scene.region_spec is None:
                raise ValueError("--epg.focus_failed draws doors from a region's cells: it needs --door-region / --object-region")
            if self.nproc > 1:
                raise ValueError("--epg.focus_failed reads the run's rows, which only rank 0 keeps on resume: drop --nproc")
            if self.epg.accept_weighted and scene.region_strata:
                raise ValueError("--epg.accept_weighted weighs doors against a uniform draw over the region: drop --region_strata")
        if self.eval_strata and (scene is None or scene.region_spec is None):
            raise ValueError("--eval_strata spreads the validation doors over a region's cells: it needs --door-region / --object-region")
        if not 0 <= self.eval_strata <= MAX_STRATA:
            raise ValueError(f"--eval_strata is cells a side, in [0, {MAX_STRATA}] (0: uniform validation doors), got {self.eval_strata}")
        if self.keep_best is None:
            self.keep_best = scene is not None and scene.region_spec is None and not self.curriculum.enabled
        if self.curriculum.enabled and (scene is None or not self.curriculum.can_stage(scene)):
            raise ValueError(
                "--curriculum.walks scene needs a door whose handle is moved or which starts ajar (--handle-offset, --door-angle)"
                if self.curriculum.walks == "scene"
                else "--curriculum.start needs a --door-region to widen (e.g. --door-region workspace) or a non-zero "
                "--door-offset to walk out to"
            )
        for name in ("env_steps", "eval_episodes", "eval_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"--{name} must be >= 1, got {getattr(self, name)}")
        if self.stop_at_success is not None:
            if self.env is not None:
                raise ValueError("--stop_at_success reads validation success; a Gym run validates returns: drop it")
            if not 0 < self.stop_at_success <= 1:
                raise ValueError(f"--stop_at_success is a success rate in (0, 1], got {self.stop_at_success}")
        if self.stop_generations < 1:
            raise ValueError(f"--stop_generations must be >= 1, got {self.stop_generations}")
        if self.test_episodes < 0:
            raise ValueError(f"--test_episodes must be >= 0, got {self.test_episodes}")
        check_run_seed(self.seed)
        if self.generations is not None and self.generations < 1:
            raise ValueError(f"--generations must be >= 1, got {self.generations}")
        if self.nproc < 1:
            raise ValueError(f"--nproc must be >= 1, got {self.nproc}")
        if self.workers < 0:
            raise ValueError(f"--workers must be >= 0 (0 = in-process), got {self.workers}")
        if self.envs < 1:
            raise ValueError(f"--envs must be >= 1, got {self.envs}")
        if self.train_threads < 0:
            raise ValueError(f"--train_threads must be >= 0 (0: chosen for this machine), got {self.train_threads}")
        if self.resume and self.overwrite:
            raise ValueError("--resume and --overwrite contradict each other; pass one")

    def task(self) -> "Task":
        from epg_lerobot.tasks import GymTask, ImageTask

        return GymTask(self.env) if self.env is not None else ImageTask(self.scenario.plain(), self.policy_path)

    @property
    def out(self) -> Path:
        return Path(self.output_dir) if self.output_dir else Path("outputs/adapt") / f"{self.algo}_{self.task().dir_name}_seed{self.seed}"
