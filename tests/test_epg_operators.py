"""Each EPG operator on a small problem whose answer is known."""

from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.configs.types import FeatureType, PolicyFeature

from epg_lerobot.envs.rollout import Episode, EpisodeJob
from epg_lerobot.epg.configuration_epg import CrossoverConfig, EPGConfig
from epg_lerobot.epg.crossover import average_params, distill, mixture_kl_bound, train_classifier, trajectory_weights
from epg_lerobot.epg.mutation import action_distances, annealed_sigma, calibrate_sigma, mutation_noise
from epg_lerobot.epg.selection import fitness, select_elites
from epg_lerobot.learning.configuration_ppo import PPOConfig
from epg_lerobot.learning.fitness_shaping import centered_ranks
from epg_lerobot.learning.ppo import Transitions, episodes_to_transitions, gae, ppo_update
from epg_lerobot.policies.epg_gaussian.configuration_epg_gaussian import EPGGaussianConfig
from epg_lerobot.policies.epg_gaussian.modeling_epg_gaussian import EPGGaussianPolicy
from epg_lerobot.policies.loading import load_policy


def small_policy(seed: int) -> EPGGaussianPolicy:
    torch.manual_seed(seed)
    config = EPGGaussianConfig(
        image_size=16,
        conv_channels=(4, 4),
        conv_kernel=3,
        hidden_dim=16,
        input_features={
            "observation.image": PolicyFeature(FeatureType.VISUAL, (3, 16, 16)),
            "observation.state": PolicyFeature(FeatureType.STATE, (4,)),
        },
        output_features={"action": PolicyFeature(FeatureType.ACTION, (4,))},
    )
    policy = EPGGaussianPolicy(config)
    for p in policy.parameters():  # a non-trivial random policy, not the near-zero head of a fresh one
        torch.nn.init.normal_(p, 0.0, 0.1)
    return policy


