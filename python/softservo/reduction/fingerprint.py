"""Fingerprints of what a reduced basis was built for: mesh, material, cables, fixed nodes...

A basis is only valid for the model it was sampled from. Each part is hashed on its own so
that a refusal can say which part changed. Everything is taken from the scene and its placed
mesh (no full model is built to check a basis).
"""

from __future__ import annotations

import hashlib

import numpy as np

from softservo.mesh_io import TetMesh
from softservo.scene import Scene, fixed_node_indices

#: The parts of a model a basis depends on, in the order they are reported.
PARTS = ("mesh", "material", "fixed", "gravity", "cables", "effectors")


def _digest(*items: object) -> str:
    h = hashlib.sha256()
    for item in items:
        if isinstance(item, np.ndarray):
            arr = np.ascontiguousarray(item)
            h.update(str(arr.dtype).encode() + str(arr.shape).encode())
            h.update(arr.tobytes())
        else:
            h.update(repr(item).encode())
        h.update(b"|")
    return h.hexdigest()[:16]


def scene_fingerprint(scene: Scene, mesh: TetMesh) -> dict[str, str]:
    """One short hash per part of the model a scene describes (see `PARTS`).

    Parameters
    ----------
    scene : Scene
        The scene.
    mesh : TetMesh
        Its mesh placed in the world frame (``scene.load_mesh()``).

    Returns
    -------
    dict
        part -> hex digest.
    """
    points = np.asarray(mesh.points, dtype=np.float64)
    cables = [
        (c.name, np.asarray(c.pull_point), np.asarray(c.attach), float(c.max_displacement))
        for c in scene.cables
    ]
    material = (
        scene.law,
        scene.young_modulus,
        scene.poisson_ratio,
        scene.total_mass,
        scene.density,
    )
    return {
        "mesh": _digest(points, np.asarray(mesh.tets, dtype=np.int64)),
        "material": _digest(*[float(v) if not isinstance(v, str) else v for v in material]),
        "fixed": _digest(fixed_node_indices(scene, points)),
        "gravity": _digest(np.asarray(scene.gravity, dtype=np.float64)),
        "cables": _digest(*[item for cable in cables for item in cable], scene.embed_tolerance),
        "effectors": _digest(*[(e.name, np.asarray(e.point)) for e in scene.effectors]),
    }


def mismatches(expected: dict[str, str], found: dict[str, str]) -> list[str]:
    """The parts whose hashes differ (or are missing), in `PARTS` order."""
    return [p for p in PARTS if expected.get(p) != found.get(p)]
