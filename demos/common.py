"""What every figure demo shares: its command line, running (or reusing) a scene, quiet logs.

Each demo is a literate script (``# #`` / ``# ##`` comment headings and prose, as jupytext's
light format renders them): a docstring saying which figure and which claims of the paper it
checks, then its steps in the order they run (set up, simulate, draw, check), and a short
``main`` that parses the arguments and calls them. ``--fast`` runs every step on a coarse mesh
(h = 0.2) and, for the sweeps, on the variants that decide the claims, so the test suite can run
each demo. The demos use only what ``femcell`` exports at the top level.
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display needed; set before pyplot is imported anywhere

import femcell  # noqa: E402
from femcell import RunResult  # noqa: E402

FINAL = ("escaped", "choked", "steady", "t_end")  # "failed" (or an interrupted run) is redone
FAST_H = 0.2  # --fast: the resolution of the golden tests


def demo_parser(doc: str, out: str) -> argparse.ArgumentParser:
    """The options every demo takes: --h, --fast, --out, --reuse."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--h", type=float, default=None, help="element size along the bottom (0.1)")
    ap.add_argument(
        "--fast", action="store_true", help=f"coarse (h = {FAST_H}) and fewer variants: a check"
    )
    ap.add_argument("--out", type=Path, default=Path(out), help=f"output folder ({out})")
    ap.add_argument("--reuse", action="store_true", help="reuse finished runs in --out")
    return ap


def add_set_option(ap: argparse.ArgumentParser, applies_to: str = "") -> None:
    """--set SECTION.KEY=VALUE, repeatable: scene overrides (TOML values) for the demo's runs."""
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help=f"another scene override{applies_to} (TOML value), repeatable",
    )


def finish_args(ap: argparse.ArgumentParser, argv) -> argparse.Namespace:
    """Parse, fill --h from --fast, create --out, and keep compiler logs quiet."""
    args = ap.parse_args(argv)
    if args.h is None:
        args.h = FAST_H if args.fast else 0.1
    args.out.mkdir(parents=True, exist_ok=True)
    femcell.quiet_compilers()
    return args


def same_scene(run_dir: Path, scene) -> tuple[bool, str]:
    """Whether run_dir holds a finished run of ``scene`` (its name aside); else why not."""
    summary = run_dir / "summary.json"
    if not summary.is_file():
        return False, "no summary.json"
    old = json.loads(summary.read_text())
    want = json.loads(json.dumps(scene.to_dict()))
    have = dict(old.get("scene") or {})
    want.pop("name", None), have.pop("name", None)
    if have != want:
        return False, "a different scene"
    if old.get("outcome") not in FINAL:
        return False, f"outcome {old.get('outcome')!r}"
    return True, old["outcome"]


def run_scene(name: str, overrides, run_dir: Path, reuse: bool = False) -> RunResult:
    """Run a bundled scene (with overrides) into run_dir, or reuse a finished run of it."""
    scene = femcell.load_scene(name, list(overrides))
    if reuse:
        ok, why = same_scene(run_dir, scene)
        print(f"{name}: {'reusing' if ok else 'not reusing'} {run_dir} ({why})")
        if ok:
            return femcell.load(run_dir)
    t0 = time.perf_counter()
    femcell.run(scene, run_dir, progress=False)
    print(f"{name}: {time.perf_counter() - t0:.1f} s")
    return femcell.load(run_dir)


def run_label(result: RunResult) -> str:
    """The run's scene name (the bundled scene's), else its directory's name."""
    return result.scene.name or result.run_dir.name


def profile_at(result: RunResult, t: float) -> int:
    """Index of the stored profile nearest to time t."""
    return int(abs(result.profiles().t - t).argmin())


def write_wave_branches(path: Path, branches) -> Path:
    """Travelling-wave branches as one CSV: a row per solution (its ``summary()``: Rdot, Gamma,
    C, q, dp, m, b_min, x_bmin, iterations)."""
    solutions = [s for branch in branches for s in branch.solutions]
    with Path(path).open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(solutions[0].summary())
        for s in solutions:
            writer.writerow([repr(v) for v in s.summary().values()])
    return Path(path)


def write_wave_profiles(path: Path, solutions) -> Path:
    """Travelling-wave profiles in long format: Rdot, x, b, p at every bottom node."""
    with Path(path).open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(("Rdot", "x", "b", "p"))
        for s in solutions:
            for x, b, p in zip(s.x, s.b, s.p, strict=True):
                writer.writerow([repr(float(v)) for v in (s.Rdot, x, b, p)])
    return Path(path)
