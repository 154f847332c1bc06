"""The node functions of the executable-motion problem and their derivatives, compiled once.

Not a block of the paper: issue 26 ("start in seconds"). The second stage's NLP
(:mod:`planner.optimisation.nlp`) is the node blocks of :mod:`planner.optimisation.rows`
mapped over their nodes. Here, per block, four functions of one node:

- ``rows``: (z, p, r) -> rows, cost (the block itself);
- ``jac``: (z, p, r) -> rows, ∂rows/∂z (sparse);
- ``grad``: (z, p, r) -> cost, ∂cost/∂z (only the limit block has a cost: ``has_cost``);
- ``hess``: (z, p, r, λ, σ) -> the upper triangle of ∂²(σ cost + λ · rows)/∂z².

They are small (the limit node's Hessian: 19 k instructions, 378 nonzeros) and the same
for every robot, phase structure and request (all of those are inputs). Built as SX in
0.3 s, generated as C (0.1 s, 0.66 MB of source) and compiled by the machine's C compiler
into one shared library (5-7 s with ``-O1`` on 2 cores), they evaluate about ten times
faster than CasADi's SX virtual machine (the Hessian over 700 limit nodes: 6 ms against
60 ms). The library goes into the disk cache (:mod:`planner.cache`), keyed
by the package and CasADi versions and the digest of the modules it is generated from
(:func:`recipe`), and is loaded from there by every later process (milliseconds).

Without a C compiler (``STEPOVER_COMPILER=none``, or none on the PATH) the SX functions
are used as they are: everything works, each Ipopt iteration is slower, and
:attr:`Kernels.note` says so (the service logs it and shows it in ``/readyz``).
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import casadi as ca

from planner.cache import Entry, cache_dir, locked
from planner.optimisation import rows
from planner.optimisation.rows import clearance_block, floor_block, limit_block

log = logging.getLogger(__name__)
COMPILER_ENV = "STEPOVER_COMPILER"
# -O1: the library compiles in 5 s instead of 7 at -O2, and evaluates as fast (measured
# on the limit node's Hessian mapped over 700 nodes).
FLAGS = ("-shared", "-fPIC", "-O1")
BLOCKS = (("limit", limit_block), ("clearance", clearance_block), ("floor", floor_block))
DERIVED = ("jac", "grad", "hess")  # each block's derivative functions: <block>_<what>


@dataclass(frozen=True)
class Kernel:
    """One row block's node functions (see the module docstring)."""

    name: str
    labels: tuple[str, ...]
    rows: ca.Function
    jac: ca.Function
    grad: ca.Function
    hess: ca.Function
    has_cost: bool  # False: the block's cost is 0 (its rows are constraints only)


@dataclass(frozen=True)
class Kernels:
    """Every block's node functions, and how this process got them."""

    blocks: tuple[Kernel, ...]
    compiled: bool  # False: CasADi's SX virtual machine (no C compiler)
    note: str  # for the log and /readyz
    seconds: float  # s, to get them (build, and load or compile)

    def block(self, name: str) -> Kernel:
        return next(k for k in self.blocks if k.name == name)


def symbolic() -> tuple[Kernel, ...]:
    """The node functions as SX (0.3 s)."""
    out = []
    for name, make in BLOCKS:
        fun, labels = make()
        z, p, r = (ca.SX.sym(n, fun.sparsity_in(i)) for i, n in enumerate(("z", "p", "r")))
        rows, cost = fun(z, p, r)
        lam, sigma = ca.SX.sym("lam", rows.shape[0]), ca.SX.sym("sigma")
        lagrangian = sigma * cost + ca.dot(lam, rows)
        hess = ca.triu(ca.hessian(lagrangian, z)[0])
        cse = {"cse": True}
        out.append(
            Kernel(
                name,
                tuple(labels),
                fun,
                ca.Function(f"{name}_jac", [z, p, r], [rows, ca.jacobian(rows, z)], cse),
                ca.Function(f"{name}_grad", [z, p, r], [cost, ca.gradient(cost, z)], cse),
                ca.Function(f"{name}_hess", [z, p, r, lam, sigma], [hess], cse),
                not ca.SX(cost).is_zero(),
            )
        )
    return tuple(out)


def compiler() -> str | None:
    """The C compiler to use: ``STEPOVER_COMPILER`` ("none": none), else cc, gcc or clang."""
    given = os.environ.get(COMPILER_ENV)
    if given:
        return None if given.lower() == "none" else shutil.which(given)
    return next((c for c in map(shutil.which, ("cc", "gcc", "clang")) if c), None)


