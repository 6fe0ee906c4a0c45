"""Tests of femcell.fem.mesh: tags, area, grading, bottom points, bands, validation, cache, MPI."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import dolfinx.fem
import gmsh
import numpy as np
import pytest
import ufl
from dolfinx.mesh import compute_midpoints, exterior_facet_indices
from mpi4py import MPI

from femcell.config.schema import Cell, Numerics, default_h_rim
from femcell.config.validation import SceneError
from femcell.fem import compat
from femcell.fem.mesh import (
    AXIS,
    BOTTOM,
    RIM,
    SLAB,
    TOP,
    MeshParams,
    bottom_sizes,
    build_gmsh_model,
    create_mesh,
)

REPO = Path(__file__).resolve().parents[2]
PARAMS = MeshParams(Rout=4.0, h_surface=0.1, h_max=0.4)


@pytest.fixture(scope="module")
def slab():
    return create_mesh(PARAMS, cache_dir=None)


def edges(mesh) -> tuple[np.ndarray, np.ndarray]:
    """Midpoints (n, 3) and lengths (n,) of the locally owned edges."""
    mesh.topology.create_connectivity(1, 0)
    # dolfinx 0.9's compute_midpoints of vertices needs vertex-to-cell connectivity
    mesh.topology.create_connectivity(0, mesh.topology.dim)
    owned = mesh.topology.index_map(1).size_local
    vertices = mesh.topology.connectivity(1, 0).array.reshape(-1, 2)[:owned]
    x = compute_midpoints(mesh, 0, vertices.ravel()).reshape(-1, 2, 3)
    return x.mean(axis=1), np.linalg.norm(x[:, 1] - x[:, 0], axis=1)


def integral(form, comm) -> float:
    """A functional summed over the ranks of comm."""
    return comm.allreduce(dolfinx.fem.assemble_scalar(dolfinx.fem.form(form)), op=MPI.SUM)


def area(mesh) -> float:
    return integral(1.0 * ufl.dx(domain=mesh), mesh.comm)


def test_cell_and_facet_tags(slab):
    mesh, R = slab.mesh, PARAMS.Rout
    assert np.all(slab.cell_tags.values == SLAB)
    assert len(slab.cell_tags.indices) == mesh.topology.index_map(2).size_local
    mesh.topology.create_connectivity(1, 2)
    exterior = exterior_facet_indices(mesh.topology)
    tags = slab.facet_tags
    assert np.array_equal(np.sort(tags.indices), np.sort(exterior))  # every boundary facet, once
    x = compute_midpoints(mesh, 1, tags.indices)
    for tag, coord, value in [(BOTTOM, 1, 0.0), (TOP, 1, 1.0), (RIM, 0, R), (AXIS, 0, 0.0)]:
        on = tags.values == tag
        assert on.any()
        assert np.allclose(x[on, coord], value, atol=1e-12), tag
        assert not np.isclose(x[~on, coord], value, atol=1e-9).any()
    ds = ufl.Measure("ds", domain=mesh, subdomain_data=tags)
    for tag, length in [(BOTTOM, R), (TOP, R), (RIM, 1.0), (AXIS, 1.0)]:
        got = integral(1.0 * ds(tag), mesh.comm)
        assert got == pytest.approx(length, rel=1e-12)


def test_area(slab):
    assert area(slab.mesh) == pytest.approx(PARAMS.Rout, rel=1e-12)


def test_bottom_nodes_exact(slab):
    x = slab.mesh.geometry.x
    bottom = x[np.abs(x[:, 1]) < 1e-6]
    assert np.all(bottom[:, 1] == 0.0)
    assert bottom[:, 0].min() == 0.0 and bottom[:, 0].max() == PARAMS.Rout


def test_bottom_sizes(slab):
    r, h = bottom_sizes(slab)
    assert np.all(np.diff(r) > 0) and h.sum() == pytest.approx(PARAMS.Rout, rel=1e-12)
    middle = (r > 0.5) & (r < PARAMS.Rout - 1.5)
    assert np.allclose(h[middle], PARAMS.h_surface, rtol=0.1)
    h_rim = PARAMS.rim_size  # the default, default_h_rim(h_surface)
    rim = (r > PARAMS.Rout - 0.8) & (r < PARAMS.Rout - 4 * h_rim)  # before the corner grading
    assert np.allclose(h[rim], h_rim, rtol=0.1)
    assert h[-1] == pytest.approx(h_rim / 10, rel=0.3)  # graded into the clamped corner
    assert np.all(np.exp(np.abs(np.diff(np.log(h)))) < 1.1 * PARAMS.growth)


def test_sizes_grow_away_from_bottom(slab):
    p = PARAMS
    mid, length = edges(slab.mesh)
    assert length.max() <= 1.3 * p.h_max
    inner = (mid[:, 0] > 1.0) & (mid[:, 0] < p.Rout - 1.5)
    expected = np.minimum(p.h_surface + (p.growth - 1) * mid[:, 1], p.h_max)
    ratio = length[inner] / expected[inner]
    assert 0.8 < np.median(ratio) < 1.1 and ratio.max() < 1.5
    means = [length[inner & (mid[:, 1] >= a) & (mid[:, 1] < b)].mean() for a, b in
             [(0, 0.1), (0.1, 0.3), (0.3, 0.6), (0.6, 1.0)]]  # fmt: skip
    assert np.all(np.diff(means) > 0)


def test_rim_and_axis_sizes():
    p = MeshParams(Rout=4.0, h_surface=0.1, h_max=0.4, h_rim=0.02, h_axis=0.04)
    r, h = bottom_sizes(create_mesh(p, cache_dir=None))
    assert np.allclose(h[(r > p.Rout - 0.8) & (r < p.Rout - 0.08)], 0.02, rtol=0.1)
    assert h[-1] == pytest.approx(0.002, rel=0.3)
    assert h[0] == pytest.approx(0.04, rel=0.15)


def test_bottom_points_are_vertices():
    points = (0.123456789, 2.0, 3.98)
    slab = create_mesh(dataclasses.replace(PARAMS, bottom_points=points), cache_dir=None)
    x = slab.mesh.geometry.x
    bottom_r = x[x[:, 1] == 0.0, 0]
    for r0 in points:
        assert np.min(np.abs(bottom_r - r0)) < 1e-14
    assert area(slab.mesh) == pytest.approx(PARAMS.Rout, rel=1e-12)


def test_bands_refine(slab):
    band = dataclasses.replace(PARAMS, bands=((1.0, 2.0, 0.025),))
    refined = create_mesh(band, cache_dir=None)
    r, h = bottom_sizes(refined)
    assert np.allclose(h[(r > 1.0) & (r < 2.0)], 0.025, rtol=0.15)
    assert np.allclose(h[(r > 2.4) & (r < 2.75)], PARAMS.h_surface, rtol=0.05)
    assert np.all(np.exp(np.abs(np.diff(np.log(h)))) < 1.1 * PARAMS.growth)  # graded, no jumps
    cells = refined.mesh.topology.index_map(2).size_global
    assert cells > slab.mesh.topology.index_map(2).size_global


@pytest.mark.parametrize(
    ("field", "kwargs"),
    [
        ("Rout", dict(Rout=1.0)),
        ("Rout", dict(Rout=600.0)),
        ("Rout", dict(Rout="wide")),
        ("h_surface", dict(h_surface=0.0)),
        ("h_surface", dict(h_surface=0.75)),
        ("growth", dict(growth=1.0)),
        ("growth", dict(growth=3.5)),
        ("h_surface", dict(h_max=0.01)),
        ("h_max", dict(h_max=2.0)),
        ("h_rim", dict(h_rim=0.2)),
        ("h_axis", dict(h_axis=-0.01)),
        ("h_surface", dict(h_surface=float("nan"))),
        (r"bottom_points\[1\]", dict(bottom_points=(1.0, 4.0))),
        (r"bottom_points\[0\]", dict(bottom_points=(0.0,))),
        (r"bands\[0\]", dict(bands=((1.0, 2.0),))),
        (r"bands\[0\].r1", dict(bands=((2.0, 1.0, 0.01),))),
        (r"bands\[0\].h", dict(bands=((1.0, 2.0, 0.5),))),
    ],
)
def test_validation_names_the_field(field, kwargs):
    with pytest.raises(ValueError, match=rf"MeshParams\.{field}(?!\w)"):
        MeshParams(**{"Rout": 4.0, **kwargs})


def test_validation_message_has_value_and_range():
    with pytest.raises(
        SceneError, match=r"^MeshParams\.h_surface = 0\.75: must be >= 0\.0001 and <= 0\.5$"
    ):
        MeshParams(Rout=4.0, h_surface=0.75)
    with pytest.raises(SceneError, match=r"h_rim = 0\.2: must be <= MeshParams\.h_surface = 0\.1$"):
        MeshParams(Rout=4.0, h_surface=0.1, h_rim=0.2)


def test_params_share_the_scene_defaults_and_ranges():
    """One place for every default and range: the scene's; a valid scene always meshes."""
    num = Numerics()
    p = MeshParams.from_numerics(num, Rout=Cell().Rout)
    assert (p.h_surface, p.growth, p.h_max, p.h_rim) == (
        num.h_surface, num.growth, num.h_max, num.h_rim)  # fmt: skip
    assert MeshParams(Rout=4.0).rim_size == default_h_rim(MeshParams(Rout=4.0).h_surface)
    assert MeshParams(Rout=4.0).key() == MeshParams.from_numerics(num, Rout=4.0).key()
    for key, value in (("growth", 1.0), ("h_surface", 0.6), ("h_max", 1.5)):
        with pytest.raises(SceneError, match=rf"^numerics\.{key} = "):
            Numerics(**{key: value})
        with pytest.raises(SceneError, match=rf"^MeshParams\.{key} = "):
            MeshParams(Rout=4.0, **{key: value})


