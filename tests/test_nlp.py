"""The second stage's NLP (planner.optimisation.nlp): assembled from the node functions'
own derivatives, its gradient, Jacobian and Hessian of the Lagrangian are CasADi's
derivatives of the same NLP; one formulation per phase structure serves every robot
(HRP-2, Talos, a URDF robot), and each of their plans passes every check."""

from __future__ import annotations

from importlib import resources

import casadi as ca
import numpy as np
import pytest
from conftest import PAPER_REQUEST
from plans import BIPED_LEGS

import planner
import planner.api as api
from planner.chain.delta import check_feasibility
from planner.chain.footholds import gait_for
from planner.optimisation.grid import ExecOptions
from planner.optimisation.kernels import obtain
from planner.optimisation.nlp import build, formulation_for
from planner.optimisation.window import WindowOptions, canonical, window_for

BIPED = resources.files("planner").joinpath("data/biped.urdf").read_text()
LEGS = BIPED_LEGS


def _problem_gait(robot: str = "hrp2"):
    problem = api._problem(api.parse_request({**PAPER_REQUEST, "robot": robot}))
    return problem, gait_for(problem, check_feasibility(problem))


def _point(form, robot, seed: int = 0):
    rng = np.random.default_rng(seed)
    n_y = 9 * form.used.size
    y = np.array([0.0, 0.62, 0.0, -0.05, 0.105, 0.0, 0.05, 0.105, 0.0])
    r = form.numbers(robot)
    p = np.concatenate(
        [
            np.tile(y, form.used.size) + 0.01 * rng.standard_normal(n_y),
            0.1 * rng.standard_normal(form.n_p - n_y - r.size),
            r,
        ]
    )
    return 0.01 * rng.standard_normal(form.n_x), p, rng.standard_normal(form.n_g)


def _rel(a: ca.DM, b: ca.DM) -> float:
    return float(ca.mmax(ca.fabs(a - b))) / max(1.0, float(ca.mmax(ca.fabs(b))))


def test_derivatives_are_casadis_own_of_the_nlp(tmp_path) -> None:
    # The reference: CasADi's own derivatives of the same NLP, written with the node
    # functions as SX (differentiable; the compiled ones have no derivatives of their own),
    # whose derivative functions give the compiled ones' numbers bit for bit.
    problem, gait = _problem_gait()
    window = canonical(window_for(gait, WindowOptions()), WindowOptions())
    sx = build(window, 0.005, ExecOptions(), obtain(tmp_path, None))
    form, _ = formulation_for(gait, 0.005, ExecOptions())
    x, p, lam = _point(form, problem.robot)
    X, P, f, g = (sx.nlp[k] for k in ("x", "p", "f", "g"))
    for name in ("jac_g", "grad_f"):
        for a, b in zip(sx.warm_options[name](x, p), form.warm_options[name](x, p), strict=True):
            assert a.sparsity() == b.sparsity() and _rel(a, b) == 0.0, name
    mine = form.warm_options["hess_lag"](x, p, 0.7, lam)
    assert _rel(mine, sx.warm_options["hess_lag"](x, p, 0.7, lam)) == 0.0
    jac = form.warm_options["jac_g"](x, p)[1]
    ref = ca.Function("j", [X, P], [ca.jacobian(g, X)])(x, p)
    assert jac.sparsity() == ref.sparsity()
    assert _rel(jac, ref) < 1e-12
    grad = form.warm_options["grad_f"](x, p)[1]
    assert _rel(grad, ca.Function("g", [X, P], [ca.gradient(f, X)])(x, p)) < 1e-12
    lf, lg = ca.MX.sym("lf"), ca.MX.sym("lg", form.n_g)
    hess_ref = ca.Function("h", [X, P, lf, lg], [ca.triu(ca.hessian(lf * f + ca.dot(lg, g), X)[0])])
    assert _rel(mine, hess_ref(x, p, 0.7, lam)) < 1e-12


def test_the_bounds_follow_the_robot() -> None:
    form, _ = formulation_for(_problem_gait()[1], 0.005, ExecOptions())
    from planner.robot.builtin import get_builtin

    lo_h, hi_h = form.bounds(get_builtin("hrp2"))
    lo_t, hi_t = form.bounds(get_builtin("talos"))
    assert lo_h.shape == lo_t.shape == (form.n_g,)
    rows = form.rows("limit")
    assert (lo_h[rows] != lo_t[rows]).any() and (hi_h[rows] != hi_t[rows]).any()
    assert (lo_h[form.rows("clearance")] == lo_t[form.rows("clearance")]).all()


@pytest.mark.parametrize("robot", ["hrp2", "talos", "biped"])
def test_one_formulation_serves_every_robot(robot: str) -> None:
    request = {**PAPER_REQUEST, "obstacle": {"height": 0.02, "width": 0.20, "distance": 1.0}}
    request["robot"] = {"urdf": BIPED, "legs": LEGS} if robot == "biped" else robot
    form, built = formulation_for(*_gait_of(request), 0.005, ExecOptions())
    hrp2, _ = formulation_for(*_gait_of({**request, "robot": "hrp2"}), 0.005, ExecOptions())
    assert form is hrp2 and not built  # the same built NLP, whichever robot asks
    doc = planner.plan(request).document()  # returned: it passed every check (verify)
    assert doc["diagnostics"]["stage"] == "optimised", doc["second_stage"]
    assert doc["second_stage"]["build_time"] == 0.0


def _gait_of(request: dict) -> tuple:
    problem = api._problem(api.parse_request(request))
    return (gait_for(problem, check_feasibility(problem)),)
