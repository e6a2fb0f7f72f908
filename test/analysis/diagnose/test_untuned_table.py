"""The table of untuned cases (untuned/cases.csv) says of each case what its own ride says: the batch of its
file, and a ride labelled "untuned case" exactly when the table calls it untuned (a tuned case's SYNTHETIC
ride says "development case")."""

from __future__ import annotations

import ast
import csv
import re
from pathlib import Path

UNTUNED = Path(__file__).parent / "untuned"


def _labels(fn: ast.AST) -> set[str]:
    return {k.value.value for node in ast.walk(fn) if isinstance(node, ast.Call) for k in node.keywords
            if k.arg == "label" and isinstance(k.value, ast.Constant)}


def test_every_case_is_in_the_table_with_its_batch_and_the_label_of_its_ride():
    rows = {r["test"]: r for r in csv.DictReader((UNTUNED / "cases.csv").open())}
    seen = set()
    for path in sorted(UNTUNED.glob("test_batch*.py")):
        batch = int(re.match(r"test_batch(\d+)_", path.name).group(1))
        tree = ast.parse(path.read_text())
        helpers = [n for n in tree.body if isinstance(n, ast.FunctionDef) and not n.name.startswith("test_")]
        for fn in (n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name.startswith("test_")):
            assert fn.name in rows, f"{path.name}::{fn.name} is not in cases.csv"
            row = rows[fn.name]
            assert int(row["batch"]) == batch, fn.name
            assert row["status"] in ("untuned", "tuned") and row["first_run"] in ("passed", "failed"), fn.name
            labels = _labels(fn) or set().union(*(_labels(h) for h in helpers))
            assert labels == {"untuned case" if row["status"] == "untuned" else "development case"}, fn.name
            assert row["status"] == "tuned" or row["first_run"] == "passed", fn.name  # a failure was a lesson
            seen.add(fn.name)
    assert seen == set(rows)
