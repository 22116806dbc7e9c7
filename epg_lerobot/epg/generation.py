"""One EPG generation (paper Algorithm 1), top to bottom.

Runs unchanged on one process or several (`ctx.ranks`): rollouts are split over the ranks and shared, each
elite's PPO runs on one rank, and the value net, classifier and child are trained data-parallel.

Three things the paper leaves open are decided here by measurement on the shifted door (docs/results/door.md):
- the mutation scale is set in action units (`action_distance`), not as a raw sigma;
- the unperturbed parent competes in its own population (elitism), so a generation can not lose what the
  last one found unless a mutant beats it on the same episodes;
- every individual runs the same episode seeds (common random numbers): fitness compares policies, not the
  door's jitter, which otherwise decides most of an episode's outcome.
"""

import numpy as np
import torch

from epg_lerobot.envs.rollout import Episode
from epg_lerobot.epg.configuration_epg import EPGConfig
from epg_lerobot.epg.crossover import average_params, distill, recombine, train_classifier, trajectory_weights
from epg_lerobot.epg.mutation import action_distances, annealed_sigma, calibrate_sigma, mutation_noise
from epg_lerobot.epg.selection import fitness, select_elites
from epg_lerobot.learning.algorithm import Algorithm, episodes_of
from epg_lerobot.learning.batches import select_rows
from epg_lerobot.learning.context import AdaptContext, GenerationResult
from epg_lerobot.learning.focus import FAILED_KEY, Focus, importance_weights, seeds_one_per_cell
from epg_lerobot.learning.ppo import (
    Transitions,
    advantages_for,
    episodes_to_transitions,
    fit_value,
    has_signal,
    ppo_update,
    value_targets,
)
from epg_lerobot.seeds import Purpose

CALIBRATION_STATES = 256  # parent states the action distance is measured on


class EPG(Algorithm):
    """--algo epg: `epg_generation` with --epg.*; the episodes it logs as "elite" are its selected individuals'."""

    elite_kind = "elite"

    def __init__(self, cfg: EPGConfig) -> None:
        self.cfg = cfg
        self.parent = 0 if cfg.keep_parent else None  # the unperturbed parent is individual 0

    def generation(self, generation: int, mu: torch.Tensor) -> GenerationResult:
        return epg_generation(self.ctx, self.cfg, generation, mu)

    def elites(self, result: GenerationResult) -> list[bool]:
        return episodes_of(result, result.info["elites"])


