"""The hand-written stubs agree with the built module (mypy.stubtest)."""

from __future__ import annotations

import subprocess
import sys

import pathlib

ALLOW = pathlib.Path(__file__).resolve().parents[1] / "stubtest-allowlist.txt"


def test_stubs_match_the_native_module() -> None:
    r = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "pyankle._pyankle", "--allowlist", str(ALLOW)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stdout + r.stderr
