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


def plant_overrides(
    scene: Scene,
    *,
    latency: int | None = None,
    noise_mm: float | None = None,
    modulus_scale: float | None = None,
    attach_offset_mm: tuple[float, float, float] | None = None,
) -> dict[str, dict[str, Any]]:
    """Overrides of the simulated robot's ``[plant]`` and ``[sensor]`` tables (values given only).

    Parameters
    ----------
    scene : Scene
        The model's scene: its modulus and length unit turn the values into the file's form.
    latency : int, optional
        Measurement latency (steps).
    noise_mm : float, optional
        Sensor noise σ per axis (mm).
    modulus_scale : float, optional
        The plant's Young's modulus as a multiple of the model's.
    attach_offset_mm : (float, float, float), optional
        Added to every cable attachment point of the plant (mm).

    Examples
    --------
    >>> from softservo import find_scene
    >>> plant_overrides(find_scene("diamond"), latency=1, modulus_scale=1.0)["sensor"]
    {'latency': 1}
    """
    mm = 1e-3 / scene.unit_scale  # one millimetre in the scene's length unit
    sensor: dict[str, Any] = {}
    if latency is not None:
        sensor["latency"] = int(latency)
    if noise_mm is not None:
        sensor["noise"] = float(noise_mm) * mm
    plant: dict[str, Any] = {}
    if modulus_scale is not None:
        plant["young_modulus"] = float(modulus_scale) * scene.young_modulus
    if attach_offset_mm is not None:
        plant["attach_offset"] = [float(v) * mm for v in attach_offset_mm]
    tables = {"plant": plant, "sensor": sensor}
    return {name: table for name, table in tables.items() if table}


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