def random_obs(n: int, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return {"observation.image": torch.randn((n, 3, 16, 16), generator=g), "observation.state": torch.randn((n, 4), generator=g)}


def test_mutation_noise_is_standard_normal_and_reproducible():
    eps = mutation_noise(16, 20_000, torch.Generator().manual_seed(0))
    assert eps.shape == (16, 20_000)
    assert eps.std().item() == pytest.approx(1.0, rel=0.02) and eps.mean().abs().item() < 1e-2
    torch.testing.assert_close(eps, mutation_noise(16, 20_000, torch.Generator().manual_seed(0)))
    assert annealed_sigma(0.1, 0.5, 3) == pytest.approx(0.0125)


def test_calibration_hits_a_power_law_distance_in_two_evaluations():
    calls = []

    def distance_of(sigma: float) -> float:  # d = 3 sigma^0.5: a power law, the secant's exact case
        calls.append(sigma)
        return 3 * sigma**0.5

    sigma, distance = calibrate_sigma(distance_of, 0.3, 0.02, rtol=1e-6)
    assert distance == pytest.approx(0.3, rel=1e-6) and sigma == pytest.approx(0.01, rel=1e-5)
    assert len(calls) <= 3


def test_calibrated_mutants_move_the_action_mean_by_the_target_distance():
    """The distance it targets is the distance it produces, on a conv policy and states it never saw."""
    policy = small_policy(5)
    mu = policy.get_flat_params()
    eps = mutation_noise(6, mu.numel(), torch.Generator().manual_seed(0))
    calibration, fresh = random_obs(256, seed=1), random_obs(256, seed=2)
    for target in (0.05, 0.2):
        sigma, distance = calibrate_sigma(lambda s: float(action_distances(policy, mu, mu + s * eps, calibration).mean()), target, 0.02)
        assert distance == pytest.approx(target, rel=0.02)
        produced = action_distances(policy, mu, mu + sigma * eps, fresh)
        assert produced.mean().item() == pytest.approx(target, rel=0.1)
        assert produced.min().item() > 0.5 * target  # no mutant is a copy of the parent
    torch.testing.assert_close(policy.get_flat_params(), mu)  # the parent's parameters are left in place


def test_calibration_refuses_a_non_positive_target():
    with pytest.raises(ValueError, match="must be > 0"):
        calibrate_sigma(lambda s: s, 0.0, 0.02)


def test_selection_keeps_the_top_n():
    returns = np.array([[0, 1], [1, 1], [0, 0], [1, 0], [1, 1]], dtype=float)
    f = fitness(returns)
    np.testing.assert_array_equal(f, [0.5, 1.0, 0.0, 0.5, 1.0])
    np.testing.assert_array_equal(select_elites(f, 3), [1, 4, 0])  # ties: lower index first
    with pytest.raises(ValueError, match="n_elites"):
        select_elites(f, 6)


def test_trajectory_weights_normalise_per_elite_and_handle_ties():
    w = trajectory_weights(np.array([[0.0, 2.0, 1.0], [3.0, 3.0, 3.0]]))
    np.testing.assert_allclose(w, [[0.0, 1.0, 0.5], [1.0, 1.0, 1.0]])


def test_classifier_learns_which_elite_visited_which_states():
    g = torch.Generator().manual_seed(0)
    centres = torch.tensor([[-2.0, 0, 0, 0], [2.0, 0, 0, 0], [0, 2.0, 0, 0]])
    labels = torch.arange(3).repeat_interleave(200)
    states = centres[labels] + 0.3 * torch.randn((600, 4), generator=g)
    weights = torch.ones(600)
    classifier = train_classifier(states, labels, weights, 3, CrossoverConfig(classifier_steps=300), g)
    test_labels = torch.arange(3).repeat_interleave(50)
    test_states = centres[test_labels] + 0.3 * torch.randn((150, 4), generator=g)
    accuracy = (classifier(test_states).argmax(-1) == test_labels).float().mean().item()
    assert accuracy > 0.95


def test_zero_weight_trajectories_do_not_teach_the_classifier():
    g = torch.Generator().manual_seed(1)
    states = torch.randn((400, 4), generator=g)
    labels = torch.cat([torch.zeros(200, dtype=torch.long), torch.ones(200, dtype=torch.long)])
    weights = torch.cat([torch.ones(200), torch.zeros(200)])  # elite 1's trajectories all scored the minimum
    classifier = train_classifier(states, labels, weights, 2, CrossoverConfig(classifier_steps=200), g)
    assert torch.softmax(classifier(states), -1)[:, 0].mean().item() > 0.9


def test_mixture_kl_bound_is_exact_for_a_certain_classifier_and_zero_for_a_member():
    child = torch.distributions.Normal(torch.zeros(5, 4), torch.ones(5, 4))
    means = torch.stack([torch.zeros(5, 4), torch.ones(5, 4)])
    stds = torch.ones(2, 5, 4)
    on_first = torch.tensor([[1.0, 0.0]]).repeat(5, 1)
    on_second = torch.tensor([[0.0, 1.0]]).repeat(5, 1)
    torch.testing.assert_close(mixture_kl_bound(child, means, stds, on_first), torch.zeros(5))
    torch.testing.assert_close(mixture_kl_bound(child, means, stds, on_second), torch.full((5,), 2.0))  # 4 dims x 0.5


def test_distillation_makes_the_child_match_the_compound_expert():
    elites = [small_policy(1), small_policy(2)]
    child = small_policy(3)
    child.set_flat_params(average_params(torch.stack([e.get_flat_params() for e in elites])))
    obs = random_obs(256)
    probs = torch.stack([(obs["observation.state"][:, 0] > 0).float(), (obs["observation.state"][:, 0] <= 0).float()], -1)
    with torch.no_grad():
        dists = [e.distribution(obs) for e in elites]
    means, stds = torch.stack([d.mean for d in dists]), torch.stack([d.stddev for d in dists])

    def bound() -> float:
        with torch.no_grad():
            return mixture_kl_bound(child.distribution(obs), means, stds, probs).mean().item()

    before = bound()
    distill(
        child,
        obs,
        means,
        stds,
        probs,
        None,
        0.0,
        CrossoverConfig(distill_steps=300, distill_lr=1e-3, minibatch_size=64),
        torch.Generator().manual_seed(0),
    )
    assert bound() < 0.3 * before


def test_lambda_zero_ignores_the_demo_and_lambda_positive_uses_it():
    elite = small_policy(1)
    obs = random_obs(64)
    with torch.no_grad():
        dist = elite.distribution(obs)
    means, stds, probs = dist.mean[None], dist.stddev[None], torch.ones(64, 1)
    demo = {**random_obs(32, seed=9), "action": torch.full((32, 4), 0.9)}
    cfg = CrossoverConfig(distill_steps=20, minibatch_size=16)

    def run(lam, demo_batch):
        child = small_policy(3)
        distill(child, obs, means, stds, probs, demo_batch, lam, cfg, torch.Generator().manual_seed(0))
        return child.get_flat_params()

    torch.testing.assert_close(run(0.0, demo), run(0.0, None))
    assert not torch.allclose(run(1.0, demo), run(0.0, demo))
    assert EPGConfig(lambda0=0.01, lambda_decay=0.5).lam(2) == pytest.approx(0.0025)


def test_gae_on_a_known_episode():
    rewards = torch.tensor([0.0, 0.0, 1.0, 0.0, 0.0])
    values = torch.zeros(5)
    adv, targets = gae(rewards, values, [3, 5], [True, False], gamma=0.9, lam=1.0)
    torch.testing.assert_close(adv, torch.tensor([0.81, 0.9, 1.0, 0.0, 0.0]))
    torch.testing.assert_close(targets, adv)


def test_gae_bootstraps_a_truncated_episode_and_not_a_terminated_one():
    """Non-zero values: a truncated episode continues past its last step (bootstrapped with the value of the
    last state seen, the next one is not stored); a terminated one (the door opened) ends there."""
    rewards, values = torch.tensor([0.0, 0.0, 0.0, 0.0]), torch.tensor([0.5, 1.0, 0.5, 1.0])
    adv, targets = gae(rewards, values, [2, 4], [False, True], gamma=0.9, lam=1.0)
    # truncated: delta_1 = 0.9 * 1.0 - 1.0, delta_0 = 0.9 * 1.0 - 0.5; terminated: delta_3 = -1.0, delta_2 = 0.9 * 1.0 - 0.5
    torch.testing.assert_close(adv, torch.tensor([0.4 + 0.9 * -0.1, -0.1, 0.4 + 0.9 * -1.0, -1.0]))
    torch.testing.assert_close(targets, adv + values)


@pytest.mark.parametrize("form", ["clip", "kl"])
def test_ppo_raises_the_likelihood_of_advantageous_actions(form):
    policy = small_policy(4)
    obs = random_obs(128)
    with torch.no_grad():
        mean = policy.distribution(obs).mean
    good = mean + 0.5
    actions = torch.cat([good[:64], mean[64:] - 0.5])
    advantages = torch.cat([torch.ones(64), -torch.ones(64)])
    data = Transitions(obs, actions, torch.zeros(128), [128], [True])
    before = policy.distribution(obs).log_prob(actions).sum(-1)[:64].mean().item()
    ppo_update(policy, data, advantages, PPOConfig(form=form, epochs=10, lr=1e-3), torch.Generator().manual_seed(0))
    after = policy.distribution(obs).log_prob(actions).sum(-1)[:64].mean().item()
    assert after > before


def test_es_steps_up_a_known_fitness():
    """On f(theta) = -|theta - target|^2 every ES step from the same start moves towards the target."""
    from epg_lerobot.baselines.es import es_step

    target, mu = torch.tensor([1.0, -2.0, 0.5]), torch.zeros(3)
    for seed in range(5):
        half = torch.randn((8, 3), generator=torch.Generator().manual_seed(seed))
        eps = torch.cat([half, -half])
        fitness = -((mu + 0.1 * eps - target) ** 2).sum(1).numpy()
        stepped = es_step(mu, eps, fitness, lr=0.05, sigma=0.1)
        assert (stepped - target).norm() < (mu - target).norm()
    torch.testing.assert_close(es_step(mu, eps, fitness, lr=0.05, sigma=0.0), mu)


def test_es_centered_ranks():
    np.testing.assert_allclose(centered_ranks(np.array([10.0, -3.0, 0.5])), [0.5, -0.5, 0.0])


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"elites": 25}, "between 1 and --epg.population"),
        ({"sigma0": -0.1}, "sigma0"),
        ({"lambda_decay": 1.5}, "lambda_decay"),
        ({"ppo": PPOConfig(clip=0)}, "ppo.clip"),
        ({"action_distance": -0.1}, "action_distance"),
        ({"child": "mean"}, "epg.child"),
        ({"population": 1}, "population"),
    ],
)
def test_bad_hyper_parameters_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        EPGConfig(**kwargs).validate()


