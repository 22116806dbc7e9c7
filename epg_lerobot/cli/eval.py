"""epg-eval: success rate of a policy over a grid of door (a task's object) offsets, on held-out seeds, in
parallel workers.

    epg-eval --task drawer-open-v3 --object-offsets "0;0.05" --episodes 100   # policies/drawer-open_bc

    epg-eval --policy.path outputs/adapt/epg_door0.05_seed0 --door-offset 0.05 --episodes 100
    epg-eval --policy.path policies/door_bc --door-offsets "0;0.02;0.05;0.1" --episodes 50
    epg-eval --policy.path outputs/adapt/epg_door0.05_seed0 --door-offsets "0.05,-0.02,0;0.1,0,0" --stochastic true

    epg-eval --policy.path policies/door_bc --door-region workspace --grid 5 --episodes 20
    epg-eval --policy.path expert --door-region workspace --grid 5 --episodes 20    # the scripted expert: the ceiling

--door-offset is one offset, as in every CLI (one number: dx = dy, dz = 0; or dx,dy,dz); --door-offsets is a
list of them, separated by semicolons; --door-region with --grid N is an N x N grid of cells over a region
(its centres; a heat map PNG lands beside the JSON), and without --grid one scenario whose episodes draw their
door from the region.
"""

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from epg_lerobot.cli import run_cli
from epg_lerobot.envs.scenario import DOOR_TASK, Offset, OffsetRegion, region_file_name
from epg_lerobot.envs.task_names import task_folders
from epg_lerobot.envs.task_scenario import SceneFlags
from epg_lerobot.envs.worker_server import start_early


def parse_offset_grid(text: str) -> list[Offset]:
    try:
        grid = [Offset(item) for item in text.split(";") if item.strip()]
    except ValueError as err:
        raise ValueError(f"--door-offsets {text!r}: {err} (offsets are separated by ';')") from err
    if not grid:
        raise ValueError(f"--door-offsets {text!r} names no offset")
    return grid


GridDraw = Literal["centre", "uniform"]  # named: draccus shows a field's help only where its type is a plain name
EXPERT = "expert"  # --policy.path expert: the scripted expert, the ceiling on the same episodes


@dataclass
class EvalConfig:
    """The scene (every DoorScenario flag, flat: --door-offset, --jitter, ...), a grid of door offsets, and
    what to run."""

    scenario: SceneFlags = field(default_factory=SceneFlags)  # the scene evaluated in (--task, --door-offset / --object-offset, ...)
    door_offsets: str | None = None  # a grid instead of --door-offset: offsets separated by ';' ("0;0.05;0.1,0,0")
    object_offsets: str | None = None  # --door-offsets under its general name (a task's object offsets)
    policy_path: str | None = None  # the policy to evaluate (also --policy.path; none: the task's); "expert": the scripted expert
    episodes: int = 50  # held-out test episodes per door offset
    workers: int = 2  # env worker processes (0: in-process)
    seed: int = 0  # picks the test seeds
    stochastic: bool = False  # sample actions instead of the mean
    output_json: str | None = None  # default: outputs/eval/<policy path>_<offsets>[_<every other non-default setting>].json
    overwrite: bool = False  # replace an existing report
    log_mcap: str | None = None  # write every episode into this MCAP run log (replay with epg-view)
    env: str | None = None  # a Gymnasium id: mean return of a state-space policy instead of the door grid
    grid: int = 0  # with --door-region: success in each cell of an N x N grid over it, heat map PNG beside the JSON
    grid_draw: GridDraw = "centre"  # where a cell's episodes put the door: its centre, or uniform over the cell (edges included)

    def scenarios(self) -> list:
        """One fixed-offset scenario per offset asked for: --door-offsets, the grid's cells inside the region,
        or the one scenario (a --door-region without --grid draws every episode's door from the region)."""
        if self.grid and self.grid_draw == "uniform":
            scene = self.scenario.plain()
            return [
                scene.with_region(cell.spec).validate()
                for cell, inside in zip(self.grid_regions(), self.cell_inside(), strict=True)
                if inside
            ]
        if self.grid:
            offsets = [Offset(cell) for cell, inside in zip(self.grid_cells(), self.cell_inside(), strict=True) if inside]
        elif self.offset_list is not None:
            offsets = parse_offset_grid(self.offset_list)
        else:
            return [self.scenario.plain().validate()]
        return [self.scenario.plain().at(offset).validate() for offset in offsets]

    @property
    def offset_list(self) -> str | None:
        if None not in (self.door_offsets, self.object_offsets) and self.door_offsets != self.object_offsets:
            raise ValueError("--object-offsets and --door-offsets name one thing: pass one")
        return self.object_offsets if self.object_offsets is not None else self.door_offsets

    def grid_cells(self) -> list[tuple[float, float, float]]:
        if self.scenario.plain().region_spec is None:
            raise ValueError("--grid needs a --door-region to lay the grid over (e.g. --door-region workspace)")
        if self.grid < 2 or self.offset_list is not None:
            raise ValueError(f"--grid must be >= 2 (got {self.grid}) and comes without --door-offsets")
        if self.scenario.region_strata:
            raise ValueError("--grid is the judge's own cells: it comes without --region_strata")
        return self.scenario.plain().validate().region.grid(self.grid)

    def grid_regions(self) -> list[OffsetRegion]:
        self.grid_cells()  # the same checks
        return self.scenario.plain().region.cells(self.grid)

    def cell_inside(self) -> list[bool]:
        """Per grid cell, row by row: whether it is evaluated (its centre inside the region, or with uniform
        draws any of it)."""
        if self.grid_draw == "uniform":
            return [cell.has_room() for cell in self.grid_regions()]
        return [self.scenario.plain().region.contains(cell) for cell in self.grid_cells()]


