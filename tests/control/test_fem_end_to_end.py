"""A few steps of every controller on the FEM Diamond (the model) against a stiffer Diamond."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

import softservo
from softservo.control import (
    ActuatorLimits,
    AnalyticPlant,
    ConstrainedAllocation,
    ControllerConfig,
    Line,
    ServoLoop,
    make_controller,
)


def stiffer_copy(scene: Path, folder: Path, factor: float) -> Path:
    """The same scene with the Young modulus scaled (the robot differs from its model)."""
    data = tomllib.loads(scene.read_text())
    data["mesh"]["file"] = str((scene.parent / data["mesh"]["file"]).resolve())
    data["material"]["young_modulus"] *= factor
    out = folder / "plant.toml"
    out.write_text(tomli_w.dumps(data))
    return out


def builtin_scene() -> Path:
    from softservo.builtin import builtin_scene_path

    try:
        path = builtin_scene_path("diamond")
    except softservo.SceneError as exc:  # the built-in meshes are not generated yet
        pytest.skip(f"built-in diamond not available: {exc}")
    return path


@pytest.fixture(params=["builtin", pytest.param("sofa", marks=pytest.mark.shared)])
def scene(request) -> Path:
    if request.param == "builtin":
        return builtin_scene()
    return request.getfixturevalue("sofa_scene")


def run(kind, scene, tmp_path, steps=30, loss=None, allocator=None, **config):
    model = softservo.load_scene(scene)
    plant = AnalyticPlant(softservo.load_scene(stiffer_copy(scene, tmp_path, 1.25)), loss=loss)
    rest = model.effector_position()
    target = rest + np.array([0.003, 0.0, 0.005])
    ctrl = make_controller(kind, model, ControllerConfig(**config), allocator)
    loop = ServoLoop(plant, ctrl, Line(rest, target, steps=10))
    records = loop.run(steps)
    return records, np.linalg.norm(plant.truth().effector - target)


def test_closed_loop_corrects_what_open_loop_cannot(scene, tmp_path):
    _, open_error = run("open-loop", scene, tmp_path)
    records, closed_error = run("closed-loop", scene, tmp_path)
    assert open_error > 2e-4  # the stiffer robot misses in open loop
    assert closed_error < 0.1 * open_error
    model_gap = np.linalg.norm(records[-1].model_effector - records[-1].measured)
    assert model_gap < 5e-5  # the predictor sits on the robot once it stops
    assert (records[-1].model_tension > 0).all()
    assert records[-1].times["model_solve"] > 0.0


def test_switched_through_a_loss_on_the_fem(scene, tmp_path):
    for mode in ("converge", "carry"):
        records, error = run("switched", scene, tmp_path, 40, [(15, 25)], loss_mode=mode)
        assert [r.event for r in records if r.event] == ["lost", "regained"]
        assert {r.mode for r in records[15:25]} == {"open-loop"}
        assert error < 1e-4  # back on target after the loss
        cmds = np.array([r.delta_a for r in records])
        assert np.abs(np.diff(cmds[12:30], axis=0)).max() < 1.5e-3  # no jump of the inputs


def test_constrained_allocation_on_the_fem(scene, tmp_path):
    model = softservo.load_scene(scene)
    limits = ActuatorLimits.for_robot(model, rate=2e-3, lower=-np.inf, min_tension=0.05)
    records, error = run("closed-loop", scene, tmp_path, allocator=ConstrainedAllocation(limits))
    assert error < 1e-4
    assert min(r.model_tension.min() for r in records) > 0.05 - 1e-3
