"""The form compiler's cache: a slow compile in another process is waited for, and a claim a
dead compile left behind does not block every later run (femcell.fem.jit_cache)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from femcell.fem.jit_cache import (
    JIT_WAIT_S,
    POLL_S,
    STALE_AFTER_S,
    set_aside_if_orphaned,
    set_aside_stale_claims,
)

ROOT = Path(__file__).resolve().parents[2]

# One small form compiled through femcell (compat.compile_form), in the cache under
# $XDG_CACHE_HOME; SLOW_COMPILE makes this process's compile of the form (after it has claimed
# it) take that many seconds longer.
COMPILE = """
import os, sys, time
if os.environ.get("INTERRUPT_COMPILE"):  # Ctrl-C in this process's first compile of the form
    import ffcx.codegeneration.jit as jit
    compile_objects = jit._compile_objects
    def interrupted(decl, objects, names, module_name, *args, **kwargs):
        if module_name.startswith("libffcx_forms_"):
            jit._compile_objects = compile_objects
            raise KeyboardInterrupt
        return compile_objects(decl, objects, names, module_name, *args, **kwargs)
    jit._compile_objects = interrupted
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
form = (3.25 * u * v + ufl.inner(ufl.grad(u), ufl.grad(v))) * ufl.dx
try:
    compat.compile_form(form)
except KeyboardInterrupt:
    print("interrupted", flush=True)
    compat.compile_form(form)  # again, in the same process (a notebook cell run again)
print("compiled", flush=True)
"""


def compile_in(cache: Path, slow: float = 0.0, interrupt: bool = False) -> subprocess.Popen:
    env = {**os.environ, "XDG_CACHE_HOME": str(cache), "PYTHONPATH": str(ROOT)}
    if slow:
        env["SLOW_COMPILE"] = str(slow)
    if interrupt:
        env["INTERRUPT_COMPILE"] = "1"
    return subprocess.Popen([sys.executable, "-c", COMPILE], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip


def finished(proc: subprocess.Popen, timeout: float = 600) -> tuple[int, str]:
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out + err


def claims_in(cache: Path, kind: str = "forms") -> list[Path]:
    """The unfinished claims (``.c`` without ``.c.cached``) in the compiler's cache."""
    folder = cache / "fenics"
    return [
        c for c in folder.glob(f"libffcx_{kind}_*.c") if not c.with_suffix(".c.cached").exists()
    ]


def wait_for_claim(cache: Path, proc: subprocess.Popen, kind: str = "forms") -> None:
    deadline = time.monotonic() + 120
    while not claims_in(cache, kind):
        assert time.monotonic() < deadline and proc.poll() is None, finished(proc)
        time.sleep(0.05)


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


def owned_claim(folder: Path, pid: int) -> Path:
    claim = folder / "libffcx_forms_x.c"
    claim.write_text("")
    claim.with_suffix(".c.owner").write_text(f"{socket.gethostname()} {pid}\n")
    return claim


def test_a_claim_is_set_aside_only_when_its_owner_has_ended(tmp_path):
    sleeper = subprocess.Popen(["sleep", "30"])
    claim = owned_claim(tmp_path, sleeper.pid)
    assert not set_aside_if_orphaned(claim) and claim.exists()  # it runs
    sleeper.kill()  # not waited for: a zombie has ended too (SIGKILL takes a moment to land)
    deadline = time.monotonic() + 10
    while not set_aside_if_orphaned(claim):
        assert time.monotonic() < deadline and claim.exists()
        time.sleep(0.05)
    sleeper.wait()
    assert claim.with_suffix(".c.stale").exists() and not claim.exists()
    assert not claim.with_suffix(".c.owner").exists()
    compiler = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)", claim.name])
    other = owned_claim(tmp_path, sleeper.pid)  # the owner has ended, its compiler has not
    assert not set_aside_if_orphaned(other) and other.exists()
    compiler.kill()
    compiler.wait()
    assert set_aside_if_orphaned(other)
    other = owned_claim(tmp_path, sleeper.pid)  # another host's pid is not judged
    other.with_suffix(".c.owner").write_text(f"not-{socket.gethostname()} {sleeper.pid}\n")
    assert not set_aside_if_orphaned(other) and other.exists()


