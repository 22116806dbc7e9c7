"""The knobs of EPG and of its crossover: plain dataclasses, one per operator, that the epg-adapt CLI parses
as --epg.*, --epg.ppo.* (PPO's, in learning/configuration_ppo.py), --epg.crossover.* (kept apart from the
operators so that --help and a bad flag answer without importing torch)."""

from dataclasses import dataclass, field
from typing import Literal

from epg_lerobot.envs.scenario import MAX_STRATA
from epg_lerobot.learning.configuration_ppo import PPOConfig


@dataclass
class CrossoverConfig:
    classifier_hidden: int = 64  # hidden units of the elite classifier pi_c(j|s)
    classifier_steps: int = 300  # its gradient steps
    classifier_lr: float = 3e-3  # its Adam step size
    dagger_iterations: int = 2  # rounds of child rollouts + distillation
    dagger_episodes: int = 1  # child episodes added to the state set per DAgger iteration
    distill_steps: int = 100  # gradient steps per round
    distill_lr: float = 1e-5  # Adam step size of the child
    minibatch_size: int = 128  # states per distillation step

    def validate(self) -> None:
        for name in ("classifier_hidden", "classifier_steps", "dagger_iterations", "distill_steps", "minibatch_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"--epg.crossover.{name} must be >= 1, got {getattr(self, name)}")
        if self.dagger_episodes < 0:
            raise ValueError(f"--epg.crossover.dagger_episodes must be >= 0, got {self.dagger_episodes}")


FitnessActions = Literal["sample", "mean"]  # named: draccus shows a field's help only where its type is a plain name
Child = Literal["distill", "best", "average", "recombine"]  # named: draccus shows a field's help only where its type is a plain name


@dataclass
class EPGConfig:
    population: int = 24  # individuals per generation, the parent included (keep_parent)
    elites: int = 1  # individuals selected (truncation selection)
    episodes_per_individual: int = 2  # shared seeds: one the parent fails, one it does not (probe_episodes)
    action_distance: float = 0.15  # RMS shift of the perturbed action means on the parent's states; 0: fixed sigma
    action_distance_decay: float = 1.0  # target_g = action_distance * decay^g
    sigma0: float = 0.02  # with action_distance 0: sigma_g = sigma0 * sigma_decay^g; else the calibration's first guess
    sigma_decay: float = 0.95  # per generation, with action_distance 0
    keep_parent: bool = True  # elitism: the unperturbed parent is individual 0 and wins ties
    common_seeds: bool = True  # every individual on the same episode seeds
    probe_episodes: int = 16  # > K: the parent probes up to this many seeds, K at a time, for K/2 it fails; all share those + others
    optimal_mutation: bool = False  # PPO on each elite's own episodes (paper 4.2); needs fitness_actions sample
    fitness_actions: FitnessActions = "mean"  # how individuals act for their fitness; mean: as evaluated (no PPO)
    child: Child = "best"  # distill = Algorithm 2's crossover
    recombination_step: float = 0.6  # child recombine: mu + step * sum_i w_i (theta_i - mu), w = centred ranks
    check_children: int = 0  # with >= 2 elites: episodes on which the best elite, the average and the child are compared
    accept_episodes: int = 4  # fresh episodes the child must beat its parent on to replace it (0: it always does)
    accept_margin: float = 0.0  # by more than this total return (0: strictly better; 1: two more successes; -0.5: a tie will do)
    accept_cap: int = 0  # on a tie, accept_episodes more fresh episodes at a time, up to this many in all (0: a tie keeps the parent)
    accept_strata: int = 0  # with a region: the acceptance doors one per cell of its N x N grid, their number replacing accept_episodes
    focus_failed: float = 0.0  # with a region: this share of probe and acceptance doors from cells where the parent failed lately
    accept_confirm: int = 0  # a child that passes the acceptance test plays this many more fresh doors beside its parent; kept if as good
    accept_weighted: bool = False  # with focus_failed: acceptance returns weighted by uniform / focused door density (importance weights)
    race: bool = True  # stop an individual's episodes once it can no longer win (bounded returns: the door's success)
    race_group: int = 0  # with race: individuals raced together, in index order, later groups knowing who won; 0: as many as run at once
    lambda0: float = 0.001  # weight of the demo term in the distilled child (eq. 10)
    lambda_decay: float = 0.9  # lambda_g = lambda0 * lambda_decay^g
    ppo: PPOConfig = field(default_factory=PPOConfig)
    crossover: CrossoverConfig = field(default_factory=CrossoverConfig)

    def validate(self) -> None:
        if self.population < 2 or self.episodes_per_individual < 1:
            raise ValueError("--epg.population must be >= 2 and --epg.episodes_per_individual >= 1")
        if not 1 <= self.elites <= self.population:
            raise ValueError(f"--epg.elites ({self.elites}) must be between 1 and --epg.population ({self.population})")
        if self.action_distance < 0 or not 0 < self.action_distance_decay <= 1:
            raise ValueError(
                "--epg.action_distance must be >= 0 and --epg.action_distance_decay in (0, 1], "
                f"got {self.action_distance}, {self.action_distance_decay}"
            )
        if self.sigma0 <= 0 or not 0 < self.sigma_decay <= 1:
            raise ValueError(f"--epg.sigma0 must be > 0 and --epg.sigma_decay in (0, 1], got {self.sigma0}, {self.sigma_decay}")
        if self.child not in ("distill", "best", "average", "recombine"):
            raise ValueError(f"--epg.child must be distill, best, average or recombine, got {self.child!r}")
        if self.recombination_step <= 0:
            raise ValueError(f"--epg.recombination_step must be > 0, got {self.recombination_step}")
        if self.fitness_actions not in ("sample", "mean"):
            raise ValueError(f"--epg.fitness_actions must be sample or mean, got {self.fitness_actions!r}")
        if self.acts_with_mean and self.optimal_mutation:
            raise ValueError("--epg.fitness_actions mean leaves PPO no action noise to learn from: add --epg.optimal_mutation false")
        if self.probe_episodes and self.probe_episodes <= self.episodes_per_individual:
            raise ValueError(
                f"--epg.probe_episodes ({self.probe_episodes}) must be 0 or more than "
                f"--epg.episodes_per_individual ({self.episodes_per_individual})"
            )
        if self.race_group < 0:
            raise ValueError(f"--epg.race_group must be >= 0 (0: as many as run at once), got {self.race_group}")
        if self.accept_margin <= -1:
            raise ValueError(f"--epg.accept_margin must be > -1 (-0.5: a tie with the parent will do), got {self.accept_margin}")
        if self.check_children < 0 or self.accept_episodes < 0:
            raise ValueError(
                f"--epg.check_children and --epg.accept_episodes must be >= 0, got {self.check_children}, {self.accept_episodes}"
            )
        if self.accept_cap and (self.accept_cap < 2 * self.accept_episodes or self.accept_cap % self.accept_episodes):
            raise ValueError(
                f"--epg.accept_cap must be 0 or a multiple of --epg.accept_episodes ({self.accept_episodes}) of at least twice it, "
                f"got {self.accept_cap}"
            )
        if not 0 <= self.accept_strata <= MAX_STRATA:
            raise ValueError(
                f"--epg.accept_strata is cells a side, in [0, {MAX_STRATA}] (0: uniform acceptance doors), got {self.accept_strata}"
            )
        if self.accept_strata and (self.accept_cap or not self.accept_episodes):
            raise ValueError(
                "--epg.accept_strata plays one block of one door per cell: it comes with --epg.accept_cap 0 and --epg.accept_episodes > 0"
            )
        if not 0 <= self.focus_failed <= 1:
            raise ValueError(f"--epg.focus_failed is the share of focused doors, in [0, 1] (0: off), got {self.focus_failed}")
        if self.accept_confirm < 0 or (self.accept_confirm and not self.accept_episodes):
            raise ValueError(
                f"--epg.accept_confirm is fresh episodes after a passed acceptance test (0: off), >= 0 and with --epg.accept_episodes > 0, "
                f"got {self.accept_confirm}"
            )
        if self.accept_weighted and not (0 < self.focus_failed < 1 and self.accept_episodes and not self.accept_strata):
            raise ValueError(
                "--epg.accept_weighted weighs the focused acceptance doors against the uniform ones: it needs --epg.focus_failed "
                f"in (0, 1) (got {self.focus_failed}), --epg.accept_episodes > 0 and no --epg.accept_strata"
            )
        if self.lambda0 < 0 or not 0 < self.lambda_decay <= 1:
            raise ValueError(f"--epg.lambda0 must be >= 0 and --epg.lambda_decay in (0, 1], got {self.lambda0}, {self.lambda_decay}")
        self.ppo.validate()
        self.crossover.validate()

    @property
    def acts_with_mean(self) -> bool:
        return self.fitness_actions == "mean"

    def lam(self, generation: int) -> float:
        """lambda_g = lambda0 * lambda_decay^g: lean on the demo early, on the shifted scene later (as DAPG)."""
        return self.lambda0 * self.lambda_decay**generation
