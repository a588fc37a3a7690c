"""Pneumatic robots from scene files: [[cavity]] and [[fixed]] keys, the Robot's cavity API,
the built-in pneumatic finger and SoftRobots' PneunetGripper finger (../shared)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import softservo
from softservo import _fem
from softservo.experiments.log import STEPS_FILE
from softservo.scene import SceneError, build_model, parse_scene, read_scene

SOFA_PNEUNET = """
length_unit = "mm"
[mesh]
file = "{mesh}"
[material]
young_modulus = 500e3
poisson_ratio = 0.3
total_mass = 0.04
[[material.region]]  # the strain-limiting layer: 1500 kPa added to the 500
box_min = [-100.0, 22.5, -8.0]
box_max = [-19.0, 28.0, 8.0]
young_modulus = 2000e3
[gravity]
acceleration = [-9.81, 0.0, 0.0]
[fixed]
box_min = [-10.0, 0.0, -20.0]
box_max = [0.0, 30.0, 20.0]
[[effector]]
name = "tip"
point = [-113.0, 25.0, 0.0]
[[cavity]]
name = "cavity"
surface = "{surface}"
max_pressure = 5e3
"""


def test_the_builtin_pneumatic_finger_bends_as_pressure_rises():
    robot = softservo.load_scene("pneunet")
    assert (robot.n_cables, robot.n_cavities, robot.n_actuators) == (0, 1, 1)
    assert robot.cable_names == ["chambers"] and robot.cavity_controls == ["pressure"]
    assert robot.max_displacement[0] == pytest.approx(80e3)
    tips, volumes = [], []
    for p in (0.0, 5e3, 10e3, 15e3):
        robot.set_cavity_pressure(np.array([p]))
        assert robot.cavity_pressure()[0] == pytest.approx(p)
        tips.append(robot.effector_position()[1])
        volumes.append(robot.cavity_volume()[0])
    assert np.all(np.diff(tips) < 0), tips  # bends down, monotonically
    assert np.all(np.diff(volumes) > 0), volumes
    assert tips[0] - tips[-1] > 1.5e-3  # 1.8 mm at 15 kPa
    # The generic input vector: set_cable_displacement with n_actuators entries.
    robot.set_cable_displacement(np.array([5e3]))
    assert robot.effector_position()[1] == pytest.approx(tips[1], abs=1e-7)
    J = robot.jacobian()
    assert J.shape == (3, 1) and J[1, 0] < 0  # m/Pa
    with pytest.raises(_fem.InfeasibleCommandError, match="exceeds its limit 80000 Pa"):
        robot.set_cavity_pressure(np.array([90e3]))


@pytest.fixture
def sofa_pneunet(shared_dir, tmp_path):
    """SoftRobots' PneunetGripper finger as a scene file in the documented keys."""
    mesh = shared_dir / "meshes" / "pneunetCutCoarse.vtk"
    surface = shared_dir / "meshes" / "pneunetCavityCut.stl"
    if not (mesh.is_file() and surface.is_file()):
        pytest.skip("SoftRobots' PneunetGripper files are not in ../shared/meshes")
    path = tmp_path / "pneunet_sofa.toml"
    path.write_text(SOFA_PNEUNET.format(mesh=mesh, surface=surface))
    return path


def test_softrobots_pneunet_finger_loads_and_bends(sofa_pneunet):
    robot = softservo.load_scene(sofa_pneunet)
    stiff = robot.model.element_stiffness
    assert set(np.unique(stiff)) == {1.0, 4.0} and 20 < (stiff == 4.0).sum() < 400
    v0 = robot.model.cavity_rest_volumes[0]
    assert 2e-6 < v0 < 2e-5  # m^3: the chambers of a 115 mm finger
    tips, volumes = [], []
    for p in (0.0, 1.5e3, 3e3, 5e3):
        robot.set_cavity_pressure(np.array([p]))
        tips.append(robot.effector_position().copy())
        volumes.append(robot.cavity_volume()[0])
    bend = np.array([t[1] for t in tips])
    assert np.all(np.diff(volumes) > 0), volumes
    assert np.all(np.diff(bend) < 0) or np.all(np.diff(bend) > 0), bend  # monotonic
    assert abs(bend[-1] - bend[0]) > 1e-3


def test_softrobots_pneunet_finger_benchmarks(sofa_pneunet, capsys):
    from softservo.cli import main

    argv = ["bench", str(sofa_pneunet), "--json", "--steps", "2", "--warmup", "0"]
    assert main([*argv, "--policies", "every_iteration"]) == 0
    result = json.loads(capsys.readouterr().out)
    (cavity,) = result["inputs"]
    assert cavity["name"] == "cavity" and 625.0 - 1e-6 <= cavity["low"] < cavity["high"] <= 1875.0
    assert result["policies"]["every_iteration"]["rate_hz"] > 0


