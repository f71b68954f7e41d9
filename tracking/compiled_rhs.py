"""The closed loop's right-hand side as compiled C, where a C compiler is at hand.

CVODES spends most of a closed-loop flight in the right-hand side: casadi's ``SX``
virtual machine evaluates its few hundred operations per plant in about 1.8 us, and a
flight of the schema's straight plan calls it some 3600 times.  The same function
generated as C by casadi's code generator and compiled (``cc -O2``) is evaluated
through ``casadi.external`` about four times faster; the three stacked flights of the
straight plan's verification took 14 ms against 33 ms.

The code generator writes the same operations in the same order, and the compiler is
told not to contract or reorder floating-point arithmetic (``-ffp-contract=off``, no
``-ffast-math``), so the compiled function gives the virtual machine's numbers: the
right-hand sides agree bit for bit (a test).  The compilation can run in the
background: a flight asks for the compiled function and gets ``None`` until it is
built, and flies on the virtual machine (CVODES) meanwhile.  Once it is built the
closed loop is flown by the compiled integrator (:mod:`tracking.flight_integrator`),
another integrator: a plan's closed-loop figures then differ from the earlier ones at
the integrators' accuracy (1e-7 m or better against a DOP853 reference; 2.6e-9 m
measured on a fully actuated plan), never more.

Compiled libraries are kept on disk, named by a hash of the generated source and the
compiler's flags, in ``AUVPLAN_RHS_CACHE_DIR`` (default ``~/.cache/auvplan/rhs``), so
that the processes of a service and later runs share them; ``AUVPLAN_COMPILE_RHS=0``
turns compilation off.  Without a compiler (``cc``, or ``CC``) nothing is compiled.
A compilation takes about a second of CPU, so a process compiles a set of plants only
once it has flown it ``COMPILE_AFTER`` times (a request with a one-off actuator set
never pays for a compiler), and one compilation at a time.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path

import casadi as ca

from models.dynamics import CASADI_BUILD_LOCK

log = logging.getLogger(__name__)

FLAGS = ("-O2", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math")
COMPILE_AFTER = 3  # flights of a set of plants before this process compiles it
_REMEMBERED = 4096  # sets of plants counted
_SOURCES_KEPT = 64
_NAMES = ("t", "x", "p", "u")

_lock = threading.Lock()
_settled = threading.Condition(_lock)  # a compilation ended (built or failed)
_sources: dict[object, tuple[str, str]] = {}  # the plants' key -> (C source, its hash)
_uses: dict[object, int] = {}  # the plants' key -> flights asked for
_one_compiler = threading.Lock()  # one compilation at a time in a process
_built: dict[str, Path] = {}  # source hash -> compiled library
_pending: set[str] = set()
_failed: set[str] = set()


def compiler() -> str | None:
    """The C compiler to use, or ``None`` (compilation off, or none installed)."""
    if os.environ.get("AUVPLAN_COMPILE_RHS", "1").strip().lower() in ("0", "false", "no"):
        return None
    return shutil.which(os.environ.get("CC", "cc"))


def cache_dir() -> Path:
    default = Path.home() / ".cache" / "auvplan" / "rhs"
    return Path(os.environ.get("AUVPLAN_RHS_CACHE_DIR", str(default)))


def _generate(dae: dict[str, ca.SX]) -> tuple[str, str]:
    """C source of ``dae`` (and of its Jacobian, which casadi's integrator asks an
    external function for when it is built, though CVODES's functional iteration never
    calls it) and its hash.  Called under :data:`CASADI_BUILD_LOCK`."""
    f = ca.Function("closed_loop_rhs", [dae[n] for n in _NAMES], [dae["ode"]], _NAMES, ["ode"])
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "closed_loop_rhs.c"
        generator = ca.CodeGenerator(path.name, {"with_header": False})
        generator.add(f)
        generator.add(f.jacobian())
        generator.generate(tmp + os.sep)
        source = path.read_text()
    digest = hashlib.sha256((source + " ".join(FLAGS) + ca.__version__).encode()).hexdigest()
    return source, digest[:32]


def _compile(source: str, digest: str, cc: str) -> None:
    target = cache_dir() / f"closed_loop_rhs_{digest}.so"
    try:
        with _one_compiler:
            if not target.exists():
                target.parent.mkdir(parents=True, exist_ok=True)
                with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
                    c_file = Path(tmp) / "closed_loop_rhs.c"
                    c_file.write_text(source)
                    built = Path(tmp) / target.name
                    subprocess.run(
                        [cc, *FLAGS, str(c_file), "-o", str(built), "-lm"],
                        check=True,
                        capture_output=True,
                        timeout=120,
                    )
                    os.replace(built, target)  # atomic: another process may race us
        with _lock:
            _built[digest] = target
    except (OSError, subprocess.SubprocessError) as error:
        log.warning("closed-loop right-hand side not compiled (%s); flying on casadi's VM", error)
        with _lock:
            _failed.add(digest)
    finally:
        with _settled:
            _pending.discard(digest)
            _settled.notify_all()


def compiled_library(
    key: object, dae: dict[str, ca.SX], *, wait: bool = False
) -> tuple[Path, str] | None:
    """The shared library of ``dae`` (whose numbers ``key`` names) and its hash, or
    ``None`` until it is compiled (in a thread, from the ``COMPILE_AFTER``-th call with
    ``key``, which first looks for the library on disk; ``wait``: now), when compiling
    failed, or without a compiler.  It exports casadi's C interface of the function
    ``closed_loop_rhs`` (inputs ``t, x, p, u``, output ``ode``) and of its Jacobian."""
    cc = compiler()
    if cc is None:
        return None
    with _lock:
        if len(_uses) > _REMEMBERED:  # one-off sets (fuzzed actuators): forget them
            _uses.clear()
        _uses[key] = uses = _uses.get(key, 0) + 1
        known = key in _sources
    if not (wait or known or uses >= COMPILE_AFTER):
        return None
    with CASADI_BUILD_LOCK:
        generated = _sources.get(key)
        if generated is None:
            generated = _sources[key] = _generate(dae)
            if len(_sources) > _SOURCES_KEPT:  # the oldest source (about 160 kB each)
                _sources.pop(next(iter(_sources)))
    source, digest = generated
    with _lock:
        library = _built.get(digest)
        if library is None and digest not in _failed:
            cached = cache_dir() / f"closed_loop_rhs_{digest}.so"
            if cached.exists():
                library = _built[digest] = cached
            elif digest not in _pending:
                _pending.add(digest)
                start = True
            else:
                start = False
        else:
            start = False
    if library is None:
        if start:
            if wait:
                _compile(source, digest, cc)
            else:
                threading.Thread(
                    target=_compile, args=(source, digest, cc), daemon=True, name="rhs-cc"
                ).start()
        if not wait:
            return None
        with _settled:  # compiled here, or by another thread that started first
            _settled.wait_for(lambda: digest not in _pending, timeout=180)
            library = _built.get(digest)
        if library is None:
            return None
    return library, digest


def forget_library(digest: str) -> None:
    """A library that does not load here (another machine's, a damaged file): not used
    again by this process."""
    with _lock:
        _failed.add(digest)
        _built.pop(digest, None)


def compiled_dae(key: object, dae: dict[str, ca.SX], *, wait: bool = False) -> ca.Function | None:
    """``dae`` as a casadi DAE function (``t, x, z, p, u -> ode, alg, quad, zero``) that
    calls the compiled library of :func:`compiled_library` (or ``None`` as it says).  A
    new function each call, so that no two integrators share one."""
    found = compiled_library(key, dae, wait=wait)
    if found is None:
        return None
    library, digest = found
    with CASADI_BUILD_LOCK:
        try:
            external = ca.external("closed_loop_rhs", str(library))
        except RuntimeError as error:  # not loadable here (another machine's library)
            log.warning("compiled right-hand side %s not loaded (%s)", library, error)
            forget_library(digest)
            return None
        sym = {n: ca.MX.sym(n, dae[n].shape[0]) for n in _NAMES}
        ode = external(*(sym[n] for n in _NAMES))
        empty = ca.MX(0, 1)
        inputs = {"z": empty, **sym}
        return ca.Function(
            "closed_loop_dae",
            [inputs[n] for n in ca.dyn_in()],
            [ode, empty, empty, empty],
            list(ca.dyn_in()),
            list(ca.dyn_out()),
        )
