"""Population inference, measured side by side in one run: N individuals' actions in one batched forward
(`EPGGaussianPolicy.population_distribution`, vmap over functional_call) against loading each parameter
vector in turn (set_flat_params + distribution, what a rollout did before), and what it buys a rollout.

    .venv/bin/python benchmarks/bench_population.py --individuals 8

Rows: inference alone (individual-steps/s) for the door's image policy and the paper's Swimmer MLP; then
Swimmer rollouts of N individuals x 2 episodes (acting with the mean) on 1 in-process env (one individual a
step) and on N in-process envs (N individuals a step, one forward), against the N envs' own rate with random
actions (the env-bound ceiling).
"""

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from common import env_only_rate  # noqa: E402  (benchmarks/common.py: a script's folder is on its path)

from epg_lerobot.envs.door import DoorEnv  # noqa: E402
from epg_lerobot.envs.gym_envs import make_state_pool  # noqa: E402
from epg_lerobot.envs.scenario import DoorScenario  # noqa: E402
from epg_lerobot.learning.context import AdaptContext  # noqa: E402
from epg_lerobot.policies.epg_gaussian.modeling_epg_gaussian import EPGValueNetwork  # noqa: E402
from epg_lerobot.policies.loading import load_policy, make_state_policy  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def inference_rates(loaded, batch: dict[str, torch.Tensor], repeats: int) -> tuple[float, float]:
    """(batched, one at a time) individual-steps/s for len(batch) individuals, one row each."""
    policy, n = loaded.policy, next(iter(batch.values())).shape[0]
    mu = policy.get_flat_params()
    flats = torch.stack([mu + 0.01 * torch.randn_like(mu) for _ in range(n)])
    with torch.no_grad():
        start = time.perf_counter()
        for _ in range(repeats):
            policy.population_distribution(flats, batch).mean.numpy()
        batched = time.perf_counter() - start
        start = time.perf_counter()
        for _ in range(repeats):
            for r in range(n):
                policy.set_flat_params(flats[r])
                policy.distribution({k: v[r : r + 1] for k, v in batch.items()}).mean.numpy()
        one_by_one = time.perf_counter() - start
    return n * repeats / batched, n * repeats / one_by_one


def rollout_rate(env_id: str, individuals: int, sub_envs: int) -> float:
    envs = make_state_pool(env_id, 0, sub_envs)
    torch.manual_seed(0)
    loaded = make_state_policy(envs.single_observation_space["agent_pos"].shape[0], envs.single_action_space.shape[0])
    ctx = AdaptContext(loaded, EPGValueNetwork(loaded.policy.config), envs, 0)
    mu = loaded.policy.get_flat_params()
    params = [mu + 0.01 * torch.randn_like(mu) for _ in range(individuals)]
    start = time.perf_counter()
    episodes = ctx.rollout(params, [[1000 + i, 2000 + i] for i in range(individuals)], 0, 1, mean_actions=True)
    rate = sum(ep.length for ep in episodes) / (time.perf_counter() - start)
    envs.close()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--individuals", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    torch.set_num_threads(1)  # as epg-adapt
    n = args.individuals
    door = load_policy(ROOT / "policies" / "door_bc")
    env = DoorEnv(DoorScenario())
    obs = [env.reset(seed=s)[0] for s in range(n)]
    env.close()
    door_batch = door.batch({k: np.stack([o[k] for o in obs]) for k in obs[0]})
    mlp = make_state_policy(8, 2)
    mlp_batch = mlp.batch({"agent_pos": np.random.default_rng(0).normal(size=(n, 8)).astype(np.float32)})
    rows = []
    for name, loaded, batch in (("door image policy", door, door_batch), ("Swimmer MLP", mlp, mlp_batch)):
        batched, one = inference_rates(loaded, batch, args.repeats)
        rows.append((f"inference, {name}, {n} individuals", "individual-steps/s", one, batched))
    single, together = rollout_rate("Swimmer-v5", n, 1), rollout_rate("Swimmer-v5", n, n)
    rows.append((f"Swimmer rollouts, {n} x 2 episodes: 1 env vs {n} envs", "env steps/s", single, together))
    ceiling_envs = make_state_pool("Swimmer-v5", 0, n)
    ceiling = env_only_rate(ceiling_envs, 20_000)
    ceiling_envs.close()
    print(f"{'what':<58} {'unit':<20} {'one at a time':>14} {'batched':>10} {'ratio':>7}")
    for what, unit, one, batched in rows:
        print(f"{what:<58} {unit:<20} {one:>14.0f} {batched:>10.0f} {batched / one:>7.1f}")
    print(
        f"Swimmer, {n} envs, random actions (no policy): {ceiling:.0f} env steps/s; batched rollouts reach {together / ceiling:.0%} of it"
    )
    print(f"({os.cpu_count()} CPUs, torch threads 1)")


if __name__ == "__main__":
    main()