def write_scene(tmp_path: Path, cavity: str, fixed: str | None = None) -> Path:
    src = softservo.builtin_scene_path("pneunet").read_text()
    meshes = softservo.builtin_scene_path("pneunet").parent
    src = src.replace('file = "pneunet.vtu"', f'file = "{meshes / "pneunet.vtu"}"')
    head = src[: src.index("[[cavity]]")]
    if fixed is not None:
        head = head.replace(head[head.index("[fixed]") : head.index("[control]")], fixed)
    path = tmp_path / "scene.toml"
    path.write_text(head + cavity.replace("SURFACE", str(meshes / "pneunet_cavity.vtu")))
    return path


@pytest.mark.parametrize(
    ("cavity", "message"),
    [
        (
            '[[cavity]]\nname = "c"\nsurface = "SURFACE"\nmax_volume = 1.0\n',
            r"scene.toml:\d+: \[cavity\] #0 max_volume does not apply to control = 'pressure'",
        ),
        (
            '[[cavity]]\nname = "c"\nsurface = "SURFACE"\ncontrol = "flow"\n',
            r"scene.toml:\d+: .*control.*'flow'",
        ),
        (
            '[[cavity]]\nname = "c"\nsurface = "SURFACE"\nmin_pressure = 10.0\nmax_pressure = 5.0\n',
            r"min_pressure.* must be below max_pressure",
        ),
    ],
)
def test_bad_cavity_keys_name_the_line(tmp_path, cavity, message):
    with pytest.raises(SceneError, match=message):
        read_scene(write_scene(tmp_path, cavity))


def test_a_missing_or_open_surface_names_the_cavity_line(tmp_path):
    path = write_scene(tmp_path, '[[cavity]]\nname = "c"\nsurface = "nowhere.stl"\n')
    with pytest.raises(SceneError, match=r"scene.toml:\d+: cavity 0 'c': surface file not found"):
        build_model(read_scene(path))
    import meshio

    open_surface = tmp_path / "open.stl"
    s = meshio.read(softservo.builtin_scene_path("pneunet").parent / "pneunet_cavity.vtu")
    tri = s.cells_dict["triangle"][1:]
    meshio.write(open_surface, meshio.Mesh(s.points, [("triangle", tri)]))
    path = write_scene(tmp_path, f'[[cavity]]\nname = "c"\nsurface = "{open_surface}"\n')
    with pytest.raises(
        SceneError, match=r"scene.toml:\d+: cavity 0 'c': the surface is not closed"
    ):
        build_model(read_scene(path))


def test_fixed_as_an_array_of_boxes_with_axes(tmp_path):
    fixed = (
        "[[fixed]]\nbox_min = [-5.0, 0.0, -8.0]\nbox_max = [0.0, 20.0, 8.0]\n\n"
        '[[fixed]]\nbox_min = [-100.0, 0.0, -8.0]\nbox_max = [-95.0, 0.0, 8.0]\naxes = "y"\n\n'
    )
    cavity = '[[cavity]]\nname = "c"\nsurface = "SURFACE"\n'
    scene = read_scene(write_scene(tmp_path, cavity, fixed))
    assert [p.axes for p in scene.fixed_parts] == ["xyz", "y"]
    robot = softservo.Robot(scene)
    dofs = robot.model.dof_index
    clamped = np.all(dofs < 0, axis=1)
    roller = (dofs[:, 1] < 0) & (dofs[:, 0] >= 0)
    assert clamped.sum() > 10 and roller.sum() > 3
    robot.set_cavity_pressure(np.array([10e3]))
    rest = robot.model.rest_positions
    assert np.allclose(robot.node_positions()[roller, 1], rest[roller, 1])
    bad = fixed.replace('axes = "y"', 'axes = "yy"')
    with pytest.raises(SceneError, match=r"axes must be distinct letters of 'xyz', got 'yy'"):
        read_scene(write_scene(tmp_path, cavity, bad))


def test_reduction_with_cavities_is_refused(tmp_path):
    path = write_scene(tmp_path, '[[cavity]]\nname = "c"\nsurface = "SURFACE"\n')
    text = path.read_text() + '\n[reduction]\nfile = "r.npz"\n'
    scene = parse_scene(text, path)
    with pytest.raises(SceneError, match=r"\[reduction\] and \[\[cavity\]\] together"):
        softservo.model_of(scene)