def test_a_compile_killed_while_another_process_waits_for_it_is_taken_over(tmp_path):
    """The waiting process used to wait JIT_WAIT_S (300 s) and fail; it takes the claim over
    within a poll once its owner is gone (kill -9: nothing of the owner's ran)."""
    first = compile_in(tmp_path, slow=120.0)
    wait_for_claim(tmp_path, first)
    second = compile_in(tmp_path)
    time.sleep(2.0)  # the second one is waiting for the first one's claim now
    started = time.monotonic()
    first.kill()
    first.wait()
    code, output = finished(second, timeout=120)
    assert code == 0 and "compiled" in output, output
    assert time.monotonic() - started < POLL_S + 60
    assert list((tmp_path / "fenics").glob("libffcx_forms_*.c.stale"))


def test_a_run_stopped_in_its_first_compile_leaves_no_claim(tmp_path):
    """SIGTERM while the first run of a cold cache compiles: the next run used to wait
    JIT_WAIT_S for the claim and fail ("JIT compilation timed out")."""
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path), "PYTHONPATH": str(ROOT)}
    args = [sys.executable, "-m", "femcell", "run", "two-phase", "--quiet", "--set",
            "numerics.h_surface=0.2", "--set", "stopping.t_end=0.002"]  # fmt: skip
    first = subprocess.Popen([*args, "--out", str(tmp_path / "a")], env=env, text=True,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    wait_for_claim(tmp_path, first, kind="*")
    first.send_signal(signal.SIGTERM)
    code, output = finished(first, timeout=60)
    assert code == 128 + signal.SIGTERM and "Traceback" not in output, output
    assert claims_in(tmp_path, "*") == []
    assert not list((tmp_path / "fenics").glob("*.c.owner"))
    second = subprocess.run([*args, "--out", str(tmp_path / "b")], env=env, text=True,
                            capture_output=True, timeout=120)  # fmt: skip
    assert second.returncode == 0, second.stderr


def test_an_interrupted_compile_is_handed_back_at_once(tmp_path):
    """Ctrl-C in a compile (FFCx cleans up after an Exception only): the same process compiles
    the form again at once instead of waiting JIT_WAIT_S for its own claim."""
    started = time.monotonic()
    proc = compile_in(tmp_path, interrupt=True)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0 and out.split() == ["interrupted", "compiled"], out + err
    assert time.monotonic() - started < 60
    assert list((tmp_path / "fenics").glob("libffcx_forms_*.c.failed"))


KILL_FAMILY = """
import subprocess, sys, time
from pathlib import Path
from femcell.fem import jit_cache
NAP = "import time; time.sleep(60)"
# a compiler driver naming the module, with a child (cc1, as) naming it too
compiler = subprocess.Popen([sys.executable, "-c",
    "import subprocess, sys; subprocess.Popen([sys.executable, '-c', sys.argv[1],"
    " 'libffcx_forms_x.o']); exec(sys.argv[1])", NAP, "libffcx_forms_x.c"])
other = subprocess.Popen([sys.executable, "-c", NAP])  # this process's own, unrelated child
time.sleep(1.0)
family = [p for p, (parent, _) in jit_cache._processes().items() if parent == compiler.pid]
jit_cache._kill_compilers([Path("/cache/libffcx_forms_x.c")])
compiler.wait()
def alive(pid):  # running, not a zombie waiting for init to reap it
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False
deadline = time.monotonic() + 10
while any(alive(p) for p in family) and time.monotonic() < deadline:
    time.sleep(0.05)
print(compiler.returncode, len(family), [p for p in family if alive(p)], other.poll())
other.kill()
"""


def test_the_hand_back_ends_the_compiler_and_its_children_only():
    """The compiler of an unfinished claim and its children are killed; the process's other
    children (a notebook kernel's own) are not."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", KILL_FAMILY], env=env, capture_output=True,
                          text=True, timeout=60)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == [str(-signal.SIGKILL), "1", "[]", "None"], done.stdout
