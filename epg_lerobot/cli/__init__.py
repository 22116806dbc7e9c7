"""The CLIs, one module each (record, train, eval, adapt, view: the console entry points), and their shared
plumbing: draccus parsing that also accepts --kebab-case flags, one finite check over every number, clean errors."""

import dataclasses
import math
import os
import re
import sys
import warnings
from collections.abc import Callable

# epg-lerobot works from local datasets and policies only; without this, LeRobot may ask the Hub about a
# dataset it could read from disk. HF_HUB_OFFLINE=0 in the environment allows the Hub again.
os.environ.setdefault("HF_HUB_OFFLINE", "1")
if not sys.stderr.isatty():  # third-party bars (datasets' "Map:", the Hub's) redraw into a log line after line; ours throttle
    os.environ.setdefault("HF_DATASETS_DISABLE_PROGRESS_BARS", "1")
    os.environ.setdefault("HF_HUB_DISABLE_PROGRESS_BARS", "1")
    warnings.filterwarnings("ignore", message="Cannot enable progress bars")  # LeRobot re-enables them after each file

import draccus

from epg_lerobot.configs import SCENARIO_FIELD, flag_name
from epg_lerobot.envs.scenario import register_draccus_codecs
from epg_lerobot.envs.task_scenario import SceneFlags

_FLAG = re.compile(r"^--([A-Za-z0-9_.-]+)(=.*)?$")


_NEGATIVE_VALUE = re.compile(r"^-\.?\d")


def normalize_flags(argv: list[str]) -> list[str]:
    """`--door-offset 0.05` -> `--door_offset 0.05` (draccus only knows field names); values are untouched,
    and a negative one is attached (`--door-offset -0.05,0,0` -> `--door_offset=-0.05,0,0`): argparse would
    take it for a flag."""
    out: list[str] = []
    for arg in argv:
        match = _FLAG.match(arg)
        if match:
            out.append(f"--{match.group(1).replace('-', '_')}{match.group(2) or ''}")
        elif _NEGATIVE_VALUE.match(arg) and out and _FLAG.match(out[-1]) and "=" not in out[-1]:
            out[-1] = f"{out[-1]}={arg}"
        else:
            out.append(arg)
    return out


def lift_scenario_flags(config_cls: type, argv: list[str]) -> list[str]:
    """`--door_offset 0.05` -> `--scenario.door_offset 0.05` for a config that holds its SceneFlags as
    `scenario`: every CLI takes the scenario's flags (--task included) flat, as the docs write them."""
    if SCENARIO_FIELD not in {f.name for f in dataclasses.fields(config_cls)}:
        return argv
    names = {f.name for f in dataclasses.fields(SceneFlags)}
    out = []
    for arg in argv:
        match = _FLAG.match(arg)
        out.append(f"--{SCENARIO_FIELD}.{arg[2:]}" if match and match.group(1) in names else arg)
    return out


def pop_flag(argv: list[str], name: str) -> tuple[str | None, list[str]]:
    """Remove `--name value` or `--name=value` from argv (draccus cannot hold e.g. `--policy.path`)."""
    value, rest, skip = None, [], False
    for i, arg in enumerate(argv):
        if skip:
            skip = False
        elif arg == f"--{name}" and i + 1 < len(argv):
            value, skip = argv[i + 1], True
        elif arg.startswith(f"--{name}="):
            value = arg.split("=", 1)[1]
        else:
            rest.append(arg)
    return value, rest


def check_finite_flags(cfg, prefix: str = "") -> None:
    """Every number in a config (nested configs and offsets included) is finite. One check for all flags:
    NaN passes every range test written as a comparison (`nan <= 0` is False) and fails much later."""
    for f in dataclasses.fields(cfg):
        value, key = getattr(cfg, f.name), f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value):
            check_finite_flags(value, f"{key}.")
            continue
        numbers = value if isinstance(value, tuple | list) else (value,)
        if any(isinstance(v, float) and not math.isfinite(v) for v in numbers):
            raise ValueError(f"--{flag_name(key)} must be a finite number, got {value}")


def parse_config(config_cls: type, argv: list[str] | None = None):
    """draccus parsing with LeRobot's `--policy.path` / `--policy.type` conventions.

    `--policy.type` must name epg_gaussian (the only policy type here); `--policy.path` loads a saved
    policy's config, which the config class receives through its `policy_path` field.
    """
    register_draccus_codecs()
    args = lift_scenario_flags(config_cls, normalize_flags(sys.argv[1:] if argv is None else argv))
    policy_type, args = pop_flag(args, "policy.type")
    if policy_type not in (None, "epg_gaussian"):
        raise SystemExit(f"error: --policy.type {policy_type!r}: epg-lerobot trains and runs 'epg_gaussian' policies")
    policy_path, args = pop_flag(args, "policy.path")
    cfg = draccus.parse(config_cls, args=args)
    if policy_path is not None:
        if not hasattr(cfg, "policy_path"):
            raise SystemExit(f"error: {config_cls.__name__} takes no --policy.path")
        cfg.policy_path = policy_path
    return cfg


def run_cli(
    config_cls: type,
    body: Callable,
    argv: list[str] | None = None,
    errors: tuple[type[Exception], ...] = (),
    on_interrupt: str = "finished work was saved",
) -> int:
    """Parse flags into `config_cls`, run `body(cfg)`; user errors (and `errors`) become one clear line and
    exit code 2; Ctrl-C exits 130 saying `on_interrupt` (what a stop keeps; "" where nothing is saved)."""
    try:
        cfg = parse_config(config_cls, argv)
    except draccus.utils.DecodingError as err:  # a flag's value that does not parse: name the flag, not the traceback
        reason = re.sub(r"^\w+Error: ", "", err.message.split("Underlying error is ")[-1].strip().strip('"'))
        print(f"error: --{flag_name('.'.join(err.key_path))}: {reason}", file=sys.stderr)
        return 2
    try:
        check_finite_flags(cfg)
        body(cfg)
    except (ValueError, FileNotFoundError, FileExistsError, *errors) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"interrupted{': ' + on_interrupt if on_interrupt else ''}", file=sys.stderr)
        return 130
    return 0
