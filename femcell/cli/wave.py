"""``femcell wave``: the travelling-wave front at one speed, or its branch over a range."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from .arguments import finite, like_key, new_file, positive

#: The finest strip the command builds (h_front = 0.01 / refine); finer ones are untested.
MOST_REFINE = 16.0
DEFAULT_BRANCH = "wave-branch.csv"


def register(sub) -> None:
    q = sub.add_parser("wave", help="travelling-wave front: q, dp, m, b_min at an imposed Rdot")
    q.add_argument("--Rdot", type=finite, help="front speed")
    q.add_argument(
        "--sweep", metavar="A:B:N", help="instead: N speeds from A to B (--sweep=-5:20:51)"
    )
    q.add_argument(
        "--Gamma", type=like_key("bubble.Gamma"), default=0.0, help="static capillary parameter"
    )
    q.add_argument(
        "--C", type=like_key("bubble.C"), default=0.0, help="film parameter (Ca = C Rdot)"
    )
    q.add_argument("--refine", type=positive, default=1.0, help="mesh refinement factor")
    q.add_argument(
        "--out", type=new_file, help="branch CSV (with --sweep; default wave-branch.csv)"
    )
    q.add_argument("--profiles", type=new_file, help="write the b(x), p(x) profiles to this CSV")
    q.set_defaults(func=cmd_wave)


def parse_sweep(text: str) -> tuple[float, float, int]:
    from ..config.validation import SceneError

    try:
        a, b, n = text.split(":")
        a, b, n = float(a), float(b), int(n)
    except ValueError:
        raise SceneError(f"--sweep = {text!r}: must be A:B:N (two numbers and a count)") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise SceneError(f"--sweep = {text!r}: A and B must be finite numbers")
    if n < 1:
        raise SceneError(f"--sweep = {text!r}: N must be >= 1")
    return a, b, n


def _check(args):
    from ..config.validation import SceneError

    if (args.Rdot is None) == (args.sweep is None):
        raise SceneError("wave: give either --Rdot V or --sweep A:B:N")
    if args.refine > MOST_REFINE:  # the types checked the rest (finite, in the scene's ranges)
        raise SceneError(
            f"wave: --refine = {args.refine:g}: must be > 0 and <= {MOST_REFINE:g} (the finest"
            " strip the travelling-wave study is tested on)"
        )
    if args.sweep is not None and args.out is None:  # the default branch CSV: writable here?
        try:
            new_file(DEFAULT_BRANCH)
        except argparse.ArgumentTypeError as exc:
            raise SceneError(f"wave: --out (default {DEFAULT_BRANCH}): {exc}") from None


def _strip(tw, fastest: float, speed: str, C: float, refine: float):
    """The strip for these options; one the mesh refuses (its lengths grow with the fastest
    speed, its sizes shrink with --refine) is bad input, said in the user's options."""
    from ..config.validation import SceneError

    try:
        return tw.strip_for(fastest, C, refine=refine)
    except ValueError as exc:
        raise SceneError(
            f"wave: {speed}, --C = {C:g}, --refine = {refine:g} give no strip the mesh"
            f" accepts: {exc}"
        ) from None


def cmd_wave(args) -> int:
    _check(args)
    sweep = parse_sweep(args.sweep) if args.sweep else None
    import numpy as np

    from ..fenics_start import import_ufl_ffcx

    import_ufl_ffcx()  # before dolfinx is imported: no pkg_resources (femcell.fenics_start)
    from ..studies import travelling as tw

    fastest = args.Rdot if sweep is None else float(max(sweep[0], sweep[1], 0.0))
    speed = (
        f"--Rdot = {fastest:g}" if sweep is None else f"--sweep {args.sweep} (fastest {fastest:g})"
    )
    params = _strip(tw, fastest, speed, args.C, args.refine)
    if sweep is None:
        wave = tw.travelling_wave(tw.WaveParams(args.Gamma, args.C), args.Rdot, strip=params)
        print(wave.to_json())
        solutions = [wave.solution]
    else:
        out = args.out or Path(DEFAULT_BRANCH)
        branch = tw.wave_branch(np.linspace(*sweep), args.Gamma, args.C, params=params, out=out)
        print(branch.to_json())
        solutions = branch.solutions
    if args.profiles is not None:
        tw.write_profiles_csv(args.profiles, solutions)
    return 0