def test_mesh_key_is_stable_and_tells_every_mesh_apart(monkeypatch):
    """The cache key is 12 lowercase hex digits (it names the cached file); equal parameters give
    it again in a fresh interpreter with another hash seed; each parameter the mesh depends on,
    and the mesher's revision, changes it."""
    from femcell.fem import mesh as mesh_module

    key = PARAMS.key()
    assert re.fullmatch(r"[0-9a-f]{12}", key), key
    fields = dataclasses.asdict(PARAMS)
    code = f"from femcell.fem.mesh import MeshParams; print(MeshParams(**{fields!r}).key())"
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OMPI_", "PMIX_", "PRTE_"))}
    env.update(
        PYTHONHASHSEED="4321", PYTHONPATH=os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    )
    fresh = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert fresh.returncode == 0, fresh.stderr[-2000:]
    assert fresh.stdout.split()[-1] == key
    changes = [
        {"Rout": 4.5},
        {"h_surface": 0.09},
        {"growth": 1.3},
        {"h_max": 0.5},
        {"h_rim": 0.02},
        {"h_corner": 0.001},
        {"h_axis": 0.05},
        {"bottom_points": (1.0,)},
        {"bands": ((0.0, 1.0, 0.02),)},
        {"surface_layer": 0.1},
        {"surface_layer": 0.1, "layer_band": (0.0, 2.0)},
    ]
    keys = {dataclasses.replace(PARAMS, **change).key() for change in changes}
    assert len(keys | {key}) == len(changes) + 1
    monkeypatch.setattr(mesh_module, "_REVISION", mesh_module._REVISION + 1)
    assert PARAMS.key() not in keys | {key}


