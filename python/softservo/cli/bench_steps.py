"""The model step as the controllers take it, for ``softservo bench``.

It lives in the CLI layer because it uses the controllers' predictor, which the model-layer
`softservo.bench` may not import.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from softservo.bench import ModelStep
from softservo.control.predictor import SimulationPredictor


def exact_jacobian_step(robot: Any) -> ModelStep:
    """The step as the controllers take it: `SimulationPredictor` with its exact-Ĵ rule.

    The solve's own factor only where it is one Newton update from the converged state, a
    fresh factorisation otherwise; Ĵ, Waa and λ read once per step.
    """
    predictor = SimulationPredictor(robot, with_tension=True)  # resets the robot

    def step(cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        predictor.command = commanded_inputs(robot)  # wherever it was put
        predictor.advance(cmd - predictor.command)
        state = predictor.state()
        return state.effector, state.jacobian

    return step


def commanded_inputs(robot: Any) -> np.ndarray:
    """Every actuator's command now: the cables' displacements, then each cavity's input.

    The workspace keeps a pressure-controlled cavity's command as its pressure (its
    ``cable_command`` entry is not it).
    """
    command = np.array(robot.workspace.cable_command, dtype=np.float64)
    n_cables = int(getattr(robot, "n_cables", command.size))
    controls = list(getattr(robot, "cavity_controls", []))
    if controls:
        pressure = np.asarray(robot.cavity_pressure(), dtype=np.float64)
        for k, control in enumerate(controls):
            if control == "pressure":
                command[n_cables + k] = pressure[k]
    return command
