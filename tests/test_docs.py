"""The README and docs hold together: every relative link resolves (a file, or a heading of a markdown page),
and the README stays a five-minute read."""

import dataclasses
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
LINK = re.compile(r"\]\(([^)\s]+)\)")
FENCE = re.compile(r"^```.*?^```", re.S | re.M)


def anchors(page: Path) -> set[str]:
    """GitHub's heading anchors: lower case, punctuation dropped, spaces to hyphens."""
    headings = re.findall(r"^#+ (.+)$", FENCE.sub("", page.read_text()), re.M)
    return {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-") for h in headings}


def links(page: Path) -> list[str]:
    return [t for t in LINK.findall(FENCE.sub("", page.read_text())) if not re.match(r"^[a-z]+:", t)]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    broken = []
    for target in links(page):
        path, _, anchor = target.partition("#")
        resolved = (page.parent / path).resolve() if path else page
        if not resolved.exists():
            broken.append(target)
        elif anchor and resolved.suffix == ".md" and anchor not in anchors(resolved):
            broken.append(target)
    assert not broken, f"{page.relative_to(ROOT)} links to what is not there: {broken}"


def test_the_readme_is_a_five_minute_read():
    assert len((ROOT / "README.md").read_text().splitlines()) <= 250


def leaf_flags(config_class, prefix: str = "") -> list[str]:
    """Every flag a config dataclass takes, nested sections dotted, the scenario's flat (as users type them)."""
    from epg_lerobot.configs import flag_name

    flags = []
    for f in dataclasses.fields(config_class):
        kind = f.type if isinstance(f.type, type) else None
        if kind is not None and dataclasses.is_dataclass(kind):
            flags += leaf_flags(kind, f"{prefix}{f.name}.")
        else:
            flags.append(flag_name(prefix + f.name))
    return flags


def test_every_cli_flag_is_on_the_cli_page():
    """docs/guide/cli.md holds each CLI's --help; a flag added since must be documented there (scripts/cli_page.py)."""
    from epg_lerobot.cli.eval import EvalConfig
    from epg_lerobot.cli.record import RecordConfig
    from epg_lerobot.cli.view import ViewConfig
    from epg_lerobot.configs.adapt import AdaptConfig
    from epg_lerobot.configs.train import TrainConfig

    page = (ROOT / "docs" / "guide" / "cli.md").read_text()
    missing = {
        c.__name__: [f for f in leaf_flags(c) if f"--{f} " not in page]
        for c in (RecordConfig, TrainConfig, EvalConfig, AdaptConfig, ViewConfig)
    }
    assert not any(missing.values()), f"flags missing from docs/guide/cli.md: {missing}"
