"""The mesh budget: gmsh's meshes as estimated without gmsh, and the refusal before gmsh runs.

Docstrings of the explicit cases say what used to happen (reproduced on main at e72526e).
"""

from __future__ import annotations

import pytest
from mpi4py import MPI

import femcell.fem.mesh as mesh_module
from femcell.cli import main
from femcell.config.toml_io import bundled_scenes, load_scene
from femcell.config.validation import SceneError
from femcell.coupling.model import BAND_QUANTUM, band_for, front_band_width, mesh_params
from femcell.fem import mesh_budget
from femcell.fem.mesh import MeshParams, bottom_sizes, create_mesh
from femcell.fem.mesh_budget import (
    MEASURED_PEAKS,
    STATED_FACTOR,
    check_budget,
    estimate,
    memory_of,
    params_sizes,
    scene_sizes,
)
from femcell.physics.singular import RHO_MAX

# Parameter sets that exercise each refined set of the size field: plain, graded fast and
# slowly, a fine corner, the surface layer whole and as a band, the inlet vertex, extra bands.
CALIBRATION = [
    dict(Rout=20.0, h_surface=0.1, h_max=0.25),
    dict(Rout=3.0, h_surface=0.2, h_max=0.5),
    dict(Rout=20.0, h_surface=0.1, h_max=1.0, growth=3.0),
    dict(Rout=20.0, h_surface=0.1, h_max=0.25, growth=1.05),
    dict(Rout=20.0, h_surface=0.2, h_max=0.25, h_corner=1e-5),
    dict(Rout=10.0, h_surface=0.1, h_max=0.25, surface_layer=0.5, layer_band=(2.0, 6.0)),
    dict(Rout=10.0, h_surface=0.1, h_max=0.25, bottom_points=(0.05,), h_axis=0.05),
    dict(Rout=10.0, h_surface=0.1, h_max=0.2, h_rim=0.005, bands=((5.0, 6.0, 0.02),)),
]


@pytest.mark.parametrize("options", CALIBRATION, ids=lambda o: ",".join(map(str, o.values())))
def test_estimate_is_within_the_stated_factor_of_gmsh(options):
    params = MeshParams(**options)
    slab = create_mesh(params, MPI.COMM_SELF, cache_dir=None)
    cells = slab.mesh.topology.index_map(2).size_global
    edges = bottom_sizes(slab)[0].size
    est = estimate(params_sizes(params))
    assert 1 / STATED_FACTOR < est.cells / cells < STATED_FACTOR, (est.cells, cells)
    assert 1 / STATED_FACTOR < est.bottom_edges / edges < STATED_FACTOR, (est.bottom_edges, edges)
    assert est.film_nodes == 2 * est.bottom_edges + 1


def test_memory_model_meets_the_measured_peaks():
    """The constants reproduce the peaks they were fitted to within 25%, and the dense
    matrices dominate as the film grows (the 4th peak: few cells, many film nodes)."""
    for cells, nodes, peak in MEASURED_PEAKS:
        assert 0.8 < memory_of(cells, nodes) / peak < 1.25, (cells, nodes)
    assert memory_of(4224, 3693) > 3 * memory_of(4501, 939)


def test_scene_estimate_covers_the_mesh_the_run_builds():
    """The scene is checked before it knows its band: its estimate is the largest mesh any
    band can give, and close to the one the run builds."""
    assert mesh_budget.LAYER_THICKNESS == RHO_MAX
    assert mesh_budget._BAND_SLACK >= BAND_QUANTUM
    for name in bundled_scenes():
        scene = load_scene(name)
        band = band_for(scene, scene.bubble.Rinit) if front_band_width(scene) else None
        built = estimate(params_sizes(mesh_params(scene, band)))
        checked = estimate(scene_sizes(scene))
        assert built.cells <= checked.cells * 1.001 and checked.cells < 1.5 * built.cells, name
        assert built.bottom_edges == pytest.approx(checked.bottom_edges, rel=1e-9), name


