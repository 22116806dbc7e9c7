"""One EPG generation on a real (state-space) MuJoCo env: elitism, common random numbers, the mutation's scale."""

import numpy as np
import pytest
import torch

from epg_lerobot.envs.gym_envs import make_state_pool
from epg_lerobot.epg.configuration_epg import EPGConfig
from epg_lerobot.epg.generation import epg_generation
from epg_lerobot.learning.context import AdaptContext
from epg_lerobot.policies.epg_gaussian.modeling_epg_gaussian import EPGValueNetwork
from epg_lerobot.policies.loading import make_state_policy


@pytest.fixture(scope="module")
def reacher():
    envs = make_state_pool("Reacher-v5")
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

    assert hard_seed_choice([1, 1, 0, 1, 1, 1, 0, 1], 4) == [2, 6, 0, 1]  # both failures first, then the first successes
    assert hard_seed_choice([0] * 8, 4) == [0, 1, 2, 3]  # nothing to prefer: the first ones
    assert hard_seed_choice([1, 0, 0, 0, 0, 1], 3) == [1, 2, 0]  # ceil(3/2) = 2 failures, 1 more in order


def test_probing_stops_once_the_parent_has_failed_often_enough(reacher):
    from epg_lerobot.envs.rollout import Episode, EpisodeJob
    from epg_lerobot.epg.generation import enough_hard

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
    demanding = EPGConfig(accept_episodes=2, accept_margin=1e6)  # better, but not by that much
    kept, _, info = accept_child(reacher, demanding, 0, flailing, good)
    assert torch.equal(kept, flailing) and not info["child_accepted"]
    near = good + 1e-3 * torch.randn(good.numel(), generator=torch.Generator().manual_seed(1))
    strict, lenient = EPGConfig(accept_episodes=2), EPGConfig(accept_episodes=2, accept_margin=-0.5)
    parent, child = (good, near) if not accept_child(reacher, strict, 0, good, near)[2]["child_accepted"] else (near, good)
    _, _, info = accept_child(reacher, strict, 0, parent, child)
    assert not info["child_accepted"] and info["accept_child_fitness"] > info["accept_parent_fitness"] - 0.25  # not better, nearly equal
    assert accept_child(reacher, lenient, 0, parent, child)[2]["child_accepted"]  # within half a return of its parent: a tie will do


def test_the_sequential_acceptance_verdict_on_known_totals():
    from epg_lerobot.epg.generation import acceptance_verdict

    assert acceptance_verdict(False, 2.0, 3.0, last=False) == "reject"  # the race found it below the bar
    assert acceptance_verdict(True, 3.0, 3.0, last=False) == "tie"  # equal, with blocks to go: more episodes
    assert acceptance_verdict(True, 4.0, 3.0, last=False) == "accept"
    assert acceptance_verdict(True, 4.0, 3.0, last=True) == "accept"
    assert acceptance_verdict(False, 3.0, 3.0, last=True) == "reject"  # equal at the cap: the parent stays


def test_a_sequential_acceptance_decides_in_one_block_where_the_totals_differ(reacher):
    from epg_lerobot.epg.generation import accept_child

    good = reacher.start
    flailing = good + 3.0 * torch.randn(good.numel(), generator=torch.Generator().manual_seed(0))
    sequential = EPGConfig(accept_episodes=2, accept_cap=6)
    kept, steps, info = accept_child(reacher, sequential, 0, good, flailing)
    assert torch.equal(kept, good) and not info["child_accepted"] and info["accept_blocks"] == 1 and steps == 4 * 50
    taken, _, info = accept_child(reacher, sequential, 0, flailing, good)
    assert torch.equal(taken, good) and info["child_accepted"] and info["accept_blocks"] == 1
    one_block = accept_child(reacher, EPGConfig(accept_episodes=2), 0, flailing, good)[2]
    assert "accept_blocks" not in one_block and {k: one_block[k] for k in info if k != "accept_blocks"} == one_block
    with pytest.raises(ValueError, match="--epg.accept_cap must be 0 or a multiple of --epg.accept_episodes"):
        EPGConfig(accept_episodes=4, accept_cap=6).validate()


def test_a_stratified_acceptance_plays_one_door_per_cell_for_child_and_parent(reacher):
    """--epg.accept_strata 2 on the door's workspace: 4 cells, so 4 doors each (Reacher runs the seeds; the
    doors are the door scenario's), the same decisions as the uniform test on this child and parent."""
    from epg_lerobot.envs.scenario import DoorScenario
    from epg_lerobot.epg.generation import accept_child

    good = reacher.start
    flailing = good + 3.0 * torch.randn(good.numel(), generator=torch.Generator().manual_seed(0))
    reacher.cells_of = DoorScenario(door_region="workspace")
    try:
        kept, steps, info = accept_child(reacher, EPGConfig(accept_episodes=2, accept_strata=2), 0, good, flailing)
        assert torch.equal(kept, good) and not info["child_accepted"] and info["accept_cells"] == 4 and steps == 8 * 50
        assert info["accept_child_episodes"] == 4
        taken, _, info = accept_child(reacher, EPGConfig(accept_episodes=2, accept_strata=2), 0, flailing, good)
        assert torch.equal(taken, good) and info["child_accepted"]
    finally:
        reacher.cells_of = None
    with pytest.raises(ValueError, match="accept_cap 0"):
        EPGConfig(accept_episodes=4, accept_cap=8, accept_strata=5).validate()
    with pytest.raises(ValueError, match=r"cells a side, in \[0, 10\]"):
        EPGConfig(accept_strata=11).validate()


