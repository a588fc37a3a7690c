"""Energy-conserving sampling and weighting (ECSW): a few weighted elements for all of them.

For training states q_s and every element e, g_se = V_eᵀ f_e(q_s) (reduced force of the
element). ECSW looks for weights w >= 0, mostly zero, with
‖G w − G 1‖ ≤ tol ‖G 1‖ (each snapshot's block scaled to unit norm), by the active-set
non-negative least squares of Lawson and Hanson stopped at the tolerance: the error bound
of the hyper-reduced forces on the training set is `tol` by construction. SciPy's
``optimize.nnls`` solves the same problem but forms the normal matrix of all elements,
which does not fit in memory for fine meshes, and does not stop early.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.linalg


@dataclass(frozen=True)
class EcswResult:
    """Sampled elements, their weights, and the training error reached."""

    elements: np.ndarray  # mesh element indices
    weights: np.ndarray  # > 0
    error: float  # ‖G w − b‖ / ‖b‖ on the training set
    iterations: int


def sparse_nnls(
    gt: np.ndarray,
    b: np.ndarray,
    tol: float,
    max_elements: int | None = None,
    progress: Callable[[float], None] | None = None,
) -> EcswResult:
    """Lawson-Hanson NNLS of min ‖Gw − b‖, w >= 0, stopped once ‖Gw − b‖ <= tol ‖b‖.

    Parameters
    ----------
    gt : numpy.ndarray
        Gᵀ, shape (n_elements, n_rows) (rows of Gᵀ are contiguous; float32 is fine).
    b : numpy.ndarray
        Right-hand side, shape (n_rows,).
    tol : float
        Relative residual to reach.
    max_elements : int, optional
        Stop when this many elements are active.
    progress : callable, optional
        Called with the current relative residual after every added element.

    Examples
    --------
    >>> g = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]])
    >>> r = sparse_nnls(g.T, g @ np.ones(3), tol=1e-9)
    >>> sorted(r.elements.tolist()), bool(r.error < 1e-9)
    ([2], True)
    """
    b = np.asarray(b, dtype=np.float64)
    nb = float(np.linalg.norm(b))
    rows = gt.shape[1]
    active: list[int] = []
    ga = np.zeros((0, rows))  # Gᵀ of the active elements (float64)
    gram = np.zeros((0, 0))  # ga gaᵀ: normal equations of the active set
    rhs = np.zeros(0)  # ga b
    w = np.zeros(0)
    res = b.copy()
    it = 0
    limit = max_elements or gt.shape[0]
    while np.linalg.norm(res) > tol * nb and len(active) < limit:
        it += 1
        grad = gt @ res.astype(gt.dtype)
        grad[active] = -np.inf
        j = int(np.argmax(grad))
        if not grad[j] > 0:
            break
        col = np.asarray(gt[j], dtype=np.float64)
        cross = ga @ col
        gram = np.block([[gram, cross[:, None]], [cross[None, :], np.array([[col @ col]])]])
        rhs = np.append(rhs, col @ b)
        ga = np.vstack([ga, col])
        active.append(j)
        w = np.append(w, 0.0)
        while True:
            z = _solve_normal(gram, rhs)
            if np.all(z > 0):
                w = z
                break
            # Step back to the boundary of the feasible set; drop the elements it zeroes.
            neg = z <= 0
            alpha = np.min(w[neg] / (w[neg] - z[neg]))
            w = w + alpha * (z - w)
            keep = w > 1e-12 * max(1.0, float(w.max()))
            active = [a for a, k in zip(active, keep, strict=True) if k]
            w, ga, rhs = w[keep], ga[keep], rhs[keep]
            gram = gram[np.ix_(keep, keep)]
            if not active:
                break
        res = b - ga.T @ w
        if progress is not None:
            progress(float(np.linalg.norm(res)) / nb)
    return EcswResult(
        elements=np.asarray(active, dtype=np.int64),
        weights=np.asarray(w, dtype=np.float64),
        error=float(np.linalg.norm(res) / nb),
        iterations=it,
    )


def _solve_normal(gram: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Least squares of the active set from its normal equations (Cholesky, lstsq if singular)."""
    try:
        factor = scipy.linalg.cho_factor(gram, check_finite=False)
        return scipy.linalg.cho_solve(factor, rhs, check_finite=False)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(gram, rhs, rcond=None)[0]
