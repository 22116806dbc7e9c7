"""The CLIs' --help: every flag says what it is (draccus takes a field's inline comment as its help)."""

import pytest
from draccus.argparsing import ArgumentParser

from epg_lerobot.cli.adapt import AdaptConfig
from epg_lerobot.cli.eval import EvalConfig
from epg_lerobot.cli.record import RecordConfig
from epg_lerobot.cli.train import TrainConfig
from epg_lerobot.cli.view import ViewConfig
from epg_lerobot.envs.scenario import register_draccus_codecs


@pytest.mark.parametrize("config", [AdaptConfig, EvalConfig, RecordConfig, TrainConfig, ViewConfig])
def test_every_flag_has_a_help_line(config):
    register_draccus_codecs()
    flags = [a for a in ArgumentParser(config_class=config).parser._actions if a.option_strings and a.option_strings[0] != "-h"]
    helps = {a.option_strings[0]: (a.help or "").strip() for a in flags if a.dest != "config_path"}
    assert len(helps) >= 3
    assert not [flag for flag, text in helps.items() if not text or "type: ignore" in text]
    assert helps.get("--resume", "continue").split()[0] in ("continue", "add")  # its own text, not its neighbour's
    assert "usage:" in ArgumentParser(config_class=config).parser.format_help()  # renders: no bare % in a help line


def test_progress_bars_redraw_rarely_when_stderr_is_not_a_terminal(capsys):
    import time

    from epg_lerobot.progress import progress_bar

    for _ in progress_bar(range(100), desc="work"):  # ~1 s: tqdm's default would redraw ~10 times
        time.sleep(0.01)
    redraws = capsys.readouterr().err.count("\r")
    assert 1 <= redraws <= 3


def test_slow_tests_are_marked_and_run_last(request):
    """scripts/test.sh --fast skips the end-to-end runs; the whole suite runs them after every quicker test."""
    import ast
    from pathlib import Path

    def is_slow(decorator) -> bool:
        return isinstance(decorator, ast.Attribute) and decorator.attr == "slow"

    marked = [
        node.name
        for path in Path(__file__).parent.glob("test_*.py")
        for node in ast.walk(ast.parse(path.read_text()))
        if isinstance(node, ast.FunctionDef) and any(is_slow(d) for d in node.decorator_list)
    ]
    assert len(marked) >= 10
    order = [item.get_closest_marker("slow") is not None for item in request.session.items]
    assert order == sorted(order)  # no quick test after a slow one
