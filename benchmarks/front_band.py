"""The front band against the whole-surface layer: two-phase-st with numerics.front_band = 0
("off", the surface layer under the whole bottom) and a few band widths.

Each configuration runs in a fresh interpreter (``femcell.run(scene, None)``: mesh from the
cache, step, no output files). "wall" is that child's wall time, "CPU" its processor time
(user + system, ``resource.getrusage(RUSAGE_CHILDREN)``), which a shared machine inflates far
less. Errors are the largest deviation of R(t), p_b(t) and b_min(t) from the whole-layer run of
the same preset (linearly interpolated onto its times, over the common time range), relative
to that run's range of the quantity; ``--fine`` adds a whole-layer run at h_surface = 0.05 and
the errors of every row against it (columns "vs fine"). The load average is printed before and
after the table.

    python benchmarks/front_band.py [--widths 3,5,8] [--presets default,accurate] [--fine]
        [--set KEY=VALUE ...] [--json out/front_band.json]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENE = "two-phase-st"
QUANTITIES = ("R", "p_b", "b_min")
_DRIVER = r"""
import json, sys
import numpy as np
import femcell
scene = femcell.load_scene(sys.argv[1], json.loads(sys.argv[2]))
result = femcell.run(scene, None, progress=False)
s, series = result.summary, {**result.series, "its": result.diagnostics["newton_its"]}
band = s.get("front_band") or {}
dofs = [band.get("slab_dofs_min", s["slab_dofs"]), band.get("slab_dofs_max", s["slab_dofs"])]
print(json.dumps(dict(outcome=s["outcome"], steps=s["steps"], its=int(np.sum(series["its"])),
    slab_dofs=dofs,
    rebuilds=band.get("rebuilds", 0), rebuild_s=band.get("rebuild_s", 0.0),
    **{k: np.asarray(series[k]).tolist() for k in ("t", "R", "p_b", "b_min")})))
"""


def run_one(sets: list[str]) -> dict:
    """One run in a fresh interpreter: its JSON line with the wall and CPU time added."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
    env["OMP_NUM_THREADS"] = "1"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-c", _DRIVER, SCENE, json.dumps(sets)],
        capture_output=True, text=True, env=env, cwd=ROOT, check=False,
    )  # fmt: skip
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"{sets}: exit {proc.returncode}\n{proc.stderr[-2000:]}")
    row = json.loads(proc.stdout.strip().splitlines()[-1])
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {**row, "wall": wall, "cpu": cpu, "sets": sets}


def max_error(row: dict, ref: dict) -> dict[str, float]:
    """Largest deviation of each quantity from ``ref`` over the common time range, relative
    to ref's range of it."""
    t, t_ref = np.asarray(row["t"]), np.asarray(ref["t"])
    inside = t_ref <= t[-1]
    out = {}
    for k in QUANTITIES:
        values = np.interp(t_ref[inside], t, np.asarray(row[k]))
        scale = np.ptp(ref[k]) or 1.0
        out[k] = float(np.max(np.abs(values - np.asarray(ref[k])[inside])) / scale)
    return out


def table(rows: list[dict], fine: dict | None) -> str:
    head = "| preset | front_band | wall s | CPU s | steps | Newton its | rebuilds | rebuild s |"
    head += " slab dofs | err R | err p_b | err b_min |"
    if fine:
        head += " vs fine R | vs fine p_b | vs fine b_min |"
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        dofs = r["slab_dofs"]
        dofs = f"{dofs[0]}" if dofs[0] == dofs[1] else f"{dofs[0]}–{dofs[1]}"
        cells = [r["preset"], r["width"], f"{r['wall']:.1f}", f"{r['cpu']:.1f}", r["steps"],
                 r["its"], r["rebuilds"], f"{r['rebuild_s']:.2f}", dofs]  # fmt: skip
        cells += [f"{r['err'][k]:.1e}" for k in QUANTITIES]
        if fine:
            cells += [f"{r['fine_err'][k]:.1e}" for k in QUANTITIES]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--widths", default="3,5,8", help="band widths, comma-separated")
    ap.add_argument("--presets", default="default,accurate", help="numerics.preset values")
    ap.add_argument("--fine", action="store_true", help="also a whole-layer h_surface 0.05 run")
    ap.add_argument("--set", action="append", default=[], help="further scene overrides")
    ap.add_argument("--json", type=Path, help="also write the rows here")
    args = ap.parse_args()
    print(f"load before: {os.getloadavg()}", flush=True)
    fine = None
    if args.fine:
        fine = run_one([*args.set, "numerics.h_surface=0.05", "numerics.front_band=0"])
        print(f"fine reference: {fine['wall']:.1f} s wall, {fine['cpu']:.1f} s CPU", flush=True)
    rows = []
    for preset in args.presets.split(","):
        base = None
        for width in ["0", *args.widths.split(",")]:
            sets = [*args.set, f"numerics.preset='{preset}'", f"numerics.front_band={width}"]
            row = {**run_one(sets), "preset": preset, "width": width if width != "0" else "off"}
            base = base or row
            row["err"] = max_error(row, base)
            if fine:
                row["fine_err"] = max_error(row, fine)
            rows.append(row)
            print(f"  {preset} front_band={width}: {row['wall']:.1f} s", flush=True)
    print(table(rows, fine))
    print(f"load after: {os.getloadavg()}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        keep = [{k: v for k, v in r.items() if k not in ("t", *QUANTITIES)} for r in rows]
        args.json.write_text(json.dumps(keep, indent=1))


if __name__ == "__main__":
    main()
