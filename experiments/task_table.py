"""The 50-task table (issue #31): per Meta-World task, the door's pipeline with shipped defaults and `--task`.

    .venv/bin/python experiments/task_table.py --work /work/table            # all 50, seed 0 (resumes)
    .venv/bin/python experiments/task_table.py --work /work/table --tasks drawer-open-v3 --seeds 0 1 2
    .venv/bin/python experiments/task_table.py --aggregate-only              # the table and the reward choice from the records
    .venv/bin/python experiments/task_table.py --work /work/table --tasks push-v3 --seeds 1 2 \
        --variant no_curriculum --adapt-flags "--curriculum.unsolved_start 0"  # one change, beside the table

Per task, each step one CLI run with its defaults (only --task, the offset and the paths), skipped when its
output exists, so an interrupted run resumes where it stopped:
1. `epg-record --task T` (1 scripted demo + 9 noisy copies; a failing demo seed is skipped);
2. `epg-train` on it (BC, 3,000 steps);
3. `epg-eval` of the scripted expert at nominal and of BC at nominal and at the shift (100 test episodes each);
   the shift is the object's (0.05, 0.05, 0) cut per axis to the task's measured workspace (the other sign
   where an axis has no room on the positive side);
4. `epg-adapt --task T --object-offset <shift>` (EPG, shipped defaults: 20k learning steps, 100 test episodes);
5. where the moved demo applies (experiments/task_moved_demo.py says so), the door's workspace recipe:
   `epg-adapt --algo moved_demo --object-region workspace --generations 4`, judged by `epg-eval --grid 5` (20
   episodes a cell).
A step counts as done once its CLI exits 0 (a marker file beside its output). Big artefacts stay under --work;
each task's small record goes to experiments/task_table/<task>_seed<s>.json, the table to
docs/results/task_table.md. A row measured before a default it depends on changed (the curriculum's budget,
`--keep_best` at one offset) or through another camera than its task's now is marked, and measured again by the
same command: its EPG only (its moved-demo grid kept) where the camera is the same.

A variant (`--variant NAME --adapt-flags "..."`) is one change to epg-adapt's defaults on the same demo, BC and
evals (step 4 only): its records go to experiments/task_table/variants/NAME/, and docs/results/task_table_variants.md
sets each beside the shipped defaults' run of the same task and seed (the table's, or the variant `shipped`, run
with no flags, for a seed the table does not have).

The reward per task is chosen here too, by validation at the shift, not by the test: the runs of each task other
than the door that change nothing but `--reward` (rows and variants) are compared by each run's best validation at
the shift (what --keep_best reads; a curriculum that stalled short of it counts 0): progress, unless success alone
validated higher on average over the same 3 or more seeds. Choices go to experiments/task_rewards.json;
experiments/task_workspaces.py --aggregate-only writes them into the package's task file, which epg-adapt reads
(a row then rewarded otherwise is marked and measured again, its run kept as the variant of its reward).
"""

import argparse
import json
import shlex
import subprocess
from pathlib import Path

import numpy as np
from common import DEFAULT_REWARD, REWARD_CHOICES, run_step  # experiments/common.py: a script's folder is on its path

from epg_lerobot.curriculum import at_target, steps_at_target
from epg_lerobot.envs.scenario import DOOR_TASK
from epg_lerobot.envs.task_names import MT10, TASKS, check_task
from epg_lerobot.envs.task_scenario import DOOR_CAMERA, adapt_reward, policy_camera

ROOT = Path(__file__).resolve().parents[1]
RECORDS = ROOT / "experiments" / "task_table"
PAGE = ROOT / "docs" / "results" / "task_table.md"
VARIANTS = RECORDS / "variants"
VARIANTS_PAGE = ROOT / "docs" / "results" / "task_table_variants.md"
CHART = ROOT / "docs" / "task_table.png"
SHIPPED = "shipped"  # the variant with no flags: the shipped defaults on a seed the table has no row for
SHIFT = 0.05
ALTERNATIVE_REWARD, REWARD_SEEDS = "sparse", 3  # success alone replaces the progress reward only on 3 seeds' evidence
DIFFER_TOO = "against today's shipped runs they differ in that too"  # a variant run measured under an older default
STALE_MARK = " *"  # a row measured before a default it depends on changed (`stale`)


