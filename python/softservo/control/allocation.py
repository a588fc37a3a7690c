"""Allocation: from a requested effector motion v to cable-displacement increments Δδ_a.

The paper's allocation, eq. (11), is the pseudo-inverse: Δδ_a = Ĵ⁺ v, the smallest
increment that moves the effector by v to first order (Ĵ is n_e × n_a with n_e <= n_a, so
Ĵ⁺ = Ĵᵀ(ĴĴᵀ)⁻¹ when Ĵ has full row rank). It ignores that cables only pull: where Ĵ⁺
lowers a cable's displacement faster than the structure follows, that cable goes slack and
the motion is not the one commanded (the paper restricts its workspace for this).

`ConstrainedAllocation` solves instead the small QP

    minimise    ‖Ĵ Δ − v‖² + ε ‖Δ‖²
    subject to  lower <= δ + Δ <= upper          (displacement limits)
                |Δ_i| <= r_i                     (per-step rate limits)
                λ + Waa⁻¹ Δ >= λ_min             (every cable stays taut)

where λ + Waa⁻¹ Δ is the model's linearised tension after the step: for displacement-
controlled cables δ_a = δ_a^free + Waa λ_a (eqs. (3)-(6)) with δ_a^free unchanged by the
cable commands, so Δλ = Waa⁻¹ Δδ_a. With n_a > n_e the null space of Ĵ (pulling all cables
together) lets it keep tension without giving up the motion.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
import quadprog
import scipy.optimize

from softservo import _fem
from softservo.control import _checks
from softservo.control.limits import ActuatorLimits

#: Singular values of Ĵ below RCOND × (largest one) are treated as zero by `pseudo_inverse`:
#: a direction the model says the cables can hardly move would otherwise get huge increments.
RCOND = 1e-6
#: The solvers of `ConstrainedAllocation`: the core's (set-up and solve in C++) or quadprog's.
SOLVERS = ("core", "quadprog")
_SOLVED = 0  # `softservo._fem.allocate_taut`'s status of a solved problem
#: λ (N), Waa (m/N) and λ_min (N), checked: what the tension rows are made of.
_Tension = tuple[np.ndarray, np.ndarray, float]


def pseudo_inverse(jacobian: np.ndarray, rcond: float = RCOND) -> np.ndarray:
    """Ĵ⁺ by SVD (numpy.linalg.pinv), cutting singular values below ``rcond`` × the largest.

    Parameters
    ----------
    jacobian : numpy.ndarray
        Ĵ, shape (n_effector_dofs, n_actuators).
    rcond : float
        Relative cut-off, > 0 (default `RCOND`).

    Returns
    -------
    numpy.ndarray
        Ĵ⁺, shape (n_actuators, n_effector_dofs).
    """
    j = _checks.matrix("jacobian", jacobian)
    return np.linalg.pinv(j, rcond=_checks.positive("rcond", rcond))


@dataclass(frozen=True)
class ActuatorLoadState:
    """The actuators' inputs and, from the model, their tensions and compliance there.

    What an allocator may use besides Ĵ and v.

    Attributes
    ----------
    displacement : numpy.ndarray
        Current commanded cable displacements δ (m), shape (n_actuators,).
    tension : numpy.ndarray, optional
        Predicted current tensions λ (N), shape (n_actuators,), from the model.
    actuator_compliance : numpy.ndarray, optional
        Waa (m/N), shape (n_actuators, n_actuators), from the model.
    """

    displacement: np.ndarray
    tension: np.ndarray | None = None
    actuator_compliance: np.ndarray | None = None


@dataclass(frozen=True)
class AllocationResult:
    """The increment chosen and how it was chosen.

    Attributes
    ----------
    increment : numpy.ndarray
        Δδ_a (m), shape (n_actuators,).
    residual : float
        ‖Ĵ Δδ_a − v‖ (m): how much of the requested motion is given up.
    active : tuple of str
        Constraints active at the solution (empty for the pseudo-inverse).
    relaxed : tuple of str
        Tension constraints that had to be relaxed (``relax_tension`` only).
    predicted_tension : numpy.ndarray or None
        λ + Waa⁻¹ Δδ_a when the tension model was given (N).
    seconds : float
        Wall time of the allocation.
    """

    increment: np.ndarray
    residual: float
    active: tuple[str, ...] = ()
    relaxed: tuple[str, ...] = ()
    predicted_tension: np.ndarray | None = None
    seconds: float = 0.0


class Allocator(Protocol):
    """Maps a requested effector motion to cable increments."""

    def allocate(
        self, jacobian: np.ndarray, request: np.ndarray, state: ActuatorLoadState
    ) -> AllocationResult:
        """Δδ_a for the request v (m), given Ĵ and the actuator state."""
        ...


@runtime_checkable
class BoundedAllocator(Allocator, Protocol):
    """An allocator with displacement limits (`ConstrainedAllocation`).

    The switched controller clips the robot's open-loop input to these limits, which the
    allocator enforces on closed-loop increments.
    """

    @property
    def limits(self) -> ActuatorLimits:
        """Displacement, rate and tension limits."""
        ...


class InfeasibleAllocationError(ValueError):
    """The constraints of `ConstrainedAllocation` admit no increment; the message names one."""


@dataclass(frozen=True)
class PseudoInverseAllocation:
    """The paper's allocation, eq. (11): Δδ_a = Ĵ⁺ v.

    Parameters
    ----------
    rcond : float
        Relative singular-value cut-off of `pseudo_inverse`.

    Examples
    --------
    >>> alloc = PseudoInverseAllocation()
    >>> J = np.array([[1.0, 0.0], [0.0, 2.0]])
    >>> alloc.allocate(J, np.array([1.0, 1.0]), ActuatorLoadState(np.zeros(2))).increment.tolist()
    [1.0, 0.5]
    """

    rcond: float = RCOND

    def allocate(
        self, jacobian: np.ndarray, request: np.ndarray, state: ActuatorLoadState
    ) -> AllocationResult:
        """Δδ_a = Ĵ⁺ v."""
        t0 = time.perf_counter()
        j = _checks.matrix("jacobian", jacobian)
        v = _checks.vector("request", request, j.shape[0])
        dx = pseudo_inverse(j, self.rcond) @ v
        return AllocationResult(
            increment=dx,
            residual=float(np.linalg.norm(j @ dx - v)),
            predicted_tension=_predicted_tension(state, dx),
            seconds=time.perf_counter() - t0,
        )


class ConstrainedAllocation:
    """Allocation as a small QP keeping cables taut within displacement and rate limits.

    See the module docstring for the problem (docs/control.md, "Allocation"). Set up and
    solved in scaled variables by Goldfarb and Idnani's dual active-set method in the C++ core
    (`softservo._fem.allocate_taut`; on the Trunk's 8 cables 23.5 µs a call back to back,
    9.9 of them in C++, and 48 alternated with other solvers, where NumPy's set-up and
    quadprog took 165: docs/benchmarks.md); a
    problem it finds infeasible is handed to quadprog, set up with NumPy, and only then
    called infeasible, diagnosed with a small LP that names the cable whose constraint
    cannot be met.

    Parameters
    ----------
    limits : ActuatorLimits
        Displacement, rate and tension limits.
    regularization : float
        ε relative to ‖Ĵ‖²: keeps the QP strictly convex and picks the small increment in
        Ĵ's null space.
    relax_tension : bool
        When the tension constraints cannot all hold (e.g. a slack cable that the rate limit
        does not let tighten in one step), solve with them as heavily penalised soft
        constraints and report them in ``relaxed`` instead of raising.
    relax_weight : float
        The soft constraints' weight relative to ‖ĴᵀĴ‖₂ (``relax_tension`` only).
    solver : {"core", "quadprog"}
        "core" (default) solves in C++; "quadprog" sets the QP up with NumPy and solves it
        with quadprog (the same problem: the increments agree to about 1e-10 relative).

    Examples
    --------
    >>> J = np.array([[1.0, -1.0]])  # two antagonistic cables
    >>> Waa = np.eye(2) * 0.01       # 100 N/m each
    >>> state = ActuatorLoadState(np.array([0.01, 0.01]), np.array([1.0, 1.0]), Waa)
    >>> r = ConstrainedAllocation(ActuatorLimits()).allocate(J, np.array([0.04]), state)
    >>> bool((r.predicted_tension >= -1e-9).all()), round(float((J @ r.increment)[0]), 6)
    (True, 0.04)
    """

    def __init__(
        self,
        limits: ActuatorLimits | None = None,
        regularization: float = 1e-6,
        relax_tension: bool = False,
        relax_weight: float = 1e6,
        solver: str = "core",
    ) -> None:
        if solver not in SOLVERS:
            raise ValueError(f"solver must be one of {', '.join(SOLVERS)}, got {solver!r}")
        self.solver = solver
        self.limits = limits if limits is not None else ActuatorLimits()
        self.regularization = _checks.positive("regularization", regularization)
        self.relax_tension = bool(relax_tension)
        self.relax_weight = _checks.positive("relax_weight", relax_weight)
        self._bounds_of: ActuatorLimits | None = None
        self._bounds_cache: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def allocate(
        self, jacobian: np.ndarray, request: np.ndarray, state: ActuatorLoadState
    ) -> AllocationResult:
        """Solve the QP for Δδ_a; raise `InfeasibleAllocationError` naming the constraint."""
        t0 = time.perf_counter()
        if self.solver == "core":
            solved = self._allocate_in_core(jacobian, request, state, t0)
            if solved is not None:
                return solved
        # Checked one argument at a time, so that a bad one is named; solved by quadprog when
        # asked for or when the core found no solution (quadprog then solves, relaxes or
        # raises the named infeasibility).
        j = _checks.matrix("jacobian", jacobian)
        n_e, n = j.shape
        if n == 0:
            raise ValueError("jacobian has no column: the allocation needs at least one cable")
        v = _checks.vector("request", request, n_e)
        delta = _checks.vector("state.displacement", state.displacement, n)
        lower, upper, rate, lo, hi = self._increment_bounds(delta)
        for bad in np.flatnonzero(lo > hi):
            k = int(bad)
            raise InfeasibleAllocationError(
                f"cable {self.limits.name(k)}: displacement {delta[k]:.6g} m cannot reach "
                f"[{lower[k]:.6g}, {upper[k]:.6g}] m within the rate limit {rate[k]:.6g} m/step"
            )
        tension = self._tension_state(state, n)
        names = _RowNames(n, (lower, upper, delta, lo, hi), tension is not None)
        dx, active, relaxed, predicted = self._solve_quadprog(j, v, lo, hi, tension, names)
        return AllocationResult(
            increment=dx,
            residual=float(np.linalg.norm(j @ dx - v)),
            active=active,
            relaxed=relaxed,
            predicted_tension=_predicted_tension(state, dx) if predicted is None else predicted,
            seconds=time.perf_counter() - t0,
        )

    def _allocate_in_core(
        self, jacobian: np.ndarray, request: np.ndarray, state: ActuatorLoadState, t0: float
    ) -> AllocationResult | None:
        """The core's solution, or None for the checked path (bad input, no solution).

        The core checks sizes and finiteness itself; whatever it refuses goes the checked
        path, whose messages name the argument (its checks cost more than the core's solve).
        """
        try:
            j = np.asarray(jacobian, dtype=np.float64)
            delta = np.asarray(state.displacement, dtype=np.float64)
        except (ValueError, TypeError):
            return None
        if j.ndim != 2 or j.shape[1] == 0 or delta.shape != (j.shape[1],):
            return None
        if not np.isfinite(delta).all():  # an infinite one could leave its cable unbounded
            return None
        lower, upper, _, lo, hi = self._increment_bounds(delta)
        min_tension = self.limits.min_tension
        taut = min_tension is not None
        given = state.tension is not None and state.actuator_compliance is not None
        if min_tension is not None and not (min_tension >= 0 and given):
            return None  # the checked path names what is missing
        try:
            status, dx, rows, predicted, residual = _fem.allocate_taut(
                j, request, lo, hi, state.tension if taut else None,
                state.actuator_compliance if taut else None,
                float(min_tension or 0.0), self.regularization, RCOND,
            )  # fmt: skip
        except (ValueError, TypeError):
            return None
        if status != _SOLVED:
            return None
        names = _RowNames(j.shape[1], (lower, upper, delta, lo, hi), taut)
        return AllocationResult(
            increment=dx,
            residual=residual,
            active=names.active_labels(rows, self.limits),
            # without tension rows the core predicts none; the state may still allow it
            predicted_tension=_predicted_tension(state, dx) if predicted is None else predicted,
            seconds=time.perf_counter() - t0,
        )

    def _solve_quadprog(
        self,
        j: np.ndarray,
        v: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        tension: _Tension | None,
        names: _RowNames,
    ) -> tuple[np.ndarray, tuple[str, ...], tuple[str, ...], np.ndarray | None]:
        """The QP set up with NumPy and solved by quadprog: increment, active, relaxed, λ."""
        n_e, n = j.shape
        taut = None if tension is None else self._tension_rows(*tension)
        # Scale to the size of what is asked so the QP is O(1): quadprog's tolerances are
        # absolute, and increments are ~1e-4 m.
        jjt = j @ j.T
        eig = np.linalg.eigvalsh(jjt) if n_e else np.zeros(1)
        scale = float(np.abs(_minimum_norm(j, v, jjt, eig)).max())
        if tension is not None and taut is not None:  # (both or neither)
            scale = max(scale, float(np.abs(tension[1] @ np.maximum(taut[1], 0.0)).max()))
        scale = max(scale, 1e-12)
        rows = _Constraints(names, lo, hi, taut, scale)
        g = j.T @ j
        # ‖ĴᵀĴ‖₂ = the largest eigenvalue of ĴĴᵀ (n_e × n_e: no SVD of the n_a × n_a matrix)
        g.flat[:: n + 1] += self.regularization * max(float(eig[-1]), 1e-12)
        a = j.T @ v / scale
        c, b = rows.matrix, rows.rhs
        relaxed: tuple[str, ...] = ()
        try:
            if c.shape[1] == 0:  # no row at all (quadprog needs one): least squares
                x, iact = np.linalg.solve(g, a), np.zeros(0, dtype=int)
            else:
                x, _, _, _, _, iact = quadprog.solve_qp(g, a, c, b, 0)
        except ValueError as exc:
            if "inconsistent" not in str(exc) or taut is None:
                raise
            if not self.relax_tension:
                raise InfeasibleAllocationError(self._diagnose(*taut, lo, hi)) from None
            labels = names.labels(self.limits)
            x, iact, relaxed = self._solve_relaxed(g, a, c, b, names.n_box, labels, scale)
        dx = x[:n] * scale
        active = names.active_labels(np.asarray(iact) - 1, self.limits)
        predicted = None if tension is None or taut is None else tension[0] + taut[0] @ dx
        return dx, active, relaxed, predicted

    def _bounds(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The limits' (lower, upper, rate) for n cables, checked once per limits (frozen)."""
        if self._bounds_of is not self.limits:
            self._bounds_of, self._bounds_cache = self.limits, {}
        if n not in self._bounds_cache:
            self._bounds_cache[n] = self.limits.bounds(n)
        return self._bounds_cache[n]

    def _increment_bounds(self, delta: np.ndarray) -> tuple[np.ndarray, ...]:
        """(lower, upper, rate, lo, hi): the limits, and the increment's bounds from δ."""
        lower, upper, rate = self._bounds(len(delta))
        return lower, upper, rate, np.maximum(lower - delta, -rate), np.minimum(upper - delta, rate)

    def _tension_state(self, state: ActuatorLoadState, n: int) -> _Tension | None:
        """λ, Waa and λ_min checked, or None when tautness is not constrained."""
        min_tension = self.limits.min_tension
        if min_tension is None:
            return None
        if state.tension is None or state.actuator_compliance is None:
            raise ValueError(
                "ConstrainedAllocation needs state.tension and state.actuator_compliance "
                "(the model's λ and Waa) to keep cables taut; set min_tension=None to drop it"
            )
        lam = _checks.vector("state.tension", state.tension, n)
        waa = _checks.matrix("state.actuator_compliance", state.actuator_compliance, (n, n))
        return lam, waa, _checks.non_negative("min_tension", min_tension)

    def _tension_rows(
        self, lam: np.ndarray, waa: np.ndarray, min_tension: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Waa⁻¹ and λ_min − λ: the tension rows' matrix and right-hand side."""
        try:
            stiff = np.linalg.solve(waa, np.eye(len(lam)))
        except np.linalg.LinAlgError:
            raise ValueError("state.actuator_compliance (Waa) is singular") from None
        return stiff, min_tension - lam

    def _diagnose(self, stiff: np.ndarray, need: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> str:
        """Name the cable whose tautness fails worst at the best compromise (an LP)."""
        n = stiff.shape[0]
        # maximise t  s.t.  stiff Δ - t >= need,  lo <= Δ <= hi,  t <= 1
        res = scipy.optimize.linprog(
            c=np.r_[np.zeros(n), -1.0],
            A_ub=np.c_[-stiff, np.ones(n)],
            b_ub=-need,
            bounds=[
                *(
                    (_finite_or_none(l_i), _finite_or_none(h_i))
                    for l_i, h_i in zip(lo, hi, strict=True)
                ),
                (None, 1.0),
            ],
            method="highs",
        )
        if res.status != 0 or res.x is None:
            return "the tension constraints cannot be met within the displacement and rate limits"
        margin = stiff @ res.x[:n] - need
        i = int(np.argmin(margin))
        return (
            f"cable {self.limits.name(i)} cannot be kept taut this step: within the "
            f"displacement and rate limits its predicted tension stays {-margin[i]:.4g} N "
            f"short of min_tension={self.limits.min_tension:g} N"
        )

    def _solve_relaxed(
        self,
        g: np.ndarray,
        a: np.ndarray,
        c: np.ndarray,
        b: np.ndarray,
        n_box: int,
        labels: list[str],
        scale: float,
    ) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
        """Solve the same QP with a penalised slack s >= 0 on every tension row."""
        n, m = c.shape
        n_t = m - n_box
        w = self.relax_weight * max(float(np.linalg.norm(g, 2)), 1e-12)
        g2 = np.block([[g, np.zeros((n, n_t))], [np.zeros((n_t, n)), w * np.eye(n_t)]])
        a2 = np.r_[a, np.zeros(n_t)]
        c2 = np.zeros((n + n_t, m + n_t))
        c2[:n, :m] = c
        c2[n:, n_box:m] = np.eye(n_t)  # tension rows gain + s
        c2[n:, m:] = np.eye(n_t)  # s >= 0
        b2 = np.r_[b, np.zeros(n_t)]
        x, _, _, _, _, iact = quadprog.solve_qp(g2, a2, c2, b2, 0)
        s = x[n:]
        relaxed = tuple(labels[n_box + i] for i in np.flatnonzero(s > 1e-9))
        return x, np.array([i for i in iact if i <= m]), relaxed


def _minimum_norm(j: np.ndarray, v: np.ndarray, jjt: np.ndarray, eig: np.ndarray) -> np.ndarray:
    """Ĵ⁺ v, the QP's scale: Ĵᵀ(ĴĴᵀ)⁻¹ v, or `pseudo_inverse` where Ĵ is near singular.

    ``eig``: the eigenvalues of ĴĴᵀ (ascending), the squared singular values of Ĵ; none below
    `RCOND` of the largest means the cheap form gives what the SVD would.
    """
    if jjt.size and eig[0] > (RCOND**2) * eig[-1] > 0:
        return j.T @ np.linalg.solve(jjt, v)
    return pseudo_inverse(j) @ v


class _RowNames:
    """The QP's rows in their order (docs/control.md, "Allocation") and their names.

    Box rows first (a lower then an upper bound per cable, where finite), then one tension
    row per cable when tautness is constrained. Names are made only for the rows asked about.
    """

    def __init__(
        self,
        n: int,
        bounds: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        tension: bool,
    ) -> None:
        lo, hi = bounds[3], bounds[4]
        finite = np.empty(2 * n, dtype=bool)
        finite[0::2], finite[1::2] = np.isfinite(lo), np.isfinite(hi)
        self._bounds = bounds  # lower, upper, delta, lo, hi: for the names, made on demand
        self.cable, self.signs, self.box = _box_rows(n, finite)
        self.n_box = len(self.cable)
        self.tension = tension
        self.count = self.n_box + (n if tension else 0)

    def labels(self, limits: ActuatorLimits) -> list[str]:
        """Every row's name."""
        return [self._label(k, limits) for k in range(self.count)]

    def active_labels(self, rows: np.ndarray, limits: ActuatorLimits) -> tuple[str, ...]:
        """The names of the active rows (0-based; entries out of range are unused slots)."""
        return tuple(self._label(int(k), limits) for k in rows if 0 <= k < self.count)

    def _label(self, k: int, limits: ActuatorLimits) -> str:
        if k >= self.n_box:
            return f"cable {limits.name(k - self.n_box)}: tension >= min_tension"
        lower, upper, delta, lo, hi = self._bounds
        i = int(self.cable[k])
        if self.signs[k] > 0:
            edge, reached = "lower", lo[i] == lower[i] - delta[i]
        else:
            edge, reached = "upper", hi[i] == upper[i] - delta[i]
        what = f"{edge} displacement" if reached else "rate"
        return f"cable {limits.name(i)}: {what} limit"


class _Constraints:
    """The QP's inequality rows Cᵀ x >= b (quadprog's convention: C is n × m), scaled.

    In the order of `_RowNames`; x = Δ / scale, every tension row normalised.
    """

    def __init__(
        self,
        names: _RowNames,
        lo: np.ndarray,
        hi: np.ndarray,
        taut: tuple[np.ndarray, np.ndarray] | None,
        scale: float,
    ) -> None:
        n, n_box = len(lo), names.n_box
        self.matrix = np.empty((n, names.count))
        self.rhs = np.empty(names.count)
        self.matrix[:, :n_box] = names.box
        self.rhs[:n_box] = np.where(names.signs > 0, lo[names.cable], -hi[names.cable]) / scale
        if taut is not None:
            stiff, slack = taut
            norm = np.sqrt(np.einsum("ij,ij->i", stiff, stiff))
            self.matrix[:, n_box:] = (stiff * (scale / norm)[:, None]).T
            self.rhs[n_box:] = slack / norm


@functools.lru_cache(maxsize=64)
def _box_rows_cached(n: int, finite: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    mask = np.frombuffer(finite, dtype=bool)
    cable = np.repeat(np.arange(n), 2)[mask]
    signs = np.tile([1.0, -1.0], n)[mask]
    box = (np.eye(n)[cable] * signs[:, None]).T
    for array in (cable, signs, box):
        array.flags.writeable = False  # shared between calls
    return cable, signs, box


def _box_rows(n: int, finite: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The box rows' cables, signs (+1 lower bound, −1 upper) and columns of C (n × rows).

    They depend only on which bounds are finite: made once per pattern.
    """
    return _box_rows_cached(n, finite.tobytes())


def _predicted_tension(state: ActuatorLoadState, dx: np.ndarray) -> np.ndarray | None:
    if state.tension is None or state.actuator_compliance is None:
        return None
    return np.asarray(state.tension, dtype=np.float64) + np.linalg.solve(
        np.asarray(state.actuator_compliance, dtype=np.float64), dx
    )


def _finite_or_none(bound: float) -> float | None:
    """A finite bound as a float, an infinite one as None (no bound, for linprog)."""
    return float(bound) if np.isfinite(bound) else None
