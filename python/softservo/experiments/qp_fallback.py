"""The taut-cable QP with a last solver for the cases the QP solvers get wrong.

`ConstrainedAllocation` solves in the C++ core and hands what it cannot solve to quadprog.
quadprog (Goldfarb-Idnani) declares some feasible problems inconsistent when the tension
rows Waa⁻¹ are nearly dependent: on the Trunk a short cable runs along the first half of
the long cable beside it (the same nine points), so their columns of Waa nearly coincide,
and with every cable held just taut several such rows are active at once. The LP that
`ConstrainedAllocation` then runs to name the failing cable finds the constraints
satisfiable with margin (measured: 2.2 N), so the QP is re-solved by SLSQP; only when that
fails too is the error raised. (The core's solver, the same method with its directions
recomputed by QR at each change, solved all 2,595 allocations of a 1,200-step Trunk run at
240 Hz; the same run with quadprog first had 12 called inconsistent.)
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from softservo.control import ActuatorLimits, ConstrainedAllocation
from softservo.control.allocation import ActuatorLoadState, AllocationResult


@dataclass
class FallbackQP:
    """`ConstrainedAllocation`, re-solved with SLSQP when quadprog fails on it.

    Parameters
    ----------
    inner : ConstrainedAllocation
        The QP; its problem and limits are kept.

    Attributes
    ----------
    fallbacks : int
        How many allocations the second solver made.
    """

    inner: ConstrainedAllocation
    fallbacks: int = 0

    @property
    def limits(self) -> ActuatorLimits:
        """Displacement, rate and tension limits (the switched controller clips to them)."""
        return self.inner.limits

    def allocate(
        self, jacobian: np.ndarray, request: np.ndarray, state: ActuatorLoadState
    ) -> AllocationResult:
        """The inner QP's increment, or SLSQP's for the same problem when quadprog fails."""
        t0 = time.perf_counter()
        try:
            return self.inner.allocate(jacobian, request, state)
        except ValueError as exc:
            out = self._slsqp(jacobian, request, state)
            if out is None:
                raise exc from None
            self.fallbacks += 1
            return AllocationResult(
                increment=out,
                residual=float(np.linalg.norm(np.asarray(jacobian) @ out - request)),
                active=("slsqp",),
                predicted_tension=_tension_after(state, out),
                seconds=time.perf_counter() - t0,
            )

    def _slsqp(
        self, jacobian: np.ndarray, request: np.ndarray, state: ActuatorLoadState
    ) -> np.ndarray | None:
        j = np.asarray(jacobian, dtype=np.float64)
        v = np.asarray(request, dtype=np.float64)
        n = j.shape[1]
        lower, upper, rate = self.inner.limits.bounds(n)
        delta = np.asarray(state.displacement, dtype=np.float64)
        lo = np.maximum(lower - delta, -rate)
        hi = np.minimum(upper - delta, rate)
        scale = max(float(np.abs(np.linalg.pinv(j) @ v).max()), 1e-9)
        g = j.T @ j
        eps = self.inner.regularization * max(float(np.linalg.norm(g, 2)), 1e-12)
        constraints = []
        min_tension = self.inner.limits.min_tension
        if min_tension is not None and state.tension is not None:
            stiff = np.linalg.inv(np.asarray(state.actuator_compliance, dtype=np.float64))
            lam = np.asarray(state.tension, dtype=np.float64)
            norms = np.maximum(np.linalg.norm(stiff, axis=1), 1e-12)
            constraints.append(
                {
                    "type": "ineq",
                    # tension margin in metres of cable per row, O(1) in units of scale
                    "fun": lambda x: (lam + stiff @ (x * scale) - min_tension) / norms / scale,
                    "jac": lambda x: stiff / norms[:, None],
                }
            )

        def cost(x: np.ndarray) -> tuple[float, np.ndarray]:
            r = j @ x - v / scale
            return float(r @ r + eps * x @ x), 2.0 * (j.T @ r + eps * x)

        bounds = [
            (a / scale if np.isfinite(a) else None, b / scale if np.isfinite(b) else None)
            for a, b in zip(lo, hi, strict=True)
        ]
        x0 = np.clip(np.zeros(n), [b[0] if b[0] is not None else -np.inf for b in bounds],
                     [b[1] if b[1] is not None else np.inf for b in bounds])  # fmt: skip
        res = scipy.optimize.minimize(
            cost, x0, jac=True, bounds=bounds, constraints=constraints, method="SLSQP",
            options={"maxiter": 200, "ftol": 1e-12},
        )  # fmt: skip
        if not res.success:
            return None
        return np.asarray(res.x) * scale


def _tension_after(state: ActuatorLoadState, increment: np.ndarray) -> np.ndarray | None:
    if state.tension is None or state.actuator_compliance is None:
        return None
    return np.asarray(state.tension) + np.linalg.solve(state.actuator_compliance, increment)
