"""Reduced-order models: offline sampling, POD basis, ECSW hyper-reduction, online robot.

``softservo reduce SCENE --out NAME.npz`` builds a model (`reduce_scene`); a scene table
``[reduction] file = "NAME.npz"`` makes `softservo.load_scene` return a `ReducedRobot` (or,
for a set of local bases from ``softservo reduce --regions K``, a `LocalReducedRobot`).
See docs/reduction.md.
"""

from __future__ import annotations

from softservo.reduction.basis_file import ReducedBasis, load_basis
from softservo.reduction.build import ReduceOptions, reduce_scene
from softservo.reduction.fingerprint import scene_fingerprint
from softservo.reduction.loader import load_reduced
from softservo.reduction.robot import ReducedRobot

__all__ = [
    "ReduceOptions",
    "ReducedBasis",
    "ReducedRobot",
    "load_basis",
    "load_reduced",
    "reduce_scene",
    "scene_fingerprint",
]
