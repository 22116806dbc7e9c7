"""What an adaptation run adapts in, as one small object per kind: the shifted door (from the BC policy) or a
Gymnasium state-space env (from a fresh MLP, the paper's Gym experiments). The runner asks its task for the
policy, the envs, a held-out evaluation and how to name and plot the run; it holds no door-versus-Gym branch.
"""

from dataclasses import dataclass

from epg_lerobot.distributed import Ranks
from epg_lerobot.envs.gym_envs import make_state_env, make_state_pool
from epg_lerobot.envs.rollout import Episode
from epg_lerobot.envs.scenario import DOOR_TASK
from epg_lerobot.envs.task_scenario import Scenario
from epg_lerobot.envs.vector import make_image_pool
from epg_lerobot.evaluation import evaluate, evaluate_state_env
from epg_lerobot.policies.epg_gaussian.configuration_epg_gaussian import PolicyFeatureError
from epg_lerobot.policies.loading import LoadedPolicy, load_policy, make_state_policy
from epg_lerobot.seeds import SeedRange


def check_policy_matches_env(config, scenario: Scenario) -> None:
    if config.image_size != scenario.image_size:
        raise PolicyFeatureError(
            f"the policy sees {config.image_size}x{config.image_size} images, the env renders "
            f"{scenario.image_size}x{scenario.image_size}: pass --image_size {config.image_size}"
        )
    if config.camera is not None and config.camera != scenario.camera:
        raise PolicyFeatureError(
            f"the policy learnt from the {config.camera} camera's images, the env shows it {scenario.camera}'s: "
            f"pass --camera {config.camera}"
        )
    if config.action_dim != 4:
        raise PolicyFeatureError(f"the {scenario.task} env takes 4-D actions, the policy outputs {config.action_dim}")


def policy_task(meta: dict) -> str | None:
    """The task a saved policy learnt: epg-train stamps its dataset's, epg-adapt its scenario's (the door's names
    none); None for a policy of stock lerobot-train."""
    if "task" in meta:
        return meta["task"]
    return meta["scenario"].get("task", DOOR_TASK) if "scenario" in meta else None


def check_policy_task(meta: dict, task: str, path) -> None:
    learnt = policy_task(meta)
    if learnt is not None and learnt != task:
        raise PolicyFeatureError(
            f"{path} was trained on {learnt}, this run's task is {task}: pass --task {learnt} or another --policy.path"
        )


def check_policy_fits(loaded: LoadedPolicy, scenario: Scenario, path) -> None:
    """Refuse an image policy the scene would mislead: another task than it learnt (said first: the camera, size and
    actions of another task's policy are symptoms of that), other images (size, camera) or actions."""
    check_policy_task(loaded.meta, scenario.task, path)
    check_policy_matches_env(loaded.policy.config, scenario)


@dataclass
class ImageTask:
    """The door in `scenario`, adapted from the image policy at `policy_path`; success is what counts."""

    scenario: Scenario
    policy_path: str
    metric = "success_rate"
    curve = ("success.png", "success rate (held-out)")
    uses_demo = True  # EPG's crossover may lean on the demonstration (eq. 10)
    renders = True  # its policies are stamped with the renderer they saw

    @property
    def name(self) -> str:
        return self.scenario.name

    @property
    def dir_name(self) -> str:
        return self.scenario.dir_name

    @property
    def identity(self) -> dict:
        """What the saved policy and test report say it was adapted in."""
        return {"scenario": self.scenario.to_dict()}

    @property
    def return_bounds(self) -> tuple[float, float] | None:
        return self.scenario.return_bounds

    @property
    def log_scene(self) -> Scenario:
        """What a run log replays its episodes in."""
        return self.scenario

    def load_policy(self) -> LoadedPolicy:
        loaded = load_policy(self.policy_path)
        check_policy_fits(loaded, self.scenario, self.policy_path)
        return loaded

    def make_envs(self, workers: int, count: int = 1):
        return make_image_pool([self.scenario] * max(count, workers), workers)

    def evaluate(
        self, loaded: LoadedPolicy, envs, episodes: int, seed: int, ranks: Ranks, split: SeedRange, keep_observations: bool
    ) -> tuple[dict, list[Episode]]:
        """Success on held-out seeds of `split`, acting with the mean; the episodes too (for the run log)."""
        results, rollouts = evaluate(
            loaded,
            [self.scenario],
            episodes,
            seed=seed,
            progress=False,
            envs=envs,
            keep_observations=keep_observations,
            ranks=ranks,
            split=split,
        )
        low, high = results[0].interval95
        return {
            "success_rate": results[0].success_rate,
            "successes": results[0].successes,
            "episodes": results[0].episodes,
            "ci95": [low, high],
            "eval_return": results[0].mean_return,
            "eval_steps": sum(ep.length for ep in rollouts),
        }, rollouts

    def postfix(self, evaluation: dict) -> dict:
        return {"success": f"{evaluation['success_rate']:.0%}"}


@dataclass
class GymTask:
    """A Gymnasium env by id, learned from scratch by a small MLP on its state; the mean return counts."""

    env_id: str
    metric = "eval_return"
    curve = ("return.png", "mean return (held-out)")
    uses_demo = False  # EPG without demonstrations: lambda = 0
    renders = False
    return_bounds = None  # unbounded returns: nothing to race on

    @property
    def name(self) -> str:
        return self.env_id

    @property
    def dir_name(self) -> str:
        return self.env_id.replace("/", "_")

    @property
    def identity(self) -> dict:
        return {"env": self.env_id}

    @property
    def log_scene(self) -> str:
        return self.env_id

    def load_policy(self) -> LoadedPolicy:
        """A fresh MLP sized to the env, drawn from torch's global generator (the runner seeds it)."""
        probe = make_state_env(self.env_id)
        try:
            return make_state_policy(probe.observation_space["agent_pos"].shape[0], probe.action_space.shape[0])
        finally:
            probe.close()

    def make_envs(self, workers: int, count: int = 1):
        return make_state_pool(self.env_id, workers, count)

    def evaluate(
        self, loaded: LoadedPolicy, envs, episodes: int, seed: int, ranks: Ranks, split: SeedRange, keep_observations: bool
    ) -> tuple[dict, list[Episode]]:
        return evaluate_state_env(loaded, envs, episodes, seed, ranks=ranks, split=split), []

    def postfix(self, evaluation: dict) -> dict:
        return {"return": f"{evaluation['eval_return']:.1f}"}


Task = ImageTask | GymTask
