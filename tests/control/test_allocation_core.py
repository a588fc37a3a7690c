"""The core's taut-cable QP (C++, Goldfarb-Idnani) against quadprog on the same problems.

`ConstrainedAllocation` solves in the core by default (`softservo._fem.allocate_taut`) and
hands what the core cannot solve to quadprog; ``solver="quadprog"`` sets the QP up with NumPy
and solves it there. On random problems (finite and infinite bounds, with and without the
tension rows, one to three effector rows) both give the same increment, the same active rows
and the same verdict on infeasible ones.
"""

from __future__ import annotations

import numpy as np
import pytest

from softservo import _fem
from softservo.control import (
    ActuatorLimits,
    ActuatorLoadState,
    ConstrainedAllocation,
    InfeasibleAllocationError,
)
from softservo.control import allocation as allocation_module

SOLVED, INFEASIBLE = 0, 1


def _problem(seed: int, taut: bool):
    rng = np.random.default_rng(seed)
    n, n_e = int(rng.integers(2, 9)), int(rng.integers(1, 4))
    jac = rng.normal(size=(n_e, n)) * 0.3
    a = rng.normal(size=(n, n))
    waa = (a @ a.T + 0.5 * np.eye(n)) * 1e-3  # m/N, symmetric positive definite
    state = ActuatorLoadState(rng.uniform(0.0, 0.02, n), rng.uniform(-0.5, 2.0, n), waa)
    lower = np.where(rng.random(n) < 0.3, -np.inf, 0.0)
    upper = np.where(rng.random(n) < 0.3, np.inf, 0.02)
    limits = ActuatorLimits(
        lower=lower, upper=upper, rate=float(rng.uniform(5e-5, 5e-3)),
        min_tension=0.1 if taut else None,
    )  # fmt: skip
    return jac, rng.normal(size=n_e) * 1e-4, state, limits


def _solve(solver: str, jac, request, state, limits):
    try:
        return ConstrainedAllocation(limits, solver=solver).allocate(jac, request, state)
    except InfeasibleAllocationError as exc:
        return exc


@pytest.mark.parametrize("taut", [True, False])
def test_core_and_quadprog_agree_on_random_problems(taut):
    solved = infeasible = 0
    for seed in range(300):
        problem = _problem(seed, taut)
        core, theirs = _solve("core", *problem), _solve("quadprog", *problem)
        assert type(core) is type(theirs), f"seed {seed}: {core!r} vs {theirs!r}"
        if isinstance(core, Exception):
            infeasible += 1
            continue
        solved += 1
        scale = max(np.abs(theirs.increment).max(), 1e-12)
        np.testing.assert_allclose(core.increment, theirs.increment, rtol=0, atol=1e-8 * scale)
        assert set(core.active) == set(theirs.active), f"seed {seed}"
        assert core.residual == pytest.approx(theirs.residual, rel=1e-6, abs=1e-15)
        if taut:
            np.testing.assert_allclose(core.predicted_tension, theirs.predicted_tension, atol=1e-8)
            assert (core.predicted_tension >= 0.1 - 1e-8).all()
    assert solved >= 50 and (infeasible >= 20 or not taut)  # both kinds were exercised


def test_the_core_reports_infeasible_and_the_class_names_the_cable():
    n = 3
    jac, waa = np.eye(n), np.eye(n) * 1e-2
    lo, hi = np.full(n, -1e-6), np.full(n, 1e-6)
    slack = np.array([0.0, 0.0, -5.0])  # cable 2 needs +5 N: 0.05 m, beyond the rate
    status, increment, _, _, _ = _fem.allocate_taut(
        jac, np.zeros(n), lo, hi, slack, waa, 0.0, 1e-6, 1e-6
    )
    assert status == INFEASIBLE and increment is None
    limits = ActuatorLimits(lower=-np.inf, rate=1e-6, min_tension=0.0)
    with pytest.raises(InfeasibleAllocationError, match=r"cable 2 cannot be kept taut"):
        ConstrainedAllocation(limits).allocate(jac, np.zeros(n), ActuatorLoadState(
            np.zeros(n), slack, waa
        ))  # fmt: skip