def test_params_frozen_normalised_and_key():
    p = MeshParams(Rout=4, bottom_points=[3.0, 1.0, 3.0], bands=[(2, 3, 0.01), [0, 1, 0.02]])
    assert p.Rout == 4.0 and isinstance(p.Rout, float)
    assert p.bottom_points == (1.0, 3.0)
    assert p.bands == ((0.0, 1.0, 0.02), (2.0, 3.0, 0.01))
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.Rout = 5.0  # type: ignore[misc]
    assert p.rim_size == 0.025 and p.axis_size == 0.1
    assert p.key() == MeshParams(Rout=4.0, bottom_points=(1.0, 3.0), bands=p.bands).key()
    assert p.key() == dataclasses.replace(p, h_rim=0.025, h_axis=0.1).key()  # resolved defaults
    assert p.key() != dataclasses.replace(p, growth=1.3).key()
    assert re.fullmatch(r"[0-9a-f]{12}", p.key()), p.key()


def cached_files(params: MeshParams) -> list[str]:
    """The files a cached mesh leaves: gmsh's file, and its arrays where dolfinx reads them."""
    key = params.key()
    return [f"slab-{key}.msh", *([f"slab-{key}.npz"] if compat.MESH_FROM_ARRAYS else [])]


def test_cache_round_trip(tmp_path):
    first = create_mesh(PARAMS, cache_dir=tmp_path / "cache")
    files = sorted(p.name for p in (tmp_path / "cache").iterdir())
    assert files == cached_files(PARAMS)  # and no temporary file left behind
    second = create_mesh(PARAMS, cache_dir=tmp_path / "cache")
    assert np.array_equal(first.mesh.geometry.x, second.mesh.geometry.x)
    assert np.array_equal(compat.geometry_dofmap(first.mesh), compat.geometry_dofmap(second.mesh))
    n = first.mesh.topology.index_map(2).size_global
    assert second.mesh.topology.index_map(2).size_global == n
    assert np.array_equal(first.facet_tags.values, second.facet_tags.values)


