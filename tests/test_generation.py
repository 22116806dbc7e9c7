"""One EPG generation on a real (state-space) MuJoCo env: elitism, common random numbers, the mutation's scale."""

import numpy as np
import pytest
import torch

from epg_lerobot.envs.gym_envs import make_state_vector_env
from epg_lerobot.epg.context import AdaptContext
from epg_lerobot.epg.generation import EPGConfig, epg_generation
from epg_lerobot.policies.epg_gaussian.modeling_epg_gaussian import EPGValueNetwork
from epg_lerobot.policies.loading import make_state_policy


@pytest.fixture(scope="module")
def reacher():
    envs = make_state_vector_env("Reacher-v5", 0)
    torch.manual_seed(0)
    loaded = make_state_policy(envs.single_observation_space["agent_pos"].shape[0], envs.single_action_space.shape[0])
    ctx = AdaptContext(loaded, EPGValueNetwork(loaded.policy.config), envs, seed=0)
    ctx.start = loaded.policy.get_flat_params()  # a fresh MLP: near-zero actions, a small control cost
    yield ctx
    envs.close()


def generation(ctx, **overrides):
    cfg = EPGConfig(population=4, episodes_per_individual=2, optimal_mutation=False, **overrides)
    return epg_generation(ctx, cfg, 0, ctx.start)


def test_every_individual_runs_the_same_episode_seeds_and_the_parent_is_individual_0(reacher):
    result = generation(reacher)
    seeds = np.array([ep.job.seed for ep in result.episodes]).reshape(4, 2)
    assert (seeds == seeds[0]).all()
    assert result.info["parent_fitness"] == result.fitness[0]
    assert result.info["action_distance"] == pytest.approx(EPGConfig().action_distance, rel=0.02)
    unshared = generation(reacher, common_seeds=False)
    assert len({ep.job.seed for ep in unshared.episodes}) == 8


def test_elitism_keeps_the_parent_when_every_mutant_is_worse(reacher):
    """Mutants that move the action mean by 5 (actions live in [-1, 1]) only flail: the parent must survive
    unchanged, with its fitness; without elitism the child is a mutant and its fitness is lower."""
    mu = reacher.start
    kept = generation(reacher, action_distance=5.0)
    assert kept.info["parent_kept"] and kept.info["best_fitness"] == kept.fitness[0] == kept.info["parent_fitness"]
    torch.testing.assert_close(kept.child, mu)
    lost = generation(reacher, action_distance=5.0, keep_parent=False, accept_episodes=0)  # no acceptance test either
    assert lost.info["best_fitness"] < kept.info["parent_fitness"]
    assert not torch.equal(lost.child, mu)


def test_hard_seed_choice_takes_the_parents_failures_and_keeps_ordinary_seeds():
    from epg_lerobot.epg.generation import hard_seed_choice

    assert hard_seed_choice([1, 1, 0, 1, 1, 1, 0, 1], 4) == [0, 1, 2, 6]  # both failures, then the first successes
    assert hard_seed_choice([0] * 8, 4) == [0, 1, 2, 3]  # nothing to prefer: the first ones
    assert hard_seed_choice([1, 0, 0, 0, 0, 1], 3) == [0, 1, 2]  # ceil(3/2) = 2 failures, 1 more in order


def test_probing_stops_once_the_parent_has_failed_often_enough(reacher):
    from epg_lerobot.epg.generation import enough_hard
    from epg_lerobot.rollout import Episode, EpisodeJob

    def episodes(returns):
        return [Episode(EpisodeJob(i), {}, np.zeros((1, 2)), np.array([r], np.float32), True, bool(r)) for i, r in enumerate(returns)]

    assert not enough_hard(episodes([1, 1, 1, 1]), 4) and not enough_hard(episodes([1, 0, 1, 1]), 4)
    assert enough_hard(episodes([1, 0, 1, 1, 1, 0, 1, 1]), 4) and enough_hard(episodes([0, 0, 0, 0]), 4)
    result = generation(reacher, probe_episodes=8, accept_episodes=0)  # Reacher has no success: every episode counts as failed
    seeds = np.array([ep.job.seed for ep in result.episodes]).reshape(4, 2)
    assert (seeds == seeds[0]).all()
    assert result.learn_steps == sum(ep.length for ep in result.episodes)  # no probe beyond the first chunk


def test_a_child_replaces_its_parent_only_where_it_does_better_on_fresh_episodes(reacher):
    from epg_lerobot.epg.generation import accept_child

    cfg = EPGConfig(accept_episodes=2)
    good = reacher.start
    flailing = good + 3.0 * torch.randn(good.numel(), generator=torch.Generator().manual_seed(0))  # saturated actions
    kept, steps, info = accept_child(reacher, cfg, 0, good, flailing)
    assert torch.equal(kept, good) and not info["child_accepted"] and steps == 4 * 50
    assert info["accept_child_fitness"] < info["accept_parent_fitness"]
    taken, _, info = accept_child(reacher, cfg, 0, flailing, good)
    assert torch.equal(taken, good) and info["child_accepted"]
    assert accept_child(reacher, cfg, 0, good, good.clone())[1] == 0  # an unchanged child costs no episodes
