"""Success rates of a policy over a grid of door scenarios, on held-out seeds.

Held-out seeds come from the test range (epg-eval, an adaptation's final test) or the validation range (an
adaptation's learning curve), never from the seeds anything learns on (`epg_lerobot.seeds`), so a success
rate measures generalisation to unseen door/hand jitter, not memory of training episodes.
"""

import math
from dataclasses import dataclass

import numpy as np

from epg_lerobot.distributed import SINGLE, Ranks
from epg_lerobot.envs.rollout import Episode, EpisodeJob, PolicyActor
from epg_lerobot.envs.task_scenario import Scenario
from epg_lerobot.envs.vector import make_image_pool, make_scenario_env
from epg_lerobot.policies.loading import LoadedPolicy
from epg_lerobot.progress import progress_bar
from epg_lerobot.seeds import TEST, SeedRange, generator_seed, held_out_seeds


@dataclass
class ScenarioResult:
    scenario: Scenario
    successes: int
    episodes: int
    mean_steps: float
    mean_return: float

    @property
    def success_rate(self) -> float:
        return self.successes / self.episodes

    @property
    def interval95(self) -> tuple[float, float]:
        return wilson_interval(self.successes, self.episodes)

    def to_dict(self) -> dict:
        low, high = self.interval95
        return {
            self.scenario.offset_key: list(self.scenario.offset),
            "scenario": self.scenario.to_dict(),
            "successes": self.successes,
            "episodes": self.episodes,
            "success_rate": self.success_rate,
            "ci95": [low, high],
            "mean_steps": self.mean_steps,
            "mean_return": self.mean_return,
        }


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval: unlike the normal approximation it stays inside [0, 1] at 0% and 100%."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def eval_jobs(scenarios: list[Scenario | None], episodes: int, seed: int, split: SeedRange = TEST) -> list[EpisodeJob]:
    seeds = held_out_seeds(split, seed, len(scenarios), episodes)
    return [EpisodeJob(seeds[s][e], scenario, {"scenario_index": s}) for s, scenario in enumerate(scenarios) for e in range(episodes)]


def run_eval_jobs(
    loaded: LoadedPolicy,
    envs,
    jobs: list[EpisodeJob],
    seed: int,
    deterministic: bool,
    progress: bool,
    keep_observations: bool,
    ranks: Ranks = SINGLE,
) -> list[Episode]:
    """Episodes of `jobs` (split over `ranks`, every rank gets them all): the policy's mean actions, or
    (not deterministic) actions sampled with noise seeded by (seed, episode seed)."""
    noise = None if deterministic else [generator_seed(seed, job.seed) for job in jobs]
    actor = PolicyActor([loaded.policy.get_flat_params()], [0] * len(jobs), noise)
    with progress_bar(total=len(jobs), desc="eval", unit="ep", disable=not progress, leave=False) as bar:
        return ranks.collect(envs, jobs, loaded, actor, keep_observations, on_episode=lambda _: bar.update(1))


def evaluate_state_env(
    loaded: LoadedPolicy,
    envs,
    episodes: int,
    seed: int = 0,
    deterministic: bool = True,
    progress: bool = False,
    ranks: Ranks = SINGLE,
    split: SeedRange = TEST,
) -> dict:
    """Mean return (and success rate, for the sparse envs) of a state-space policy on held-out seeds."""
    jobs = eval_jobs([None], episodes, seed, split)  # one "scenario": whatever the env is
    rollouts = run_eval_jobs(loaded, envs, jobs, seed, deterministic, progress, keep_observations=False, ranks=ranks)
    returns = np.array([ep.ret for ep in rollouts])
    return {
        "eval_return": float(returns.mean()),
        "eval_return_std": float(returns.std()),
        "success_rate": float(np.mean([ep.success for ep in rollouts])),
        "eval_steps": int(sum(ep.length for ep in rollouts)),
    }


def expert_episodes(jobs: list[EpisodeJob]) -> list[Episode]:
    """Meta-World's scripted expert (it reads the true door pose) on each job, in this process: where it
    fails, no image policy can be asked to succeed. Physics only: it never looks at a frame."""
    from epg_lerobot.datasets.record import record_demo_episode

    env = make_scenario_env(jobs[0].scenario, render=False)
    episodes = []
    try:
        for job in jobs:
            env.next_scenario = job.scenario
            frames = record_demo_episode(env, job.seed)
            success = bool(frames[-1]["next.success"][0])
            actions, rewards = np.stack([f["action"] for f in frames]), np.array([f["next.reward"][0] for f in frames])
            episodes.append(Episode(job, {}, actions.astype(np.float32), rewards.astype(np.float32), success, success))
    finally:
        env.close()
    return episodes


def evaluate(
    loaded: LoadedPolicy | None,
    scenarios: list[Scenario],
    episodes: int,
    workers: int = 2,
    seed: int = 0,
    deterministic: bool = True,
    progress: bool = True,
    envs=None,
    keep_observations: bool = False,
    ranks: Ranks = SINGLE,
    split: SeedRange = TEST,
) -> tuple[list[ScenarioResult], list[Episode]]:
    """Pass `envs` to reuse running workers (adaptation evaluates every generation); else they are made here.
    `loaded=None`: the scripted expert instead of a policy, on the same held-out episodes."""
    if loaded is None:
        rollouts = expert_episodes(eval_jobs(scenarios, episodes, seed, split))
        return scenario_results(scenarios, rollouts), rollouts
    own_envs = envs is None
    if own_envs:
        envs = make_image_pool([scenarios[0]] * max(1, workers), workers)
    try:
        rollouts = run_eval_jobs(
            loaded, envs, eval_jobs(scenarios, episodes, seed, split), seed, deterministic, progress, keep_observations, ranks
        )
    finally:
        if own_envs:
            envs.close()
    return scenario_results(scenarios, rollouts), rollouts


def scenario_results(scenarios: list[Scenario], rollouts: list[Episode]) -> list[ScenarioResult]:
    results = []
    for s, scenario in enumerate(scenarios):
        mine = [ep for ep in rollouts if ep.job.tag["scenario_index"] == s]
        results.append(
            ScenarioResult(
                scenario,
                sum(ep.success for ep in mine),
                len(mine),
                float(np.mean([ep.length for ep in mine])),
                float(np.mean([ep.ret for ep in mine])),
            )
        )
    return results


def format_table(results: list[ScenarioResult]) -> str:
    lines = [f"{'offset (m)':<22} {'success':>8} {'95% interval':>15} {'mean steps':>11}"]
    for r in results:
        low, high = r.interval95
        offset = ",".join(f"{v:g}" for v in r.scenario.offset)
        lines.append(f"{offset:<22} {r.success_rate:>7.0%} {f'[{low:.0%}, {high:.0%}]':>15} {r.mean_steps:>11.1f}")
    return "\n".join(lines)