def shift_of(task: str) -> tuple[float, float, float]:
    """(0.05, 0.05, 0) cut per axis to the task's measured workspace."""
    from epg_lerobot.envs.scenario import DOOR_WORKSPACE
    from epg_lerobot.envs.task_scenario import task_defaults

    space = DOOR_WORKSPACE if task == DOOR_TASK else task_defaults(task).workspace
    shift = []
    for axis in (0, 1):
        high, low = space.high[axis], space.low[axis]
        shift.append(min(SHIFT, high) if high > 0 else max(-SHIFT, low))
    return (round(shift[0], 4), round(shift[1], 4), 0.0)


def moved_demo_applies(task: str) -> bool | None:
    path = ROOT / "experiments" / "task_moved_demo" / f"{task}.json"
    return json.loads(path.read_text())["object"]["applies"] if path.exists() else None


def at_shift(rows: list[dict]) -> list[dict]:
    return [r for r in rows if at_target(r)]


def steps_to(rows: list[dict], level: float) -> int | None:
    """Learning steps at the first validation at the shift at or above `level`."""
    return next((r["env_steps"] for r in at_shift(rows) if r.get("success_rate", 0) >= level), None)


def task_folder(work: Path, task: str) -> Path:
    """A task's steps under `work`, one folder per camera: every step depends on it."""
    camera = policy_camera(task)
    return work / (task if camera == DOOR_CAMERA else f"{task}_{camera}")


def rate(result: dict) -> dict:
    return {k: result[k] for k in ("successes", "episodes", "success_rate", "ci95")}


def validated_at_shift(rows: list[dict]) -> list[dict]:
    return [r for r in at_shift(rows) if r.get("evaluated", True)]


def best_at_shift(rows: list[dict]) -> dict:
    """The validation at the shift `--keep_best` returns: the highest (the start's included), ties the later."""
    return max(reversed(validated_at_shift(rows)), key=lambda r: r["success_rate"])


def last_stage(rows: list[dict]) -> dict:
    """Where a run ended and what EPG decided there: its last stage (1: the shift; a curriculum's retreat can end
    it short of its widest), the best validation there, and per generation there whether selection kept the
    parent (no mutant beat it on the training episodes), or acceptance took the child or turned it down (on a tie
    too: the parent stays)."""
    generations = [r for r in rows if r["generation"] >= 0]
    if not generations:
        return {}
    last = generations[-1].get("region_fraction", 1.0)
    there = [r for r in generations if r.get("region_fraction", 1.0) == last]
    kept = sum(bool(r.get("parent_kept")) for r in there)
    accepted = sum(not r.get("parent_kept") and r.get("child_accepted", True) for r in there)
    tied = sum(r.get("child_accepted") is False and r["accept_child_fitness"] == r["accept_parent_fitness"] for r in there)
    return {
        "epg_last_stage": last,
        "epg_last_stage_validation": max(r["success_rate"] for r in there),
        "epg_last_stage_decisions": {
            "parent_kept": kept,
            "child_accepted": accepted,
            "child_rejected": len(there) - kept - accepted,
            "child_tied": tied,
        },
    }


def stalled(record: dict) -> str:
    """Where a curriculum that never reached the shift ended, in words."""
    stage, validation = record["epg_last_stage"], record["epg_last_stage_validation"]
    return f"stalled {stage * 100:g}% of the way to the shift (validation there {validation:.0%} at best)"


def decisions(record: dict) -> str:
    """What EPG did on the stage where a run ended, in words ("" for a record measured before it was kept)."""
    counts = record.get("epg_last_stage_decisions")
    if counts is None:
        return ""

    def children(k: int) -> str:
        return f"{k} {'child' if k == 1 else 'children'}"

    generations = counts["parent_kept"] + counts["child_accepted"] + counts["child_rejected"]
    return (
        f" (its {generations} generations there: selection kept the parent {counts['parent_kept']}x, acceptance took "
        f"{children(counts['child_accepted'])}, turned {counts['child_rejected']} down, {counts['child_tied']} of them on a tie)"
    )


