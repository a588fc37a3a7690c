"""Offline sampling of a robot's workspace with the full-order model.

Commands are spread over the box [0, max_displacement] of every cable (the zero command first:
the gravity-settled shape; the box's corners when there are samples enough; scrambled Sobol
points inside) and visited along a
nearest-neighbour path so that every solve starts near its solution. At each equilibrium we
keep the node displacements and the static responses K⁻¹Haᵀ to unit cable tensions (the
directions Waa, Wea and J are made of), which the reduced basis must contain.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.stats import qmc

from softservo._fem import FemError
from softservo.robot import Robot
from softservo.toml_check import SceneError


@dataclass(frozen=True)
class Snapshots:
    """What the sampling kept, one row per converged command."""

    commands: np.ndarray  # (S, n_a) m
    displacements: np.ndarray  # (S, n_free) m, node displacements from rest
    responses: np.ndarray  # (S, n_a, n_free) m/N, K⁻¹Haᵀ at each state
    effectors: np.ndarray  # (S, n_e) m
    tensions: np.ndarray  # (S, n_a) N
    failed: int  # commands the full model could not solve (skipped)


def face_commands(limits: np.ndarray, n: int, seed: int) -> np.ndarray:
    """`n` commands on the faces of the box: facet k % (2 d) has one cable at 0 or its limit.

    Facets in turn (cable 0 let out, cable 1 let out, ..., cable 0 at its limit, ...); the
    other cables from a scrambled Sobol sequence over their ranges.
    """
    d = len(limits)
    if n <= 0:
        return np.zeros((0, d))
    pts = qmc.Sobol(d=max(d - 1, 1), scramble=True, seed=seed + 1).random_base2(
        int(np.ceil(np.log2(n)))
    )[:n]
    out = np.empty((n, d))
    for k in range(n):
        c, high = k % d, (k // d) % 2
        others = [i for i in range(d) if i != c]
        out[k, others] = pts[k, : d - 1] * limits[others]
        out[k, c] = limits[c] if high else 0.0
    return out


def workspace_commands(
    max_displacement: np.ndarray,
    n: int,
    seed: int,
    names: list[str],
    corners: bool = True,
    faces: int = 0,
) -> np.ndarray:
    """`n` commands in the box [0, max_displacement], the zero command first.

    With `corners` and at least twice as many samples as the box has corners (2^cables), the
    corners come next: Sobol points fill the inside of the box but none reach its faces, where
    some cables are let out and the others pulled to their limit (the states farthest from
    the rest). Then `faces` points on the box's faces (`face_commands`: one cable let out or
    at its limit, the others spread), where the held-out Jacobian errors are largest;
    scrambled Sobol points make up the rest.

    Raises
    ------
    SceneError
        If a cable has no finite ``max_displacement`` (the workspace would be unbounded).
    """
    limits = np.asarray(max_displacement, dtype=np.float64)
    for name, limit in zip(names, limits, strict=True):
        if not np.isfinite(limit):
            raise SceneError(
                f"cable '{name}' has no max_displacement: the workspace to sample is unbounded "
                "(give [[cable]] max_displacement in the scene)"
            )
    if n < 2:
        raise ValueError(f"samples must be >= 2, got {n}")
    d = len(limits)
    first = [np.zeros((1, d))]
    if corners and d <= 8 and n >= 2 * 2**d:
        bits = (np.arange(1, 2**d)[:, None] >> np.arange(d)[None, :]) & 1
        first.append(bits * limits)
    first.append(face_commands(limits, min(faces, n - sum(len(f) for f in first)), seed))
    head = np.vstack(first)
    sobol = qmc.Sobol(d=d, scramble=True, seed=seed)
    rest = n - len(head)
    points = sobol.random_base2(int(np.ceil(np.log2(max(rest, 1)))))[:rest] * limits
    return np.vstack([head, points])


def nearest_neighbour_path(commands: np.ndarray) -> np.ndarray:
    """The commands reordered greedily, each followed by the nearest one not yet visited."""
    left = list(range(1, len(commands)))
    order = [0]
    while left:
        last = commands[order[-1]]
        k = int(np.argmin([np.linalg.norm(commands[i] - last) for i in left]))
        order.append(left.pop(k))
    return commands[order]


def free_vector(dof_index: np.ndarray, node_values: np.ndarray, n_free: int) -> np.ndarray:
    """Values on the free DOFs of an (n_nodes, 3) array."""
    out = np.zeros(n_free)
    free = dof_index >= 0
    out[dof_index[free]] = node_values[free]
    return out


def sample_workspace(
    robot: Robot,
    commands: np.ndarray,
    progress: Callable[[int, int], None] | None = None,
) -> Snapshots:
    """Solve the full model at every command (in path order); keep the snapshots.

    Commands the full model cannot solve are skipped and counted; the robot restarts from
    its gravity-settled shape after one.
    """
    model, ws = robot.model, robot.workspace
    dof = np.asarray(model.dof_index)
    rest = np.asarray(model.rest_positions)
    n_free = int(model.n_free)
    kept: dict[str, list] = {k: [] for k in ("cmd", "u", "y", "e", "t")}
    failed = 0
    robot.reset()
    for i, cmd in enumerate(nearest_neighbour_path(commands)):
        try:
            robot.set_cable_displacement(cmd)
        except FemError:
            failed += 1
            robot.reset()
            continue
        ws.refactorize()
        hat = np.asarray(ws.cable_projection)
        kept["cmd"].append(cmd.copy())
        kept["u"].append(free_vector(dof, robot.node_positions() - rest, n_free))
        kept["y"].append(
            np.stack(
                [ws.factor_solve(np.ascontiguousarray(hat[:, c])) for c in range(hat.shape[1])]
            )
        )
        kept["e"].append(robot.effector_position().copy())
        kept["t"].append(robot.cable_tension().copy())
        if progress is not None:
            progress(i + 1, len(commands))
    if not kept["cmd"]:
        raise FemError("the full model solved none of the sampled commands")
    return Snapshots(
        commands=np.array(kept["cmd"]),
        displacements=np.array(kept["u"]),
        responses=np.array(kept["y"]),
        effectors=np.array(kept["e"]),
        tensions=np.array(kept["t"]),
        failed=failed,
    )
