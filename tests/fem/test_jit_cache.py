"""The form compiler's cache: a slow compile in another process is waited for, and a claim a
dead compile left behind does not block every later run (femcell.fem.jit_cache)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from femcell.fem.jit_cache import JIT_WAIT_S, STALE_AFTER_S, set_aside_stale_claims

ROOT = Path(__file__).resolve().parents[2]

# One small form compiled through femcell (compat.compile_form), in the cache under
# $XDG_CACHE_HOME; SLOW_COMPILE makes this process's compile of the form (after it has claimed
# it) take that many seconds longer.
COMPILE = """
import os, sys, time
if os.environ.get("SLOW_COMPILE"):
    import ffcx.codegeneration.jit as jit
    compile_objects = jit._compile_objects
    def slow(decl, objects, names, module_name, *args, **kwargs):
        if module_name.startswith("libffcx_forms_"):  # the form's, not its element's
            time.sleep(float(os.environ["SLOW_COMPILE"]))
        return compile_objects(decl, objects, names, module_name, *args, **kwargs)
    jit._compile_objects = slow
import dolfinx, ufl
from mpi4py import MPI
from femcell.fem import compat
mesh = dolfinx.mesh.create_unit_square(MPI.COMM_SELF, 2, 2)
V = compat.lagrange_space(mesh, 1)
u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
compat.compile_form((3.25 * u * v + ufl.inner(ufl.grad(u), ufl.grad(v))) * ufl.dx)
print("compiled", flush=True)
"""


def compile_in(cache: Path, slow: float = 0.0) -> subprocess.Popen:
    env = {**os.environ, "XDG_CACHE_HOME": str(cache), "PYTHONPATH": str(ROOT)}
    if slow:
        env["SLOW_COMPILE"] = str(slow)
    return subprocess.Popen([sys.executable, "-c", COMPILE], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip


def finished(proc: subprocess.Popen) -> tuple[int, str]:
    out, err = proc.communicate(timeout=600)
    return proc.returncode, out + err


def test_only_old_unfinished_claims_are_set_aside(tmp_path):
    old = time.time() - STALE_AFTER_S - 60
    for name, marked, age in (("dead", False, old), ("done", True, old), ("busy", False, None)):
        claim = tmp_path / f"libffcx_forms_{name}.c"
        claim.write_text("")
        if marked:
            claim.with_suffix(".c.cached").write_text("")
        if age is not None:
            os.utime(claim, (age, age))
    moved = set_aside_stale_claims(tmp_path)
    assert [p.name for p in moved] == ["libffcx_forms_dead.c"]
    assert (tmp_path / "libffcx_forms_dead.c.stale").exists()
    assert (tmp_path / "libffcx_forms_done.c").exists() and (
        tmp_path / "libffcx_forms_busy.c"
    ).exists()
    assert set_aside_stale_claims(tmp_path / "missing") == []


def test_a_claim_a_killed_compile_left_does_not_block_the_next_run(tmp_path):
    """Used to: "JIT compilation timed out" in every later run until the cache was cleaned."""
    first = compile_in(tmp_path, slow=120.0)  # killed in the middle of its compile
    deadline = time.monotonic() + 120
    while not list((tmp_path / "fenics").glob("libffcx_forms_*.c")):
        assert time.monotonic() < deadline and first.poll() is None, finished(first)
        time.sleep(0.2)
    first.kill()
    first.wait()
    claims = list((tmp_path / "fenics").glob("libffcx_forms_*.c"))
    assert claims and not list((tmp_path / "fenics").glob("libffcx_forms_*.c.cached"))
    past = time.time() - STALE_AFTER_S - 60
    for claim in claims:  # as if it had been killed a while ago
        os.utime(claim, (past, past))
    code, output = finished(compile_in(tmp_path))
    assert code == 0 and "compiled" in output, output


def test_a_compile_slower_than_ffcx_default_wait_is_waited_for(tmp_path):
    """Two processes compile one form; the first takes 15 s (FFCx waits 10 s by default):
    the second waits for it and reads its module."""
    assert JIT_WAIT_S > 15
    first = compile_in(tmp_path, slow=15.0)
    deadline = time.monotonic() + 120
    while not list((tmp_path / "fenics").glob("libffcx_forms_*.c")):
        assert time.monotonic() < deadline and first.poll() is None, finished(first)
        time.sleep(0.2)
    second = compile_in(tmp_path)
    for proc in (first, second):
        code, output = finished(proc)
        assert code == 0 and "compiled" in output, output
    assert len(list((tmp_path / "fenics").glob("libffcx_forms_*.c.cached"))) == 1  # once