def test_a_problem_the_core_does_not_solve_goes_to_quadprog(monkeypatch):
    jac, request, state, limits = _problem(3, taut=True)
    expected = ConstrainedAllocation(limits, solver="quadprog").allocate(jac, request, state)
    calls = []

    def iteration_limit(*args):
        calls.append(args)
        return 2, None, np.zeros(0, dtype=np.int32), None, 0.0

    monkeypatch.setattr(allocation_module._fem, "allocate_taut", iteration_limit)
    got = ConstrainedAllocation(limits).allocate(jac, request, state)
    assert calls and np.array_equal(got.increment, expected.increment)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"request": np.zeros(2)}, "request must be a vector of length 3"),
        ({"lo": np.full(4, np.nan)}, "must not be NaN"),
        ({"lo": np.full(4, 2.0)}, "lo <= hi"),
        ({"compliance": np.zeros((4, 4))}, "Waa.*singular"),
        ({"tension": np.full(4, np.inf)}, "must be finite"),
        ({"compliance": np.eye(3)}, "actuator compliance must have shape"),
    ],
)
def test_bad_input_to_the_core_is_a_value_error_naming_it(change, match):
    args = {
        "jacobian": np.ones((3, 4)), "request": np.zeros(3), "lo": -np.ones(4),
        "hi": np.ones(4), "tension": np.ones(4), "compliance": np.eye(4),
    }  # fmt: skip
    args.update(change)
    with pytest.raises(ValueError, match=match):
        _fem.allocate_taut(**args)


def test_an_unknown_solver_is_refused():
    with pytest.raises(ValueError, match="solver must be one of core, quadprog"):
        ConstrainedAllocation(solver="osqp")


def test_without_rows_the_core_gives_the_regularised_least_squares():
    jac = np.array([[1.0, 2.0, 0.5]])
    v = np.array([3e-4])
    status, dx, active, predicted, residual = _fem.allocate_taut(
        jac, v, np.full(3, -np.inf), np.full(3, np.inf)
    )
    g = jac.T @ jac + 1e-6 * float((jac @ jac.T)[0, 0]) * np.eye(3)
    assert status == SOLVED and len(active) == 0 and predicted is None
    np.testing.assert_allclose(dx, np.linalg.solve(g, jac.T @ v), rtol=1e-8)
    assert residual == pytest.approx(float(np.abs(jac @ dx - v)[0]))


@pytest.mark.parametrize("jacobian_scale", [0.0, 1e-6, 1e-8])
def test_a_nearly_zero_jacobian_still_keeps_every_cable_taut(jacobian_scale):
    for seed in range(40):
        jac, request, state, limits = _problem(seed, taut=True)
        jac = jac * jacobian_scale
        core, theirs = (
            _solve("core", jac, request, state, limits),
            _solve("quadprog", jac, request, state, limits),
        )
        assert type(core) is type(theirs), f"seed {seed}"
        if isinstance(core, Exception):
            continue
        assert (core.predicted_tension >= 0.1 - 1e-8).all(), f"seed {seed}"
        scale = max(np.abs(theirs.increment).max(), 1e-12)
        np.testing.assert_allclose(core.increment, theirs.increment, atol=1e-6 * scale)


def test_the_fast_path_gives_what_the_checked_path_gives_at_its_edges():
    jac, request, state, _ = _problem(5, taut=True)
    free = ActuatorLimits(lower=-np.inf, min_tension=None)
    core = ConstrainedAllocation(free).allocate(jac, request, state)
    theirs = ConstrainedAllocation(free, solver="quadprog").allocate(jac, request, state)
    # without tension rows the tension is still predicted from the state's λ and Waa
    np.testing.assert_allclose(core.predicted_tension, theirs.predicted_tension, rtol=1e-8)
    with pytest.raises(ValueError):  # no cable at all: refused, not a crash
        ConstrainedAllocation(free).allocate(np.zeros((1, 0)), np.zeros(1), ActuatorLoadState(
            np.zeros(0)
        ))  # fmt: skip
    bounded = ActuatorLimits(lower=0.0, upper=0.02, min_tension=None)
    n = jac.shape[1]
    infinite = ActuatorLoadState(np.r_[np.inf, np.zeros(n - 1)])
    with pytest.raises(ValueError, match=r"state\.displacement"):
        ConstrainedAllocation(bounded).allocate(jac, request, infinite)
