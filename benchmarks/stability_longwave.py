"""Full against reduced as the wavelength grows: sigma_n of the soft slab and of the front laws
in a wide cell (the rim far from the front), n = 1..N at two radii.

The reduced model is the long-wave limit of the full one: their growth rates must approach
each other as the wavelength 2 pi R / n grows compared with the slab thickness, away from the
rim (whose bulge the reduced model leaves out). Writes benchmarks/results/stability_longwave.json.

    .venv/bin/python benchmarks/stability_longwave.py [--Rout 40] [--R 10 20] [--modes 1:8]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import femcell

sys.path.insert(0, str(Path(__file__).resolve().parent))
from meta import short_source  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", default="two-phase")
    p.add_argument("--Rout", type=float, default=40.0)
    p.add_argument("--Q0", type=float, default=20.0)
    p.add_argument("--R", type=float, nargs="+", default=[10.0, 20.0])
    p.add_argument("--modes", default="1:8")
    p.add_argument("--set", action="append", default=[])
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/stability_longwave.json")
    args = p.parse_args()
    overrides = [f"cell.Rout={args.Rout}", f"injection.Q0={args.Q0}", *args.set]
    scene = femcell.load_scene(args.scene, overrides)
    first, _, last = args.modes.partition(":")  # "A:B" or "n1,n2,..."
    modes = list(range(int(first), int(last) + 1)) if last else [int(n) for n in first.split(",")]
    out = {"scene": scene.to_dict(), "modes": modes, "R": args.R}
    for model in ("full", "reduced", "rigid"):
        t0 = time.perf_counter()
        result = femcell.stability(scene, modes, R=args.R, model=model)
        out[model] = {**result.as_dict(), "notes": result.notes,
                      "wall_s": time.perf_counter() - t0}  # fmt: skip
        print(model, json.dumps(result.as_dict()["sigma"]), flush=True)
    out["source"] = short_source()
    args.out.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
