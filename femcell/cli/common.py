"""Argument helpers shared by the commands."""

from __future__ import annotations


def add_set(q, help="override a scene value (TOML syntax), repeatable"):
    q.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE", help=help)


def add_scene(q):
    """The positional scene argument and its --set overrides."""
    q.add_argument("scene", help="a TOML file or a bundled scene name (see `femcell scenes`)")
    add_set(q)


def cell_overrides(args) -> list[str]:
    """--Rout and --planar as scene overrides, followed by the --set ones."""
    geometry = "planar" if args.planar else "axisymmetric"
    return [f"cell.Rout={args.Rout}", f"cell.geometry='{geometry}'", *(args.set or ())]


def scene_from_args(args):
    from ..config.toml_io import load_scene

    return load_scene(args.scene, args.set or ())


def runnable(scene):
    """``scene``, once PETSc has accepted its ``[numerics.petsc]`` options (a
    :class:`~femcell.config.validation.SceneError` naming the option otherwise): asked by the
    commands that solve, before they build anything. Not again inside a worker pool (its
    parent asked before it launched the pool, whose ranks start PETSc on their own
    COMM_SELF: PETSc started here would wait for the other ranks)."""
    from ..fenics_start import import_ufl_ffcx
    from ..studies.sweep import in_pool

    import_ufl_ffcx()  # before dolfinx is imported: no pkg_resources (femcell.fenics_start)
    if not in_pool():
        from ..coupling.petsc_check import check_petsc_options

        check_petsc_options(scene.numerics.petsc)
    return scene
