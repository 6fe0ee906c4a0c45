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
    from ..config.scene import bundled_scenes, load_scene

    for name in bundled_scenes():
        print(f"{name:16s} {load_scene(name).description}")
    return 0


def derived_lines(scene) -> list[str]:
    """The derived numbers of a scene as TOML comment lines (the output stays valid TOML)."""
    from ..config.units import derived_numbers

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
    return lines


def cmd_show(args) -> int:
    from ..config.scene import scene_to_toml

    scene = scene_from_args(args)
    print("\n".join(derived_lines(scene)))
    print(scene_to_toml(scene), end="")
    return 0
