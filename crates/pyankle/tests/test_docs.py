"""The docs site: every python block of the tutorial and the sweeps page runs as written (the
same runner scripts/test-wheel.sh uses against the installed wheel), and the site builds with
warnings as errors when mkdocs is installed (.ci/run installs it)."""

from __future__ import annotations

import pathlib
import shutil
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]
RUNNER = ROOT / "scripts" / "run-doc-examples.py"
PAGES = ["tutorial.md", "sweeps.md"]


@pytest.mark.parametrize("page", PAGES)
def test_the_page_runs_as_written(page: str, tmp_path: pathlib.Path) -> None:
    # Run from an empty folder, as a reader would, in a fresh interpreter.
    r = subprocess.run(
        [sys.executable, str(RUNNER), str(ROOT / "docs" / page)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "blocks ran" in r.stdout


def test_the_runner_fails_on_a_failing_block(tmp_path: pathlib.Path) -> None:
    page = tmp_path / "bad.md"
    page.write_text("# t\n\n```python\nx = 1\n```\n\ntext\n\n```python\nassert x == 2\n```\n")
    r = subprocess.run([sys.executable, str(RUNNER), str(page)], capture_output=True, text=True)
    assert r.returncode == 1 and f"{page}:10: this block failed" in r.stderr, r.stderr


def test_the_site_builds_strict(tmp_path: pathlib.Path) -> None:
    mkdocs = shutil.which("mkdocs", path=str(pathlib.Path(sys.executable).parent))
    if mkdocs is None:
        pytest.skip("mkdocs is not installed (pip install -r crates/pyankle/requirements-docs.txt)")
    r = subprocess.run(
        [mkdocs, "build", "--strict", "-f", str(ROOT / "mkdocs.yml"), "-d", str(tmp_path / "site")],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    api = (tmp_path / "site" / "api" / "index.html").read_text()
    # The reference carries the real defaults and the property docs (not empty headings).
    assert "pyankle.optimize_parallel_spring" in api and "Ellipsis" not in api
    assert "positive_energy_j" in api and "N·m" in api
