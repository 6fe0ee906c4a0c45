"""``femcell stability SCENE --modes A:B --R R1,R2,...``: azimuthal growth rates of the front.

Prints JSON ``{"R", "Rdot", "t", "n", "sigma", "model"}`` (sigma[i][j] for R[i], n[j]; null
where the reduced model is ill-posed) for ``--model`` (default full). With ``--out DIR`` it also
computes the other two models and the amplitudes integrated along each base run, and writes
``DIR/stability.csv`` (model, t, R, n, sigma, ln_amplification) and ``DIR/stability.png``.
"""

from __future__ import annotations

import math
from pathlib import Path

from .common import add_scene

MODEL_CHOICES = ("full", "reduced", "rigid")


def register(sub) -> None:
    q = sub.add_parser("stability", help="azimuthal growth rates sigma_n of the bubble front")
    add_scene(q)
    q.add_argument("--modes", default="2:12", metavar="A:B", help="modes A to B (default 2:12)")
    q.add_argument("--R", default="5,10,15", metavar="R1,R2,...", help="front radii")
    q.add_argument("--model", choices=MODEL_CHOICES, default="full", help="default full")
    q.add_argument("--out", type=Path, help="write stability.csv and stability.png here")
    q.add_argument("--refine", type=float, default=0.5, help="travelling-wave strip refinement")
    q.set_defaults(func=cmd_stability)


def parse_modes(text: str) -> list[int]:
    """'A:B' (inclusive) or 'n1,n2,...' as a list of modes."""
    from ..config.validation import SceneError

    try:
        if ":" in text:
            a, b = text.split(":")
            a, b = int(a), int(b)
            if not 0 <= a <= b:
                raise ValueError
            return list(range(a, b + 1))
        return [int(k) for k in text.split(",")]
    except ValueError:
        raise SceneError(
            f"stability: --modes = {text!r}: must be A:B with integers 0 <= A <= B (or n1,n2,...)"
        ) from None


def parse_radii(text: str) -> list[float]:
    from ..config.validation import SceneError

    try:
        radii = [float(r) for r in text.split(",")]
    except ValueError:
        raise SceneError(f"stability: --R = {text!r}: must be numbers R1,R2,...") from None
    if not all(math.isfinite(r) for r in radii):
        raise SceneError(f"stability: --R = {text!r}: must be finite numbers")
    return radii


def cmd_stability(args) -> int:
    from ..fenics_start import import_ufl_ffcx

    import_ufl_ffcx()  # before dolfinx is imported: no pkg_resources (femcell.fenics_start)
    from ..config.validation import SceneError
    from ..stability.api import check_modes, stability
    from ..stability.states import analysis_scene, check_radii
    from .common import scene_from_args

    modes, radii = parse_modes(args.modes), parse_radii(args.R)
    if not (math.isfinite(args.refine) and args.refine > 0):
        raise SceneError(f"stability: --refine = {args.refine}: must be > 0")
    scene = scene_from_args(args)
    analysis_scene(scene)  # every refusal before any solver starts
    check_modes(modes)
    check_radii(scene, radii)
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        raise SceneError(f"stability: --out = {str(args.out)!r} is not a directory")
    if args.out is None:
        result = stability(scene, modes, R=radii, model=args.model, refine=args.refine)
        print(result.to_json())
        return 0
    results = {
        model: stability(scene, modes, R=radii, model=model, amplification=True,
                         refine=args.refine)
        for model in MODEL_CHOICES
    }  # fmt: skip
    print(results[args.model].to_json())
    _write(args.out, scene, results)
    return 0


def _write(out: Path, scene, results) -> None:
    from ..stability.plot import save_stability

    save_stability(out, scene, {m: results[m] for m in MODEL_CHOICES})
