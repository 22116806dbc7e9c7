"""The adaptation run (`run_adaptation`, configured by `configs.adapt.AdaptConfig`): set up, then generations
until the env-step budget is spent, checkpointing each. It sits above the algorithms (EPG, BC + PPO, ES) and
below the epg-adapt CLI.

Shared by every `--algo`: the same env, the same budget accounting (learning steps vs evaluation steps),
the same held-out evaluation of each generation's policy, the same outputs.
"""

import dataclasses
import json
import os
import time
from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path

import draccus
import torch

from epg_lerobot.algorithms import make_algorithm
from epg_lerobot.checkpoint import CHECKPOINT, RunState, has_checkpoint, load_checkpoint, save_checkpoint, share_start
from epg_lerobot.configs.adapt import AdaptConfig
from epg_lerobot.curriculum import at_target, budget_spent, steps_at_target
from epg_lerobot.distributed import Ranks, close_ranks, init_ranks
from epg_lerobot.learning.algorithm import Algorithm
from epg_lerobot.learning.context import AdaptContext, GenerationResult
from epg_lerobot.learning.focus import failure_focus
from epg_lerobot.learning.metrics import MetricsRow
from epg_lerobot.plots import save_curve
from epg_lerobot.policies.epg_gaussian.modeling_epg_gaussian import EPGValueNetwork
from epg_lerobot.policies.loading import save_policy
from epg_lerobot.progress import progress_bar
from epg_lerobot.run_dir import check_resumed_config, clear_output_dir, interrupts_deferred, output_dir_lock
from epg_lerobot.runlog import RunLogWriter
from epg_lerobot.seeds import TEST, VALIDATION, SeedRange
from epg_lerobot.tasks import ImageTask, Task

METRICS = "metrics.jsonl"
CONFIG = "adapt_config.json"
RUN_MARKERS = (CONFIG, METRICS, CHECKPOINT)  # what an epg-adapt run writes (its config first)
RUN_LOG = "run.mcap"
TEST_REPORT = "test.json"


RESUMABLE = {
    "env_steps",
    "generations",
    "test_episodes",
    "keep_best",
    "eval_every",
    "workers",
    "envs",
    "nproc",
    "train_threads",
    "world_size",
    "log_mcap",
    "log_episodes",
    "resume",
    "overwrite",
    "output_dir",
}


def prepare_output(out: Path, cfg: AdaptConfig, check_only: bool = False) -> bool:
    """True when resuming, and only the run it started (flags other than RESUMABLE unchanged). An existing
    run is never replaced without --overwrite."""
    if cfg.resume:
        if not has_checkpoint(out, repair=not check_only):
            raise FileNotFoundError(f"--resume: no checkpoint at {out / CHECKPOINT}")
        check_resumed_config(out / CONFIG, draccus.encode(cfg), RESUMABLE)
        return True
    clear_output_dir(out, cfg.overwrite, RUN_MARKERS, "an epg-adapt run", check_only)
    return False


def load_demo(cfg: AdaptConfig, task: Task, loaded) -> dict[str, torch.Tensor] | None:
    """The demo batch for eq. 10's BC term, or None where lambda is 0, or the algorithm or task uses no demo.

    Only the distilled child reads it, so under any other --epg.child the dataset is checked (a wrong
    --dataset.root still fails before any rollout) but its frames are not loaded (~0.35 s of start-up)."""
    if cfg.algo != "epg" or cfg.epg.lambda0 == 0 or not task.uses_demo:
        return None
    from epg_lerobot.datasets.loading import check_policy_matches_dataset, load_all_frames, open_dataset
    from epg_lerobot.sidecar import check_dataset_task

    check_dataset_task(cfg.dataset.root, task.scenario.task)
    dataset = open_dataset(cfg.dataset.repo_id, cfg.dataset.root)
    check_policy_matches_dataset(loaded.policy.config, dataset.meta.features)
    return load_all_frames(dataset, loaded) if cfg.epg.child == "distill" else None