def run_state_eval(cfg: EvalConfig) -> dict:
    from epg_lerobot.envs.gym_envs import make_state_pool
    from epg_lerobot.evaluation import evaluate_state_env
    from epg_lerobot.policies.loading import load_policy

    loaded = load_policy(cfg.policy_path, check_renderer=False)
    envs = make_state_pool(cfg.env, cfg.workers)
    try:
        result = evaluate_state_env(loaded, envs, cfg.episodes, cfg.seed, deterministic=not cfg.stochastic, progress=True)
    finally:
        envs.close()
    print(
        f"{cfg.env}: mean return {result['eval_return']:.2f} +- {result['eval_return_std']:.2f} over {cfg.episodes} episodes, "
        f"success {result['success_rate']:.0%}"
    )
    out = report_path(cfg, cfg.env.replace("/", "_"))
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"policy": str(cfg.policy_path), "env": cfg.env, **result}, indent=2))
    return result


def report_path(cfg: EvalConfig, where: str) -> Path:
    """--output_json, or a name made of everything that makes this report differ: the policy's path, the
    offsets (or Gym env), and each other setting off its default. An existing report is never replaced
    without --overwrite."""
    if cfg.output_json:
        out = Path(cfg.output_json)
    else:
        policy = Path(cfg.policy_path)
        policy = policy.parent if policy.name == "pretrained_model" else policy
        label = "-".join(part for part in policy.parts if part not in ("/", ".", ".."))
        in_where = ("scenario", "task", "door_offset", "object_offset", "door_offsets", "object_offsets")
        in_where += ("door_region", "object_region", "grid", "env")
        unnamed = (*in_where, "policy_path", "workers", "output_json", "overwrite", "log_mcap")
        defaults = _flat_settings(EvalConfig())
        changed = [f"{name}{_tag(value)}" for name, value in _flat_settings(cfg).items() if name not in unnamed and value != defaults[name]]
        out = Path("outputs/eval") / ("_".join([label, where, *changed]) + ".json")
    if out.exists() and not cfg.overwrite:
        raise FileExistsError(f"{out} already exists; pass --overwrite true to replace it or --output_json for another file")
    return out


def _flat_settings(cfg: EvalConfig) -> dict:
    """Every setting by its flag's name: the scenario's first, flat, then the others."""
    scenario = {f.name: getattr(cfg.scenario, f.name) for f in dataclasses.fields(SceneFlags)}
    return scenario | {f.name: getattr(cfg, f.name) for f in dataclasses.fields(EvalConfig)}


def _tag(value) -> str:
    return ",".join(f"{v:g}" for v in value) if isinstance(value, tuple) else str(value)


