"""The untuned cases as data: ``cases.csv`` lists every case of this folder with its batch, whether it is
still *untuned* (written before its first run and never used to adjust the method) or *tuned* (used to
develop the method since), and how its first run went. Each test is marked from it (``pytest -m untuned``
runs the untuned ones); a test of this folder missing from the table is an error."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

CASES = {row["test"]: row for row in csv.DictReader((Path(__file__).parent / "cases.csv").open())}


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    here = Path(__file__).parent
    for item in items:
        if Path(item.fspath).parent != here:
            continue
        name = item.name.split("[")[0]
        if name not in CASES:
            raise pytest.UsageError(f"{item.nodeid}: not in {here / 'cases.csv'}; every case there says its "
                                    "batch and whether it is untuned")
        row = CASES[name]
        item.add_marker(pytest.mark.untuned if row["status"] == "untuned" else pytest.mark.tuned)
        item.add_marker(pytest.mark.batch(int(row["batch"])))
