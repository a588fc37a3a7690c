"""The tension-keeping QP set up row by row in Python: the baseline of ``bench_allocation.py``.

The same problem as `softservo.control.ConstrainedAllocation` (docs/control.md), as it was
set up before the rows were built with NumPy: one Python loop over the cables for the box
and tension rows, every row's name formatted at every call, the scale from an SVD
pseudo-inverse and the regularisation from the spectral norm of ĴᵀĴ (another SVD), and the
predicted tension by a second solve with Waa. Infeasible problems are not handled here (the
benchmark's states have none).
"""

from __future__ import annotations

import numpy as np
import quadprog

from softservo.control import ActuatorLimits, ActuatorLoadState


def allocate_rows(
    limits: ActuatorLimits,
    jacobian: np.ndarray,
    request: np.ndarray,
    state: ActuatorLoadState,
    regularization: float = 1e-6,
) -> tuple[np.ndarray, tuple[str, ...]]:
    """Δδ_a and the names of the active rows, the QP set up row by row."""
    j, v = np.asarray(jacobian, dtype=np.float64), np.asarray(request, dtype=np.float64)
    n = j.shape[1]
    delta = np.asarray(state.displacement, dtype=np.float64)
    lower, upper, rate = limits.bounds(n)
    lo, hi = np.maximum(lower - delta, -rate), np.minimum(upper - delta, rate)
    waa = np.asarray(state.actuator_compliance, dtype=np.float64)
    stiff = np.linalg.solve(waa, np.eye(n))
    slack = float(limits.min_tension or 0.0) - np.asarray(state.tension, dtype=np.float64)
    scale = float(np.abs(np.linalg.pinv(j, rcond=1e-6) @ v).max())
    scale = max(scale, float(np.abs(waa @ np.maximum(slack, 0.0)).max()), 1e-12)
    rows, rhs, labels = [], [], []
    for i in range(n):
        e = np.zeros(n)
        e[i] = 1.0
        if np.isfinite(lo[i]):
            which = "lower displacement" if lo[i] == lower[i] - delta[i] else "rate"
            rows.append(e)
            rhs.append(lo[i] / scale)
            labels.append(f"cable {limits.name(i)}: {which} limit")
        if np.isfinite(hi[i]):
            which = "upper displacement" if hi[i] == upper[i] - delta[i] else "rate"
            rows.append(-e)
            rhs.append(-hi[i] / scale)
            labels.append(f"cable {limits.name(i)}: {which} limit")
    for i in range(n):
        norm = float(np.linalg.norm(stiff[i]))
        rows.append(stiff[i] * scale / norm)
        rhs.append(slack[i] / norm)
        labels.append(f"cable {limits.name(i)}: tension >= min_tension")
    g = j.T @ j
    g = g + regularization * max(float(np.linalg.norm(g, 2)), 1e-12) * np.eye(n)
    x, _, _, _, _, iact = quadprog.solve_qp(g, j.T @ v / scale, np.array(rows).T, np.array(rhs), 0)
    dx = x[:n] * scale
    np.linalg.solve(waa, dx)  # the predicted tension's second solve
    return dx, tuple(labels[i - 1] for i in iact if 0 < i <= len(labels))
