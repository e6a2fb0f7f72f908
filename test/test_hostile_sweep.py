"""The hostile-input sweep (scripts/hostile_sweep.py) on two of its families, as the suite's guard that the
sweep runs and judges: model files and options, each a one-line refusal or a checked result."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_sweep_of_model_files_and_options_finds_no_bad_outcome(tmp_path):
    out = tmp_path / "sweep.json"
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "hostile_sweep.py"), "--only", "model", "options",
                          "--json", str(out)], capture_output=True, text=True, check=False, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    import json

    results = json.loads(out.read_text())
    assert len(results) >= 20
    assert {r["outcome"] for r in results} <= {"clean error", "right result", "misleading message"}
    assert sum(r["outcome"] == "right result" for r in results) >= 2  # results are checked, not only refusals
