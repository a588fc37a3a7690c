"""The plant's own FEM instance: the model's scene made wrong in declared ways.

`plant_scene` derives the plant's scene from the model's (another mesh in the same frame,
another law and material, the cable attachment points moved); `FemPlant` settles it under
gravity (`settle`) and solves its quasi-static equilibrium for given cable displacements and
external loads.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from softservo import _fem
from softservo.plant.config import DEFAULT_ATTACH_SHIFT, PlantConfig
from softservo.plant.loads import Embedding, LoadSchedule, embed_point
from softservo.robot import Robot
from softservo.scene import CableSpec, Scene
from softservo.toml_check import SceneError

#: Sub-steps tried, in turn, when a solve fails right after the external load changed.
LOAD_SUBSTEPS = (4, 16)
#: The factor policy of the settle from the unloaded mesh (Newton's method: `settle`).
SETTLE_FACTOR_POLICY = "every_iteration"
#: Fractions of gravity and of the loads of the settle's load steps, when Newton's method
#: fails at full gravity at once (the Neo-Hookean Trunk: 3.0 s of CPU at once with the
#: core's sub-steps, 0.74 s in these four steps; docs/plant.md).
SETTLE_LOAD_STEPS = (0.25, 0.5, 0.75, 1.0)
#: Newton iterations of the settle's attempt at full gravity at once (the Diamond's and the
#: Finger's plants settle in 4-5; the Neo-Hookean Trunk's diverges from the first).
SETTLE_AT_ONCE_ITERATIONS = 8


class PlantSettleError(_fem.FemError):
    """The plant found no equilibrium at rest under gravity (names the scene and the plant).

    A `softservo.FemError`, so the command line reports it as it reports the core's errors.
    """


def plant_scene(model_scene: Scene, config: PlantConfig) -> Scene:
    """The plant's scene: the model's, with the mesh, material and cables of ``config``.

    The plant's mesh is placed by the model scene's ``rotation_deg``/``translation`` (it
    must be in the same file frame as the model's mesh).
    """
    cables = tuple(_moved_cable(c, config.attach_offset) for c in model_scene.cables)
    return replace(
        model_scene,
        name=f"{model_scene.name} (plant)",
        mesh_file=config.mesh if config.mesh is not None else model_scene.mesh_file,
        law=config.law,
        young_modulus=config.young_modulus,
        poisson_ratio=config.poisson_ratio,
        cables=cables,
        solver={**model_scene.solver, **config.solver},
    )


def _moved_cable(cable: CableSpec, offset: np.ndarray | None) -> CableSpec:
    """The cable with its attachment points moved.

    By ``offset`` (m) or, if None, towards its pull point by `DEFAULT_ATTACH_SHIFT` along its
    first segment of non-zero length.
    """
    attach = np.asarray(cable.attach, dtype=np.float64)
    if offset is not None:
        return replace(cable, attach=attach + np.asarray(offset)[None, :])
    path = np.vstack([np.asarray(cable.pull_point, dtype=np.float64)[None, :], attach])
    for segment in np.diff(path, axis=0):
        length = float(np.linalg.norm(segment))
        if length > 0.0:
            return replace(cable, attach=attach - (DEFAULT_ATTACH_SHIFT / length) * segment)
    return replace(cable, attach=attach)  # all its points coincide: nothing to move along


def settle(robot: Robot) -> int:
    """Rest mesh, cables at zero, then the equilibrium under gravity by Newton's method.

    The settle is one solve far from its start (the unloaded mesh), where a factor kept
    from an earlier state is no use: it runs with `SETTLE_FACTOR_POLICY` whatever the
    plant's policy for its steps, which comes back afterwards (the last factor is the
    settled state's). Newton first goes to full gravity at once, without sub-steps; if that
    fails (within `SETTLE_AT_ONCE_ITERATIONS`), gravity and the external loads are applied
    in the load steps `SETTLE_LOAD_STEPS`, each solved with the plant's own sub-steps and
    fall-backs.

    Returns
    -------
    int
        The number of load steps the settle took: 1 at once, else ``len(SETTLE_LOAD_STEPS)``.

    Raises
    ------
    PlantSettleError
        If no equilibrium at rest is found; the message names the plant's scene, law and
        material, and the core's error.
    """
    ws = robot.workspace
    steps = ws.settings
    newton = ws.settings
    newton.factor_policy = SETTLE_FACTOR_POLICY
    at_once = ws.settings
    at_once.factor_policy = SETTLE_FACTOR_POLICY
    at_once.max_bisections = 0
    at_once.max_iterations = min(steps.max_iterations, SETTLE_AT_ONCE_ITERATIONS)
    at_once.globalization = "off"
    loads = np.array(ws.external_forces)
    zero = np.zeros(robot.n_actuators)
    try:
        ws.settings = at_once
        ws.reset()
        ws.set_cable_displacement(zero)
        return 1
    except _fem.FemError:
        try:
            ws.settings = newton
            ws.reset()
            for scale in SETTLE_LOAD_STEPS:
                ws.external_forces = scale * loads
                ws.set_load_scale(scale)
                ws.set_cable_displacement(zero)
            return len(SETTLE_LOAD_STEPS)
        except _fem.FemError as err:
            ws.external_forces = loads
            raise _settle_error(robot, err) from None
    finally:
        ws.settings = steps


def _settle_error(robot: Robot, err: Exception) -> PlantSettleError:
    scene = robot.scene
    return PlantSettleError(
        f"the simulated robot of {scene.path or scene.name} found no equilibrium at rest under "
        f"gravity, at once or in {len(SETTLE_LOAD_STEPS)} load steps ({scene.law} law, "
        f"E = {scene.young_modulus:g} Pa, nu = {scene.poisson_ratio:g}): {err}. Set its "
        "[plant] law, young_modulus or mesh (docs/plant.md)"
    )


class _SettledRobot(Robot):
    """A `Robot` whose reset is the plant's `settle` (Newton from the unloaded mesh).

    A reset that finds the robot still in the state of its last settle (same positions,
    cables at zero, same loads) does not solve again: building a simulated robot resets it
    three times (the robot, the plant, the servos and sensor), and each settle is the most
    expensive solve of a run.
    """

    settle_steps = 0  #: load steps of the last settle (`settle`)
    settles = 0  #: settles solved since construction
    _settled: tuple[np.ndarray, np.ndarray] | None = None

    def reset(self) -> None:
        """Rest mesh, cables at zero, then `settle` under gravity (unless still settled)."""
        ws = self.workspace
        if self._settled is not None and not np.any(ws.cable_command):
            positions, forces = self._settled
            if np.array_equal(ws.positions, positions) and np.array_equal(
                ws.external_forces, forces
            ):
                return
        self._settled = None
        self.settle_steps = settle(self)
        self.settles += 1
        self._settled = (np.array(ws.positions), np.array(ws.external_forces))


class FemPlant:
    """The plant's FEM robot plus its external loads.

    Parameters
    ----------
    model_scene : softservo.Scene
        The controller's model scene.
    config : PlantConfig
        How the plant differs.

    Attributes
    ----------
    scene : softservo.Scene
        The plant's scene (`plant_scene`).
    robot : softservo.Robot
        Its FEM robot (mesh, law, material, cables of the plant); its ``settle_steps`` is
        the number of load steps of the last settle (`settle`).
    loads : LoadSchedule
        External loads over time.
    """

    def __init__(self, model_scene: Scene, config: PlantConfig) -> None:
        self.config = config
        self.scene = plant_scene(model_scene, config)
        self.robot = _SettledRobot(self.scene)
        embeddings = [self._embed(load.point, k) for k, load in enumerate(config.loads)]
        self.loads = LoadSchedule(config.loads, embeddings, self.robot.n_nodes)
        self._forces = np.zeros((self.robot.n_nodes, 3))
        self.reset()

    def _embed(self, point: np.ndarray | None, k: int) -> Embedding:
        model = self.robot.model
        if point is None:
            if model.n_effector_dofs == 0:
                raise ValueError("[plant.load] without a point needs an effector to act on")
            e = model.effector_embedding(0)
            return Embedding(int(e["element"]), np.asarray(e["nodes"]), np.asarray(e["weights"]))
        try:
            return embed_point(model, point, f"[plant.load] #{k} point")
        except _fem.InputError as err:
            raise SceneError(f"{self.scene.path}: {err}") from None

    def reset(self, t: float = 0.0) -> None:
        """Rest mesh, cables at zero, the loads of time ``t``, then equilibrium (`settle`)."""
        self._forces = self.loads.nodal_forces(t)
        self.robot.workspace.external_forces = self._forces
        self.robot.reset()

    def solve(self, cable_displacement: np.ndarray, t: float) -> None:
        """Equilibrium at these cable displacements (m) under the loads of time ``t`` (s)."""
        forces = self.loads.nodal_forces(t)
        if np.array_equal(forces, self._forces):
            self.robot.set_cable_displacement(cable_displacement)
            return
        previous, self._forces = self._forces, forces
        self.robot.workspace.external_forces = forces
        try:
            self.robot.set_cable_displacement(cable_displacement)
        except (_fem.ConvergenceError, _fem.InvertedElementError):
            # The core bisects commands, not loads: step a large load change in gradually.
            self._substep_load(previous, forces, cable_displacement)

    def _substep_load(self, start: np.ndarray, end: np.ndarray, cable: np.ndarray) -> None:
        ws = self.robot.workspace
        cmd0 = np.array(ws.cable_command)
        for n in LOAD_SUBSTEPS:
            try:
                for s in np.arange(1, n + 1) / n:
                    ws.external_forces = start + s * (end - start)
                    self.robot.set_cable_displacement(cmd0 + s * (cable - cmd0))
                return
            except (_fem.ConvergenceError, _fem.InvertedElementError):
                if n == LOAD_SUBSTEPS[-1]:
                    ws.external_forces = end
                    raise
        # unreachable: the loop returns or raises

    @property
    def effector_points(self) -> np.ndarray:
        """True effector points (n_effectors, 3) in m."""
        return np.asarray(self.robot.effector_position()).reshape(-1, 3)
