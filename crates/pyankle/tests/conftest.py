"""Shared fixtures: the raw data files, read with the csv module (independent of the Rust parser)."""

from __future__ import annotations

import csv
import pathlib

import pytest

DATA = pathlib.Path(__file__).resolve().parents[3] / "data" / "gait"


def read_csv(name: str) -> dict[str, list[str]]:
    with open(DATA / name, newline="") as f:
        rows = list(csv.DictReader(f))
    return {k: [r[k] for r in rows] for k in rows[0]}


@pytest.fixture(scope="session")
def winter1991_raw() -> dict[str, list[str]]:
    return read_csv("winter1991_natural_cadence.csv")


@pytest.fixture(scope="session")
def winter2009_raw() -> dict[str, list[str]]:
    return read_csv("winter2009_appendix_stride.csv")
