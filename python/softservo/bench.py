"""The model-step benchmark: what ``softservo bench`` and ``benchmarks/bench_fem.py`` time.

One model step (docs/benchmarks.md) is a new absolute cable command on a circle in actuator
space, every cable taut and each moving at most 0.5 mm, the equilibrium to relative residual
1e-6, then the effector position, the compliance (Waa, Wea) and J, both with ``fresh=False``
(the factor the solve left is used as is). A robot with pressure cavities has each cavity's
input on a circle of its own at the same angle (`cavity_circles`), after the cables'. A run
measures one factor policy on its own workspace; J's error is checked afterwards against a
fresh tangent on a second workspace.
"""

from __future__ import annotations

import math
import os
import platform
import resource
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy

from softservo import _fem
from softservo.robot import Robot
from softservo.solver_settings import FACTOR_POLICIES

#: Factor policies the core supports, in the order they are measured: label -> settings.
POLICIES: dict[str, dict[str, Any]] = {
    **{p: {"factor_policy": p} for p in FACTOR_POLICIES},
    # The worker's factor pipelined one equilibrium behind: J waits for it (docs/fem.md).
    "background_wait": {"factor_policy": "background", "background_wait": True},
}
#: The in-run baseline: plain Newton, a fresh tangent factorised at every iteration.
BASELINE_POLICY = "every_iteration"
#: Relative residual of every equilibrium.
RTOL = 1e-6
#: The circle δ = CENTRE + RADIUS (cos θ, sin θ, −cos θ, −sin θ) (m); every cable stays taut.
CENTRE, RADIUS = 3e-3, 2e-3
#: Largest cable increment per step (m).
INCREMENT = 0.5e-3
#: A bounded cavity's circle as fractions of its input range [min, max]: centre and radius
#: (10-30 kPa on the built-in pneunet's 0-80 kPa: the tip between -4.8 and -8.9 mm).
CAVITY_CENTRE, CAVITY_RADIUS = 0.25, 0.125
#: Largest relative J error against a fresh tangent the benchmark accepts (the J it aims at).
J_ERROR_BOUND = 1e-2
#: Rate at which the paper's SOFA model of the Diamond is updated (Hz, its section VI.A): a
#: constant for comparison, not measured here.
SOFA_REFERENCE_HZ = 15.0


class PolicyUnavailable(Exception):
    """A policy, or one of its settings, that this build of the core does not know."""


