"""The plant's own FEM instance: the model's scene made wrong in declared ways.

`plant_scene` derives the plant's scene from the model's (another mesh in the same frame,
another law and material, every cable attachment point moved by a fixed offset);
`FemPlant` solves its quasi-static equilibrium for given cable displacements and external
loads.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from softservo import _fem
from softservo.plant.config import PlantConfig
from softservo.plant.loads import Embedding, LoadSchedule, embed_point
from softservo.robot import Robot
from softservo.scene import Scene
from softservo.toml_check import SceneError

#: Sub-steps tried, in turn, when a solve fails right after the external load changed.
LOAD_SUBSTEPS = (4, 16)


def plant_scene(model_scene: Scene, config: PlantConfig) -> Scene:
    """The plant's scene: the model's, with the mesh, material and cables of ``config``.

    The plant's mesh is placed by the model scene's ``rotation_deg``/``translation`` (it
    must be in the same file frame as the model's mesh).
    """
    cables = tuple(
        replace(c, attach=np.asarray(c.attach) + config.attach_offset[None, :])
        for c in model_scene.cables
    )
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
        Its FEM robot (mesh, law, material, cables of the plant).
    loads : LoadSchedule
        External loads over time.
    """

    def __init__(self, model_scene: Scene, config: PlantConfig) -> None:
        self.config = config
        self.scene = plant_scene(model_scene, config)
        self.robot = Robot(self.scene)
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
        """Rest mesh, cables at zero, the loads of time ``t``, then equilibrium."""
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