def test_a_weighted_acceptance_compares_importance_weighted_totals(reacher):
    """--epg.accept_weighted: the logged fitnesses are the weighted means of the episodes the test ran (rerun
    here on the same doors), and the verdict is the weighted totals' comparison, not the plain one's."""
    from epg_lerobot.envs.scenario import DoorScenario
    from epg_lerobot.epg.generation import accept_child
    from epg_lerobot.learning.focus import FAILED_KEY, failure_focus, importance_weights
    from epg_lerobot.seeds import Purpose

    good = reacher.start
    flailing = good + 3.0 * torch.randn(good.numel(), generator=torch.Generator().manual_seed(0))
    reacher.focus = failure_focus(DoorScenario(door_region="workspace"), [{"generation": 0, FAILED_KEY: [[0.125, 0.098]]}], 0.5)
    try:
        seeds = reacher.focused_seeds(0, Purpose.ACCEPT, 8)
        weights = importance_weights(seeds, reacher.focus)
        assert len(set(weights)) == 2  # focused doors and uniform ones
        returns = {}
        for name, params in (("parent", good), ("child", flailing)):
            returns[name] = np.array([ep.ret for ep in reacher.rollout([params], [seeds], 0, Purpose.ACCEPT, True)])
        for parent, child, name in ((good, flailing, "child"), (flailing, good, "parent")):
            kept, _, info = accept_child(reacher, EPGConfig(accept_episodes=8, focus_failed=0.5, accept_weighted=True), 0, parent, child)
            mine, theirs = (returns["parent"], returns["child"]) if name == "child" else (returns["child"], returns["parent"])
            assert info["accept_weights"] == [round(w, 5) for w in weights]
            assert info["accept_parent_fitness"] == pytest.approx(np.dot(weights, mine) / 8)
            assert info["accept_child_fitness"] == pytest.approx(np.dot(weights, theirs) / 8)
            assert info["child_accepted"] == (np.dot(weights, theirs) > np.dot(weights, mine))
            assert torch.equal(kept, child if info["child_accepted"] else parent)
        plain = accept_child(reacher, EPGConfig(accept_episodes=8, focus_failed=0.5), 0, good, flailing)[2]
        assert "accept_weights" not in plain and plain["accept_parent_fitness"] == pytest.approx(returns["parent"].mean())
    finally:
        reacher.focus = None


def test_a_confirmed_acceptance_keeps_a_child_only_where_it_is_as_good_on_more_fresh_episodes(reacher):
    """--epg.accept_confirm: a child that passed the test plays that many more fresh episodes beside its parent;
    the verdict is whether its total there is at least the parent's (rerun here on the same seeds)."""
    from epg_lerobot.epg.generation import accept_child
    from epg_lerobot.seeds import Purpose

    good = reacher.start
    flailing = good + 3.0 * torch.randn(good.numel(), generator=torch.Generator().manual_seed(0))
    kept, steps, info = accept_child(reacher, EPGConfig(accept_episodes=2, accept_confirm=4), 0, flailing, good)
    assert torch.equal(kept, good) and info["child_accepted"] and info["child_confirmed"] and steps == (4 + 8) * 50
    assert info["confirm_child_fitness"] > info["confirm_parent_fitness"] and info["confirm_child_episodes"] == 4
    rejected = accept_child(reacher, EPGConfig(accept_episodes=2, accept_confirm=4), 0, good, flailing)[2]
    assert not rejected["child_accepted"] and "child_confirmed" not in rejected  # failed the test: no confirmation
    seeds, seen = reacher.training_seeds(0, Purpose.CONFIRM, 4), set()
    for n in range(2, 6):  # near-equal children: whichever way the confirmation goes, it goes by the totals
        near = good + 1e-2 * torch.randn(good.numel(), generator=torch.Generator().manual_seed(n))
        for parent, child in ((good, near), (near, good)):
            kept, _, info = accept_child(reacher, EPGConfig(accept_episodes=2, accept_confirm=4), 0, parent, child)
            if "child_confirmed" not in info:
                continue
            totals = [sum(ep.ret for ep in reacher.rollout([p], [seeds], 0, Purpose.CONFIRM, True)) for p in (parent, child)]
            assert info["child_confirmed"] == info["child_accepted"] == (totals[1] >= totals[0])
            assert info["confirm_parent_fitness"] == pytest.approx(totals[0] / 4)
            assert torch.equal(kept, child if info["child_accepted"] else parent)
            seen.add(info["child_confirmed"])
    assert seen == {True, False}  # children that passed the test, confirmed and not
    with pytest.raises(ValueError, match="--epg.accept_confirm is fresh episodes"):
        EPGConfig(accept_episodes=0, accept_confirm=4).validate()


