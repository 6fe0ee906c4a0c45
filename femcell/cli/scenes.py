"""``femcell scenes`` (the bundled scenes) and ``femcell show SCENE`` (a scene as TOML)."""

from __future__ import annotations

from .common import add_scene, scene_from_args


def register(sub) -> None:
    q = sub.add_parser("scenes", help="list the bundled scenes")
    q.set_defaults(func=cmd_scenes)
    q = sub.add_parser("show", help="print a scene (after overrides) as TOML")
    add_scene(q)
    q.set_defaults(func=cmd_show)


def cmd_scenes(args) -> int:
    from ..config.scene import bundled_scenes, load_scene

    for name in bundled_scenes():
        print(f"{name:16s} {load_scene(name).description}")
    return 0


def cmd_show(args) -> int:
    from ..config.scene import scene_to_toml

    print(scene_to_toml(scene_from_args(args)), end="")
    return 0
