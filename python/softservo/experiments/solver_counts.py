"""How many Newton iterations the equilibrium solves of a control step took, for the log.

The model and the simulated robot each solve one quasi-static equilibrium per control step
(at most). Their last solve's statistics (`softservo._fem.SolveStats`, a dict for the
reduced robot) say how many Newton iterations it took; `newton_iterations` reads them from
the model robot or, through ``plant.robot``, from the simulated robot's FEM instance.
"""

from __future__ import annotations

from typing import Any


def _stats_of(obj: object) -> Any:
    """The last solve's statistics of a model robot or a simulated robot, or None."""
    stats = getattr(obj, "stats", None)
    if stats is None:  # a simulated robot: its FEM plant's robot
        stats = getattr(getattr(getattr(obj, "plant", None), "robot", None), "stats", None)
    return stats


def newton_iterations(obj: object) -> int | None:
    """Newton iterations of the last equilibrium solve of ``obj``, None when it does not say.

    ``obj`` is a `softservo.Robot` (``stats.iterations``), a reduced robot (``stats`` is a
    dict) or a simulated robot of `softservo.plant` (``plant.robot.stats``); an object
    without solver statistics (an analytic model, hardware) gives None.

    Examples
    --------
    >>> import numpy as np, softservo
    >>> robot = softservo.load_scene("finger")
    >>> robot.set_cable_displacement(np.array([0.002]))
    >>> newton_iterations(robot) >= 1, newton_iterations(object())
    (True, None)
    """
    stats = _stats_of(obj)
    if stats is None:
        return None
    if isinstance(stats, dict):
        value = stats.get("iterations")
    else:
        value = getattr(stats, "iterations", None)
    return None if value is None else int(value)
