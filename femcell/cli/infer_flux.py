"""``femcell infer-flux RUN_DIR``: the outflow Q(t) = q_front(Rdot) R from a measured R(t)."""

from __future__ import annotations

import json
from pathlib import Path


def register(sub) -> None:
    q = sub.add_parser("infer-flux", help="infer Q(t) from R(t) with the travelling-wave q_front")
    q.add_argument("run", type=Path, help="a run directory (series.csv) or a t,R CSV file")
    q.add_argument("--Gamma", type=float, help="default: the run's bubble.Gamma")
    q.add_argument("--C", type=float, help="default: the run's bubble.C")
    q.add_argument("--out", type=Path, help="default: inferred_flux.csv beside the series")
    q.set_defaults(func=cmd_infer_flux)


def _parameters(args, series: Path) -> tuple[float, float]:
    from ..config.validation import SceneError

    summary = series.with_name("summary.json")
    bubble = (
        json.loads(summary.read_text()).get("scene", {}).get("bubble", {})
        if summary.is_file()
        else {}
    )
    Gamma = args.Gamma if args.Gamma is not None else bubble.get("Gamma")
    C = args.C if args.C is not None else bubble.get("C")
    if Gamma is None or C is None:
        raise SceneError(
            f"infer-flux: {series} has no summary.json with the scene; give --Gamma and --C"
        )
    return float(Gamma), float(C)


def cmd_infer_flux(args) -> int:
    from ..config.validation import SceneError

    series = args.run / "series.csv" if args.run.is_dir() else args.run
    if not series.is_file():
        raise SceneError(f"infer-flux: {series} does not exist")
    Gamma, C = _parameters(args, series)
    from ..studies.reduced import front_table, infer_flux

    out = infer_flux(series, front_table(Gamma, C), args.out)
    Q_true = out["Q_true"]
    report = {"path": out["path"], "Gamma": Gamma, "C": C, "rows": int(out["t"].size)}
    if Q_true.size and not all(map(lambda v: v != v, Q_true)):
        import numpy as np

        rel = np.abs(out["Q_inferred"] - Q_true) / np.abs(Q_true)
        report["relative_difference_median"] = float(np.median(rel))
    print(json.dumps(report, indent=2))
    return 0