def run_eval(cfg: EvalConfig) -> dict:
    task = DOOR_TASK if cfg.env is not None else cfg.scenario.plain().task
    cfg.policy_path = cfg.policy_path or task_folders(task)[2]
    if cfg.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {cfg.episodes}")
    if cfg.workers < 0:
        raise ValueError(f"--workers must be >= 0 (0 = in-process), got {cfg.workers}")
    if cfg.workers:
        start_early()  # the env workers' modules import on the other core while this process imports its own
    import torch  # torch, the envs and the plots: only once the flags are good

    from epg_lerobot.evaluation import evaluate, format_table
    from epg_lerobot.plots import save_grid_maps
    from epg_lerobot.policies.loading import load_policy
    from epg_lerobot.tasks import check_policy_fits

    # forwards of a few rows: torch's default intra-op threads (one per core) only fight the env workers and
    # each other; measured on 2 cores beside other runs, 16 ms per conv2d call against ~0.2 ms on one thread
    torch.set_num_threads(1)
    if cfg.env is not None:
        if cfg.policy_path == EXPERT:
            raise ValueError("--policy.path expert is the door's scripted expert; Gymnasium envs have none")
        report_path(cfg, cfg.env.replace("/", "_"))  # refuse an existing report before any episode runs
        return run_state_eval(cfg)
    scenarios = cfg.scenarios()
    out = report_path(cfg, report_where(cfg, scenarios))
    loaded = None if cfg.policy_path == EXPERT else load_policy(cfg.policy_path)
    if loaded is not None:
        check_policy_fits(loaded, scenarios[0], cfg.policy_path)
    results, episodes = evaluate(
        loaded, scenarios, cfg.episodes, cfg.workers, cfg.seed, deterministic=not cfg.stochastic, keep_observations=cfg.log_mcap is not None
    )
    print(format_table(results))
    if cfg.log_mcap:
        from epg_lerobot.runlog import RunLogWriter

        log = RunLogWriter(cfg.log_mcap, scenarios[0], {"command": "epg-eval", "policy": str(cfg.policy_path)})
        try:
            for episode in episodes:
                log.write_episode(episode, "eval", generation=-1)
            for result in results:
                log.write_metrics({"env_steps": 0, "success_rate": result.success_rate, **result.to_dict()})
        finally:
            log.close()
        print(f"wrote the run log {cfg.log_mcap}")
    report = {
        "policy": str(cfg.policy_path),
        "episodes_per_scenario": cfg.episodes,
        "seed": cfg.seed,
        "stochastic": cfg.stochastic,
        "results": [r.to_dict() for r in results],
    }
    if cfg.grid:
        report["grid"] = grid_report(cfg, results)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2))
    print(f"wrote {out}")
    if cfg.grid:
        grid = report["grid"]
        region = cfg.scenario.plain().region_spec
        print(f"grid {cfg.grid} x {cfg.grid} over {region}: mean {grid['mean_success']:.0%}, lowest cell {grid['min_success']:.0%}")
        print(f"wrote {save_grid_maps(out.with_suffix('.png'), [(str(cfg.policy_path), report)])}")
    return report


def report_where(cfg: EvalConfig, scenarios: list) -> str:
    """The offsets or region in a report's name, after the task where it is not the door."""
    scene = cfg.scenario.plain()
    task = "" if scene.task == DOOR_TASK else f"{scene.task}_"
    if cfg.grid:
        return f"{task}grid{cfg.grid}_{region_file_name(scene.region_spec)}"
    if scene.region_spec is not None:
        return f"{task}region_{region_file_name(scene.region_spec)}"
    return task + "_".join(",".join(f"{v:g}" for v in s.offset) for s in scenarios)


def grid_report(cfg: EvalConfig, results: list) -> dict:
    """The grid's cells row by row (row = y index, col = x index), each with its result or None outside the
    workspace, plus the mean and lowest success over the cells inside."""
    scene = cfg.scenario.plain()
    region, n, key = scene.region, cfg.grid, scene.offset_key
    evaluated = iter(r.to_dict() for r in results)  # in the order of the cells evaluated
    cells = [
        {"row": i // n, "col": i % n, key: list(cell), "result": next(evaluated) if inside else None}
        for i, (cell, inside) in enumerate(zip(region.grid(n), cfg.cell_inside(), strict=True))
    ]
    if cfg.grid_draw == "uniform":
        for cell, box in zip(cells, region.cells(n), strict=True):
            cell["box"] = box.spec
    rates = [c["result"]["success_rate"] for c in cells if c["result"] is not None]
    cell_cols, cell_rows = cells[:n], cells[::n]
    return {
        "n": n,
        "draw": cfg.grid_draw,
        "region": scene.region_spec,
        "x_centres": [c[key][0] for c in cell_cols],
        "y_centres": [c[key][1] for c in cell_rows],
        "extent": [region.low[0], region.high[0], region.low[1], region.high[1]],
        "cells": cells,
        "mean_success": float(sum(rates) / len(rates)),
        "min_success": float(min(rates)),
        "cells_inside": len(rates),
    }


def main(argv: list[str] | None = None) -> int:
    return run_cli(EvalConfig, run_eval, argv, on_interrupt="no report was written (an evaluation does not resume)")


if __name__ == "__main__":
    raise SystemExit(main())
