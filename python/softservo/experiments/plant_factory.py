"""Where the runner gets its simulated robot, and how it reads the robot's ground truth.

The simulated robot comes from `softservo.plant` (the higher-fidelity FEM plant with its
actuator and sensor imperfections). The runner only needs two things of it: the robot
interface (``read``, ``send``, sizes, ``dt``) for the controller, and the ground truth for
the metrics: both together are `softservo.interface.SimulatedPlant` (docs/contracts.md,
"Robot interface").
"""

from __future__ import annotations

from typing import Any

import numpy as np

from softservo.interface import SimulatedPlant
from softservo.scene import Scene


class PlantUnavailableError(RuntimeError):
    """The simulated robot package is not installed in this build."""


def build_plant(
    scene: Scene,
    sensor: str = "ideal",
    loss: tuple[tuple[int, int], ...] = (),
    seed: int = 0,
    overrides: dict[str, Any] | None = None,
) -> SimulatedPlant:
    """The default simulated robot of `scene` (`softservo.plant.make_simulated_robot`).

    Parameters
    ----------
    scene : Scene
        The robot's scene; its ``[plant]`` and ``[sensor]`` tables say how the plant differs
        from the model.
    sensor : {"ideal", "camera"}
        Marker positions plus noise, or the virtual camera chain.
    loss : tuple of (int, int)
        Half-open read-step intervals without markers.
    seed : int
        Seed of every random effect.
    overrides : dict, optional
        ``{"plant": {...}, "sensor": {...}}`` replacing the scene's tables key by key (scene
        file form and units, e.g. ``{"sensor": {"latency": 1, "noise": 0.0}}``).
    """
    try:
        from softservo import plant
    except ImportError as exc:  # pragma: no cover - depends on the build
        raise PlantUnavailableError(
            f"the simulated robot (softservo.plant) is not available: {exc}"
        ) from None
    return plant.make_simulated_robot(
        scene, sensor=sensor, seed=seed, loss=list(loss), overrides=overrides or None
    )


def sensor_overrides(latency: int | None = None, noise_mm: float | None = None) -> dict:
    """Overrides of the simulated robot's ``[sensor]`` table (only the values given)."""
    table: dict[str, Any] = {}
    if latency is not None:
        table["latency"] = int(latency)
    if noise_mm is not None:
        table["noise"] = float(noise_mm)
    return {"sensor": table} if table else {}


def simulated(robot: object) -> SimulatedPlant:
    """``robot`` as a `SimulatedPlant`; a clear error when it has no ground truth.

    The runner's metrics and the stability analysis need ``truth()`` and
    ``true_jacobian()`` (docs/contracts.md, "Robot interface"); a hardware robot has neither.
    """
    if not isinstance(robot, SimulatedPlant):
        raise ValueError(
            f"{type(robot).__name__} has no truth() accessor: metrics need the ground truth "
            "of a simulated robot (truth() and true_jacobian(), softservo.interface.SimulatedPlant)"
        )
    return robot


def truth_of(robot: SimulatedPlant) -> np.ndarray:
    """The robot's true effector position (m), for metrics only."""
    return np.array(robot.truth().effector, dtype=np.float64).reshape(-1)


def true_tension(robot: SimulatedPlant) -> np.ndarray | None:
    """The robot's true cable tensions (N), or None when it does not know them."""
    tension = robot.truth().cable_tension
    return None if tension is None else np.array(tension, dtype=np.float64).reshape(-1)


def true_jacobian(robot: SimulatedPlant) -> np.ndarray:
    """The simulated robot's true Jacobian J now (Theorem 1's γ)."""
    return np.array(robot.true_jacobian(), dtype=np.float64)
