"""A fake runner for the phase-diagram tests, and the diagram it makes on a known boundary.

The runner writes what a finished run leaves in its directory (scene.toml, summary.json,
series.csv) for a known outcome rule, so that the bisection can be checked against the exact
boundary without running the solver.
"""

from __future__ import annotations

import json
import os

from femcell.config.toml_io import load_scene
from femcell.io.rundir import canonical_toml
from femcell.studies.phase import parse_axis, phase_diagram

SCENE = load_scene("choke")
# x = bubble.Rinit, y = injection.Q0; the rule below only uses them as numbers.
X = parse_axis("bubble.Rinit=1:5:5")  # 1, 2, 3, 4, 5
Y = parse_axis("injection.Q0=0.3:10.3:6", "--y")  # 0.3, 2.3, ..., 10.3


def choked(x, y):
    """The known boundary: choked iff y > 2 (x - 1) + 1, i.e. y > 2x - 1."""
    return y > 2 * x - 1


class FakeRunner:
    """Writes what a finished run leaves in its directory; counts the runs."""

    def __init__(self, rule=choked, tight_rule=None):
        self.rule, self.calls, self.runs = rule, 0, []
        self.tight_rule, self.tight_runs = tight_rule or rule, []

    def __call__(self, jobs):
        self.calls += 1
        for i, (scene, d) in enumerate(jobs):
            x, y = scene.bubble.Rinit, scene.injection.Q0
            tight = scene.numerics.step_tol < SCENE.numerics.step_tol
            outcome = "choked" if (self.tight_rule if tight else self.rule)(x, y) else "escaped"
            if tight:
                self.tight_runs.append((x, y))
            d.mkdir(parents=True, exist_ok=True)
            (d / "scene.toml").write_text(canonical_toml(scene))
            t_final = 1.0 + 0.01 * y
            summary = dict(outcome=outcome, t_final=t_final, wall_s=2.0, steps=3)
            (d / "summary.json").write_text(json.dumps(summary))
            b = [1.0, 0.5, 0.05 if outcome == "choked" else 0.3 + 0.01 * x]
            rows = "\n".join(f"{t},{v}" for t, v in zip((0.0, 0.5, t_final), b))
            (d / "series.csv").write_text(f"t,b_min\n{rows}\n")
            self.runs.append((x, y))
            yield i


def true_boundary(e):
    """The exact crossing on the boundary's edge (x = (y + 1)/2 or y = 2x - 1)."""
    return (e.fixed + 1) / 2 if e.along == "x" else 2 * e.fixed - 1


def known_diagram(tmp_path, refine=3):
    return phase_diagram(
        SCENE, X, Y, tmp_path, FakeRunner(), refine=refine, log=open(os.devnull, "w")
    )