def test_h_surface_1e_3_is_refused_naming_key_and_estimate(tmp_path, capsys, monkeypatch):
    """Used to: numerics.h_surface = 1e-3 sat in set-up for 13 minutes at 6 GB (ignoring
    SIGTERM); 1e-4 aborted inside gmsh with a C++ stack (exit 134)."""
    monkeypatch.setenv("FEMCELL_MEMORY_LIMIT", "16G")
    for value in ("1e-3", "1e-4"):
        out = tmp_path / value
        code = main(["run", "two-phase", "--set", f"numerics.h_surface={value}", "--out", str(out)])
        err = capsys.readouterr().err.strip()
        assert code == 2 and len(err.splitlines()) == 1 and not out.exists(), err
        assert f"numerics.h_surface = {float(value)!r}: the slab mesh would have ~" in err
        assert "film nodes, needing ~" in err and "16 GiB allowed (FEMCELL_MEMORY_LIMIT)" in err


def test_h_surface_1e_300_is_refused_by_its_range(capsys, tmp_path):
    """Used to: numerics.h_surface = 1e-300 ran a 3-node film and reported a normal "escaped"
    with p_b < 0 (a silent wrong answer)."""
    code = main(["run", "two-phase", "--set", "numerics.h_surface=1e-300", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and "numerics.h_surface = 1e-300: must be >= 0.0001" in err


def test_create_mesh_refuses_before_gmsh_is_called(monkeypatch):
    def no_gmsh(params):
        raise AssertionError("gmsh was called")

    monkeypatch.setenv("FEMCELL_MEMORY_LIMIT", "4G")
    monkeypatch.setattr(mesh_module, "build_gmsh_model", no_gmsh)
    params = MeshParams(Rout=400.0, h_surface=0.002, h_max=0.5)
    with pytest.raises(SceneError, match=r"^MeshParams\.h_surface = 0\.002: the slab mesh"):
        create_mesh(params, MPI.COMM_SELF, cache_dir=None)


def test_the_key_named_is_the_one_that_costs(monkeypatch):
    monkeypatch.setenv("FEMCELL_MEMORY_LIMIT", "2G")
    with pytest.raises(SceneError, match=r"^numerics\.h_rim = 1e-05: "):
        load_scene("two-phase", ["numerics.h_rim=1e-5"])  # 1e5 edges within 1 of the rim
    with pytest.raises(SceneError, match=r"^numerics\.h_surface = 0\.02: .* smaller cell\.Rout$"):
        load_scene("two-phase", ["cell.Rout=500", "numerics.h_surface=0.02"])


def test_the_limit_is_the_environment_s_or_the_machine_s(monkeypatch):
    sizes = scene_sizes(load_scene("two-phase"))
    need = estimate(sizes).bytes
    monkeypatch.setenv("FEMCELL_MEMORY_LIMIT", str(int(need * 1.01)))
    check_budget(sizes)
    monkeypatch.setenv("OMPI_COMM_WORLD_LOCAL_SIZE", "2")  # two ranks on this node: twice
    with pytest.raises(SceneError, match=r"x 2 ranks"):
        check_budget(sizes)
    monkeypatch.delenv("OMPI_COMM_WORLD_LOCAL_SIZE")
    monkeypatch.setenv("FEMCELL_MEMORY_LIMIT", "lots")
    with pytest.raises(SceneError, match=r"^FEMCELL_MEMORY_LIMIT = 'lots': must be a size"):
        check_budget(sizes)
    monkeypatch.delenv("FEMCELL_MEMORY_LIMIT")
    limit, source = mesh_budget.memory_limit()
    assert 0 < limit < float("inf") and "physical memory" in source
    assert mesh_budget.parse_bytes("1.5K") == 1536 and mesh_budget.parse_bytes("2e9") == 2e9


def test_estimates_never_raise():
    """Sizes at the edge of floats give an infinite estimate, not an exception."""
    tiny = mesh_budget.MeshSizes(500.0, 1e-300, 1.0 + 1e-15, 1.0, 1e-300, 5e-324, 1e-300)
    est = estimate(tiny)
    assert est.bytes == float("inf") or est.bytes > 1e30