def test_material_regions_in_a_scene(tmp_path):
    cavity = '[[cavity]]\nname = "c"\nsurface = "SURFACE"\n'
    path = write_scene(tmp_path, cavity)
    text = path.read_text()
    region = (
        "[[material.region]]\nbox_min = [-100.0, 0.0, -8.0]\nbox_max = [0.0, 2.0, 8.0]\n"
        "young_modulus = 2e6\n"
    )
    layered = text.replace("[gravity]", region + "[gravity]")
    path.write_text(layered)
    robot = softservo.Robot(read_scene(path))
    assert sorted(set(robot.model.element_stiffness)) == [1.0, 4.0]
    path.write_text(
        layered.replace("young_modulus = 2e6", "young_modulus = 2e6\npoisson_ratio = 0.4")
    )
    with pytest.raises(
        SceneError, match=r"scene.toml:\d+: \[material.region\] #0 poisson_ratio must equal"
    ):
        read_scene(path)


@pytest.mark.slow
def test_closed_loop_servoes_the_pneumatic_finger_within_0_3_mm(tmp_path):
    from softservo.experiments import ExperimentSpec, run_experiment

    spec = ExperimentSpec(controller="closed-loop", steps=150)
    result = run_experiment(spec, "pneunet", tmp_path / "run", progress=False, plots=False)
    assert result.error == ""
    s = result.summary
    assert s["circle"]["lift_mm"] == pytest.approx(-4.0)  # the scene's [control] lift
    assert s["max_error_mm"] < 0.3 and s["mean_error_mm"] < 0.1
    inputs = np.array(
        [
            json.loads(line)["delta_a"]
            for line in (result.folder / STEPS_FILE).read_text().splitlines()
        ]
    )
    assert inputs.min() >= 0.0 and inputs.max() < 80e3  # pressures (Pa) within the bounds


@pytest.mark.slow
def test_switched_servoes_the_pneumatic_finger_within_0_3_mm_while_lost(tmp_path):
    """The scene's loss mode (carry) keeps the closed loop's correction through a loss."""
    from softservo.experiments import ExperimentSpec, run_experiment

    spec = ExperimentSpec(controller="switched", steps=200, loss=((100, 160),))
    result = run_experiment(spec, "pneunet", tmp_path / "run", progress=False, plots=False)
    assert result.error == ""
    s = result.summary
    assert s["loss_mode"] == "carry" and s["lost_steps"] == 60
    assert s["max_error_mm"] < 0.3 and s["max_error_mm_lost"] < 0.3


def test_a_volume_controlled_cavity_in_a_scene(tmp_path):
    cavity = (
        '[[cavity]]\nname = "c"\nsurface = "SURFACE"\ncontrol = "volume"\n'
        "max_volume = 2000.0\nmin_volume = -500.0\n"  # mm^3
    )
    robot = softservo.Robot(read_scene(write_scene(tmp_path, cavity)))
    assert robot.cavity_controls == ["volume"]
    assert robot.max_displacement[0] == pytest.approx(2e-6) and robot.min_input[0] == pytest.approx(
        -5e-7
    )
    v0 = robot.model.cavity_rest_volumes[0]
    robot.set_actuation(np.array([1e-6]))  # m^3
    assert robot.cavity_volume()[0] - v0 == pytest.approx(1e-6, rel=1e-6)
    assert robot.cavity_pressure()[0] > 0
    with pytest.raises(_fem.InputError, match="volume-controlled"):
        robot.set_cavity_pressure(np.array([1e3]))
    with pytest.raises(
        _fem.InfeasibleCommandError, match=r"volume change 3000 mm\^3 exceeds its limit 2000 mm\^3"
    ):
        robot.set_actuation(np.array([3e-6]))
    assert robot.cavity_volume()[0] - v0 == pytest.approx(1e-6, rel=1e-6)  # unchanged


def test_the_emulated_dynamixel_robot_refuses_a_pneumatic_scene():
    from types import SimpleNamespace

    from softservo.emulator.robot import EmulatedRobot

    scene = softservo.find_scene("pneunet")
    with pytest.raises(ValueError, match=r"Dynamixel bus carries cable displacements only.*bridge"):
        EmulatedRobot(SimpleNamespace(scene=scene), publish="tcp://127.0.0.1:0")


def test_the_simulated_robots_ranges_cover_its_cavities():
    from softservo.plant import make_simulated_robot

    ranges = make_simulated_robot("pneunet").cable_ranges
    assert ranges.names == ("chambers",) and ranges.lower[0] == 0.0 and ranges.upper[0] > 0


def test_an_empty_cavity_range_is_named_in_pascals():
    from softservo.cable_ranges import CableRanges

    ranges = CableRanges.of_scene(softservo.find_scene("pneunet"))
    assert ranges.units == ("Pa",)
    with pytest.raises(ValueError, match=r"cavity 'chambers': .* lower 1e\+08 Pa \(robot file"):
        ranges.narrowed(lower=1e8, why="robot file x.toml")