def epg_generation(ctx: AdaptContext, cfg: EPGConfig, generation: int, mu: torch.Tensor) -> GenerationResult:
    k = cfg.episodes_per_individual
    # the parent runs first: its states calibrate the mutation, its failures pick the shared seeds, and it
    # competes for its place (elitism)
    probed, parent_episodes, seeds_of = parent_probe(ctx, cfg, generation, mu)
    # 1. random mutation, its scale set in action units on the parent's states
    n_mutants = cfg.population - 1 if cfg.keep_parent else cfg.population
    eps = mutation_noise(n_mutants, mu.numel(), ctx.generator(generation, Purpose.MUTATION), mu.dtype)
    sigma, distance = mutation_scale(ctx, cfg, generation, mu, eps, probed)
    mutants = mu[None] + sigma * eps
    thetas = torch.cat([mu[None], mutants]) if cfg.keep_parent else mutants
    # 2. rollouts in the target scene, fitness = mean return; a mutant that can no longer be an elite stops
    first = 1 if cfg.keep_parent else 0
    parent_total = sum(ep.ret for ep in parent_episodes) if cfg.keep_parent else None
    bounds = race_bounds(ctx, cfg)
    mutant_episodes, _ = race(
        ctx, list(mutants), seeds_of[first:], generation, Purpose.ROLLOUT, cfg.acts_with_mean, bounds, parent_total,
        cfg.elites, cfg.race_group or ctx.parallel_episodes, first=first,
    )  # fmt: skip
    episodes_of = ([parent_episodes] if cfg.keep_parent else []) + mutant_episodes
    episodes = [ep for eps in episodes_of for ep in eps]
    learn_steps = sum(ep.length for ep in probed) + sum(ep.length for eps in mutant_episodes for ep in eps)
    floor = bounds[0] if bounds else 0.0  # a raced-out mutant's unplayed episodes count as the worst return
    returns = np.array([[ep.ret for ep in eps] + [floor] * (k - len(eps)) for eps in episodes_of])
    fitnesses = fitness(returns)
    # 3. truncation selection (ties go to the lower index: the parent)
    elites = select_elites(fitnesses, cfg.elites)
    everything, elite_data = elite_transitions(ctx, cfg, episodes_of, elites)
    # 4. optimal mutation: PPO on each elite's own episodes, advantages from the shared value baseline
    skipped = n_mutants * k - sum(len(eps) for eps in mutant_episodes)
    info: dict = {
        "sigma": sigma,
        "action_distance": distance,
        "elites": elites.tolist(),
        "best_fitness": float(fitnesses[elites[0]]),
        "raced_out_episodes": skipped,
    }
    info.update(probe_episodes=len(probed), probe_failures=sum(not ep.success for ep in probed))
    if ctx.focus is not None:
        info.update(focus_failures(ctx.focus, probed))
    if cfg.keep_parent:
        info.update(parent_fitness=float(fitnesses[0]), parent_kept=bool(elites[0] == 0))
    improved = thetas[elites].clone()
    if cfg.optimal_mutation and any(has_signal(returns[j]) for j in elites):
        with ctx.training():
            improved, ppo_info = optimal_mutation(ctx, cfg, generation, everything, thetas, elites, elite_data, returns)
        info.update(ppo_info)
    # 5. crossover
    if cfg.child == "recombine":
        child, child_steps = recombine(mu, mutants, fitnesses[first:], cfg.recombination_step), 0
    else:
        child, child_steps, child_info = make_child(ctx, cfg, generation, improved, elite_data, returns[elites])
        info.update(child_info)
    # 6. the child replaces its parent only where it beats it on fresh episodes
    child, accept_steps, accept_info = accept_child(ctx, cfg, generation, mu, child)
    info.update(accept_info)
    return GenerationResult(child, learn_steps + child_steps + accept_steps, fitnesses, episodes, info)