def epg_fields(run_dir: Path) -> dict:
    """A row's EPG columns, read from its epg-adapt run folder."""
    test = json.loads((run_dir / "test.json").read_text())
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    config = json.loads((run_dir / "adapt_config.json").read_text())
    won = (test.get("best_validation") or {}).get("validated_after_the_stages")  # stages stopped short; their last policy won
    best = test["best_validation"] if won else best_at_shift(rows)
    # that last policy's validation at the shift, won or lost (records from before the field: only when it won)
    last = test.get("validation_after_the_stages") or (best if won else validated_at_shift(rows)[-1])
    return {
        "epg_target_budget": config["curriculum"]["target_budget"],
        "epg_keep_best": config["keep_best"],
        "epg_reward": test["scenario"]["reward"],
        "epg_test": rate(test),
        "epg_validation_start": rows[0]["success_rate"],
        "epg_validation_best": best["success_rate"],
        "epg_best_generation": best["generation"],
        "epg_validation_last": last["success_rate"],
        "epg_tested_generation": test["tested_generation"],
        "epg_curriculum_start": next((r["region_fraction"] for r in rows if "region_fraction" in r), None),
        **last_stage(rows),
        "epg_steps_on_shift": steps_at_target(rows),
        "epg_learning_steps": test["learning_env_steps"],
        "epg_steps_to_90": steps_to(rows, 0.9),
        "epg_wall_s": round(rows[-1]["wall_time"], 1),
        "epg_last_competes": True,
    }


def measure(task: str, seed: int, work: Path, variant: str | None = None, flags: tuple[str, ...] = (), moved: dict | None = None) -> dict:
    """One row; `moved`, an earlier row's moved-demo grid through the same camera, is kept where only its EPG is measured again."""
    where = task_folder(work, task)
    demo, bc = where / "demo", where / "bc"
    shift = shift_of(task)
    offset = ",".join(f"{v:g}" for v in shift)
    seconds = {
        "record": run_step("epg-record", demo, "--task", task, "--root", str(demo), "--skip_failed_demos", "true", "--overwrite", "true")
    }
    seconds["train"] = run_step("epg-train", bc, "--dataset.root", str(demo), "--output_dir", str(bc), "--overwrite", "true")
    evals = {
        "expert": ("expert", "0"),
        "bc": (str(bc), f"0;{offset}"),
    }
    reports = {}
    for name, (policy, offsets) in evals.items():
        out = where / f"eval_{name}.json"
        seconds[f"eval_{name}"] = run_step(
            "epg-eval",
            out,
            "--task",
            task,
            "--policy.path",
            policy,
            "--door-offsets",
            offsets,
            "--episodes",
            "100",
            "--output_json",
            str(out),
            "--overwrite",
            "true",  # a run killed after writing its report but before its marker runs again
        )
        reports[name] = json.loads(out.read_text())["results"]
    run_dir = where / epg_run_name(variant, seed)
    paths = ["--policy.path", str(bc), "--dataset.root", str(demo), "--output_dir", str(run_dir), "--overwrite", "true"]
    seconds["adapt"] = run_step("epg-adapt", run_dir, "--task", task, "--object-offset", offset, "--seed", str(seed), *paths, *flags)
    applies = moved_demo_applies(task)
    if applies and variant is None and moved is None:
        moved_dir, grid = where / f"moved_demo_seed{seed}", where / f"grid_moved_demo_seed{seed}.json"
        recipe = ["--algo", "moved_demo", "--object-region", "workspace", "--generations", "4"]
        moved_paths = ["--policy.path", str(bc), "--dataset.root", str(demo), "--output_dir", str(moved_dir), "--overwrite", "true"]
        seconds["moved_demo"] = run_step("epg-adapt", moved_dir, "--task", task, *recipe, "--seed", str(seed), *moved_paths)
        grid_flags = ["--object-region", "workspace", "--grid", "5", "--episodes", "20", "--output_json", str(grid), "--overwrite", "true"]
        seconds["moved_demo_grid"] = run_step("epg-eval", grid, "--task", task, "--policy.path", str(moved_dir), *grid_flags)
        report = json.loads(grid.read_text())["grid"]
        moved = {"grid_mean": report["mean_success"], "grid_min": report["min_success"], "cells": report["cells_inside"]}

    return {
        "task": task,
        "seed": seed,
        **({} if variant is None else {"variant": variant, "adapt_flags": list(flags)}),
        "mt10": task in MT10,
        "shift": list(shift),
        "expert_nominal": rate(reports["expert"][0]),
        "camera": reports["bc"][0]["scenario"]["camera"],
        "bc_nominal": rate(reports["bc"][0]),
        "bc_shift": rate(reports["bc"][1]),
        **epg_fields(run_dir),
        "moved_demo_applies": applies,
        "moved_demo_grid": moved,
        "seconds": {k: round(v, 1) for k, v in seconds.items()},
        "goal_sites_placed": True,
    }


def percent(result: dict) -> str:
    low, high = result["ci95"]
    return f"{result['successes']}/{result['episodes']} [{low:.0%}, {high:.0%}]"


