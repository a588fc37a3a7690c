"""[reduction] round trip, stale bases refused, bad files named."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

import softservo
from softservo import SceneError
from softservo.builtin import meshes_dir
from softservo.reduction import ReducedRobot


def scene_copy(tmp_path: Path, basis_file: Path | None, edit=lambda text: text) -> Path:
    """The built-in Diamond's scene file in tmp_path, with a [reduction] table and edits."""
    src = meshes_dir()
    shutil.copy(src / "diamond.vtu", tmp_path / "diamond.vtu")
    text = edit((src / "diamond.toml").read_text())
    if basis_file is not None:
        text += f'\n[reduction]\nfile = "{basis_file.name}"\n'
        if basis_file.parent != tmp_path:
            shutil.copy(basis_file, tmp_path / basis_file.name)
    path = tmp_path / "robot.toml"
    path.write_text(text)
    return path


def test_reduction_table_round_trip(tmp_path, diamond_basis_file):
    path = scene_copy(tmp_path, diamond_basis_file)
    scene = softservo.read_scene(path)
    assert scene.reduction_file == tmp_path / diamond_basis_file.name
    robot = softservo.load_scene(path)
    assert isinstance(robot, ReducedRobot)
    direct = softservo.reduction.load_reduced(softservo.find_scene("diamond"), diamond_basis_file)
    cmd = np.array([3e-3, 1e-3, 2e-3, 0.5e-3])
    robot.set_cable_displacement(cmd)
    direct.set_cable_displacement(cmd)
    assert np.array_equal(robot.effector_position(), direct.effector_position())
    assert softservo.load_scene("diamond").__class__ is softservo.Robot


@pytest.mark.parametrize(
    ("old", "new", "part"),
    [
        ("young_modulus = 180e3", "young_modulus = 200e3", "material"),
        ("attach = [[0.0, 97.0, 45.0]]", "attach = [[0.0, 96.0, 45.0]]", "cables"),
        ("box_max = [15.0, 15.0, 10.0]", "box_max = [20.0, 20.0, 10.0]", "fixed"),
        ("acceleration = [0.0, 0.0, -9.81]", "acceleration = [0.0, 0.0, -9.8]", "gravity"),
    ],
)
def test_a_stale_basis_is_refused(tmp_path, diamond_basis_file, old, new, part):
    def edit(text: str) -> str:
        assert old in text
        return text.replace(old, new, 1)

    path = scene_copy(tmp_path, diamond_basis_file, edit)
    with pytest.raises(SceneError, match=rf"built for another model.*different {part}"):
        softservo.load_scene(path)


def test_another_mesh_is_refused(tmp_path, diamond_basis_file):
    path = scene_copy(tmp_path, diamond_basis_file)
    shutil.copy(meshes_dir() / "diamond_fine.vtu", tmp_path / "diamond.vtu")
    with pytest.raises(SceneError, match="different mesh"):
        softservo.load_scene(path)


def test_missing_and_broken_files_are_named(tmp_path, diamond_basis_file):
    missing = scene_copy(tmp_path, None, lambda t: t + '\n[reduction]\nfile = "none.npz"\n')
    with pytest.raises(SceneError, match=r"none\.npz does not exist"):
        softservo.load_scene(missing)
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    bad = scene_copy(tmp_path, None, lambda t: t + '\n[reduction]\nfile = "bad.npz"\n')
    with pytest.raises(SceneError, match=r"bad\.npz: not a reduced model file"):
        softservo.load_scene(bad)
    typo = scene_copy(tmp_path, None, lambda t: t + '\n[reduction]\nfiles = "x.npz"\n')
    with pytest.raises(SceneError, match=r"robot.toml:\d+: unknown key"):
        softservo.read_scene(typo)
