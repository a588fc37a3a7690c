"""The QP as ``benchmarks/bench_allocation.py``'s baseline sets it up solves the same problem.

The baseline (the rows built one by one in Python) is loaded from its file; on states where
cables pull against each other, both give the same increment and name the same active rows.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from softservo.control import ActuatorLimits, ActuatorLoadState, ConstrainedAllocation

ROWS_FILE = Path(__file__).resolve().parents[2] / "benchmarks" / "baseline" / "allocation_rows.py"


def _allocate_rows():
    spec = importlib.util.spec_from_file_location("bench_allocation_rows", ROWS_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.allocate_rows


@pytest.mark.parametrize("seed", range(6))
def test_the_baseline_qp_gives_the_same_increment_and_active_rows(seed):
    rng = np.random.default_rng(seed)
    n = 8
    jac = rng.normal(size=(3, n)) * 0.5
    a = rng.normal(size=(n, n))
    waa = a @ a.T * 1e-3 + np.eye(n) * 1e-4  # m/N, symmetric positive definite
    tension = rng.uniform(0.0, 0.2, n)
    state = ActuatorLoadState(rng.uniform(0.0, 5e-3, n), tension, waa)
    limits = ActuatorLimits(
        lower=np.where(np.arange(n) == 2, -np.inf, 0.0), upper=6e-3, rate=5e-4, min_tension=0.01
    )
    request = rng.normal(size=3) * 2e-4
    ours = ConstrainedAllocation(limits).allocate(jac, request, state)
    theirs, active = _allocate_rows()(limits, jac, request, state)
    np.testing.assert_allclose(ours.increment, theirs, rtol=1e-8, atol=1e-14)
    assert ours.active == active
