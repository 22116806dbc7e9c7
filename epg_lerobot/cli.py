"""Shared command-line plumbing: draccus parsing that also accepts --kebab-case flags, and clean errors."""

import re
import sys
from collections.abc import Callable

import draccus

from epg_lerobot.envs.scenario import register_draccus_codecs

_FLAG = re.compile(r"^--([A-Za-z0-9_.-]+)(=.*)?$")


def normalize_flags(argv: list[str]) -> list[str]:
    """`--door-offset 0.05` -> `--door_offset 0.05` (draccus only knows field names); values are untouched."""
    out = []
    for arg in argv:
        match = _FLAG.match(arg)
        out.append(f"--{match.group(1).replace('-', '_')}{match.group(2) or ''}" if match else arg)
    return out


def parse_config(config_cls: type, argv: list[str] | None = None):
    register_draccus_codecs()
    return draccus.parse(config_cls, args=normalize_flags(sys.argv[1:] if argv is None else argv))


def run_cli(config_cls: type, body: Callable, argv: list[str] | None = None) -> int:
    """Parse flags into `config_cls`, run `body(cfg)`; user errors become one clear line and exit code 2."""
    cfg = parse_config(config_cls, argv)
    try:
        body(cfg)
    except (ValueError, FileNotFoundError, FileExistsError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: finished work was saved", file=sys.stderr)
        return 130
    return 0