def test_weighted_return_bounds_count_each_unplayed_episode_at_its_weight():
    from epg_lerobot.envs.rollout import Episode, EpisodeJob
    from epg_lerobot.epg.generation import return_bounds_so_far

    def episode(ret: float) -> Episode:
        return Episode(EpisodeJob(0, None), {}, np.zeros((1, 4)), np.array([ret], np.float32), True, ret > 0)

    played = [[episode(1.0)], [episode(0.0), episode(1.0)]]
    lower, upper = return_bounds_so_far(played, 3, (0.0, 1.0), [2.0, 0.1, 0.5])
    assert lower.tolist() == pytest.approx([2.0, 0.1]) and upper.tolist() == pytest.approx([2.6, 0.6])
    lower, upper = return_bounds_so_far(played, 3, (0.0, 1.0))
    assert lower.tolist() == [1.0, 1.0] and upper.tolist() == [3.0, 2.0]


def test_outranked_stops_only_individuals_that_cannot_win_a_stable_sort():
    from epg_lerobot.epg.generation import outranked

    # three mutants after 2 of 4 episodes with 0/1 returns: totals 2, 0, 1, so bounds [2, 4], [0, 2], [1, 3]
    lower, upper = np.array([2.0, 0.0, 1.0]), np.array([4.0, 2.0, 3.0])
    assert outranked(lower, upper, None, 1).tolist() == [False, True, False]  # mutant 1 can at best tie mutant 0, which wins ties
    assert outranked(lower, upper, None, 2).tolist() == [False, False, False]  # two winners: nobody is sure to lose yet
    assert outranked(lower, upper, 3.0, 1).tolist() == [False, True, True]  # the parent has 3 and wins ties
    done = np.array([3.0, 3.0, 1.0])  # everyone finished: exactly the stable sort's winners survive
    assert outranked(done, done, None, 2).tolist() == [False, False, True]
    assert outranked(done, done, 3.0, 1).tolist() == [True, True, True]  # the parent wins every tie


@pytest.fixture(scope="module")
def door(small_dataset):
    from pathlib import Path

    from epg_lerobot.envs.scenario import DoorScenario
    from epg_lerobot.envs.vector import make_image_pool
    from epg_lerobot.policies.loading import load_policy

    loaded = load_policy(Path(__file__).parents[1] / "policies" / "door_bc")
    envs = make_image_pool([DoorScenario(door_offset=(0.05, 0.05, 0.0))])
    ctx = AdaptContext(loaded, EPGValueNetwork(loaded.policy.config), envs, seed=0, return_bounds=(0.0, 1.0))
    yield ctx
    envs.close()


@pytest.mark.slow
def test_racing_picks_the_same_child_as_running_every_episode_for_fewer_steps(door):
    """The shifted door's BC policy, sparse 0/1 returns: mutants that cannot beat the parent stop early, and
    raced one at a time, the ones after a mutant that won both episodes never start."""
    cfg = dict(population=8, episodes_per_individual=2, probe_episodes=0, accept_episodes=2)
    mu = door.policy.get_flat_params()
    full = epg_generation(door, EPGConfig(race=False, **cfg), 0, mu)
    together = epg_generation(door, EPGConfig(race_group=8, **cfg), 0, mu)
    one_by_one = epg_generation(door, EPGConfig(race_group=1, **cfg), 0, mu)
    assert full.info["raced_out_episodes"] == 0
    assert full.info["best_fitness"] == 1.0 and full.info["elites"] != [7]  # seed 0: a mutant before the last wins both
    for raced in (together, one_by_one):
        torch.testing.assert_close(raced.child, full.child, rtol=0, atol=0)
        assert raced.info["elites"] == full.info["elites"] and raced.info["best_fitness"] == full.info["best_fitness"]
        assert raced.info["child_accepted"] == full.info["child_accepted"]
        assert (raced.fitness <= full.fitness).all()  # a raced-out mutant's unplayed episodes count as failures
    assert full.learn_steps > together.learn_steps > one_by_one.learn_steps
    assert one_by_one.info["raced_out_episodes"] > together.info["raced_out_episodes"] > 0


def test_es_perturbs_at_the_same_scale_in_every_generation(reacher):
    """ES's step is lr / sigma: an annealed sigma would grow it without bound over a long run."""
    from epg_lerobot.baselines.configuration_es import ESConfig
    from epg_lerobot.baselines.es import es_generation

    steps = []
    for g in (0, 200):
        result = es_generation(reacher, ESConfig(2, 1, sigma=0.02, lr=0.001), generation=g, mu=reacher.start)
        assert result.info["sigma"] == 0.02
        steps.append((result.child - reacher.start).norm().item())
    assert 0 < steps[1] < 3 * steps[0]