def c_source(blocks: tuple[Kernel, ...], directory: Path) -> Path:
    """Every node function as one C file in ``directory`` (CasADi's code generation)."""
    gen = ca.CodeGenerator("stepover_kernels.c", {"with_header": False})
    for k in blocks:
        for f in (k.rows, k.jac, k.grad, k.hess):
            gen.add(f)
    gen.generate(str(directory) + os.sep)
    return directory / "stepover_kernels.c"


def load(library: Path) -> tuple[Kernel, ...]:
    """The node functions, evaluated by the compiled ``library`` (their names, labels and
    whether they have a cost from the rows, 0.04 s: no derivatives are built)."""
    lib = ca.Importer(str(library), "dll")
    out = []
    for name, make in BLOCKS:
        fun, labels = make()
        syms = [ca.SX.sym("a", fun.sparsity_in(i)) for i in range(fun.n_in())]
        has_cost = not ca.SX(fun(*syms)[1]).is_zero()
        f, j, g, h = (ca.external(n, lib) for n in (fun.name(), *(f"{name}_{d}" for d in DERIVED)))
        out.append(Kernel(name, tuple(labels), f, j, g, h, has_cost))
    return tuple(out)


def recipe() -> str:
    """The digest of what the compiled library is made from: the modules the node
    functions are written with (their rows, and the robot's kinematics, multibody ZMP and
    inverse dynamics they call) and the compiler flags; the cache entry also names the
    package and CasADi versions. Read from the files, not from the generated C: a process
    that finds its entry builds nothing (0.25 s saved at every start)."""
    import planner.robot.dynamics
    import planner.robot.kinematics
    import planner.robot.model
    import planner.robot.multibody

    h = hashlib.sha256(" ".join(FLAGS).encode())
    for mod in (planner.robot.model, planner.robot.kinematics, planner.robot.multibody):
        h.update(Path(str(mod.__file__)).read_bytes())
    for path in (planner.robot.dynamics.__file__, rows.__file__, __file__):
        h.update(Path(str(path)).read_bytes())
    return h.hexdigest()


def entry_for(directory: Path) -> Entry:
    """The cache entry of this package's node functions in ``directory`` (its name is
    that of the lock a filling process holds)."""
    digest = recipe()
    return Entry(directory / f"kernels-{digest[:16]}.so", digest)


def _compile(cc: str, source: Path, directory: Path) -> Path:
    fd, out = tempfile.mkstemp(dir=directory, prefix=".kernels.", suffix=".so.tmp")
    os.close(fd)
    try:
        subprocess.run([cc, *FLAGS, "-o", out, str(source)], check=True, capture_output=True)
    except BaseException:
        os.unlink(out)
        raise
    return Path(out)


def _fill(entry: Entry, cc: str, source: Path) -> str:
    """Compile into the cache entry (under its lock; another process may have filled it
    meanwhile); the note says how."""
    directory = entry.payload.parent
    with locked(directory, entry.payload.name):
        why = entry.why_not()
        if why is None:
            return f"compiled, loaded from {entry.payload} (filled by another process)"
        t0 = time.perf_counter()
        entry.commit(_compile(cc, source, directory), {"compiler": cc})
        took = time.perf_counter() - t0
        return f"compiled into {entry.payload} in {took:.1f} s (the cache entry was {why})"


def obtain(directory: Path, cc: str | None) -> Kernels:
    """The node functions: compiled, from the cache in ``directory`` (filled first when
    its entry is missing, stale or corrupt and a compiler is at hand), or else the SX ones.
    A valid entry is used whether or not this machine has a compiler (a Docker image
    ships the library its build compiled)."""
    t0 = time.perf_counter()
    entry = entry_for(directory)
    why = entry.why_not()
    if why is None:
        note = f"compiled, loaded from {entry.payload}"
    elif cc is None:
        note = f"interpreted: no C compiler (STEPOVER_COMPILER) and the cache entry was {why}"
    else:
        with tempfile.TemporaryDirectory() as tmp:
            try:
                note = _fill(entry, cc, c_source(symbolic(), Path(tmp)))
            except (OSError, subprocess.CalledProcessError) as exc:
                err = getattr(exc, "stderr", b"") or b""
                note = f"interpreted: compiling into {directory} failed ({exc} {err[:200]!r})"
    compiled = note.startswith("compiled")
    blocks = load(entry.payload) if compiled else symbolic()
    if compiled:
        log.info("second-stage node functions %s", note)
    else:
        log.warning("second-stage node functions %s; each iteration is slower", note)
    return Kernels(blocks, compiled, note, time.perf_counter() - t0)


@lru_cache(maxsize=4)
def _kernels(directory: Path, cc: str | None) -> Kernels:
    return obtain(directory, cc)


def kernels() -> Kernels:
    """This process's node functions (obtained once per cache directory and compiler)."""
    return _kernels(cache_dir(), compiler())
