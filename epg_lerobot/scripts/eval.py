"""epg-eval: success rate of a policy over a grid of door offsets, on held-out seeds, in parallel workers.

    epg-eval --policy.path outputs/adapt/epg_door0.05_seed0 --door-offset 0.05 --episodes 100
    epg-eval --policy.path policies/door_bc --door-offsets "0;0.02;0.05;0.1" --episodes 50
    epg-eval --policy.path outputs/adapt/epg_door0.05_seed0 --door-offsets "0.05,-0.02,0;0.1,0,0" --stochastic true

--door-offset is one offset, as in every CLI (one number: dx = dy, dz = 0; or dx,dy,dz); --door-offsets is a
grid of them, separated by semicolons.
"""

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

from epg_lerobot.cli import run_cli
from epg_lerobot.envs.scenario import DoorScenario, Offset
from epg_lerobot.evaluation import evaluate, format_table
from epg_lerobot.policies.loading import load_policy


def parse_offset_grid(text: str) -> list[Offset]:
    try:
        grid = [Offset(item) for item in text.split(";") if item.strip()]
    except ValueError as err:
        raise ValueError(f"--door-offsets {text!r}: {err} (offsets are separated by ';')") from err
    if not grid:
        raise ValueError(f"--door-offsets {text!r} names no offset")
    return grid


@dataclass
class EvalConfig:
    """The scene (every DoorScenario flag, flat: --door-offset, --jitter, ...), a grid of door offsets, and
    what to run."""

    scenario: DoorScenario = field(default_factory=DoorScenario)  # the scene evaluated in
    door_offsets: str | None = None  # a grid instead of --door-offset: offsets separated by ';' ("0;0.05;0.1,0,0")
    policy_path: str = "policies/door_bc"  # the policy to evaluate (also --policy.path)
    episodes: int = 50  # held-out test episodes per door offset
    workers: int = 2  # env worker processes (0: in-process)
    seed: int = 0  # picks the test seeds
    stochastic: bool = False  # sample actions instead of the mean
    output_json: str | None = None  # default: outputs/eval/<policy path>_<offsets>[_<every other non-default setting>].json
    overwrite: bool = False  # replace an existing report
    log_mcap: str | None = None  # write every episode into this MCAP run log (replay with epg-view)
    env: str | None = None  # a Gymnasium id: mean return of a state-space policy instead of the door grid

    def scenarios(self) -> list[DoorScenario]:
        grid = parse_offset_grid(self.door_offsets) if self.door_offsets is not None else [self.scenario.door_offset]
        return [dataclasses.replace(self.scenario.plain(), door_offset=offset).validate() for offset in grid]


def run_state_eval(cfg: EvalConfig) -> dict:
    from epg_lerobot.envs.gym_envs import make_state_vector_env
    from epg_lerobot.evaluation import evaluate_state_env

    loaded = load_policy(cfg.policy_path, check_renderer=False)
    envs = make_state_vector_env(cfg.env, cfg.workers)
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
        unnamed = ("scenario", "door_offset", "door_offsets", "policy_path", "workers", "output_json", "overwrite", "log_mcap", "env")
        defaults = _flat_settings(EvalConfig())
        changed = [f"{name}{_tag(value)}" for name, value in _flat_settings(cfg).items() if name not in unnamed and value != defaults[name]]
        out = Path("outputs/eval") / ("_".join([label, where, *changed]) + ".json")
    if out.exists() and not cfg.overwrite:
        raise FileExistsError(f"{out} already exists; pass --overwrite true to replace it or --output_json for another file")
    return out


def _flat_settings(cfg: EvalConfig) -> dict:
    """Every setting by its flag's name: the scenario's first, flat, then the others."""
    scenario = {f.name: getattr(cfg.scenario, f.name) for f in dataclasses.fields(DoorScenario)}
    return scenario | {f.name: getattr(cfg, f.name) for f in dataclasses.fields(EvalConfig)}


def _tag(value) -> str:
    return ",".join(f"{v:g}" for v in value) if isinstance(value, tuple) else str(value)


def run_eval(cfg: EvalConfig) -> dict:
    if cfg.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {cfg.episodes}")
    if cfg.workers < 0:
        raise ValueError(f"--workers must be >= 0 (0 = in-process), got {cfg.workers}")
    if cfg.env is not None:
        report_path(cfg, cfg.env.replace("/", "_"))  # refuse an existing report before any episode runs
        return run_state_eval(cfg)
    scenarios = cfg.scenarios()
    out = report_path(cfg, "_".join(",".join(f"{v:g}" for v in s.door_offset) for s in scenarios))
    loaded = load_policy(cfg.policy_path)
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
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2))
    print(f"wrote {out}")
    return report


def main(argv: list[str] | None = None) -> int:
    return run_cli(EvalConfig, run_eval, argv)


if __name__ == "__main__":
    raise SystemExit(main())
