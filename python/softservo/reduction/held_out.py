"""Held-out accuracy of a reduced model: its effector and J against the full model's.

The held-out commands are drawn from the workspace the reduction sampled (scrambled Sobol
points of the box [0, max_displacement] with another seed, so the training never saw them;
with the basis' ``max_tension``, pulled back to the part of the box within it as the
sampling does, `sampling.Continuation.reach`). The full and the reduced model solve each,
and both give their effector position and J = Wea Waa⁻¹ there. A basis trained on given
commands (runs' commands, ``trained_on = "commands"``) is checked half way between
consecutive training commands instead (`run_commands.midpoint_commands`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import qmc

from softservo._fem import FemError
from softservo.reduction.run_commands import midpoint_commands
from softservo.reduction.sampling import Continuation, nearest_neighbour_path
from softservo.robot import Robot


@dataclass(frozen=True)
class HeldOut:
    """The errors of a reduced model at held-out commands, one entry per command compared."""

    commands: np.ndarray  # (N, n_cables) m, the displacement commands compared at
    effector_error: np.ndarray  # (N,) m, |e_reduced - e_full| over every effector coordinate
    j_error: np.ndarray  # (N,) |J_reduced - J_full| / |J_full| (Frobenius)
    failed: int  # points the full model found no equilibrium for (not compared)
    reduced_failed: int  # commands the reduced model found no equilibrium for


def held_out_points(robot: Robot, n: int, seed: int) -> np.ndarray:
    """`n` scrambled Sobol points in the box [0, max_displacement] (seed `seed`)."""
    limits = robot.max_displacement
    sobol = qmc.Sobol(d=len(limits), scramble=True, seed=seed)
    return sobol.random_base2(int(np.ceil(np.log2(max(n, 2)))))[:n] * limits


def basis_held_out_points(full: Robot, basis: Any, n: int, seed: int) -> np.ndarray:
    """The `n` held-out commands of a `ReducedBasis`.

    Sobol points of its box, or, for a basis trained on given commands, midpoints of
    consecutive training commands (the zero command, sampled first, left out).
    """
    if basis.info.get("trained_on") == "commands":
        return midpoint_commands(np.asarray(basis.train_commands)[1:], n)
    return held_out_points(full, n, seed)


def held_out_errors(
    full: Robot,
    reduced: Any,
    n: int,
    seed: int,
    max_tension: float | None = None,
    points: np.ndarray | None = None,
) -> HeldOut:
    """The reduced model's errors at `n` held-out commands of the sampled workspace.

    Parameters
    ----------
    full : Robot
        The full-order robot of the scene (its state changes).
    reduced : ReducedRobot or LocalReducedRobot
        The reduced robot (its state changes).
    n, seed : int
        How many commands, and the seed of their Sobol sequence (not the training seed).
    max_tension : float, optional
        The basis' ``max_tension`` (its info's): commands beyond it are pulled back.
    points : numpy.ndarray, optional
        The commands to compare at; default: the reduced robot's basis' own held-out
        commands (`basis_held_out_points`: the midpoints of a basis trained on runs), else
        Sobol points of the box.
    """
    if points is None:
        basis = getattr(reduced, "basis", None)
        points = (
            held_out_points(full, n, seed)
            if basis is None
            else basis_held_out_points(full, basis, n, seed)
        )
    points = nearest_neighbour_path(points)
    full.reset()
    solver = Continuation(full, full.max_displacement, max_tension)
    rows: list[tuple[np.ndarray, float, float]] = []
    failed = reduced_failed = 0
    for point in points:
        cmd = solver.reach(point)
        if cmd is None:
            failed += 1
            continue
        e_full, j_full = full.effector_position().copy(), full.jacobian().copy()
        try:
            reduced.set_cable_displacement(cmd)
        except FemError:
            reduced_failed += 1
            continue
        e_err = float(np.linalg.norm(reduced.effector_position() - e_full))
        j_err = float(np.linalg.norm(reduced.jacobian() - j_full) / np.linalg.norm(j_full))
        rows.append((cmd, e_err, j_err))
    return HeldOut(
        commands=np.array([r[0] for r in rows]).reshape(-1, full.n_cables),
        effector_error=np.array([r[1] for r in rows]),
        j_error=np.array([r[2] for r in rows]),
        failed=failed,
        reduced_failed=reduced_failed,
    )