def moved_column(record: dict) -> str:
    grid = record.get("moved_demo_grid")
    if grid:
        return f"{grid['grid_mean']:.0%} ({grid['grid_min']:.0%})"
    return {None: "not measured", False: "does not apply"}.get(record.get("moved_demo_applies"), "-")


def reason(record: dict) -> str:
    """Why a run misses 90% at the shift, by the first stage that falls short ("" where it reaches it)."""
    expert, bc, test = (record[k]["success_rate"] for k in ("expert_nominal", "bc_nominal", "epg_test"))
    if expert < 0.9:
        return f"expert: {expert:.0%} at nominal"
    if bc < 0.9:
        return f"BC: {bc:.0%} at nominal (one demo, camera {row_camera(record)})"
    if test >= 0.9:
        return ""
    best, last = record["epg_validation_best"], record.get("epg_validation_last", 1)
    if not record.get("epg_keep_best") and best >= 0.9 > last:  # it held the bar at the shift, then lost it
        return f"fell: validation at the shift {best:.0%} at generation {record['epg_best_generation']}, {last:.0%} at the end"
    on_shift, steps = record.get("epg_steps_on_shift"), record["epg_learning_steps"]
    if record.get("epg_curriculum_start") is not None and on_shift == 0:
        if "epg_last_stage" not in record:
            return "exploration: the curriculum never reached the shift"
        return f"exploration: the curriculum {stalled(record)}"
    if record.get("epg_curriculum_start") is not None and on_shift is not None and on_shift < steps / 2:
        return f"budget: the curriculum reached the shift with {on_shift / 1000:.1f}k of {steps / 1000:.1f}k steps"
    if best == 0:
        return "exploration: no validation success at the shift"
    return f"plateau: validation at the shift {best:.0%} at best"


def seed_spread(records: list[dict]) -> list[str]:
    """For each task run on several seeds (MT10): EPG's test at the shift per seed, mean and standard deviation."""
    by_task: dict[str, list[dict]] = {}
    for r in records:
        by_task.setdefault(r["task"], []).append(r)
    lines = []
    for task, runs in sorted(by_task.items()):
        if len(runs) > 1:
            runs = sorted(runs, key=lambda r: r["seed"])
            rates = [r["epg_test"]["success_rate"] for r in runs]
            each = ", ".join(f"{r['seed']}: {rate:.0%}" for r, rate in zip(runs, rates, strict=True))
            lines.append(f"- {task} (seed: test) {each}; mean {np.mean(rates):.0%} +- {np.std(rates):.0%}")
    return ["", "EPG at the shift over seeds (100 test episodes a run):", *lines] if lines else []