def accept_child(
    ctx: AdaptContext, cfg: EPGConfig, generation: int, parent: torch.Tensor, child: torch.Tensor
) -> tuple[torch.Tensor, int, dict]:
    """(next parent, env steps spent, what was decided).

    Selection picks the best of N on K shared episodes, so the winner's fitness is biased upwards (the
    winner's curse): measured on the door, children picked this way fell from 60% to 30% over two
    generations. Fresh episodes, shared by child and parent, give an unbiased comparison; the child must
    do better by more than `accept_margin` (0: strictly better), so a policy that already succeeds on them
    stays. The parent runs first, and the child stops once it can no longer beat it.

    With `accept_cap`, a tie is not the end: both play `accept_episodes` more fresh episodes, up to the cap,
    until their totals differ (issue #32: a parent that opens ~95% of doors ties almost every 4-episode test).
    Every block is fresh, so the comparison stays unbiased; a child exactly as good as its parent is accepted
    with probability (1 - P(tied at the cap)) / 2 < 1/2, as in one block, and a worse one less often the more
    blocks it takes.

    With `accept_strata` the doors are one per cell of the region (the same for both): a child that mends a weak
    cell meets it every test, where 4 uniform doors meet one cell of 22 a sixth of the time. With sparse
    returns, exceeding the parent's total is winning more cells than it loses.

    With `accept_weighted` (and a focus), each door's return counts by its importance weight: the totals
    estimate those over uniform doors, so the focus's extra doors in the weak cells can show a mended cell
    but cannot outvote a door the child breaks elsewhere. Measured on the ajar door it is weaker than the plain
    test: the few uniform doors decide (docs/results/beyond_shift_ablations.md).
    """
    if not cfg.accept_episodes or torch.equal(child, parent):
        return child, 0, {}
    if cfg.accept_strata:
        seeds = seeds_one_per_cell(ctx.cells_of, cfg.accept_strata, ctx.seed, generation, Purpose.ACCEPT)
        k, blocks = len(seeds), 1
    else:
        k, blocks = cfg.accept_episodes, max(1, cfg.accept_cap // cfg.accept_episodes)
        seeds = ctx.focused_seeds(generation, Purpose.ACCEPT, k * blocks)
    weights = importance_weights(seeds, ctx.focus) if cfg.accept_weighted else None
    parent_total = child_total = 0.0
    steps = 0
    for block in range(blocks):
        block_seeds = seeds[block * k : (block + 1) * k]
        block_weights = None if weights is None else weights[block * k : (block + 1) * k]
        parent_episodes = ctx.rollout([parent], [block_seeds], generation, Purpose.ACCEPT, cfg.acts_with_mean)
        parent_total += weighted_total(parent_episodes, block_weights)
        last = block + 1 == blocks
        bar = parent_total + cfg.accept_margin  # the child must exceed it
        # before the last block the child races to reach the bar (a tie goes on), in the last to exceed it
        known = bar - child_total - (0.0 if last else TIE)
        (child_episodes,), (above,) = race(
            ctx, [child], [block_seeds], generation, Purpose.ACCEPT, cfg.acts_with_mean, race_bounds(ctx, cfg), known,
            winners=1, group=1, weights=block_weights,
        )  # fmt: skip
        child_total += weighted_total(child_episodes, block_weights)
        steps += sum(ep.length for ep in parent_episodes + child_episodes)
        played = block * k + len(child_episodes)
        verdict = acceptance_verdict(above, child_total, bar, last)
        if verdict != "tie":
            break
    info = {
        "child_accepted": verdict == "accept",
        "accept_child_fitness": child_total / ((block + 1) * k),  # a raced-out child: its return so far
        "accept_parent_fitness": parent_total / ((block + 1) * k),
        "accept_child_episodes": played,
    }
    if blocks > 1:
        info["accept_blocks"] = block + 1
    if cfg.accept_strata:
        info["accept_cells"] = k
    if weights is not None:
        info["accept_weights"] = [round(w, 5) for w in weights[: (block + 1) * k]]
    if verdict == "accept" and cfg.accept_confirm:
        confirmed, confirm_steps, confirm_info = confirm_child(ctx, cfg, generation, parent, child)
        steps += confirm_steps
        info.update(confirm_info, child_accepted=confirmed)
        verdict = "accept" if confirmed else "reject"
    return (child if verdict == "accept" else parent), steps, info


def confirm_child(ctx: AdaptContext, cfg: EPGConfig, generation: int, parent: torch.Tensor, child: torch.Tensor) -> tuple[bool, int, dict]:
    """(whether the child holds, env steps spent, what the confirmation saw), after it passed the acceptance test.

    At the plateau the parent fails a door in ~1 test of 8, and a child that wins that door and ties the others
    passes however much worse it is elsewhere (issue #32: a child validating 75% replaced a parent validating 100%).
    Confirmation asks more of the few children that pass: `accept_confirm` fresh doors, uniform over the scene and
    the same for both, on which the child must do at least as well as its parent (ties pass: the test above already
    asked for better). A much worse child fails it nearly always, a better one mostly holds. The parent runs first,
    and the child stops once it can no longer reach the parent's total.
    """
    seeds = ctx.training_seeds(generation, Purpose.CONFIRM, cfg.accept_confirm)
    parent_episodes = ctx.rollout([parent], [seeds], generation, Purpose.CONFIRM, cfg.acts_with_mean)
    parent_total = sum(ep.ret for ep in parent_episodes)
    (child_episodes,), (holds,) = race(
        ctx, [child], [seeds], generation, Purpose.CONFIRM, cfg.acts_with_mean, race_bounds(ctx, cfg), parent_total - TIE,
        winners=1, group=1,
    )  # fmt: skip
    return (
        holds,
        sum(ep.length for ep in parent_episodes + child_episodes),
        {
            "child_confirmed": holds,
            "confirm_child_fitness": sum(ep.ret for ep in child_episodes) / len(seeds),  # a raced-out child: its return so far
            "confirm_parent_fitness": parent_total / len(seeds),
            "confirm_child_episodes": len(child_episodes),
        },
    )


TIE = 1e-9  # returns closer than this are equal (sparse returns are whole successes, summed exactly)


def acceptance_verdict(above: bool, child_total: float, bar: float, last: bool) -> str:
    """After a block: accept (the child's total exceeds the bar), tie (it equals it and a block may follow) or
    reject. `above`: the race's word, whether the child passed the bar it raced against (in the last block the
    bar itself, before it the bar less TIE, so that a tie runs to the end of its block)."""
    if not above:
        return "reject"
    if last or child_total > bar + TIE:
        return "accept"
    return "tie"


def race_bounds(ctx: AdaptContext, cfg: EPGConfig) -> tuple[float, float] | None:
    """The range of one episode's return where racing may stop individuals early; None: run every episode
    (no known bound, racing off, or the recombined child, which ranks every mutant)."""
    return ctx.return_bounds if cfg.race and cfg.child != "recombine" else None


def race(
    ctx: AdaptContext,
    params: list[torch.Tensor],
    seeds_of: list[list[int]],
    generation: int,
    purpose: int,
    mean_actions: bool,
    bounds: tuple[float, float] | None,
    known_total: float | None,
    winners: int,
    group: int,
    first: int = 0,
    weights: list[float] | None = None,
) -> tuple[list[list[Episode]], list[bool]]:
    """(each individual's episodes on its seeds, in order; whether it is among the `winners` best).

    params[i] is individual first + i of the population: its episodes are tagged so, whichever round and
    group ran them.

    `known_total` is a competitor that runs nothing here and wins every tie: the parent's total in
    selection, the bar a child must exceed in the acceptance test. With bounds, individuals run `group` at a
    time in index order, each group a round at a time (one seed each, or as many as leave no env idle: 2
    seeds for one individual on 2 workers), and an individual stops, or never starts,
    once `winners` others (that one included) are sure to rank above it whatever its remaining episodes
    return: ties go to the lower index, so once `winners` individuals reached the highest possible total,
    every later one is out unplayed. An episode depends only on (parameters, seed), so the winners, their
    episodes and their order are exactly those of running everything; only losers' episodes are skipped.
    The seeds the parent failed on come first, where most mutants fail too and stop soonest.
    With `weights` (one per seed position) every total, known_total included, is a weighted one.
    """
    k = len(seeds_of[0]) if seeds_of else 0
    episodes: list[list[Episode]] = [[] for _ in params]
    everyone = list(range(len(params)))
    groups = [everyone[g : g + group] for g in range(0, len(everyone), group)] if bounds else [everyone]
    for members in groups:
        per_round = max(1, ctx.parallel_episodes // len(members)) if bounds else max(1, k)
        for indices in [list(range(r, min(k, r + per_round))) for r in range(0, k, per_round)]:
            # before a round too: a perfect parent leaves no one
            running = still_in(members, episodes, k, bounds, known_total, winners, weights)
            played = ctx.rollout(
                [params[i] for i in running],
                [[seeds_of[i][r] for r in indices] for i in running],
                generation,
                purpose,
                mean_actions,
                individuals=[first + i for i in running],
            )
            for n, i in enumerate(running):
                episodes[i] += played[n * len(indices) : (n + 1) * len(indices)]
    running = still_in(everyone, episodes, k, bounds, known_total, winners, weights)
    return episodes, [i in running for i in range(len(params))]


def still_in(
    running: list[int],
    episodes: list[list[Episode]],
    k: int,
    bounds,
    known_total: float | None,
    winners: int,
    weights: list[float] | None = None,
) -> list[int]:
    lower, upper = return_bounds_so_far(episodes, k, bounds, weights)
    out = outranked(lower, upper, known_total, winners)
    return [i for i in running if not out[i]]


def return_bounds_so_far(
    episodes: list[list[Episode]], k: int, bounds: tuple[float, float] | None, weights: list[float] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Each individual's lowest and highest possible total return over k episodes (weighted: weights[r] on the
    r-th), given those it ran, which are always its first ones."""
    w = np.ones(k) if weights is None else np.asarray(weights, dtype=np.float64)
    totals = np.array([weighted_total(eps, weights) for eps in episodes], dtype=np.float64)
    left = np.array([w[len(eps) :].sum() for eps in episodes])
    unplayed = np.array([k - len(eps) for eps in episodes])
    if bounds is None:  # no known range: only finished individuals are known
        return np.where(unplayed > 0, -np.inf, totals), np.where(unplayed > 0, np.inf, totals)
    return totals + left * bounds[0], totals + left * bounds[1]


def weighted_total(episodes: list[Episode], weights: list[float] | None) -> float:
    """The episodes' total return, episode r's times weights[r] (None: a plain sum)."""
    if weights is None:
        return sum(ep.ret for ep in episodes)
    return sum(w * ep.ret for w, ep in zip(weights, episodes, strict=False))


def outranked(lower: np.ndarray, upper: np.ndarray, known_total: float | None, winners: int) -> np.ndarray:
    """Whether at least `winners` others surely rank above each individual (ties go to the lower index, and
    the parent, index -1 here, wins them all), i.e. it cannot be among the winners of a stable sort."""
    index = np.arange(len(lower))
    above = (lower[None, :] > upper[:, None]) | ((lower[None, :] >= upper[:, None]) & (index[None, :] < index[:, None]))
    above[index, index] = False
    count = above.sum(axis=1) + (0 if known_total is None else (known_total >= upper))
    return count >= winners


def parent_probe(
    ctx: AdaptContext, cfg: EPGConfig, generation: int, mu: torch.Tensor
) -> tuple[list[Episode], list[Episode], list[list[int]]]:
    """(all the parent's episodes, those on the shared seeds, each individual's K episode seeds).

    With common seeds and probe_episodes > K the parent runs fresh seeds K at a time until ceil(K/2) of its
    episodes failed (or probe_episodes ran), and everyone shares its failures and then others; without
    probing it runs the K shared seeds. Without common seeds individual i gets seeds of its own.
    """
    k = cfg.episodes_per_individual
    probe = cfg.common_seeds and cfg.probe_episodes > k
    seeds = ctx.focused_seeds(generation, Purpose.ROLLOUT, cfg.probe_episodes if probe else k if cfg.common_seeds else cfg.population * k)
    probed: list[Episode] = []
    if cfg.keep_parent or cfg.action_distance or probe:
        while not probed or probe and len(probed) < cfg.probe_episodes and not enough_hard(probed, k):
            chunk = seeds[len(probed) : len(probed) + k]
            probed += ctx.rollout([mu], [chunk], generation, Purpose.ROLLOUT, cfg.acts_with_mean)
    shared = hard_seed_choice([ep.ret for ep in probed], k) if probe else list(range(k))
    seeds_of = [[seeds[j] for j in shared] if cfg.common_seeds else seeds[i * k : (i + 1) * k] for i in range(cfg.population)]
    return probed, [probed[j] for j in shared] if probed else [], seeds_of


def focus_failures(focus: Focus, probed: list[Episode]) -> dict:
    """What --epg.focus_failed logs: the cells it drew from this generation and where the parent's probe
    failed (door offsets x, y), which the next generations' focus reads back from the rows."""
    failed = [focus.scenario.episode_offset(ep.job.seed)[:2] for ep in probed if not ep.success]
    return {"focus_cells": len(focus.cells), FAILED_KEY: [[round(float(v), 5) for v in xy] for xy in failed]}


def enough_hard(probed: list[Episode], k: int) -> bool:
    """Whether the parent's probe already holds ceil(k/2) failed episodes (an env without a notion of
    success fails every episode: its probe stops after the first k)."""
    return sum(not ep.success for ep in probed) >= (k + 1) // 2


def hard_seed_choice(parent_returns: list[float], k: int) -> list[int]:
    """Which of the parent's probe episodes everyone runs, in order: its ceil(k/2) worst, then others.

    A parent that succeeds on most seeds ties with every mutant on them, and a tie is no information: the
    seeds it fails on are where a better mutant would show. Half of the shared seeds stay ordinary ones, so
    a mutant that fixes a hard seed by breaking easy ones does not win.
    """
    worst = np.argsort(parent_returns, kind="stable")[: (k + 1) // 2].tolist()
    rest = [i for i in range(len(parent_returns)) if i not in worst]
    return worst + rest[: k - len(worst)]  # the hard ones first: racing stops hopeless mutants on them


def mutation_scale(
    ctx: AdaptContext, cfg: EPGConfig, generation: int, mu: torch.Tensor, eps: torch.Tensor, parent_episodes: list[Episode]
) -> tuple[float, float | None]:
    """(sigma, the mean action distance it gives on the parent's states)."""
    if not parent_episodes:
        return annealed_sigma(cfg.sigma0, cfg.sigma_decay, generation), None
    obs = calibration_states(ctx, parent_episodes)
    mine = ctx.ranks.mine(len(eps))
    my_eps = eps[mine]  # sliced once, not on every evaluation

    def distance_of(sigma: float) -> float:  # each rank measures its share of the mutants
        distances = torch.zeros(len(eps))
        distances[mine] = action_distances(ctx.policy, mu, mu[None] + sigma * my_eps, obs)
        return float(ctx.ranks.sum(distances).mean())

    with ctx.training():  # the mutants' forward passes on the parent's states, while the env workers wait
        if not cfg.action_distance:
            sigma = annealed_sigma(cfg.sigma0, cfg.sigma_decay, generation)
            return sigma, distance_of(sigma)
        target = cfg.action_distance * cfg.action_distance_decay**generation
        return calibrate_sigma(distance_of, target, cfg.sigma0)


def calibration_states(ctx: AdaptContext, episodes: list[Episode]) -> dict[str, torch.Tensor]:
    """Up to CALIBRATION_STATES of the episodes' observations, evenly spaced in time, as a policy batch."""
    raw = {key: np.concatenate([ep.observations[key] for ep in episodes]) for key in episodes[0].observations}
    n = len(next(iter(raw.values())))
    rows = np.unique(np.linspace(0, n - 1, min(n, CALIBRATION_STATES)).round().astype(int))
    return ctx.loaded.batch({key: value[rows] for key, value in raw.items()})


def elite_transitions(
    ctx: AdaptContext, cfg: EPGConfig, episodes_of: list[list[Episode]], elites: np.ndarray
) -> tuple[Transitions | None, list[Transitions]]:
    """(every episode as Transitions where the value fit reads them, else None; each elite's episodes).

    Each frame is normalised once: the elites' rows are slices of everything's. Only PPO and the distilled
    child read frames; the other children need none."""
    if cfg.optimal_mutation:
        everything = episodes_to_transitions([ep for eps in episodes_of for ep in eps], ctx.loaded.batch)
        first = np.cumsum([0, *[len(eps) for eps in episodes_of]])
        return everything, [everything.episodes(list(range(first[j], first[j + 1]))) for j in elites]
    if cfg.child == "distill":
        return None, [episodes_to_transitions(episodes_of[j], ctx.loaded.batch) for j in elites]
    return None, []


def optimal_mutation(
    ctx: AdaptContext, cfg: EPGConfig, generation: int, everything: Transitions, thetas, elites, elite_data: list[Transitions], returns
) -> tuple[torch.Tensor, dict]:
    """PPO on each elite where its episodes' returns differ; rows of the improved elites, and what PPO did.

    The value baseline is fitted here only: where no elite's returns differ, nothing would read it."""
    policy, ranks = ctx.policy, ctx.ranks
    targets = value_targets(ctx.value_net, everything, cfg.ppo, ranks)
    value_loss = fit_value(ctx.value_net, everything.obs, targets, cfg.ppo, ctx.generator(generation, Purpose.VALUE), ranks)
    improved = torch.zeros(len(elites), thetas.shape[1], dtype=thetas.dtype)
    stats = torch.zeros(len(elites), 3, dtype=torch.float64)  # ran, approx KL, epochs
    for e in ranks.mine(len(elites)):
        j = int(elites[e])
        policy.set_flat_params(thetas[j])
        if has_signal(returns[j]):
            advantages, _ = advantages_for(ctx.value_net, elite_data[e], cfg.ppo)
            result = ppo_update(policy, elite_data[e], advantages, cfg.ppo, ctx.generator(generation, Purpose.PPO, j))
            stats[e] = torch.tensor([1.0, result["approx_kl"], result["ppo_epochs"]], dtype=torch.float64)
        improved[e] = policy.get_flat_params()
    ranks.sum(improved)  # every elite's row was filled by exactly one rank
    ranks.sum(stats)
    return improved, {
        "value_loss": value_loss,
        "ppo_ran": [bool(s) for s in stats[:, 0].tolist()],
        "ppo_kl": stats[:, 1].tolist(),
        "ppo_epochs": [int(s) for s in stats[:, 2].tolist()],
    }


def make_child(
    ctx: AdaptContext, cfg: EPGConfig, generation: int, improved: torch.Tensor, elite_data: list[Transitions], elite_returns: np.ndarray
) -> tuple[torch.Tensor, int, dict]:
    """The next parent: the best (improved) elite, the elites' parameter average, or Algorithm 2's child.

    With `check_children` episodes and >= 2 elites, the three candidates run the same fresh episodes and
    their fitness is logged, so a run shows whether the crossover earns its place.
    """
    candidates = {"best": improved[0], "average": average_params(improved)}
    steps, info = 0, {}
    if cfg.child == "distill":
        with ctx.training():
            candidates["distill"], steps, info = crossover(ctx, cfg, generation, improved, elite_data, elite_returns)
    if cfg.check_children and len(improved) >= 2:
        names = list(candidates)
        seeds = ctx.training_seeds(generation, Purpose.CHILD_CHECK, cfg.check_children)
        checked = ctx.rollout([candidates[n] for n in names], [seeds] * len(names), generation, Purpose.CHILD_CHECK, cfg.acts_with_mean)
        steps += sum(ep.length for ep in checked)
        per_candidate = np.array([ep.ret for ep in checked]).reshape(len(names), cfg.check_children).mean(axis=1)
        info.update({f"check_{n}": float(f) for n, f in zip(names, per_candidate, strict=True)})
    return candidates[cfg.child], steps, info


def elite_targets(ctx: AdaptContext, elite_params: torch.Tensor, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
    """Each elite's action mean and std at every state, (n, B, A) each; each rank computes its share of rows."""
    n_rows = len(next(iter(obs.values())))
    rows = torch.tensor(ctx.ranks.mine(n_rows), dtype=torch.long)
    means = torch.zeros(len(elite_params), n_rows, ctx.policy.config.action_dim)
    stds = torch.zeros_like(means)
    with torch.no_grad():
        for j, params in enumerate(elite_params):
            ctx.policy.set_flat_params(params)
            dist = ctx.policy.distribution(select_rows(obs, rows))
            means[j, rows], stds[j, rows] = dist.mean, dist.stddev
    return ctx.ranks.sum(means), ctx.ranks.sum(stds)


def crossover(ctx: AdaptContext, cfg: EPGConfig, generation: int, elite_params: torch.Tensor, elite_data: list, elite_returns: np.ndarray):
    """Algorithm 2: classifier, compound expert, child at the elites' average, DAgger-style distillation."""
    policy, ranks, rng = ctx.policy, ctx.ranks, ctx.generator(generation, Purpose.CROSSOVER)
    state_key = "observation.state"
    n = len(elite_params)
    weights = trajectory_weights(elite_returns)
    labels, sample_weights = [], []
    for j, data in enumerate(elite_data):
        lengths = np.diff([0, *data.episode_ends])
        labels.append(torch.full((len(data),), j))
        sample_weights.append(torch.from_numpy(np.repeat(weights[j], lengths)).float())
    states = torch.cat([d.obs[state_key] for d in elite_data])
    classifier = train_classifier(states, torch.cat(labels), torch.cat(sample_weights), n, cfg.crossover, rng, ranks)

    child = average_params(elite_params)
    obs = {k: torch.cat([d.obs[k] for d in elite_data]) for k in elite_data[0].obs}
    learn_steps, lam, stats = 0, (cfg.lam(generation) if ctx.demo is not None else 0.0), {}  # no demo (Gym): lambda = 0
    for iteration in range(cfg.crossover.dagger_iterations):
        if cfg.crossover.dagger_episodes:
            seeds = ctx.training_seeds(generation, Purpose.DAGGER, cfg.crossover.dagger_episodes * cfg.crossover.dagger_iterations)
            mine = seeds[iteration * cfg.crossover.dagger_episodes : (iteration + 1) * cfg.crossover.dagger_episodes]
            child_episodes = ctx.rollout([child], [mine], generation, Purpose.DAGGER)
            learn_steps += sum(ep.length for ep in child_episodes)
            child_obs = ctx.loaded.batch(
                {k: np.concatenate([ep.observations[k] for ep in child_episodes]) for k in child_episodes[0].observations}
            )
            obs = {k: torch.cat([obs[k], child_obs[k]]) for k in obs}
        with torch.no_grad():
            probs = torch.softmax(classifier(obs[state_key]), dim=-1)
        means, stds = elite_targets(ctx, elite_params, obs)
        policy.set_flat_params(child)
        stats = distill(policy, obs, means, stds, probs, ctx.demo, lam, cfg.crossover, rng, ranks)
        child = policy.get_flat_params()
    return child, learn_steps, {**stats, "lambda": lam}
