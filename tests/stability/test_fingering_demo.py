"""demos/fingering_stability.py --fast runs and its checks (the physical answer) pass."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_fingering_demo_fast(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OMPI_", "PMIX_", "PRTE_"))}
    env["PYTHONPATH"] = str(ROOT)
    cmd = [sys.executable, str(ROOT / "demos" / "fingering_stability.py"), "--fast", "--out",
           str(tmp_path)]  # fmt: skip
    proc = subprocess.run(cmd, env=env, cwd=ROOT / "demos", capture_output=True, text=True,
                          timeout=3600)  # fmt: skip
    assert proc.returncode == 0, f"{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    report = json.loads((tmp_path / "report.json").read_text())
    assert set(report["table"]) == {"two-phase", "two-phase-st"}
    for name in report["table"]:
        assert (tmp_path / name / "stability.png").stat().st_size > 20_000
        assert (tmp_path / name / "stability.csv").is_file()
