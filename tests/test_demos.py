"""Every figure demo runs with --fast (coarse mesh, the deciding variants) and its asserts on
the paper's claims pass; the figure it draws is written."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# The demos with a --fast mode (every paper-figure demo should join this list).
DEMOS = (
    "fig5_single_phase.py",
    "fig5_two_phase.py",
    "fig7_rinit_sweep.py",
    "fig8_quasisteady.py",
    "fig10_travelling_wave.py",
    "fig11_films.py",
    "fig12_reduced.py",
)


@pytest.mark.parametrize("demo", DEMOS)
def test_demo_fast(demo, tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env = {k: v for k, v in env.items() if not k.startswith(("OMPI_", "PMIX_", "PRTE_"))}
    cmd = [sys.executable, str(ROOT / "demos" / demo), "--fast", "--out", str(tmp_path)]
    proc = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, f"{demo}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    assert (tmp_path / demo.replace(".py", ".png")).is_file()
