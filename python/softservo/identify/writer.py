"""Write an identified scene: a complete scene file, the original's with the fitted values.

Every table of the original is written again, in its length unit: mesh (its file referred
to relative to the new file), material, gravity, solver, fixed nodes, effectors, cables,
``[plant]``, ``[sensor]`` and ``[control]``. A ``[reduction]`` table is left out (its basis
was built for the uncalibrated model, and its fingerprint would refuse the new one). A
frame correction moves the whole scene, gravity included, into the tracker's frame: the
mesh placement, the cable and effector points, and the fixed box becomes the list of the
nodes it selected. A header comment says what was identified from which runs.
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w
from scipy.spatial.transform import Rotation

from softservo.scene import Scene, fixed_node_indices


def relative_path(target: Path, folder: Path) -> str:
    """``target`` relative to ``folder``; absolute when they share no folder but the root.

    (A calibration in /tmp of a scene installed under /opt names the scene absolutely;
    one kept beside its scene moves with it.)
    """
    target, folder = Path(target).resolve(), Path(folder).resolve()
    try:
        if Path(os.path.commonpath([target, folder])) == Path(target.anchor):
            return target.as_posix()
        return Path(os.path.relpath(target, folder)).as_posix()
    except ValueError:  # another drive
        return str(target)


def transformed(scene: Scene, rot: np.ndarray, t: np.ndarray) -> Scene:
    """The scene moved rigidly: every point p to R p + t (m), gravity to R g.

    The fixed box, which would no longer be axis-aligned, becomes the nodes it selects.
    """
    if np.allclose(rot, np.eye(3)) and not np.any(t):
        return scene
    mesh = scene.load_mesh()
    fixed = fixed_node_indices(scene, mesh.points)
    placed = Rotation.from_euler("xyz", scene.rotation_deg, degrees=True).as_matrix()
    new_rot = Rotation.from_matrix(rot @ placed).as_euler("xyz", degrees=True)

    def move(p: np.ndarray) -> np.ndarray:
        return np.asarray(p, dtype=np.float64) @ rot.T + t

    return replace(
        scene,
        rotation_deg=new_rot,
        translation=move(scene.translation),
        gravity=rot @ np.asarray(scene.gravity, dtype=np.float64),
        fixed_box=None,
        fixed_nodes=fixed,
        cables=tuple(
            replace(c, pull_point=move(c.pull_point), attach=move(c.attach)) for c in scene.cables
        ),
        effectors=tuple(replace(e, point=move(e.point)) for e in scene.effectors),
    )


def _floats(values: Any, scale: float = 1.0) -> list[Any]:
    arr = np.asarray(values, dtype=np.float64) / scale
    return arr.tolist()


def scene_tables(scene: Scene, folder: Path) -> dict[str, Any]:
    """The scene as TOML tables in its length unit, paths relative to ``folder``."""
    u = scene.unit_scale
    mesh: dict[str, Any] = {
        "file": relative_path(scene.mesh_file, folder),
        "rotation_deg": _floats(scene.rotation_deg),
        "translation": _floats(scene.translation, u),
    }
    if np.isfinite(scene.embed_tolerance):
        mesh["embed_tolerance"] = scene.embed_tolerance / u
    material: dict[str, Any] = {
        "law": scene.law,
        "young_modulus": float(scene.young_modulus),
        "poisson_ratio": float(scene.poisson_ratio),
    }
    if np.isfinite(scene.total_mass):
        material["total_mass"] = float(scene.total_mass)
    else:
        material["density"] = float(scene.density)
    fixed: dict[str, Any] = {}
    if scene.fixed_box is not None:
        fixed["box_min"], fixed["box_max"] = (_floats(b, u) for b in scene.fixed_box)
    if len(scene.fixed_nodes):
        fixed["nodes"] = [int(n) for n in scene.fixed_nodes]
    out: dict[str, Any] = {"length_unit": scene.length_unit, "name": scene.name, "mesh": mesh}
    out["material"] = material
    out["gravity"] = {"acceleration": _floats(scene.gravity)}
    if scene.solver:
        out["solver"] = dict(scene.solver)
    out["fixed"] = fixed
    out["effector"] = [{"name": e.name, "point": _floats(e.point, u)} for e in scene.effectors]
    out["cable"] = [_cable(c, u) for c in scene.cables]
    plant = _plant(scene, folder)
    if plant:
        out["plant"] = plant
    if scene.sensor:
        out["sensor"] = dict(scene.sensor)
    control = _control(scene)
    if control:
        out["control"] = control
    return out


def _cable(cable: Any, u: float) -> dict[str, Any]:
    out = {
        "name": cable.name,
        "pull_point": _floats(cable.pull_point, u),
        "attach": _floats(cable.attach, u),
    }
    if np.isfinite(cable.max_displacement):
        out["max_displacement"] = cable.max_displacement / u
    if cable.spool_scale != 1.0:
        out["spool_scale"] = float(cable.spool_scale)
    return out


def _plant(scene: Scene, folder: Path) -> dict[str, Any]:
    plant = dict(scene.plant)
    if "mesh" in plant and not Path(plant["mesh"]).is_absolute():
        base = Path(scene.path).parent if scene.path is not None else Path.cwd()
        plant["mesh"] = relative_path(base / plant["mesh"], folder)
    return plant


def _control(scene: Scene) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if scene.control_axes:
        out["axes"] = ["xyz"[i % 3] + (str(i // 3) if i >= 3 else "") for i in scene.control_axes]
    if scene.control_allocation:
        out["allocation"] = scene.control_allocation
    if scene.control_plane:
        out["plane"] = scene.control_plane
    if scene.control_radius is not None:
        out["radius"] = scene.control_radius / scene.unit_scale
    if scene.control_lift is not None:
        out["lift"] = scene.control_lift / scene.unit_scale
    if scene.control_loss_mode:
        out["loss_mode"] = scene.control_loss_mode
    return out


def write_scene(scene: Scene, path: str | Path, header: list[str]) -> Path:
    """Write ``scene`` to ``path`` (a complete scene file) under the comment ``header``.

    The file is written whole (a temporary file renamed over it).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = "".join(f"# {line}".rstrip() + "\n" for line in header)
    text += "\n" + tomli_w.dumps(scene_tables(scene, path.parent))
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)
    return path
