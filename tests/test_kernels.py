"""The second stage's node functions (planner.optimisation.kernels): compiled once into the
disk cache, loaded from it by the next process, rebuilt when the cache file is truncated,
filled once when two processes ask at once; without a compiler the SX functions serve,
with the same numbers; their derivatives are those of the rows."""

from __future__ import annotations

import multiprocessing as mp
import shutil
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from planner.optimisation.kernels import Kernels, compiler, obtain

CC = compiler()
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler on this machine")


@pytest.fixture(scope="module")
def filled(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Kernels]:
    directory = tmp_path_factory.mktemp("kernels")
    return directory, obtain(directory, CC)


def _inputs(f: ca.Function, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [0.5 + 0.1 * rng.standard_normal(f.sparsity_in(i).shape) for i in range(f.n_in())]


@needs_cc
def test_compiled_once_then_loaded(filled: tuple[Path, Kernels]) -> None:
    directory, first = filled
    assert first.compiled and first.note.startswith("compiled into")
    again = obtain(directory, CC)
    assert again.compiled and again.note.startswith("compiled, loaded from")
    assert len(list(directory.glob("kernels-*.so"))) == 1


@needs_cc
def test_a_truncated_library_is_rebuilt(tmp_path: Path, filled: tuple[Path, Kernels]) -> None:
    directory, _ = filled
    shutil.copytree(directory, tmp_path / "c", dirs_exist_ok=True)
    (lib,) = (tmp_path / "c").glob("kernels-*.so")
    with lib.open("r+b") as f:
        f.truncate(lib.stat().st_size // 2)
    k = obtain(tmp_path / "c", CC)
    assert k.compiled and "payload does not match its manifest" in k.note
    assert obtain(tmp_path / "c", CC).note.startswith("compiled, loaded from")


@needs_cc
def test_a_library_of_another_casadi_is_rebuilt(
    tmp_path: Path, filled: tuple[Path, Kernels]
) -> None:
    import json

    directory, _ = filled
    shutil.copytree(directory, tmp_path / "c", dirs_exist_ok=True)
    (manifest,) = (tmp_path / "c").glob("kernels-*.so.json")
    data = json.loads(manifest.read_text())
    manifest.write_text(json.dumps({**data, "casadi": "3.0.0"}))
    k = obtain(tmp_path / "c", None)  # no compiler: not trusted, so interpreted
    assert not k.compiled and "casadi '3.0.0'" in k.note


def test_without_a_compiler_the_sx_functions_serve_with_the_same_numbers(
    tmp_path: Path, filled: tuple[Path, Kernels]
) -> None:
    interpreted = obtain(tmp_path, None)
    assert not interpreted.compiled and interpreted.note.startswith("interpreted: no C compiler")
    _, compiled = filled
    for a, b in zip(interpreted.blocks, compiled.blocks, strict=True):
        for fa, fb in ((a.rows, b.rows), (a.jac, b.jac), (a.grad, b.grad), (a.hess, b.hess)):
            args = _inputs(fa, 7)
            for oa, ob in zip(fa.call(args), fb.call(args), strict=True):
                np.testing.assert_array_equal(np.asarray(ca.DM(oa)), np.asarray(ca.DM(ob)))


def test_derivatives_are_those_of_the_rows(tmp_path: Path) -> None:
    k = obtain(tmp_path, None).block("limit")
    z = ca.MX.sym("z", k.rows.sparsity_in(0))
    p = ca.MX.sym("p", k.rows.sparsity_in(1))
    r = ca.MX.sym("r", k.rows.sparsity_in(2))
    lam = ca.MX.sym("lam", len(k.labels))
    rows, cost = k.rows(z, p, r)
    ref = ca.Function(
        "ref",
        [z, p, r, lam],
        [ca.jacobian(rows, z), ca.triu(ca.hessian(0.3 * cost + ca.dot(lam, rows), z)[0])],
    )
    args = _inputs(k.hess, 3)
    zv, pv, rv, lv = args[0], args[1], args[2], args[3]
    jac_ref, hess_ref = ref(zv, pv, rv, lv)
    np.testing.assert_allclose(
        np.asarray(ca.densify(k.jac(zv, pv, rv)[1])),
        np.asarray(ca.densify(jac_ref)),
        rtol=1e-9,
        atol=1e-9,
    )
    np.testing.assert_allclose(
        np.asarray(ca.densify(k.hess(zv, pv, rv, lv, 0.3))),
        np.asarray(ca.densify(hess_ref)),
        rtol=1e-9,
        atol=1e-6,
    )


def _obtain_in(directory: str, out: str) -> None:
    k = obtain(Path(directory), CC)
    Path(out).write_text(k.note)


@needs_cc
def test_two_processes_fill_one_cache_once(tmp_path: Path) -> None:
    ctx = mp.get_context("spawn")
    procs = [
        ctx.Process(target=_obtain_in, args=(str(tmp_path / "c"), str(tmp_path / f"{i}.txt")))
        for i in range(2)
    ]
    for p in procs:
        p.start()
    for p in procs:
        p.join()
        assert p.exitcode == 0
    notes = sorted((tmp_path / f"{i}.txt").read_text() for i in range(2))
    assert notes[0].startswith("compiled into"), notes
    assert notes[1].startswith("compiled, loaded from") and "filled by another process" in notes[1]
    assert len(list((tmp_path / "c").glob("kernels-*.so"))) == 1


@needs_cc
def test_a_filled_cache_serves_a_machine_without_a_compiler(filled: tuple[Path, Kernels]) -> None:
    # The Docker image: compiled at build time, then run with no compiler installed.
    directory, _ = filled
    k = obtain(directory, None)
    assert k.compiled and k.note.startswith("compiled, loaded from")


def test_a_machine_without_a_compiler_plans_the_same_bytes(tmp_path: Path) -> None:
    # The interpreted node functions compute what the compiled ones do, bit for bit: the
    # paper's case planned in a process without a compiler (an empty cache) is the golden
    # plan (tests/golden/plans.json, recorded with the compiled ones).
    import json
    import os
    import subprocess
    import sys

    code = (
        "import json\n"
        "from planner.optimisation.kernels import kernels\n"
        "from tests.golden.digests import cases, digest\n"
        "d = digest(cases()['paper'])\n"
        "print(json.dumps([kernels().compiled, d]))\n"
    )
    env = {**os.environ, "STEPOVER_COMPILER": "none", "STEPOVER_CACHE_DIR": str(tmp_path)}
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, cwd=root, capture_output=True, text=True, check=True
    )
    compiled, digest = json.loads(out.stdout.strip().splitlines()[-1])
    stored = json.loads((root / "tests" / "golden" / "plans.json").read_text())
    assert not compiled and digest == stored["paper"]