def training_threads(cfg: AdaptConfig, task: Task) -> int:
    """--train_threads, or where it is 0: an image policy's conv passes on every core this rank's share of
    the machine has (torchrun's LOCAL_WORLD_SIZE ranks share it); a state MLP's passes are too small to gain."""
    if cfg.train_threads:
        return cfg.train_threads
    if not task.renders:
        return 1
    return max(1, (os.cpu_count() or 1) // int(os.environ.get("LOCAL_WORLD_SIZE", "1")))


def evaluate_params(
    ctx: AdaptContext,
    cfg: AdaptConfig,
    task: Task,
    params: torch.Tensor,
    log: RunLogWriter | None,
    generation: int,
    split: SeedRange = VALIDATION,
    episodes: int | None = None,
) -> dict:
    """Held-out evaluation of `params` (mean action) on validation seeds (the learning curve) or test seeds
    (the final report): the task's metrics and the steps it cost.

    With --eval_strata the validation doors take the region's cells in turn (issue #32): 20 uniform doors leave
    a weak cell of 24 out two times in five, so --keep_best could not see it; the test stays uniform, as users
    put doors."""
    ctx.policy.set_flat_params(params)
    if split is VALIDATION and cfg.eval_strata:
        task = dataclasses.replace(task, scenario=dataclasses.replace(task.scenario, region_strata=cfg.eval_strata))
    keep = cfg.log_mcap and cfg.log_episodes == "eval" and split is VALIDATION  # every rank: episodes are gathered for rank 0's log
    evaluation, rollouts = task.evaluate(ctx.loaded, ctx.envs, episodes or cfg.eval_episodes, cfg.seed, ctx.ranks, split, keep)
    if keep and log is not None:
        for episode in rollouts:
            log.write_episode(episode, "validation", generation)
    return evaluation


def log_generation(log: RunLogWriter | None, cfg: AdaptConfig, algorithm: Algorithm, generation: int, result: GenerationResult) -> None:
    """The episodes --log_episodes asks for, each under its individual's population index: all, or only the
    elites' as the algorithm picks them (EPG's selected individuals; ES: its fittest individual; PPO, one
    policy: its best-returning episode)."""
    if log is None or cfg.log_episodes not in ("all", "elites"):
        return
    for episode, chosen in zip(result.episodes, algorithm.elites(result), strict=True):
        if chosen or cfg.log_episodes == "all":
            individual = int(episode.job.tag["individual"])
            kind = algorithm.elite_kind if chosen else "individual"
            log.write_episode(episode, kind, generation, individual, parent=individual == algorithm.parent)


def write_outputs(
    out: Path,
    ctx: AdaptContext,
    cfg: AdaptConfig,
    task: Task,
    mu: torch.Tensor,
    rows: list[dict],
    test: dict | None,
    state: RunState,
) -> None:
    ctx.policy.set_flat_params(mu)
    save_policy(out / "pretrained_model", ctx.loaded, adapted_by=f"epg-adapt --algo {cfg.algo}", **task.identity)
    if test is not None:
        summary = {
            **test,
            "split": TEST.name,
            "seed": cfg.seed,
            "generations": state.generation,
            "learning_env_steps": state.env_steps,
            "tested_generation": state.best["generation"] if cfg.keep_best else state.generation - 1,
            "best_validation": state.best,
            **({"validation_after_the_stages": state.after_stages} if state.after_stages else {}),
            **({"validation_of_the_start_at_the_target": state.start_at_target} if state.start_at_target else {}),
            **task.identity,
        }
        (out / TEST_REPORT).write_text(json.dumps(summary, indent=2))
    filename, ylabel = task.curve
    measured = [r for r in rows if r.get("evaluated", True)]
    curve = {cfg.algo: [r[task.metric] for r in measured]}
    save_curve(out / filename, [r["env_steps"] for r in measured], curve, "learning env steps", ylabel, task.name)


def run_adaptation(cfg: AdaptConfig) -> Path:
    """Runs on every rank (one under a plain `epg-adapt`); only rank 0 writes outputs, logs and checkpoints."""
    ranks = init_ranks()
    try:
        with output_dir_lock(cfg.out, "epg-adapt run") if ranks.is_main else nullcontext():
            return _run_adaptation(cfg, ranks)
    finally:
        close_ranks(ranks)


@dataclass
class ValidationSchedule:
    """When a generation's child is validated: every --eval_every-th generation's and always the last, except
    where the last validation measured the same parameters on the same stage (acting with the mean on the
    same seeds gives the same result, for free). A checkpoint keeps the last result and whether it is still
    current, so a resumed run reuses or skips a validation where the uninterrupted one would."""

    every: int
    validate: Callable[[Task, torch.Tensor, int], dict]  # (stage, parameters, generation) -> the evaluation
    last: dict | None = None  # the last validation
    measured: torch.Tensor | None = None  # the parameters it measured (None: not the current ones)
    measured_on: Task | None = None  # the stage it measured them on

    def current(self, mu: torch.Tensor, stage: Task) -> bool:
        return self.measured is not None and self.measured_on is stage and torch.equal(mu, self.measured)

    def after(self, generation: int, mu: torch.Tensor, stage: Task, final: bool) -> tuple[dict, str]:
        """Generation `generation`'s validation of `mu` and how it came: "run", "reused" or "skipped" (the
        row carries the last validation, marked "evaluated": false)."""
        if self.current(mu, stage):
            return {**self.last, "eval_steps": 0}, "reused"
        if self.last is not None and not final and (generation + 1) % self.every != 0:
            return {**self.last, "eval_steps": 0}, "skipped"
        self.last, self.measured, self.measured_on = self.validate(stage, mu, generation), mu, stage
        return self.last, "run"


def _run_adaptation(cfg: AdaptConfig, ranks: Ranks) -> Path:
    out, main, task = cfg.out, ranks.is_main, cfg.task()
    torch.manual_seed(cfg.seed)  # before the policy: a Gym run's fresh MLP is drawn from it
    loaded = task.load_policy()
    demo = load_demo(cfg, task, loaded)
    algorithm = make_algorithm(cfg, task)
    resuming = prepare_output(out, cfg) if main else cfg.resume  # other ranks never touch out
    if main:
        (out / CONFIG).write_text(json.dumps({**draccus.encode(cfg), "world_size": ranks.world}, indent=2))
    torch.set_num_threads(1)  # small batches: extra intra-op threads only steal the env workers' cores
    value_net = EPGValueNetwork(loaded.policy.config)
    envs = task.make_envs(cfg.workers, cfg.envs)
    ctx = AdaptContext(loaded, value_net, envs, cfg.seed, demo, ranks, task.return_bounds, train_threads=training_threads(cfg, task))
    if algorithm is not None:
        algorithm.setup(ctx)
    mu = loaded.policy.get_flat_params()
    best_mu = mu.clone()  # the best-validated parameters so far; state.best says which generation and its value
    rows: list[dict] = []
    state = RunState(region_fraction=cfg.curriculum.first_fraction(), curriculum=cfg.curriculum.enabled)
    if resuming and main:
        mu, best_mu, state = load_checkpoint(out, value_net, task.renders)
        rows = [json.loads(line) for line in (out / METRICS).read_text().splitlines()][: state.rows]
        (out / METRICS).write_text("".join(json.dumps(r) + "\n" for r in rows))
    state = share_start(ranks, mu, best_mu, value_net, state)
    start_time = time.perf_counter() - state.wall_time
    log = open_run_log(out, cfg, task, state, resuming) if main and cfg.log_mcap else None
    by_generation = cfg.generations is not None  # then the bar counts what ends the run
    bar = progress_bar(
        total=cfg.generations if by_generation else cfg.env_steps,
        initial=state.generation if by_generation else state.env_steps,
        desc=f"{cfg.algo} {task.name}",
        unit="gen" if by_generation else "step",
        disable=not main,
    )
    stage = curriculum_stage(ctx, cfg, task, state)
    schedule = ValidationSchedule(cfg.eval_every, lambda on, params, g: evaluate_params(ctx, cfg, on, params, log, g), state.validation)
    if state.validation_current:
        schedule.measured, schedule.measured_on = mu, stage

    def record(row: MetricsRow) -> None:
        rows.append(row.to_json())
        if main:
            _append(out, rows[-1], log)

    try:
        if state.rows == 0:  # a fresh run: evaluate the starting policy first
            evaluation, _ = schedule.after(-1, mu, stage, final=True)
            state.eval_env_steps += evaluation["eval_steps"]
            state.best = {"generation": -1, task.metric: evaluation[task.metric]}
            if cfg.keep_best and not state.at_target:  # --curriculum.start: the start competes by a validation at the target
                target_validation = evaluate_params(ctx, cfg, task, mu, log, -1)
                state.eval_env_steps += target_validation["eval_steps"]
                state.start_at_target = {"generation": -1, task.metric: target_validation[task.metric]}
                state.best = dict(state.start_at_target)
            record(metrics_row(-1, state, evaluation, None, stage_info(cfg, state, stage), start_time))
            bar.set_postfix(task.postfix(evaluation))
            if starts_unsolved(cfg, task, evaluation) and not cfg.curriculum.unsolved_after:
                stage = start_curriculum(ctx, cfg, task, state, bar if main else None, "validation 0%")
        while algorithm is not None and not spent(cfg, state, rows) and (cfg.generations is None or state.generation < cfg.generations):
            if success_held(rows, cfg.stop_at_success, cfg.stop_generations):
                if main:
                    bar.write(f"validation held {cfg.stop_at_success:g} for {cfg.stop_generations} generations: done (--stop_at_success)")
                break
            g = state.generation
            if cfg.algo == "epg" and cfg.epg.focus_failed:
                ctx.focus = failure_focus(stage.scenario, rows, cfg.epg.focus_failed)
            if cfg.algo == "epg" and cfg.epg.accept_strata:
                ctx.cells_of = stage.scenario
            result = algorithm.generation(g, mu)
            mu = result.child
            log_generation(log, cfg, algorithm, g, result)
            final = spent(cfg, state, rows, result.learn_steps) or g + 1 == cfg.generations
            evaluation, how = schedule.after(g, mu, stage, final)
            result.info["eval_reused"] = how == "reused"
            if how == "skipped":
                result.info["evaluated"] = False
            elif state.at_target and evaluation[task.metric] >= state.best[task.metric]:
                # only validations of the target scene compete (a curriculum's nearer stages do not); ties: the later
                state.best, best_mu = {"generation": g, task.metric: evaluation[task.metric]}, mu.clone()
            result.info.update(stage_info(cfg, state, stage))
            if state.curriculum and how != "skipped":
                moved, state.mastered_fraction = cfg.curriculum.next_stage(
                    state.region_fraction, state.mastered_fraction, evaluation[task.metric]
                )
                if moved != state.region_fraction:  # the next generation trains and validates on the new stage
                    state.region_fraction = moved
                    stage = curriculum_stage(ctx, cfg, task, state)
            state.generation, state.env_steps = g + 1, state.env_steps + result.learn_steps
            state.eval_env_steps += evaluation["eval_steps"]
            record(metrics_row(g, state, evaluation, result.fitness, result.info, start_time))
            if not state.curriculum and starts_unsolved(cfg, task, rows[0]) and cfg.curriculum.blind(rows[1:]):
                stage = start_curriculum(ctx, cfg, task, state, bar if main else None, f"no success in {g + 1} generation(s)")
            state.wall_time, state.rows = rows[-1]["wall_time"], len(rows)  # rank 0 holds every row
            state.validation, state.validation_current = evaluation, schedule.current(mu, stage)
            if main:
                save_checkpoint(out, ctx, mu, best_mu, state)
            if not by_generation and bar.n + result.learn_steps > bar.total:  # a generation is not cut short: say what it spent
                bar.total = bar.n + result.learn_steps
            bar.update(1 if by_generation else result.learn_steps)
            stage_shown = {"stage": f"{state.region_fraction:g}"} if state.curriculum else {}  # where the next generation trains
            bar.set_postfix(gen=g, fitness=f"{result.fitness.mean():.2f}", **task.postfix(evaluation), **stage_shown)
        if cfg.keep_best and rows and not at_target(rows[-1]) and not torch.equal(mu, best_mu):
            best_mu = last_at_target(ctx, cfg, task, state, mu, best_mu, log)
        if cfg.keep_best:
            mu = best_mu
        test = (
            evaluate_params(ctx, cfg, task, mu, None, state.generation, split=TEST, episodes=cfg.test_episodes)
            if cfg.test_episodes
            else None
        )
    except KeyboardInterrupt:
        if main:
            print(interrupted_message(out, state))
        raise
    finally:
        bar.close()
        envs.close()
        if algorithm is not None:
            algorithm.close()
        if log is not None:
            log.close()  # also on Ctrl-C: the log stays a complete, readable MCAP file
    if main:
        write_outputs(out, ctx, cfg, task, mu, rows, test, state)
        print(summary_line(cfg, task, rows, test, state, time.perf_counter() - start_time))
    return out


def last_at_target(
    ctx: AdaptContext, cfg: AdaptConfig, task: Task, state: RunState, mu: torch.Tensor, best_mu: torch.Tensor, log: RunLogWriter | None
) -> torch.Tensor:
    """--keep_best after a curriculum that ended short of the target: only validations at the target compete,
    so the start policy (whose failure there began the curriculum) would be tested however far the stages got.
    The last policy is validated at the target once and competes too (ties: the later); state.after_stages
    records that validation, won or lost, and state.best says when it won."""
    evaluation = evaluate_params(ctx, cfg, task, mu, log, state.generation - 1)
    state.eval_env_steps += evaluation["eval_steps"]
    state.after_stages = {"generation": state.generation - 1, task.metric: evaluation[task.metric]}
    if evaluation[task.metric] < state.best[task.metric]:
        return best_mu
    state.best = {**state.after_stages, "validated_after_the_stages": True}
    return mu.clone()


def open_run_log(out: Path, cfg: AdaptConfig, task: Task, state: RunState, resuming: bool) -> RunLogWriter:
    """run.mcap; a resumed run copies the earlier log in up to its checkpoint and continues it: one run, one log."""
    previous = (out / RUN_LOG).rename(out / f"{RUN_LOG}.before_resume") if resuming and (out / RUN_LOG).exists() else None
    log = RunLogWriter(out / RUN_LOG, task.log_scene, json.loads((out / CONFIG).read_text()))
    if previous is not None:
        log.continue_from(previous, state.generation - 1)
        previous.unlink()
    return log


def interrupted_message(out: Path, state: RunState) -> str:
    if has_checkpoint(out):
        return (
            f"\ninterrupted: the last checkpoint ({out / CHECKPOINT}, after generation {state.generation - 1}) is kept; "
            f"continue with --resume true --output_dir {out}"
        )
    return (
        "\ninterrupted before the first generation finished: there is no checkpoint to resume; "
        f"rerun with --overwrite true --output_dir {out}"
    )


def summary_line(cfg: AdaptConfig, task: Task, rows: list[dict], test: dict | None, state: RunState, seconds: float) -> str:
    metric = task.metric
    tested = f"; test {test[metric]:.2f} on {cfg.test_episodes} held-out test episodes" if test else ""
    over = (steps_at_target(rows) if cfg.curriculum.target_budget and state.curriculum else state.env_steps) - cfg.env_steps
    budget = f" (--env_steps {cfg.env_steps}: the last generation is not cut short and ran {over} past it)" if over > 0 else ""
    if cfg.keep_best:
        tested = f"; kept generation {state.best['generation']} (validation {state.best[metric]:.2f}){tested}"
    return (
        f"{cfg.algo}: validation {metric} {rows[0][metric]:.2f} -> {rows[-1][metric]:.2f} after {state.env_steps} "
        f"learning env steps{budget} ({state.eval_env_steps} eval steps), {seconds:.0f} s{tested}; outputs in {cfg.out}"
    )


def success_held(rows: list[dict], level: float | None, validations: int) -> bool:
    """Whether the last `validations` generations' validations (a generation that kept its parent reuses the
    parent's) all reached `level` at the target scene, not a curriculum's nearer stage, the last of them on the
    current policy. Read from the rows alone, so a resumed run stops where the uninterrupted one did."""
    if level is None or not rows or not rows[-1].get("evaluated", True):
        return False
    measured = [r for r in rows if r["generation"] >= 0 and r.get("evaluated", True)][-validations:]
    return len(measured) == validations and all(at_target(r) and r["success_rate"] >= level for r in measured)


def spent(cfg: AdaptConfig, state: RunState, rows: list[dict], pending: int = 0) -> bool:
    """Whether the learning budget is spent, counting `pending` more steps of a generation on the current stage."""
    counts_target = cfg.curriculum.target_budget and state.curriculum
    target_steps = steps_at_target(rows) + (pending if state.at_target or not state.curriculum else 0)
    return budget_spent(cfg.env_steps, counts_target, state.env_steps + pending, target_steps)


def starts_unsolved(cfg: AdaptConfig, task: Task, evaluation: dict) -> bool:
    """Whether an image run starts a curriculum because its starting policy solved no validation episode
    (--curriculum.unsolved_start; issue #31: push-v3 from 0/100 at the shift to 81/100). Not for --algo bc
    (nothing trains) or moved_demo (it trains on demos)."""
    if cfg.env is not None or cfg.algo in ("bc", "moved_demo"):
        return False
    return cfg.curriculum.starts_unsolved(task.scenario, evaluation["success_rate"])


def start_curriculum(ctx: AdaptContext, cfg: AdaptConfig, task: Task, state: RunState, bar, why: str) -> Task:
    """Engage the curriculum at --curriculum.unsolved_start; its first stage (said on the progress bar, if any)."""
    state.curriculum, state.region_fraction = True, cfg.curriculum.unsolved_start
    stage = curriculum_stage(ctx, cfg, task, state)
    if bar is not None:
        where = f"{state.region_fraction:g} of the way, on {stage.name}"
        bar.write(f"{why} at {task.name}: a curriculum starts at {where} (--curriculum.unsolved_start)")
    return stage


def curriculum_stage(ctx: AdaptContext, cfg: AdaptConfig, task: Task, state: RunState) -> Task:
    """The task training and validation run on now: with a curriculum, its stage at the state's fraction (the
    region or offset, or the door's scene change: --curriculum.walks; training episodes get it through
    `ctx.scenario`); else the task itself. The final test is always on the task.

    Training episodes always name their scenario: a sub-env keeps the one of its last episode, which a
    validation's may not be (--eval_strata)."""
    if not state.curriculum:
        ctx.scenario = task.scenario if isinstance(task, ImageTask) else None
        return task
    stage = dataclasses.replace(task, scenario=cfg.curriculum.stage(task.scenario, state.region_fraction))
    ctx.scenario = stage.scenario
    return stage


def stage_info(cfg: AdaptConfig, state: RunState, stage: Task) -> dict:
    if not state.curriculum:
        return {}
    scene = stage.scenario
    where = {"train_region": scene.region_spec} if scene.region_spec is not None else {"train_offset": [float(v) for v in scene.offset]}
    if cfg.curriculum.walks == "scene":
        where.update(train_handle_offset=[float(v) for v in scene.handle_offset], train_door_angle=float(scene.door_angle))
    return {"region_fraction": state.region_fraction, **where}


def metrics_row(generation: int, state: RunState, evaluation: dict, fitness, info: dict, start_time: float) -> MetricsRow:
    return MetricsRow(
        generation,
        state.env_steps,
        state.eval_env_steps,
        evaluation["success_rate"],
        evaluation["eval_return"],
        time.perf_counter() - start_time,
        fitness,
        info,
    )


def _append(out: Path, row: dict, log: RunLogWriter | None) -> None:
    """The log's row first: a kill -9 between the two writes leaves metrics.jsonl a row short of the log,
    never a row the log lacks (resume keeps metrics.jsonl's rows up to the checkpoint either way)."""
    with interrupts_deferred():
        if log is not None:
            log.write_metrics(row)
        with (out / METRICS).open("a") as f:
            f.write(json.dumps(row) + "\n")