def test_no_advantage_signal_without_return_differences():
    from epg_lerobot.learning.ppo import has_signal

    assert not has_signal([0.0, 0.0]) and not has_signal([1.0, 1.0]) and has_signal([0.0, 1.0])


def test_recombination_steps_towards_the_better_mutants_and_ties_weigh_alike():
    from epg_lerobot.epg.crossover import recombine

    np.testing.assert_allclose(centered_ranks(np.array([0.0, 1.0, 1.0, 0.5, 0.0]), ties="average"), [-0.375, 0.375, 0.375, 0.0, -0.375])
    assert centered_ranks(np.array([1.0, 1.0, 1.0]), ties="average").tolist() == [0.0, 0.0, 0.0]  # no information, no step
    mu, mutants = torch.zeros(3), torch.eye(3)
    torch.testing.assert_close(recombine(mu, mutants, np.array([1.0, 0.0, 0.5]), 1.0), torch.tensor([0.5, -0.5, 0.0]))


def test_an_elites_rows_sliced_from_all_episodes_equal_its_episodes_normalised_alone():
    """Frames are normalised once per generation: slicing an elite's episodes out of everything's
    Transitions gives bitwise what normalising that elite's episodes alone gives (the shipped BC policy's
    real preprocessor, images included)."""
    loaded = load_policy(Path(__file__).parents[1] / "policies" / "door_bc")
    rng = np.random.default_rng(0)

    def episode(length: int, seed: int) -> Episode:
        pixels = rng.integers(0, 256, (length, 48, 48, 3), dtype=np.uint8)
        observations = {"pixels": pixels, "agent_pos": rng.normal(size=(length, 4)).astype(np.float32)}
        actions, rewards = rng.normal(size=(length, 4)).astype(np.float32), rng.random(length).astype(np.float32)
        return Episode(EpisodeJob(seed), observations, actions, rewards, terminated=seed % 2 == 0, success=False)

    episodes = [episode(length, seed) for seed, length in enumerate((5, 3, 7, 4))]
    everything = episodes_to_transitions(episodes, loaded.batch)
    sliced, alone = everything.episodes([1, 3]), episodes_to_transitions([episodes[1], episodes[3]], loaded.batch)
    assert sliced.episode_ends == alone.episode_ends == [3, 7] and sliced.terminated == alone.terminated == [False, False]
    for key in alone.obs:
        torch.testing.assert_close(sliced.obs[key], alone.obs[key], rtol=0, atol=0)
    torch.testing.assert_close(sliced.actions, alone.actions, rtol=0, atol=0)
    torch.testing.assert_close(sliced.rewards, alone.rewards, rtol=0, atol=0)