def test_cache_env_default_and_none(tmp_path, monkeypatch):
    monkeypatch.setenv("FEMCELL_MESH_CACHE", str(tmp_path / "env"))
    monkeypatch.chdir(tmp_path)
    create_mesh(PARAMS, cache_dir=None)
    assert list(tmp_path.iterdir()) == []
    create_mesh(PARAMS)  # default cache_dir: the env var overrides the repository's meshes/
    assert sorted(p.name for p in (tmp_path / "env").iterdir()) == cached_files(PARAMS)


@pytest.mark.skipif(not compat.MESH_FROM_ARRAYS, reason="the array cache is dolfinx 0.5.2's")
def test_cached_mesh_is_gmsh_models_mesh_and_needs_no_gmsh(tmp_path):
    """The mesh read back from the arrays is, to the bit, the one dolfinx's gmshio makes of
    the gmsh model; a process that finds the mesh cached never imports gmsh; a broken or
    missing array file is made again from the .msh."""
    import dolfinx.io.gmshio

    from femcell.fem import mesh as mesh_module

    cache = tmp_path / "cache"
    create_mesh(PARAMS, cache_dir=cache)
    msh = cache / f"slab-{PARAMS.key()}.msh"
    with mesh_module._gmsh_session():  # the gmsh route, as before the array cache
        gmsh.merge(str(msh))
        ref, _, ref_facets = dolfinx.io.gmshio.model_to_mesh(gmsh.model, MPI.COMM_WORLD, 0, 2)
    npz = msh.with_suffix(".npz")
    for broken in (False, True):
        if broken:
            npz.write_bytes(b"not a mesh")
        cached = create_mesh(PARAMS, cache_dir=cache)
        assert np.array_equal(cached.mesh.geometry.x, ref.geometry.x)
        assert np.array_equal(compat.geometry_dofmap(cached.mesh), compat.geometry_dofmap(ref))
        assert np.array_equal(cached.facet_tags.indices, ref_facets.indices)
        assert np.array_equal(cached.facet_tags.values, ref_facets.values)
    assert mesh_module.mesh_cache.read_arrays(npz) is not None  # made again
    code = (
        "import sys; from femcell.fem.mesh import MeshParams, create_mesh;"
        f"create_mesh({PARAMS!r}, cache_dir={str(cache)!r}); print('gmsh' in sys.modules)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[-1] == "False"


def test_foreign_gmsh_session_survives():
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("mine")
        gmsh.option.setNumber("Mesh.Algorithm", 5)
        create_mesh(PARAMS, cache_dir=None)
        assert gmsh.model.getCurrent() == "mine"
        assert "mine" in gmsh.model.list() and not any("femcell" in m for m in gmsh.model.list())
        assert gmsh.option.getNumber("Mesh.Algorithm") == 5
    finally:
        gmsh.finalize()
    create_mesh(PARAMS, cache_dir=None)  # and a fresh session after the caller's finalize


def test_build_gmsh_model_groups():
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        build_gmsh_model(dataclasses.replace(PARAMS, bottom_points=(1.5,)))
        groups = gmsh.model.getPhysicalGroups()
        assert sorted(groups) == sorted([(1, BOTTOM), (1, TOP), (1, RIM), (1, AXIS), (2, SLAB)])
        assert len(gmsh.model.getEntitiesForPhysicalGroup(1, BOTTOM)) == 2
        _, xyz = gmsh.model.mesh.getNodesForPhysicalGroup(1, BOTTOM)
        xyz = xyz.reshape(-1, 3)
        assert np.all(xyz[:, 1] == 0.0) and xyz[:, 0].min() == 0.0
        assert xyz[:, 0].max() == PARAMS.Rout
        types, _, _ = gmsh.model.mesh.getElements(2)
        assert list(types) == [2]  # first-order triangles only
    finally:
        gmsh.finalize()


MPI_SCRIPT = """
import json, sys
import dolfinx.fem
import ufl
from mpi4py import MPI
from femcell.fem.mesh import MeshParams, bottom_sizes, create_mesh

params = MeshParams(Rout=4.0, h_surface=0.1, h_max=0.4)
out = {}
for label, cache in [("nocache", None), ("cache", sys.argv[1])]:
    slab = create_mesh(params, comm=MPI.COMM_WORLD, cache_dir=cache)
    dx = ufl.dx(domain=slab.mesh)
    r, h = bottom_sizes(slab)
    out[label] = dict(
        cells=slab.mesh.topology.index_map(2).size_global,
        local=slab.mesh.topology.index_map(2).size_local,
        area=MPI.COMM_WORLD.allreduce(
            dolfinx.fem.assemble_scalar(dolfinx.fem.form(1.0 * dx)), op=MPI.SUM
        ),
        bottom=len(r),
    )
out["ranks"] = MPI.COMM_WORLD.size
out["local"] = MPI.COMM_WORLD.allgather(out["nocache"]["local"])
if MPI.COMM_WORLD.rank == 0:
    print("JSON" + json.dumps(out))
"""


@pytest.mark.mpi
def test_mpi_matches_serial(slab, tmp_path):
    script = tmp_path / "mesh_mpi.py"
    script.write_text(textwrap.dedent(MPI_SCRIPT))
    # The serial pytest process may be an MPI singleton: do not leak its MPI/PMIx state.
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OMPI_", "PMIX_", "PRTE_"))}
    env.update(OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMP_NUM_THREADS="1")
    # Under pytest-xdist another mpirun may hold the cores: allow oversubscription, and give a
    # loaded machine time (two meshings and the gathers took > 120 s at load 5).
    env.update(OMPI_MCA_rmaps_base_oversubscribe="1")
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    cmd = ["mpirun", "--allow-run-as-root", "-n", "2", sys.executable, str(script), str(tmp_path)]
    run = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900, cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-2000:]
    line = next(s for s in run.stdout.splitlines() if s.startswith("JSON"))
    out = json.loads(line[4:])
    assert out["ranks"] == 2 and min(out["local"]) > 0  # really distributed
    cells = slab.mesh.topology.index_map(2).size_global
    for label in ("nocache", "cache"):
        assert out[label]["cells"] == cells
        assert out[label]["area"] == pytest.approx(area(slab.mesh), rel=1e-12)
        assert out[label]["bottom"] == len(bottom_sizes(slab)[0])
