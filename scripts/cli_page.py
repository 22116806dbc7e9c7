"""Rewrite each CLI's --help block in docs/guide/cli.md from the CLI itself (after a flag changes):

.venv/bin/python scripts/cli_page.py
"""

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "guide" / "cli.md"
CLIS = ("epg-record", "epg-train", "epg-eval", "epg-adapt", "epg-view")


def help_block(cli: str) -> str:
    """The CLI's --help from its config sections on, the scene flags flat as users type them."""
    env = {**os.environ, "COLUMNS": "120"}
    out = subprocess.run([Path(sys.executable).parent / cli, "--help"], capture_output=True, text=True, env=env)
    if out.returncode != 0:
        raise SystemExit(f"{cli} --help failed:\n{out.stderr[-2000:]}")
    start = re.search(r"^\w+Config:", out.stdout, re.M)
    return out.stdout[start.start() :].rstrip().replace("--scenario.", "--")


def main() -> None:
    text = PAGE.read_text()
    for cli in CLIS:
        pattern = re.compile(r"(<details><summary>every <code>" + cli + r"</code> flag.*?```text\n)(.*?)(```)", re.S)
        text, found = pattern.subn(lambda m, cli=cli: m.group(1) + help_block(cli) + "\n" + m.group(3), text)
        if found != 1:
            raise SystemExit(f"{PAGE} has no --help block for {cli}")
    PAGE.write_text(text)
    print(f"wrote {PAGE}")


if __name__ == "__main__":
    main()
