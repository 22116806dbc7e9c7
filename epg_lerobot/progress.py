"""Progress bars that suit where they are shown."""

import sys

from tqdm import tqdm

NON_TTY_INTERVAL_S = 30.0


def progress_bar(iterable=None, **kwargs) -> tqdm:
    """tqdm, redrawn at most every 30 s when stderr is not a terminal (CI, nohup, a pipe): there each redraw
    is kept, and ten a second fill a log with thousands of them."""
    if not sys.stderr.isatty():
        kwargs.setdefault("mininterval", NON_TTY_INTERVAL_S)
    return tqdm(iterable, **kwargs)
