"""Offline sampling of a robot's workspace with the full-order model.

Commands are spread over the box [0, max_displacement] of every cable (the zero command first:
the gravity-settled shape; the box's corners when there are samples enough; scrambled Sobol
points inside) and visited along a
nearest-neighbour path so that every solve starts near its solution. At each equilibrium we
keep the node displacements and the static responses K⁻¹Haᵀ to unit cable tensions (the
directions Waa, Wea and J are made of), which the reduced basis must contain.

A command that fails from the last state is retried from the nearest converged sample. With
``max_tension``, the workspace is the part of the box the cables reach with bounded tensions:
a command whose equilibrium needs more (or has none) is pulled back along its ray from the
zero command to the last point that has one within the bound (`Continuation.reach`). A robot
whose box mostly has no equilibrium is sampled that way (the Trunk: its eight cables pulled
together fold the body).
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


#: Halvings of the ray when a command is pulled back to the tension-feasible part of the box:
#: the point kept lies within 1/64 of the ray's length of that part's boundary.
PULL_BACK_HALVINGS = 6


class Continuation:
    """Equilibria at displacement commands, each reached from a converged neighbour.

    A command that fails from the last state is retried from the nearest kept sample (its
    node positions restored, then its command). With `max_tension`, a command whose
    equilibrium is not found or needs a cable tension above it is pulled back (`reach`).
    The robot must be at its zero command (`Robot.reset`): the rays start there.
    """

    def __init__(self, robot: Robot, scale: np.ndarray, max_tension: float | None = None) -> None:
        self.robot = robot
        self.apply = robot.set_cable_displacement
        self.scale = scale
        self.max_tension = max_tension
        self.rest = np.array(robot.node_positions(), copy=True)
        self.points: list[np.ndarray] = []
        self.positions: list[np.ndarray] = []

    def solve(self, point: np.ndarray) -> bool:
        """Reach the equilibrium at `point` and keep it; False (robot at a kept state) if none."""
        ok = self._attempt(point)
        if ok:
            self._record(point)
        return ok

    def reach(self, point: np.ndarray) -> np.ndarray | None:
        """The command kept for `point`: itself, or pulled back along its ray; None if neither.

        Without `max_tension` this is `solve`. With it, a command whose equilibrium fails or
        has a tension above the bound is replaced by t·point, t the largest of a bisection on
        (0, 1] (`PULL_BACK_HALVINGS`) whose equilibrium has every tension within the bound,
        each trial solved from the last feasible one on the ray (the zero command first).
        """
        if self._attempt(point) and self._feasible():
            self._record(point)
            return point
        if self.max_tension is None:
            return None
        lo, hi, lo_x = 0.0, 1.0, self.rest
        for _ in range(PULL_BACK_HALVINGS):
            mid = 0.5 * (lo + hi)
            if self._restore(lo_x, lo * point) and self._tried(mid * point):
                lo, lo_x = mid, np.array(self.robot.node_positions(), copy=True)
            else:
                hi = mid
        if lo == 0.0 or not self._restore(lo_x, lo * point):
            return None
        self._record(lo * point)
        return lo * point

    def _attempt(self, point: np.ndarray) -> bool:
        if self._tried(point, feasible=False):
            return True
        return bool(self.points) and self._from_nearest(point)

    def _tried(self, point: np.ndarray, feasible: bool = True) -> bool:
        try:
            self.apply(point)
        except FemError:
            return False
        return self._feasible() if feasible else True

    def _feasible(self) -> bool:
        if self.max_tension is None:
            return True
        return float(np.max(self.robot.cable_tension()[: self.robot.n_cables])) <= self.max_tension

    def _restore(self, positions: np.ndarray, command: np.ndarray) -> bool:
        try:
            self.robot.workspace.positions = positions
            self.apply(command)  # back on that equilibrium (about one iteration)
        except FemError:
            return False
        return True

    def _record(self, point: np.ndarray) -> None:
        self.points.append(np.array(point, copy=True))
        self.positions.append(np.array(self.robot.node_positions(), copy=True))

    def _from_nearest(self, point: np.ndarray) -> bool:
        dist = [np.linalg.norm((p - point) / self.scale) for p in self.points]
        k = int(np.argmin(dist))
        return self._restore(self.positions[k], self.points[k]) and self._tried(point, False)


def sample_workspace(
    robot: Robot,
    commands: np.ndarray,
    progress: Callable[[int, int], None] | None = None,
    max_tension: float | None = None,
) -> Snapshots:
    """Solve the full model at every command (in path order); keep the snapshots.

    Parameters
    ----------
    robot : Robot
        The full-order robot (its state changes).
    commands : numpy.ndarray
        (S, n_cables) cable displacements (m).
    progress : callable, optional
        ``progress(done, total)`` after each kept command.
    max_tension : float, optional
        A bound on every cable's tension (N): a command beyond it is pulled back along its
        ray from the zero command (`Continuation.reach`), and the snapshot is taken there.

    Commands the full model cannot solve, from the last state nor from the nearest kept
    sample (nor, with `max_tension`, at any point of their ray), are skipped and counted.
    """
    dof = np.asarray(robot.model.dof_index)
    rest = np.asarray(robot.model.rest_positions)
    kept: dict[str, list] = {k: [] for k in ("cmd", "u", "y", "e", "t")}
    robot.reset()
    limits = np.max(np.abs(commands), axis=0) if len(commands) else np.ones(robot.n_cables)
    solver = Continuation(robot, np.where(limits > 0, limits, 1.0), max_tension)
    failed = 0
    for i, point in enumerate(nearest_neighbour_path(commands)):
        cmd = solver.reach(point)
        if cmd is None:
            failed += 1
            continue
        _keep(robot, cmd, dof, rest, kept)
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


def _keep(robot: Robot, cmd: np.ndarray, dof: np.ndarray, rest: np.ndarray, kept: dict) -> None:
    """Append the robot's equilibrium (at command `cmd`) to the snapshot lists."""
    ws = robot.workspace
    ws.refactorize()
    hat = np.asarray(ws.cable_projection)
    n_free = int(robot.model.n_free)
    kept["cmd"].append(np.array(cmd, dtype=np.float64))
    kept["u"].append(free_vector(dof, robot.node_positions() - rest, n_free))
    kept["y"].append(
        np.stack([ws.factor_solve(np.ascontiguousarray(hat[:, c])) for c in range(hat.shape[1])])
    )
    kept["e"].append(robot.effector_position().copy())
    kept["t"].append(robot.cable_tension().copy())
