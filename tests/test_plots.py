"""The pictures the docs show: heat maps (one per grid report, in rows when asked) and per-task success rates."""

import json
from pathlib import Path

import matplotlib.image

from epg_lerobot.plots import save_grid_maps

RECORD = Path(__file__).parents[1] / "experiments" / "workspace_uniform" / "moved_demo_seed0_grid5_uniform.json"


def test_grid_maps_go_in_one_row_or_in_rows_of_columns(tmp_path):
    report = json.loads(RECORD.read_text())
    one_row = matplotlib.image.imread(save_grid_maps(tmp_path / "row.png", [("a", report)] * 3))
    in_rows = matplotlib.image.imread(save_grid_maps(tmp_path / "rows.png", [("a", report)] * 3, columns=2))
    assert one_row.shape[:2] == (380, 1200)  # 3.6 in a map + 1.2 for the colour bar, 3.8 in high, at 100 dpi
    assert in_rows.shape[:2] == (760, 840)  # 2 columns, 2 rows (the fourth axis hidden)
    gap = matplotlib.image.imread(save_grid_maps(tmp_path / "gap.png", [("a", report), None, ("b", report)], columns=2))
    assert gap.shape == in_rows.shape and not (gap == in_rows).all()  # the second place left empty, "b" below "a"


def test_rate_dots_take_a_row_per_label_and_rates_at_the_bounds(tmp_path):
    from epg_lerobot.evaluation import wilson_interval
    from epg_lerobot.plots import save_rate_dots

    def points(*successes: int) -> list:
        return [(k / 100, wilson_interval(k, 100)) for k in successes]

    series = {"BC": points(100, 0, 50), "EPG": points(90, 100, 1)}
    image = matplotlib.image.imread(save_rate_dots(tmp_path / "dots.png", ["a", "b", "c"], series, "t", [False, True, False]))
    assert image.shape[:2] == (226, 700)  # 0.22 in a row + 1.6 in of title, axis and legend, 7 in wide, at 100 dpi
    taller = matplotlib.image.imread(save_rate_dots(tmp_path / "six.png", list("abcdef"), {k: v * 2 for k, v in series.items()}, "t"))
    assert taller.shape[0] == 292
