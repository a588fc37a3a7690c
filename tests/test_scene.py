"""Scene files: SOFA's Diamond scene loads unchanged; every mistake is named with file and line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import softservo
from softservo import SceneError, read_tet_mesh

BOX_SCENE = """
length_unit = "mm"

[mesh]
file = "{mesh}"

[material]
young_modulus = 1e5
poisson_ratio = 0.3
density = 1000.0

[gravity]
acceleration = [0.0, 0.0, -9.81]

[fixed]
box_min = [-1.0, -1.0, -1.0]
box_max = [0.5, 11.0, 11.0]

[[effector]]
name = "tip"
point = [40.0, 5.0, 5.0]

[[cable]]
name = "top"
pull_point = [0.0, 5.0, 10.0]
attach = [[40.0, 5.0, 10.0]]
max_displacement = 5.0
"""


@pytest.fixture
def box_scene(tmp_path: Path):
    """Writes a small box scene (mesh in mm) and returns a function to write variants."""
    import meshio

    from softservo.box_mesh import box_mesh

    points, tets = box_mesh((8, 2, 2), (40.0, 10.0, 10.0))
    meshio.write(tmp_path / "box.vtu", meshio.Mesh(points, [("tetra", tets)]))

    def write(text: str = BOX_SCENE, name: str = "box.toml") -> Path:
        path = tmp_path / name
        path.write_text(text.format(mesh="box.vtu"))
        return path

    return write


def test_box_scene_loads_in_si_units(box_scene):
    robot = softservo.load_scene(box_scene())
    assert robot.n_nodes == 9 * 3 * 3 and robot.n_elements == 8 * 2 * 2 * 6
    assert robot.n_actuators == 1 and robot.n_effector_dofs == 3
    assert robot.max_displacement[0] == pytest.approx(5e-3)
    tip = robot.effector_position()
    assert tip[0] == pytest.approx(0.04, abs=1e-3)  # metres
    assert tip[2] < 0.005  # sags under gravity
    assert robot.cable_tension()[0] > 0  # held by the cable at zero displacement


def test_same_scene_in_metres_gives_the_same_robot(box_scene, tmp_path):
    import meshio

    from softservo.box_mesh import box_mesh

    mm = softservo.load_scene(box_scene())
    points, tets = box_mesh((8, 2, 2), (0.04, 0.01, 0.01))
    meshio.write(tmp_path / "box_m.vtu", meshio.Mesh(points, [("tetra", tets)]))
    text = BOX_SCENE.replace('length_unit = "mm"', 'length_unit = "m"').replace(
        "{mesh}", "box_m.vtu"
    )
    for old, new in [
        ("[-1.0, -1.0, -1.0]", "[-0.001, -0.001, -0.001]"),
        ("[0.5, 11.0, 11.0]", "[0.0005, 0.011, 0.011]"),
        ("[40.0, 5.0, 5.0]", "[0.04, 0.005, 0.005]"),
        ("[0.0, 5.0, 10.0]", "[0.0, 0.005, 0.01]"),
        ("[[40.0, 5.0, 10.0]]", "[[0.04, 0.005, 0.01]]"),
        ("max_displacement = 5.0", "max_displacement = 0.005"),
    ]:
        text = text.replace(old, new)
    metres = softservo.load_scene(box_scene(text, "metres.toml"))
    assert np.allclose(metres.effector_position(), mm.effector_position(), rtol=1e-9, atol=1e-12)
    assert metres.cable_tension() == pytest.approx(mm.cable_tension(), rel=1e-9)


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("young_modulus = 1e5", "young_modulous = 1e5", r"box.toml:8: unknown key '\[material\] young_modulous'"),
        ("density = 1000.0", "density = 1000.0\ncolour = 'red'", r"box.toml:11: unknown key '\[material\] colour'"),
        ('name = "top"', 'name = "top"\nlength = 3', r"box.toml:\d+: unknown key '\[cable\] #0 length'"),
        ("young_modulus = 1e5", 'young_modulus = "soft"', r":8: \[material\] young_modulus must be a number"),
        ("young_modulus = 1e5", "young_modulus = -1e5", r":8: \[material\] young_modulus must be > 0"),
        ("poisson_ratio = 0.3", "poisson_ratio = 0.5", r"poisson_ratio must be in \(-1, 0.5\)"),
        ("density = 1000.0", "", r"needs exactly one of total_mass"),
        ("[0.5, 11.0, 11.0]", "[0.5, 11.0]", r"\[fixed\] box_max must be a list of 3 numbers"),
        ("box_min = [-1.0, -1.0, -1.0]", "box_min = [100.0, 100.0, 100.0]", "box_max must be >= box_min"),
        ("[[40.0, 5.0, 10.0]]", "[[400.0, 5.0, 10.0]]", r"cable 0 'top' attachment point 0 .* lies"),
        ('length_unit = "mm"', 'length_unit = "inch"', r"length_unit must be one of"),
        ("[mesh]", "[mesh]\nfile2 = 3", r"unknown key '\[mesh\] file2'"),
        ("[gravity]", "[gravty]", r"unknown key 'gravty'"),
        ("max_displacement = 5.0", "max_displacement = 0.0", r"max_displacement must be > 0"),
        ("acceleration = [0.0, 0.0, -9.81]", "acceleration = [0.0, 0.0, nan]", "must hold finite numbers"),
        ("[[effector]]", '[control]\nloss_mode = "hold"\n\n[[effector]]', r"box.toml:\d+: \[control\] loss_mode must be one of"),
    ],
)  # fmt: skip
def test_scene_mistakes_are_named(box_scene, old, new, message):
    assert old in BOX_SCENE
    path = box_scene(BOX_SCENE.replace(old, new))
    with pytest.raises(SceneError, match=message):
        softservo.load_scene(path)


def test_fixed_box_that_selects_nothing(box_scene):
    text = BOX_SCENE.replace("box_max = [0.5, 11.0, 11.0]", "box_max = [-0.5, 11.0, 11.0]")
    with pytest.raises(SceneError, match=r"\[fixed\] selects no node"):
        softservo.load_scene(box_scene(text))


def test_missing_table(box_scene):
    text = BOX_SCENE.replace("[material]", "[materials]")
    with pytest.raises(SceneError, match="unknown key 'materials'"):
        softservo.load_scene(box_scene(text))


def test_invalid_toml_is_reported_with_its_position(box_scene):
    with pytest.raises(SceneError, match=r"box.toml: not valid TOML: .*line 8"):
        softservo.load_scene(
            box_scene(BOX_SCENE.replace("young_modulus = 1e5", "young_modulus 1e5"))
        )


def test_missing_and_unreadable_mesh_files(box_scene, tmp_path):
    with pytest.raises(SceneError, match=r"mesh file not found: .*nowhere\.vtu"):
        softservo.load_scene(box_scene(BOX_SCENE.replace("{mesh}", "nowhere.vtu")))
    (tmp_path / "garbage.vtu").write_bytes(b"<?xml version='1.0'?><VTKFile>\x00\x01 not a mesh")
    with pytest.raises(SceneError, match=r"cannot read mesh file .*garbage\.vtu"):
        softservo.load_scene(box_scene(BOX_SCENE.replace("{mesh}", "garbage.vtu")))


def test_missing_scene_file_and_unknown_scene_name(tmp_path):
    with pytest.raises(SceneError, match=r"cannot read scene file .*absent\.toml"):
        softservo.load_scene(tmp_path / "absent.toml")
    with pytest.raises(SceneError, match="unknown scene 'octopus'"):
        softservo.load_scene("octopus")


def test_zero_volume_element_in_a_mesh_file_is_named(box_scene, tmp_path):
    import meshio

    from softservo.box_mesh import box_mesh

    points, tets = box_mesh((8, 2, 2), (40.0, 10.0, 10.0))
    tets[3] = [0, 1, 3, 4]  # 0,1 along z; 3,4 along y: coplanar x = 0 face
    meshio.write(tmp_path / "flat.vtu", meshio.Mesh(points, [("tetra", tets)]))
    with pytest.raises(SceneError, match=r"box.toml:5: element 3 \(nodes .*\) has zero volume"):
        softservo.load_scene(box_scene(BOX_SCENE.replace("{mesh}", "flat.vtu")))


@pytest.mark.shared
def test_sofa_diamond_scene_loads_and_runs_unchanged(sofa_scene):
    robot = softservo.load_scene(sofa_scene)
    assert (robot.n_nodes, robot.n_elements, robot.n_actuators) == (1628, 4147, 4)
    assert int(np.asarray(robot.model.fixed).sum()) == 58
    assert robot.cable_names == ["north", "west", "south", "east"]
    assert np.allclose(robot.model.cable_rest_lengths, 0.0883, atol=2e-4)
    before = robot.effector_position().copy()
    assert before[2] == pytest.approx(0.125, abs=0.01)  # sags a few mm from 125 mm
    robot.set_cable_displacement(np.array([0.004, 0.0, 0.0, 0.0]))
    moved = robot.effector_position() - before
    assert abs(moved).max() > 1e-3
    assert robot.jacobian().shape == (3, 4)


@pytest.mark.shared
@pytest.mark.parametrize(
    "name",
    ["diamond_4k_tet.vtu", "diamond_34k_tet.vtu", "diamond_70k_tet.vtu", "finger.vtk", "trunk.vtk"],
)
def test_every_shared_mesh_loads(shared_dir, name):
    mesh = read_tet_mesh(shared_dir / "meshes" / name)
    assert mesh.tets.shape[1] == 4 and len(mesh.tets) > 300
    assert mesh.tets.max() < len(mesh.points)


@pytest.mark.shared
@pytest.mark.slow
def test_finer_sofa_meshes_run_in_the_sofa_scene(sofa_scene, shared_dir):
    scene = softservo.read_scene(sofa_scene).with_mesh(
        shared_dir / "meshes" / "diamond_34k_tet.vtu"
    )
    robot = softservo.Robot(scene)
    assert robot.n_elements == 33719
    robot.set_cable_displacement(np.array([0.003, 0.0, 0.003, 0.0]))
    assert np.all(robot.cable_tension()[[0, 2]] > 0)


SECOND_CABLE = (
    '\n[[cable]]\nname = "top"\npull_point = [0.0, 5.0, 0.0]\nattach = [[40.0, 5.0, 0.0]]\n'
)
SECOND_EFFECTOR = '\n[[effector]]\nname = "tip"\npoint = [40.0, 5.0, 0.0]\n'


@pytest.mark.parametrize(
    ("old", "new", "where", "message"),
    [
        ("poisson_ratio = 0.3", "poisson_ratio = 0.5", "box.toml:9:", "poisson_ratio must be in (-1, 0.5), got 0.5"),
        ("poisson_ratio = 0.3", "poisson_ratio = -1.5", "box.toml:9:", "poisson_ratio must be in (-1, 0.5)"),
        ("density = 1000.0", "total_mass = 0.0", "box.toml:10:", "total_mass must be > 0, got 0 (for a robot without weight"),
        ("density = 1000.0", "total_mass = -0.2", "box.toml:10:", "total_mass must be > 0, got -0.2"),
        ("density = 1000.0", "density = -5.0", "box.toml:10:", "density must be > 0, got -5"),
        ("max_displacement = 5.0\n", "max_displacement = 5.0\n" + SECOND_CABLE, "box.toml:30:", "[cable] #1 name 'top' is already the name of [cable] #0"),
        ("[[cable]]", SECOND_EFFECTOR.strip() + "\n\n[[cable]]", "box.toml:24:", "[effector] #1 name 'tip' is already the name of [effector] #0"),
        ('name = "top"', 'name = ""', "box.toml:24:", "[cable] #0 name is empty"),
        ("[[40.0, 5.0, 10.0]]", "[[400.0, 5.0, 10.0]]", "box.toml:26:", "attachment point 0"),
        ("point = [40.0, 5.0, 5.0]", "point = [400.0, 5.0, 5.0]", "box.toml:21:", "effector 0 'tip'"),
        ("box_max = [0.5, 11.0, 11.0]", "box_max = [-0.5, 11.0, 11.0]", "box.toml:15:", "[fixed] selects no node"),
        ("box_min = [-1.0, -1.0, -1.0]\nbox_max = [0.5, 11.0, 11.0]", "nodes = [5000]", "box.toml:15:", "[fixed] node 5000 does not exist"),
    ],
)  # fmt: skip
def test_every_scene_error_names_its_line(box_scene, old, new, where, message):
    assert old in BOX_SCENE
    with pytest.raises(SceneError) as exc:
        softservo.load_scene(box_scene(BOX_SCENE.replace(old, new)))
    text = str(exc.value)
    assert where in text and message in text, text


def test_the_control_tables_loss_mode_is_read(box_scene):
    text = BOX_SCENE.replace("[[effector]]", '[control]\nloss_mode = "carry"\n\n[[effector]]')
    assert softservo.read_scene(box_scene(text)).control_loss_mode == "carry"
    assert softservo.read_scene(box_scene()).control_loss_mode is None


def test_the_scenes_loss_modes_are_the_controllers():
    from softservo.control.config import LOSS_MODES
    from softservo.scene import SCENE_LOSS_MODES

    assert tuple(SCENE_LOSS_MODES) == tuple(LOSS_MODES)
