"""The robot of a set of local bases: the `softservo.Robot` contract, one region at a time.

Each region of the command box has its own reduced model (`local_file`); the robot keeps one
`ReducedRobot` per region and solves a command in the region `LocalBasis.region_of` chooses
(with hysteresis). A region's robot starts from its own last equilibrium (the regions' reduced
coordinates are in different bases), so the first solve after a switch takes a few more
Newton iterations; every reading is the current region's. Controllers and the predictor use it
unchanged.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from softservo.reduction.basis_file import ReducedBasis
from softservo.reduction.fingerprint import scene_fingerprint
from softservo.reduction.local_file import LocalBasis, check_local_fingerprint, load_local
from softservo.reduction.robot import ReducedRobot
from softservo.scene import Scene


class _States:
    """The regions' `ReducedState` s as one: settings go to all, readings from the current."""

    def __init__(self, robot: LocalReducedRobot) -> None:
        object.__setattr__(self, "_robot", robot)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._robot.current.state, name)

    def __setattr__(self, name: str, value: Any) -> None:
        for r in self._robot.robots:
            setattr(r.state, name, value)


class LocalReducedRobot:
    """A robot whose equilibrium, effector, Waa, Wea and J come from local reduced bases.

    Same methods as `softservo.Robot` (lengths in m, forces in N).

    Parameters
    ----------
    scene : Scene
        The scene the bases were built for.
    local : LocalBasis
        The bases (`load_local`), already checked against the scene.
    robots : list of ReducedRobot, optional
        Existing robots of the regions whose cores to share (`spawn`).
    """

    def __init__(
        self, scene: Scene, local: LocalBasis, robots: list[ReducedRobot] | None = None
    ) -> None:
        self.scene = scene
        self.local = local
        self.robots = (
            [r.spawn() for r in robots]
            if robots is not None
            else [ReducedRobot(scene, part) for part in local.parts]
        )
        self.region = local.region_of(np.zeros(len(local.scale)))
        #: Region switches since the last `reset`.
        self.switches = 0
        self._switched = False

    @property
    def current(self) -> ReducedRobot:
        """The robot of the current region."""
        return self.robots[self.region]

    @property
    def state(self) -> _States:
        """The regions' states: setting ``rtol`` (and other settings) sets it in every region."""
        return _States(self)

    @property
    def basis(self) -> ReducedBasis:
        """The current region's basis."""
        return self.current.basis

    # Sizes.
    @property
    def n_actuators(self) -> int:
        """Number of cables."""
        return self.current.n_actuators

    @property
    def n_effector_dofs(self) -> int:
        """Length of the effector vector (3 per effector point)."""
        return self.current.n_effector_dofs

    @property
    def n_nodes(self) -> int:
        """Number of mesh nodes."""
        return self.current.n_nodes

    @property
    def n_elements(self) -> int:
        """Number of tetrahedra of the mesh."""
        return self.current.n_elements

    @property
    def n_sampled_elements(self) -> int:
        """Elements the current region's hyper-reduced model evaluates (ECSW)."""
        return self.current.n_sampled_elements

    @property
    def modes(self) -> int:
        """Reduced coordinates of the current region."""
        return self.current.modes

    @property
    def regions(self) -> int:
        """Number of regions."""
        return len(self.robots)

    @property
    def cable_names(self) -> list[str]:
        """Cable names in actuator order."""
        return self.current.cable_names

    @property
    def effector_names(self) -> list[str]:
        """Effector names; effector k owns entries 3k..3k+2 of the effector vector."""
        return self.current.effector_names

    @property
    def max_displacement(self) -> np.ndarray:
        """Largest allowed displacement of each cable (m)."""
        return self.current.max_displacement

    # State changes.
    def reset(self) -> None:
        """Rest shape, zero cable displacements, equilibrium under gravity (every region)."""
        for r in self.robots:
            r.reset()
        self.region = self.local.region_of(np.zeros(self.n_actuators))
        self.switches = 0
        self._switched = False

    def _switch(self, region: int) -> None:
        self._switched = region != self.region
        if self._switched:
            self.switches += 1
        self.region = region

    def set_cable_displacement(self, delta_a: np.ndarray) -> None:
        """Command absolute cable displacements (m, positive = pulled) and solve equilibrium.

        Solved in the region of the command. A cable goes slack rather than push. On a failed
        solve the robot keeps its region and last equilibrium, and the core's error is raised.
        """
        delta = np.asarray(delta_a, dtype=np.float64)
        region = self.local.region_of(delta, self.region)
        self.robots[region].set_cable_displacement(delta)
        self._switch(region)

    def set_cable_force(self, tension: np.ndarray) -> None:
        """Command cable tensions (N, >= 0), shape (n_actuators,), and solve equilibrium.

        Solved in the current region; if the cable displacements reached belong to another
        region, solved again there.
        """
        force = np.asarray(tension, dtype=np.float64)
        self.current.set_cable_force(force)
        region = self.local.region_of(self.current.cable_displacement(), self.region)
        if region != self.region:
            self.robots[region].set_cable_force(force)
        self._switch(region)

    # Readings.
    def effector_position(self) -> np.ndarray:
        """Effector positions (m), shape (n_effector_dofs,)."""
        return self.current.effector_position()

    def cable_displacement(self) -> np.ndarray:
        """Current cable displacements L0 - L (m), shape (n_actuators,)."""
        return self.current.cable_displacement()

    def cable_tension(self) -> np.ndarray:
        """Current cable tensions (N, >= 0), shape (n_actuators,)."""
        return self.current.cable_tension()

    def node_positions(self) -> np.ndarray:
        """Node positions (m), shape (n_nodes, 3), from the current region's basis."""
        return self.current.node_positions()

    def compliance(self, fresh: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(Waa, Wea) at the current equilibrium (m/N), from the current region's tangent."""
        return self.current.compliance(fresh)

    def jacobian(self, fresh: bool = True) -> np.ndarray:
        """J = Wea Waa⁻¹ at the current equilibrium, shape (n_effector_dofs, n_actuators)."""
        return self.current.jacobian(fresh)

    @property
    def stats(self) -> dict[str, Any]:
        """What the last solve did, with its ``region`` and whether it ``switched`` there."""
        return dict(self.current.stats, region=self.region, switched=self._switched)

    def spawn(self) -> LocalReducedRobot:
        """A new robot sharing this one's reduced models, with its own states."""
        return LocalReducedRobot(self.scene, self.local, robots=self.robots)


def load_local_reduced(scene: Scene, path: str | Path, scene_label: str) -> LocalReducedRobot:
    """The robot of a set of local bases, checked against `scene` (raises SceneError)."""
    local = load_local(path)
    expected = scene_fingerprint(scene, scene.load_mesh())
    check_local_fingerprint(local, expected, Path(path), scene_label)
    return LocalReducedRobot(scene, local)
