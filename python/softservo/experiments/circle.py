"""The default trajectory: the paper's circle, placed where every cable of the model stays taut.

The circle lies in the horizontal plane through the settled effector (cables at zero, under
gravity) when the model can run all of it with every cable keeping a minimum tension;
otherwise it is raised in steps of 5 mm until it can (pulling all four cables lifts the
Diamond's effector and tightens every cable). The check drives the model itself, by the
same pseudo-inverse law the controllers use, through points of the circle and reads its
tensions there.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from softservo import FemError
from softservo.control import Circle, PseudoInverseAllocation, SimulationPredictor, Trajectory
from softservo.control.predictor import ModelRobot
from softservo.experiments.spec import TrajectorySpec

#: Heights tried above the settled effector (m), lowest first.
LIFTS = tuple(0.005 * i for i in range(7))
#: Points of the circle checked, and law iterations per point.
CHECK_POINTS = 24
CHECK_ITERATIONS = 1


@dataclass(frozen=True)
class CircleChoice:
    """The trajectory picked and why.

    Attributes
    ----------
    trajectory : Trajectory
        The approach from ``start`` to the circle, then the circle.
    circle : Circle
        The circle alone.
    start : numpy.ndarray
        The settled effector (m): where the approach begins.
    lift : float
        Centre height above ``start`` (m).
    min_tension : float
        Smallest model cable tension (N) seen on the circle at that lift.
    max_reach_error : float
        Largest distance (m) between a checked circle point and the model's effector there.
    tried : tuple of (float, float)
        (lift, smallest tension) of every lift checked (NaN where the model could not run
        the circle, e.g. a cable beyond its limit).
    """

    trajectory: Trajectory
    circle: Circle
    start: np.ndarray
    lift: float
    min_tension: float
    max_reach_error: float
    tried: tuple[tuple[float, float], ...]

    def to_dict(self) -> dict:
        """JSON-ready description (mm and N)."""
        c = self.circle
        return {
            "kind": "circle",
            "radius_mm": c.radius * 1e3,
            "period_steps": c.period_steps,
            "centre_mm": (c.centre * 1e3).tolist(),
            "plane": "horizontal (xy)",
            "start_mm": (self.start * 1e3).tolist(),
            "lift_mm": self.lift * 1e3,
            "model_min_tension_n": self.min_tension,
            "model_max_reach_error_mm": self.max_reach_error * 1e3,
            "tried": [{"lift_mm": a * 1e3, "min_tension_n": t} for a, t in self.tried],
        }


def circle_tension(
    model: ModelRobot,
    circle: Circle,
    points: int = CHECK_POINTS,
    on_point: Callable[[int, int], None] | None = None,
) -> tuple[float, float]:
    """Drive the model through ``points`` points of ``circle``; smallest tension and reach error.

    Leaves the model reset (cables at zero). Raises the model's error (e.g.
    `softservo.InfeasibleCommandError` for a cable beyond its limit) if it cannot get there.
    ``on_point(i, n)`` is called before each of the n points (for a progress display).
    """
    predictor = SimulationPredictor(model, with_tension=True)
    allocator = PseudoInverseAllocation()
    start = predictor.state().effector
    first = circle.position(0)
    min_tension, reach = np.inf, 0.0
    # Walk to the circle's start in ~5 mm steps, then round it.
    n_walk = max(1, int(np.ceil(np.linalg.norm(first - start) / 0.005)))
    walk = [start + (first - start) * (i + 1) / n_walk for i in range(n_walk)]
    ring = [circle.position(round(i * circle.period_steps / points)) for i in range(points)]
    for i, target in enumerate(walk + ring):
        if on_point is not None:
            on_point(i, len(walk) + len(ring))
        for _ in range(CHECK_ITERATIONS):
            predictor.advance(predictor.allocate_towards(allocator, target, 1.0).increment)
        if i >= len(walk):
            st = predictor.state()
            assert st.tension is not None
            min_tension = min(min_tension, float(st.tension.min()))
            reach = max(reach, float(np.linalg.norm(st.effector - target)))
    model.reset()
    return min_tension, reach


class UnreachableCircleError(ValueError):
    """No placement of the requested circle keeps every cable of the model taut (bad input)."""


def default_circle(
    model: ModelRobot,
    spec: TrajectorySpec | None = None,
    on_progress: Callable[[str], None] | None = None,
) -> CircleChoice:
    """The circle of `spec` on `model`: at the settled effector, or raised until cables stay taut.

    Parameters
    ----------
    model : ModelRobot
        The controller's model (reset first, and left reset).
    spec : TrajectorySpec, optional
        Radius, period, approach; a given ``lift`` is used as is (and still checked).
    on_progress : callable, optional
        Called with a line saying which lift and point is being tried (this can take
        minutes on a soft or heavy robot).

    Raises
    ------
    UnreachableCircleError
        When no lift up to 30 mm keeps every cable at ``spec.min_tension``.
    """
    spec = spec if spec is not None else TrajectorySpec()
    model.reset()
    start = np.array(model.effector_position(), dtype=np.float64)
    lifts = (spec.lift,) if spec.lift is not None else LIFTS
    tried = []
    problem = ""
    for lift in lifts:
        circle = Circle(spec.radius, spec.period_steps, centre=start + np.array([0.0, 0.0, lift]))

        def on_point(i: int, n: int, lift: float = lift) -> None:
            if on_progress is not None:
                on_progress(f"lift {lift * 1e3:g} mm, point {i + 1} of {n}")

        try:
            tension, reach = circle_tension(model, circle, on_point=on_point)
        except (FemError, ValueError) as exc:
            model.reset()
            tried.append((lift, float("nan")))
            problem = f"; at {lift * 1e3:g} mm the model cannot run it: {exc}"
            break  # higher circles need longer pulls still
        tried.append((lift, tension))
        if tension >= spec.min_tension or spec.lift is not None:
            return CircleChoice(
                trajectory=circle.approached_from(start, spec.approach_steps),
                circle=circle,
                start=start,
                lift=lift,
                min_tension=tension,
                max_reach_error=reach,
                tried=tuple(tried),
            )
    seen = ", ".join(f"{a * 1e3:g} mm: {t:.3g} N" for a, t in tried)
    raise UnreachableCircleError(
        f"no circle of radius {spec.radius * 1e3:g} mm keeps every cable at "
        f"{spec.min_tension:g} N (smallest tension by lift: {seen}{problem})"
    )