def circle_command(
    theta: float, n_cables: int, cavities: tuple[np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    """The command at angle θ on the circle: δ_i = CENTRE + RADIUS cos(θ − 2π i / n).

    Parameters
    ----------
    theta : float
        Angle on the circle (rad).
    n_cables : int
        Number of cables.
    cavities : tuple of numpy.ndarray, optional
        Each cavity's circle ``(centre, radius)`` in its input's unit (`cavity_circles`):
        cavity j's input is centre_j + radius_j cos(θ − 2π j / n_cavities), after the cables.

    Returns
    -------
    numpy.ndarray
        Cable displacements (m), shape (n_cables,), then the cavities' inputs; for four
        cables CENTRE + RADIUS (cos θ, sin θ, −cos θ, −sin θ).

    Examples
    --------
    >>> np.round(circle_command(0.0, 4) * 1e3, 6)
    array([5., 3., 1., 3.])
    >>> circle_command(0.0, 0, (np.array([20e3]), np.array([10e3])))
    array([30000.])
    """
    phase = -2.0 * np.pi * np.arange(n_cables) / n_cables
    cables = CENTRE + RADIUS * np.cos(theta + phase)
    if cavities is None or len(cavities[0]) == 0:
        return cables
    centre, radius = (np.asarray(v, dtype=np.float64) for v in cavities)
    phase = -2.0 * np.pi * np.arange(centre.size) / centre.size
    return np.concatenate([cables, centre + radius * np.cos(theta + phase)])


def commands(
    n_cables: int,
    n_steps: int,
    increment: float = INCREMENT,
    cavities: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """The circle's first `n_steps` commands after θ = 0, no cable moving more than `increment`.

    Parameters
    ----------
    n_cables : int
        Number of cables.
    n_steps : int
        Number of commands.
    increment : float
        Largest change of any cable between consecutive commands (m): θ advances by the angle
        whose chord is `increment` (a cavity then moves at most ``increment · radius_j /
        RADIUS`` of its input a step).
    cavities : tuple of numpy.ndarray, optional
        The cavities' circles (`circle_command`).

    Returns
    -------
    numpy.ndarray
        Shape (n_steps, n_cables + n_cavities): m, then the cavities' units.

    Examples
    --------
    >>> commands(4, 3).shape
    (3, 4)
    """
    dtheta = 2.0 * np.arcsin(min(1.0, increment / (2.0 * RADIUS)))
    return np.array([circle_command(k * dtheta, n_cables, cavities) for k in range(1, n_steps + 1)])


def cavity_circles(robot: Any) -> tuple[np.ndarray, np.ndarray]:
    """Each cavity's circle ``(centre, radius)`` in its input's unit (Pa or m^3).

    A cavity bounded above circles at `CAVITY_CENTRE` ± `CAVITY_RADIUS` of its range; one
    without an upper bound gets the radius that moves the effector at rest as far as the
    cables' circle radius, by J (a column of Pa, or m^3), and a centre two radii above its
    lower bound. Empty arrays for a robot without cavities.
    """
    n_cavities = int(getattr(robot, "n_cavities", 0))
    if n_cavities == 0:
        return np.zeros(0), np.zeros(0)
    nc = int(robot.n_cables)
    low = np.asarray(robot.min_input, dtype=np.float64)[nc:]
    high = np.asarray(robot.max_displacement, dtype=np.float64)[nc:]
    span = high - low
    radius = CAVITY_RADIUS * span
    centre = low + CAVITY_CENTRE * span
    unbounded = ~np.isfinite(span)
    if unbounded.any():
        robot.reset()
        reach = np.linalg.norm(np.asarray(robot.jacobian(), dtype=np.float64)[:, nc:], axis=0)
        radius[unbounded] = RADIUS / reach[unbounded]
        centre[unbounded] = low[unbounded] + 2.0 * radius[unbounded]
    return centre, radius


def robot_commands(robot: Any, n_steps: int, increment: float = INCREMENT) -> np.ndarray:
    """`commands` for `robot`'s actuators: its cables' circle, then its cavities'."""
    n_cables = int(getattr(robot, "n_cables", robot.n_actuators))
    return commands(n_cables, n_steps, increment, cavity_circles(robot))


def max_increment(cmds: np.ndarray, n_cables: int | None = None) -> float:
    """The largest change of any cable from the circle's start through `cmds` (m).

    `n_cables` (default: every column) leaves out the cavities' columns after them; 0
    without cables.

    Examples
    --------
    >>> cmds = commands(4, 200)
    >>> bool(0.99 * INCREMENT < max_increment(cmds) <= INCREMENT)
    True
    """
    n = cmds.shape[1] if n_cables is None else int(n_cables)
    if n == 0:
        return 0.0
    start = circle_command(0.0, n)
    return float(np.abs(np.diff(np.vstack([start, cmds[:, :n]]), axis=0)).max())


def input_increments(
    cmds: np.ndarray, n_cables: int, cavities: tuple[np.ndarray, np.ndarray]
) -> np.ndarray:
    """Each actuator's largest change from the circle's start through `cmds` (its unit)."""
    start = circle_command(0.0, n_cables, cavities)
    return np.abs(np.diff(np.vstack([start, cmds]), axis=0)).max(axis=0)


def ramp_to_circle(robot: Any, increment: float = INCREMENT) -> None:
    """Move the commands from zero to the circle's start in steps of at most `increment`.

    Parameters
    ----------
    robot : Robot or any object with ``n_actuators`` and ``set_cable_displacement``
        The robot, at rest. With cavities (``n_cavities``) they ramp with the cables, each
        by at most its own circle's increment (`commands`).
    increment : float
        Largest change of any cable per step (m).
    """
    n_cables = int(getattr(robot, "n_cables", robot.n_actuators))
    cavities = cavity_circles(robot)
    target = circle_command(0.0, n_cables, cavities)
    steps = np.concatenate([np.full(n_cables, increment), increment * cavities[1] / RADIUS])
    n = math.ceil(float(np.max(np.abs(target) / np.where(steps > 0, steps, np.inf), initial=0)))
    for s in np.linspace(0.0, 1.0, n + 1)[1:]:
        robot.set_cable_displacement(s * target)


@dataclass
class Run:
    """Per-step records of one solver and policy on one mesh.

    Attributes
    ----------
    solver : str
        Who solved (``"softservo"``, or a baseline's name).
    policy : str
        The factor policy's label.
    step, cpu : list of float
        Wall and process-CPU time of each step (s).
    phases : dict of str to list of float
        Per-step phase times from the solver's stats (s).
    iterations, factorizations : list of int
        Newton iterations and numeric factorisations of each step.
    residual : list of float
        Final relative residual of each step.
    effector : dict of int to numpy.ndarray
        Effector position after command k.
    jacobian : dict of int to numpy.ndarray
        J the step returned after timed command k.
    j_error : list of float
        ‖J − J_fresh‖_F / ‖J_fresh‖_F at the checked steps.
    counts : dict of str to list of int
        Further per-step counts a solver reports (the reduced model's force and tangent
        evaluations).
    """

    solver: str
    policy: str
    step: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    phases: dict[str, list[float]] = field(default_factory=dict)
    iterations: list[int] = field(default_factory=list)
    factorizations: list[int] = field(default_factory=list)
    residual: list[float] = field(default_factory=list)
    effector: dict[int, np.ndarray] = field(default_factory=dict)
    jacobian: dict[int, np.ndarray] = field(default_factory=dict)
    j_error: list[float] = field(default_factory=list)
    counts: dict[str, list[int]] = field(default_factory=dict)

    def record(self, wall: float, cpu: float, stats: Any) -> None:
        """Append one step: its wall and CPU time (s) and the solver's stats.

        `stats` is the full model's ``SolveStats`` (phase times, iterations, factorisations,
        residual) or the reduced model's stats dict (iterations and residual only: it has no
        sparse factorisation and no phase timers).
        """
        self.step.append(wall)
        self.cpu.append(cpu)
        if isinstance(stats, Mapping):
            self.iterations.append(int(stats["iterations"]))
            self.factorizations.append(0)
            self.residual.append(float(stats["residual"]))
            for key in ("force_evaluations", "tangent_evaluations"):
                if key in stats:
                    self.counts.setdefault(key, []).append(int(stats[key]))
            return
        times = {
            "elements_assembly": stats.t_elements + stats.t_assembly,
            "factor": stats.t_factor,
            "solve": stats.t_solve,
            "compliance": stats.t_compliance,
        }
        times["other"] = wall - sum(times.values())
        for key, value in times.items():
            self.phases.setdefault(key, []).append(value)
        self.iterations.append(int(stats.iterations))
        self.factorizations.append(int(stats.factorizations))
        self.residual.append(float(stats.residual))

    def summary(self) -> dict[str, Any]:
        """Medians, 90th percentiles, rates and means of the recorded steps (JSON-ready)."""
        step = np.array(self.step)
        out: dict[str, Any] = {
            "solver": self.solver,
            "policy": self.policy,
            "steps": len(step),
            "median_step_ms": 1e3 * float(np.median(step)),
            "p90_step_ms": 1e3 * float(np.percentile(step, 90)),
            "rate_hz": float(1.0 / np.median(step)),
            "median_cpu_ms": 1e3 * float(np.median(self.cpu)),
            "rate_cpu_hz": float(1.0 / np.median(self.cpu)),
            "cpu_per_wall": float(np.sum(self.cpu) / np.sum(step)),
            "phases_median_ms": {k: 1e3 * float(np.median(v)) for k, v in self.phases.items()},
            "iterations_per_step": float(np.mean(self.iterations)),
            "iterations_max": int(np.max(self.iterations)),
            "factorizations_per_step": float(np.mean(self.factorizations)),
            "residual_max": float(np.max(self.residual)),
        }
        for key, values in self.counts.items():
            out[f"{key}_per_step"] = float(np.mean(values))
        if self.j_error:
            out["j_rel_error_max"] = float(np.max(self.j_error))
            out["j_rel_error_median"] = float(np.median(self.j_error))
        return out


#: One model step: command -> (effector, J), as a benchmark times it.
ModelStep = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def stale_step(robot: Any) -> ModelStep:
    """The step of docs/benchmarks.md, with the factor the solve left.

    Solve, effector, then Waa, Wea and J with ``fresh=False`` (whatever the factor's age).
    """

    def step(cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        robot.set_cable_displacement(cmd)
        effector = robot.effector_position()
        robot.compliance(fresh=False)
        return effector, robot.jacobian(fresh=False)

    return step


def time_steps(
    robot: Any,
    run: Run,
    cmds: np.ndarray,
    first: int = 0,
    keep: list[tuple[int, np.ndarray, np.ndarray]] | None = None,
    budget: float = math.inf,
    min_steps: int = 10,
    on_step: Callable[[], None] | None = None,
    model_step: ModelStep | None = None,
) -> None:
    """Time the model steps ``cmds[first:]`` and record them in `run`.

    Parameters
    ----------
    robot : Robot or an object with the same methods
        The robot, at equilibrium at ``cmds[first - 1]`` (or the circle's start).
    run : Run
        Where the steps are recorded.
    cmds : numpy.ndarray
        The commands, shape (n, n_actuators).
    first : int
        Index of the first command to time.
    keep : list, optional
        If given, ``(k, node positions, J)`` of every step is appended (for `j_errors`).
    budget : float
        Stop once this many seconds are spent and `min_steps` steps are done.
    min_steps : int
        Steps timed even when the budget is spent.
    on_step : callable, optional
        Called after each step (a progress bar's advance).
    model_step : callable, optional
        What one step does (`stale_step` of `robot` by default).
    """
    step = model_step if model_step is not None else stale_step(robot)
    deadline = time.perf_counter() + budget
    for k in range(first, len(cmds)):
        if k - first >= min_steps and time.perf_counter() > deadline:
            break
        w0, c0 = time.perf_counter(), time.process_time()
        effector, J = step(cmds[k])
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        run.record(wall, cpu, robot.stats)
        run.effector[k] = np.array(effector)
        run.jacobian[k] = np.array(J)
        if keep is not None:
            keep.append((k, robot.node_positions().copy(), np.array(J)))
        if on_step is not None:
            on_step()


def j_errors(
    checker: Robot,
    cmds: np.ndarray,
    kept: list[tuple[int, np.ndarray, np.ndarray]],
    on_step: Callable[[], None] | None = None,
) -> list[float]:
    """‖J − J_fresh‖_F / ‖J_fresh‖_F at each kept state, J_fresh from a fresh tangent.

    Parameters
    ----------
    checker : Robot
        A second robot on the same model (its state is overwritten).
    cmds : numpy.ndarray
        The commands the kept states were solved for.
    kept : list of (int, numpy.ndarray, numpy.ndarray)
        ``(k, node positions, J)`` as `time_steps` keeps them.
    on_step : callable, optional
        Called after each check.

    Returns
    -------
    list of float
        The relative Frobenius error of each kept J, its columns scaled to the fresh J's
        (a cable's column is in m/m, a cavity's in m/Pa: unscaled, the cavities' would
        not count beside the cables').
    """
    out = []
    for k, x, J in kept:
        checker.workspace.positions = x
        checker.set_cable_displacement(cmds[k])  # the tensions of this state; x moves < rtol
        fresh = checker.jacobian(fresh=True)
        scale = np.linalg.norm(fresh, axis=0)
        scale[scale == 0.0] = 1.0
        out.append(float(np.linalg.norm((J - fresh) / scale) / np.linalg.norm(fresh / scale)))
        if on_step is not None:
            on_step()
    return out


def apply_policy(robot: Robot, policy: str) -> None:
    """Set the workspace settings of `policy` (a key of `POLICIES`) on `robot`.

    Raises
    ------
    PolicyUnavailable
        If this build of the core does not know one of the settings or its value.
    """
    for key, value in POLICIES[policy].items():
        try:
            setattr(robot.workspace, key, value)
        except (_fem.InputError, AttributeError, ValueError, TypeError) as err:
            raise PolicyUnavailable(
                f"{policy}: {key} = {value!r} is not in this build ({err})"
            ) from None


def measure_policy(
    proto: Robot,
    policy: str,
    cmds: np.ndarray,
    warmup: int,
    *,
    budget: float = math.inf,
    min_steps: int = 10,
    j_every: int = 1,
    increment: float = INCREMENT,
    on_step: Callable[[], None] | None = None,
    model_step: Callable[[Any], ModelStep] = stale_step,
) -> Run:
    """Time one factor policy: ramp to the circle, `warmup` untimed steps, then the rest.

    Parameters
    ----------
    proto : Robot
        The robot whose model is benchmarked; its own state is not touched (the run uses a
        new workspace, and J is checked on another).
    policy : str
        A key of `POLICIES`.
    cmds : numpy.ndarray
        The commands (see `commands`): the first `warmup` are untimed.
    warmup : int
        Untimed steps after the ramp.
    budget, min_steps : float, int
        See `time_steps`.
    j_every : int
        Check J at every `j_every`-th timed step.
    increment : float
        Largest cable increment of the ramp (m).
    on_step : callable, optional
        Called after each warm-up step, timed step and J check.
    model_step : callable
        Makes the step to time from the run's robot (before its ramp): `stale_step`, or the
        controllers' step of ``softservo.cli.bench_steps.exact_jacobian_step``.

    Returns
    -------
    Run
        The timed steps, with ``j_error`` filled and the warm-up steps' effectors.

    Raises
    ------
    PolicyUnavailable
        If the core does not know the policy.
    """
    robot = proto.spawn()
    apply_policy(robot, policy)
    robot.workspace.rtol = RTOL
    step = model_step(robot)
    ramp_to_circle(robot, increment)
    run, warm = Run("softservo", policy), Run("warmup", policy)
    time_steps(robot, warm, cmds[:warmup], on_step=on_step, model_step=step)
    kept: list[tuple[int, np.ndarray, np.ndarray]] = []
    time_steps(robot, run, cmds, warmup, kept, budget, min_steps, on_step, step)
    run.effector.update(warm.effector)
    checker = proto.spawn()
    checker.workspace.factor_policy = "every_iteration"
    checker.workspace.rtol = RTOL
    run.j_error = j_errors(checker, cmds, kept[::j_every], on_step)
    return run


def machine() -> dict[str, Any]:
    """The machine and software a benchmark ran on, with the load average now."""
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "openblas_found": bool(_fem.openblas_found()),
        "load_average_start": list(os.getloadavg()),
    }


def rss_bytes() -> int | None:
    """Resident set size of this process now (bytes), from /proc/self/statm; None elsewhere.

    Examples
    --------
    >>> size = rss_bytes()
    >>> size is None or size > 0
    True
    """
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
    except (OSError, IndexError, ValueError):
        return None
    return pages * os.sysconf("SC_PAGE_SIZE")


def peak_rss_bytes() -> int:
    """Largest resident set size of this process so far (bytes; ``getrusage``).

    Examples
    --------
    >>> peak_rss_bytes() > 0
    True
    """
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(peak) * (1 if sys.platform == "darwin" else 1024)