def aggregate() -> None:
    records = [json.loads(p.read_text()) for p in sorted(RECORDS.glob("*.json"))]
    if not records:
        return
    lines = [
        "# Every Meta-World task through the door's pipeline (issue #31)",
        "",
        "Per task: `epg-record --task T` (1 scripted demo + 9 noisy copies), `epg-train` (BC), `epg-eval` (100 held-out",
        "test episodes each) and `epg-adapt --task T --object-offset <shift>` with shipped defaults (20k learning",
        "steps, 100 test episodes; the task's reward as this script chose it by validation: progress unless success",
        "alone validated higher over 3 seeds). The shift is the object's (0.05, 0.05, 0) m cut per axis to the task's",
        "measured workspace. Intervals are Wilson 95%. Regenerate (resumes): `.venv/bin/python experiments/task_table.py --work DIR`.",
        "",
        "Every row trains its own BC, the door's too: same demo and flags as the shipped `policies/door_bc`, but not",
        "bitwise it (epg-train's losses agree to 1e-5 at step 50, then float order), so its row is not the main job's run.",
        "Wall times are measured beside other work on the same 2 cores (the table runs niced).",
        "",
        "Where BC solves none of EPG's validation episodes at the shift, the shipped default `--curriculum.unsolved_start",
        "0.25` walks the object out to it (a quarter of the way, widened by a quarter each time validation there reaches",
        "80%, back halfway from a stage that solves nothing); 'curriculum from' says where it started, 'validation",
        "start -> best' and 'steps to 90%' count only validations at the shift itself. 'Short of 90%' names the first",
        "stage that falls short: the expert, BC at nominal, the budget (a curriculum that trained less than half its",
        "steps at the shift), exploration (EPG never solved a validation episode at the shift, or its curriculum stalled",
        "on a stage short of it: where, and the best validation there) or a plateau. The goal's list below adds what EPG",
        "decided in each generation of the stage where the run ended (selection kept the parent: no mutant beat it on the",
        "training episodes; or acceptance took or turned down the child on fresh ones).",
        "",
        f"{len(records)} runs over {len({r['task'] for r in records})} of {len(TASKS)} tasks so far.",
        "",
        f"![BC and EPG per task, seed 0](../{CHART.name})",
        "",
        "| task | seed | camera | shift (m) | expert, nominal | BC, nominal | BC, shift | EPG, shift (test) | validation start -> best |"
        " curriculum from | steps to 90% | learning steps | EPG wall (s) | moved demo: grid mean (lowest cell) | short of 90% |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in records:
        to90 = r["epg_steps_to_90"] if r["epg_steps_to_90"] is not None else "-"
        curriculum = f"{r['epg_curriculum_start']:g}" if r.get("epg_curriculum_start") is not None else "-"
        lines.append(
            f"| {r['task']}{' (MT10)' if r['mt10'] else ''}{STALE_MARK if outdated(r) else ''} | {r['seed']} "
            f"| {row_camera(r)} | {r['shift'][0]:g}, {r['shift'][1]:g} | "
            f"{percent(r['expert_nominal'])} | {percent(r['bc_nominal'])} | {percent(r['bc_shift'])} | {percent(r['epg_test'])} | "
            f"{r['epg_validation_start']:.0%} -> {r['epg_validation_best']:.0%} | {curriculum} | {to90} | {r['epg_learning_steps']} | "
            f"{r['epg_wall_s']} | {moved_column(r)} | {reason(r)} |"
        )
    first = [r for r in records if r["seed"] == 0]  # the goal is judged on one run per task
    eligible = [r for r in first if r["expert_nominal"]["success_rate"] >= 0.9 and r["bc_nominal"]["success_rate"] >= 0.9]
    reached = [r for r in eligible if r["epg_test"]["success_rate"] >= 0.9]
    marked = sum(map(stale, records))
    if marked:
        lines += [
            "",
            f"\\* {marked} {'row' if marked == 1 else 'rows'} ran the curriculum before `--curriculum.target_budget` became"
            " the default (20k steps that included the stages); the command above measures that EPG again.",
        ]
    lines += footnote(
        marked_rows(records, before_keep_best),
        "\\* Tested their last generation where `--keep_best`, the default at one offset since, tests a better-validated earlier"
        " one, or measured before the table kept which generation it tested: {rows}; the command above measures their EPG again.",
    )
    lines += footnote(
        marked_rows(records, before_last_competes),
        "\\* Their curriculum stopped short of the shift and `--keep_best` tested the start policy, before the last policy was"
        " validated at the shift and competed with it: {rows}; the command above measures their EPG again.",
    )
    lines += footnote(
        marked_rows(records, before_goal_sites),
        "\\* Measured while the reset frame drew the goal where the env's previous episode left it (one pixel; a run on 2"
        " workers then depended on which episodes each worker had run): {rows}; the command above measures them again, demo"
        " and BC included.",
    )
    lines += footnote(
        marked_rows(records, reward_changed),
        "\\* Their EPG ran another reward than epg-adapt's default for the task now: {rows}; the command above measures it again.",
    )
    recamera = sorted({f"{r['task']} ({row_camera(r)}, now {policy_camera(r['task'])})" for r in records if camera_changed(r)})
    if recamera:
        lines += [
            "",
            f"\\* Measured through another camera than the camera sweep chose since: {', '.join(recamera)}"
            " (docs/results/task_cameras.md); the command above measures the row again through it.",
        ]
    lines += [
        "",
        f"Goal (expert >= 90% and BC >= 90% at nominal, then EPG >= 90% at the shift), seed 0: {len(reached)} of {len(eligible)}"
        f" eligible tasks ({len(reached) / max(len(eligible), 1):.0%}; the bar is 80%){pending(eligible)}. The eligible ones short of it:",
        *(f"- {r['task']}: EPG {r['epg_test']['success_rate']:.0%}; {reason(r)}{decisions(r)}" for r in eligible if r not in reached),
        *seed_spread(records),
    ]
    PAGE.write_text("\n".join(lines) + "\n")
    save_chart(first, eligible)
    print(f"wrote {PAGE} and {CHART}")


def marked_rows(records: list[dict], test) -> list[str]:
    return [f"{r['task']} seed {r['seed']}" for r in records if test(r)]


def footnote(rows: list[str], text: str) -> list[str]:
    """A note under the table naming the rows it marks (no rows: no note)."""
    return ["", text.format(rows=", ".join(rows))] if rows else []


def pending(eligible: list[dict]) -> str:
    """Says how many of the goal's rows are marked: not what the shipped defaults measure now."""
    marked = sum(map(outdated, eligible))
    return f", {marked} of those rows marked * (measured before a default or a fix they depend on)" if marked else ""


def save_chart(first: list[dict], eligible: list[dict]) -> None:
    """BC at nominal and at the shift and EPG at the shift, per task (seed 0); tasks not eligible in grey."""
    from epg_lerobot.plots import save_rate_dots

    def points(key: str) -> list[tuple[float, tuple[float, float]]]:
        return [(r[key]["success_rate"], tuple(r[key]["ci95"])) for r in first]  # the ci95 is Wilson's

    series = {"BC, nominal": points("bc_nominal"), "BC, shift": points("bc_shift"), "EPG, shift (test)": points("epg_test")}
    title = (
        f"{len(first)} of {len(TASKS)} Meta-World tasks, seed 0, 100 test episodes each, Wilson 95% intervals\n"
        "(grey: expert or BC below 90% at nominal)"
    )
    save_rate_dots(CHART, [r["task"].removesuffix("-v3") for r in first], series, title, [r not in eligible for r in first])


def epg_run_name(variant: str | None, seed: int) -> str:
    return f"epg_seed{seed}" if variant is None else f"epg_{variant}_seed{seed}"


def stale(record: dict) -> bool:
    """Whether a row's EPG ran a curriculum under the budget before --curriculum.target_budget became the default
    (its steps at the shift were what the stages left of 20k): such a row is not the shipped defaults' any more."""
    return record.get("epg_curriculum_start") is not None and not record.get("epg_target_budget")


def before_keep_best(record: dict) -> bool:
    """Whether a row's EPG tested its last generation where `--keep_best` (the default at one offset since) tests another,
    or cannot tell (a record from before the table kept which generation was tested and which validated best)."""
    if record.get("epg_keep_best"):
        return False
    return "epg_best_generation" not in record or record["epg_best_generation"] != record["epg_tested_generation"]


def before_last_competes(record: dict) -> bool:
    """Whether a row's EPG, its curriculum ended short of the shift, tested its start policy because no validation
    at the shift competed, before the last policy was validated there at the end (`epg_lerobot.adapt.last_at_target`)."""
    stopped_short = record.get("epg_keep_best") and record.get("epg_last_stage", 1.0) < 1.0
    return bool(stopped_short) and not record.get("epg_last_competes")


# tasks whose reset frame drew the goal where the env's previous episode left it, until TaskEnv placed its target
# sites (tests/test_tasks.py): a run on 2 workers was not reproducible, and every frame a demo began with was drawn so
GOAL_SITE_TASKS = ("push-v3", "push-back-v3")


def before_goal_sites(record: dict) -> bool:
    """Whether a row of those tasks was measured before: its demo, BC and EPG are measured again, all of them."""
    return record["task"] in GOAL_SITE_TASKS and not record.get("goal_sites_placed")


def redo_folder(where: Path) -> None:
    """Every step of a task folder measured again, once for all its seeds (a stamp says it was done)."""
    stamp = where / "goal_sites_placed"
    if stamp.exists():
        return
    for done in where.glob("*.done"):
        done.unlink()
    where.mkdir(parents=True, exist_ok=True)
    stamp.touch()


def row_reward(record: dict) -> str:
    """What a run's EPG was rewarded for (records from before the table kept it: its --reward, else sparse, the default then)."""
    flags = record.get("adapt_flags", [])
    return record.get("epg_reward", flags[flags.index("--reward") + 1] if "--reward" in flags else "sparse")


def reward_changed(record: dict) -> bool:
    """Whether a row's EPG ran another reward than epg-adapt's default for its task now."""
    return row_reward(record) != adapt_reward(record["task"])


def keep_as_reward_variant(record: dict) -> None:
    """A run rewarded otherwise than epg-adapt's default for its task now, kept as the variant of its reward
    (`--reward R`: the same command), so a row measured again does not lose it."""
    reward = row_reward(record)
    path = VARIANTS / reward / f"{record['task']}_seed{record['seed']}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(dict(record, variant=reward, adapt_flags=["--reward", reward], epg_reward=reward), indent=1) + "\n")


def superseded(record: dict) -> bool:
    """Whether a run was measured before a default or a fix it depends on, the reward aside."""
    return measured_before_a_fix(record) or before_last_competes(record)


def measured_before_a_fix(record: dict) -> bool:
    """superseded, but for a stalled curriculum's tested policy: the reward choice counts such a run 0 either way."""
    return stale(record) or before_keep_best(record) or camera_changed(record) or before_goal_sites(record)


def outdated(record: dict) -> bool:
    """Whether a row is not what the shipped defaults measure now: the table marks it and its command measures it again."""
    return superseded(record) or reward_changed(record)


def row_camera(record: dict) -> str:
    """The camera a row's BC and EPG saw (records from before the camera sweep: corner4, the only one then)."""
    return record.get("camera", DOOR_CAMERA)


def camera_changed(record: dict) -> bool:
    """Whether a row's BC and EPG saw another camera than the task's measured one now."""
    return row_camera(record) != policy_camera(record["task"])


def shipped_run(task: str, seed: int) -> dict | None:
    """The shipped defaults' run of a task and seed: the table's row, else the variant `shipped`'s."""
    for path in (RECORDS / f"{task}_seed{seed}.json", VARIANTS / SHIPPED / f"{task}_seed{seed}.json"):
        if path.exists():
            return json.loads(path.read_text())
    return None


def pooled(results: list[dict]) -> str:
    from epg_lerobot.evaluation import wilson_interval

    successes, episodes = sum(r["successes"] for r in results), sum(r["episodes"] for r in results)
    return percent({"successes": successes, "episodes": episodes, "ci95": wilson_interval(successes, episodes)})


def run_columns(record: dict | None) -> str:
    """A run's test at the shift and its validation start -> best, as two table cells (and where a curriculum that
    never reached the shift stalled)."""
    if record is None:
        return "not run | -"
    validation = f"{record['epg_validation_start']:.0%} -> {record['epg_validation_best']:.0%}"
    if record.get("epg_last_stage", 1.0) < 1:
        validation += f"; {stalled(record)}"
    return f"{percent(record['epg_test'])} | {validation}"


def aggregate_variants() -> None:
    """Each variant's runs beside the shipped defaults' runs of the same task and seed, and both pooled over the pairs."""
    folders = sorted(p for p in VARIANTS.glob("*") if p.is_dir() and p.name != SHIPPED)
    if not folders:
        return
    lines = [
        "# One change at a time beside the 50-task table (issue #31)",
        "",
        "Each variant is one change to `epg-adapt`'s shipped defaults on the table's demo, BC and shift, 100 held-out",
        "test episodes a run; 'shipped' is the table's run of the same task and seed (or the variant `shipped`, the",
        "same command with no flags, where the table has no such seed). Intervals are Wilson 95%. Regenerate:",
        "`.venv/bin/python experiments/task_table.py --aggregate-only`; a variant's runs:",
        '`experiments/task_table.py --work DIR --tasks T.. --seeds S.. --variant NAME --adapt-flags "..."`.',
    ]
    for folder in folders:
        records = [json.loads(p.read_text()) for p in sorted(folder.glob("*.json"))]
        if not records:  # a variant whose first run is under way
            continue
        pairs = []
        lines += [
            "",
            f"## {folder.name}: `{shlex.join(records[0]['adapt_flags'])}`",
            "",
            "| task | seed | shipped: test at the shift | validation start -> best | variant: test at the shift | its validation |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for r in records:
            base = shipped_run(r["task"], r["seed"])
            lines.append(f"| {r['task']} | {r['seed']} | {run_columns(base)} | {run_columns(r)} |")
            if base:
                pairs.append((base["epg_test"], r["epg_test"]))
        if pairs:
            shipped, variant = pooled([b for b, _ in pairs]), pooled([v for _, v in pairs])
            lines += ["", f"Pooled over {len(pairs)} pairs: shipped {shipped}, variant {variant}."]
        if any(map(stale, records)) and "--curriculum.target_budget" not in records[0]["adapt_flags"]:
            lines += ["", f"Its runs with a curriculum ran before `--curriculum.target_budget` became the default: {DIFFER_TOO}."]
        if any(map(reward_changed, records)) and "--reward" not in records[0]["adapt_flags"]:
            sparse = ", ".join(marked_rows(records, reward_changed))
            lines += ["", f"Some of its runs were rewarded by success alone, the default then ({sparse}): {DIFFER_TOO}."]
    VARIANTS_PAGE.write_text("\n".join(lines) + "\n")
    print(f"wrote {VARIANTS_PAGE}")


def choose_reward(by_reward: dict[str, dict[int, float]]) -> dict:
    """progress, unless success alone validated higher on average over the seeds both have (3 or more)."""
    default, alternative = by_reward.get(DEFAULT_REWARD, {}), by_reward.get(ALTERNATIVE_REWARD, {})
    seeds = sorted(set(default) & set(alternative))
    rewards = (DEFAULT_REWARD, ALTERNATIVE_REWARD)
    means = {r: round(float(np.mean([by_reward[r][s] for s in seeds])), 6) if seeds else None for r in rewards}
    better = len(seeds) >= REWARD_SEEDS and means[ALTERNATIVE_REWARD] > means[DEFAULT_REWARD]
    return {"chosen": ALTERNATIVE_REWARD if better else DEFAULT_REWARD, "seeds": seeds, "mean_best_validation": means}


def write_reward_choices() -> None:
    """Each task's reward from the runs that change nothing but it: task -> reward -> seed -> best validation at the shift."""
    runs: dict[str, dict[str, dict[int, float]]] = {}
    for path in sorted([*RECORDS.glob("*.json"), *VARIANTS.glob("*/*.json")]):
        record = json.loads(path.read_text())
        flags = record.get("adapt_flags", [])
        if measured_before_a_fix(record) or (flags and (len(flags) != 2 or flags[0] != "--reward")):
            continue
        by_seed = runs.setdefault(record["task"], {}).setdefault(row_reward(record), {})
        reached = record.get("epg_last_stage", 1.0) == 1.0 or record.get("epg_last_competes")  # else no validation at the shift
        by_seed[record["seed"]] = record["epg_validation_best"] if reached else 0.0
    choices = {task: choose_reward(runs.get(task, {})) for task in TASKS if task != DOOR_TASK}
    REWARD_CHOICES.write_text(json.dumps(choices, indent=1) + "\n")
    other = sorted(task for task, c in choices.items() if c["chosen"] != DEFAULT_REWARD)
    print(f"wrote {REWARD_CHOICES}: {DEFAULT_REWARD} but for {', '.join(other) or 'none'}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="*", default=list(TASKS))
    parser.add_argument("--seeds", nargs="*", type=int, default=[0])
    parser.add_argument("--work", type=Path, default=ROOT / "outputs" / "task_table")
    parser.add_argument("--variant", help="a name for one change to epg-adapt's defaults (with --adapt-flags)")
    parser.add_argument("--adapt-flags", default="", help='the change, as epg-adapt flags in one string: "--epg.accept_cap 16"')
    parser.add_argument("--aggregate-only", action="store_true")
    args = parser.parse_args()
    flags = tuple(shlex.split(args.adapt_flags))
    if flags and not args.variant:
        parser.error("--adapt-flags changes the shipped defaults: name the change with --variant")
    if args.variant == SHIPPED and flags:
        parser.error(f"the variant {SHIPPED!r} is the shipped defaults: it takes no --adapt-flags")
    records = VARIANTS / args.variant if args.variant else RECORDS
    records.mkdir(parents=True, exist_ok=True)
    if not args.aggregate_only:
        for task in [check_task(t) for t in args.tasks]:
            for seed in args.seeds:
                path = records / f"{task}_seed{seed}.json"
                old = json.loads(path.read_text()) if path.exists() else None
                if old is not None and (flags or not outdated(old)):
                    continue
                epg_only = old is not None and (stale(old) or before_keep_best(old) or before_last_competes(old) or reward_changed(old))
                if epg_only:  # EPG measured again, the rest kept
                    print(f"{task} seed {seed}: its EPG ran before a default it depends on, measuring it again", flush=True)
                    (task_folder(args.work, task) / f"{epg_run_name(args.variant, seed)}.done").unlink(missing_ok=True)
                if old is not None and reward_changed(old) and not superseded(old):
                    keep_as_reward_variant(old)
                if old is not None and before_goal_sites(old):
                    print(f"{task} seed {seed}: measured before its goal was drawn where it is, measuring it all again", flush=True)
                    redo_folder(task_folder(args.work, task))
                kept = old is not None and not camera_changed(old) and not before_goal_sites(old)
                moved = old.get("moved_demo_grid") if kept else None
                try:
                    record = measure(task, seed, args.work, args.variant, flags, moved)
                except subprocess.CalledProcessError as err:
                    print(f"{task} seed {seed}: {err}", flush=True)
                    continue
                if moved is not None:  # its moved-demo steps' wall times are the earlier run's
                    record["seconds"].update({k: v for k, v in old["seconds"].items() if k.startswith("moved_demo")})
                path.write_text(json.dumps(record, indent=1) + "\n")
                aggregate()
                aggregate_variants()
    aggregate()
    aggregate_variants()
    write_reward_choices()


if __name__ == "__main__":
    main()
