#!/usr/bin/env python3
"""Runs the ```python blocks of markdown pages, top to bottom, one namespace per page: the docs'
tutorial is a test. Usage: run-doc-examples.py PAGE.md [PAGE.md ...]; exits 1 on the first
failing block, naming the page and the block's first line number."""

from __future__ import annotations

import pathlib
import re
import sys
import traceback

FENCE = re.compile(r"^```python[^\n]*\n(.*?)^```\s*$", re.MULTILINE | re.DOTALL)


def blocks(text: str) -> list:
    """(line number of the block's first code line, code) for each ```python block."""
    return [(text.count("\n", 0, m.start(1)) + 1, m.group(1)) for m in FENCE.finditer(text)]


def run(page: pathlib.Path) -> int:
    text = page.read_text(encoding="utf-8")
    found = blocks(text)
    if not found:
        print(f"{page}: no python blocks", file=sys.stderr)
        return 1
    ns: dict = {"__name__": "__main__"}
    for line, code in found:
        # Pad with blank lines so tracebacks give the page's own line numbers.
        src = "\n" * (line - 1) + code
        try:
            exec(compile(src, str(page), "exec"), ns)
        except Exception:
            traceback.print_exc()
            print(f"{page}:{line}: this block failed", file=sys.stderr)
            return 1
    print(f"{page}: {len(found)} blocks ran")
    return 0


if __name__ == "__main__":
    pages = [pathlib.Path(p) for p in sys.argv[1:]]
    if not pages:
        sys.exit(__doc__)
    sys.exit(max(run(p) for p in pages))
