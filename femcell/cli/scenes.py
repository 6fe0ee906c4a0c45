"""``femcell scenes`` (the bundled scenes) and ``femcell show SCENE`` (a scene as TOML)."""

from __future__ import annotations

from .common import add_scene, scene_from_args


def register(sub) -> None:
    q = sub.add_parser("scenes", help="list the bundled scenes")
    q.set_defaults(func=cmd_scenes)
    q = sub.add_parser(
        "show",
        help="print a scene (after overrides) as TOML, its derived numbers as comments on top",
    )
    add_scene(q)
    q.set_defaults(func=cmd_show)


def cmd_scenes(args) -> int:
    from ..config.toml_io import bundled_scenes, load_scene

    for name in bundled_scenes():
        print(f"{name:16s} {load_scene(name).description}")
    return 0


def derived_lines(scene) -> list[str]:
    """The derived numbers of a scene as TOML comment lines (the output stays valid TOML)."""
    from ..config.derived import derived_numbers

    d = derived_numbers(scene)
    ratio, limit = d["Q0_over_Rout"], d["choking_threshold_Q0_over_Rout"]
    side = "above" if ratio > limit else "below"
    lines = [f"# Q0/Rout = {ratio:.4g}, {side} the single-phase choking threshold {limit}"]
    if "compressibility" in d:
        lines.append(
            f"# compressibility C = 4 Q0 V0/(Rout^2 p_a) = {d['compressibility']:.4g}"
            f" (V0 = {d['V0']:.4g})"
        )
    if "time_scale_s" in d:
        lines.append(
            f"# time scale 12 mu d^3/(G b0^3) = {d['time_scale_s']:.4g} s,"
            f" t_end = {d['t_end_s']:.4g} s"
        )
        lines.append(
            f"# pressure scale G b0/d = {d['pressure_scale_Pa']:.4g} Pa,"
            f" flux scale 2 pi G b0^4/(12 mu d) = {d['flux_scale_ml_per_min']:.4g} ml/min"
        )
        lines += si_number_lines(d["nondimensional"])
    return lines


# How `femcell show` names the non-dimensional numbers of an SI scene (C is the film's, not the
# compressibility number of the line above it).
_SI_LABELS = {"C": "film parameter C"}


def si_number_lines(numbers: dict[str, float | None]) -> list[str]:
    """The non-dimensional numbers an SI scene converts to, as TOML comments, three a line."""
    items = [
        f"{_SI_LABELS.get(name, name)} = {'none' if value is None else f'{value:.6g}'}"
        for name, value in numbers.items()
    ]
    rows = [", ".join(items[i : i + 3]) for i in range(0, len(items), 3)]
    return ["# [physical] converts to the non-dimensional numbers", *(f"#   {r}" for r in rows)]


def cmd_show(args) -> int:
    from ..config.toml_io import scene_to_toml

    scene = scene_from_args(args)
    print("\n".join(derived_lines(scene)))
    print(scene_to_toml(scene), end="")
    return 0
