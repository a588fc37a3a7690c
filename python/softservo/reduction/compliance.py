"""How many modes the Jacobian needs: the Galerkin compliance of a basis at the training states.

At a training state s the full model's tangent K_s (cables included), cable projection Ha_sᵀ
and effector projection He_sᵀ give the compliance of the first r modes V_r of a basis,

    Waa_r = Ha_s V_r (V_rᵀ K_s V_r)⁻¹ V_rᵀ Ha_sᵀ,   Wea_r = He_s V_r (V_rᵀ K_s V_r)⁻¹ V_rᵀ Ha_sᵀ,

and J_r = Wea_r Waa_r⁻¹: the Jacobian the reduced model (every element, no hyper-reduction)
has at that state. Its error against the full J_s, for every r at once (the leading block of
one r_max × r_max matrix per state), says how many modes the Jacobian needs. On SOFA's 34k
Diamond it falls from 18% (24 modes) to 3% (44 modes) at the worst training state while the
displacements and responses are held to about 1% in norm from 24 modes on: the
compliance, not the shapes, sets the number of modes (docs/reduction.md).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from softservo._fem import FemError
from softservo.reduction.sampling import Snapshots
from softservo.robot import Robot


@dataclass(frozen=True)
class ComplianceCheck:
    """Relative J error ‖J_r − J_s‖/‖J_s‖ of the Galerkin compliance, per rank and state."""

    ranks: np.ndarray  # (k,) numbers of modes checked
    j_errors: np.ndarray  # (k, S) relative J error at each training state
    states: int  # training states checked (those the full model re-solved)

    def summary(self) -> dict[str, list[float]]:
        """Median and maximum J error per rank (JSON-friendly)."""
        return {
            "ranks": [int(r) for r in self.ranks],
            "j_median": [float(v) for v in np.median(self.j_errors, axis=1)],
            "j_max": [float(v) for v in np.max(self.j_errors, axis=1)],
        }

    def smallest_rank(self, tol: float) -> int | None:
        """The fewest modes whose worst training-state J error is at most `tol` (None if none)."""
        ok = np.flatnonzero(np.max(self.j_errors, axis=1) <= tol)
        return int(self.ranks[ok[0]]) if len(ok) else None


def symmetric_product(
    upper: tuple[np.ndarray, np.ndarray, np.ndarray], v: np.ndarray
) -> np.ndarray:
    """K v for K given by its upper triangle as CSC (data, indices, indptr), v of shape (n, k)."""
    data, indices, indptr = upper
    n = len(indptr) - 1
    ku = sp.csc_matrix((data, indices, indptr), shape=(n, n))
    return ku @ v + ku.T @ v - ku.diagonal()[:, None] * v


def reduced_jacobian(
    kr: np.ndarray, ha: np.ndarray, he: np.ndarray, r: int
) -> tuple[np.ndarray, np.ndarray]:
    """(Waa, J) of the first `r` modes from Vᵀ K V, Ha V and He V."""
    x = np.linalg.solve(kr[:r, :r], ha[:, :r].T)
    waa = ha[:, :r] @ x
    # Fewer modes than cables leave Waa singular (rank <= r): the pseudo-inverse keeps J finite
    # (and far off) instead of depending on round-off.
    return waa, (he[:, :r] @ x) @ np.linalg.pinv(waa)


def snapshot_states(
    robot: Robot, snap: Snapshots
) -> Iterator[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
    """The full model at every snapshot state: (index, Haᵀ, Heᵀ, responses) where it re-solves.

    Each state is restored from its node displacements and re-solved at its command (one
    Newton iteration as a rule), so the workspace then holds the state's cable tensions and
    tangent; the cable and effector projections are read there. A state the full model fails
    at is skipped (the robot reset).
    """
    model, ws = robot.model, robot.workspace
    dof = np.asarray(model.dof_index)
    free = dof >= 0
    rest = np.asarray(model.rest_positions)
    for s, (cmd, u, y) in enumerate(
        zip(snap.commands, snap.displacements, snap.responses, strict=True)
    ):
        x = rest.copy()
        x[free] += u[dof[free]]
        try:
            ws.positions = x
            robot.set_cable_displacement(cmd)
        except FemError:
            robot.reset()
            continue
        yield s, np.asarray(ws.cable_projection), np.asarray(ws.effector_projection), y


def check_compliance(
    robot: Robot,
    snap: Snapshots,
    basis: np.ndarray,
    ranks: np.ndarray,
    progress: Callable[[int, int], None] | None = None,
) -> ComplianceCheck:
    """Galerkin J error of the leading `ranks` modes of `basis` at every training state.

    Each state is restored from its snapshot (node displacements) and re-solved at its
    command (one Newton iteration as a rule) so that the tangent has the state's cable
    tensions; the full J comes from the snapshot's static responses.

    Raises
    ------
    ValueError
        If a rank is below 1 or above the basis' columns.
    """
    ranks = np.asarray(ranks, dtype=int)
    r_max = basis.shape[1]
    if len(ranks) == 0 or ranks.min() < 1 or ranks.max() > r_max:
        raise ValueError(f"ranks must lie in [1, {r_max}], got {ranks.tolist()}")
    ws = robot.workspace
    rows = []
    for s, hat, het, y in snapshot_states(robot, snap):
        kr = basis.T @ symmetric_product(ws.assemble_tangent("consistent"), basis)
        ha, he = hat.T @ basis, het.T @ basis
        waa_full = hat.T @ y.T
        j_full = (het.T @ y.T) @ np.linalg.inv(waa_full)
        norm = float(np.linalg.norm(j_full))
        rows.append(
            [
                float(np.linalg.norm(reduced_jacobian(kr, ha, he, int(r))[1] - j_full)) / norm
                for r in ranks
            ]
        )
        if progress is not None:
            progress(s + 1, len(snap.commands))
    if not rows:
        raise FemError("the full model re-solved none of the training states")
    return ComplianceCheck(ranks=ranks, j_errors=np.array(rows).T, states=len(rows))
