"""γ along a trajectory and the open-loop error between model and plant."""

from __future__ import annotations

import io

import numpy as np
import pytest
from rich.console import Console

import softservo
from softservo.control import Line, mismatch_gamma
from softservo.experiments.mismatch import (
    jacobian_pairs,
    mismatch_report,
    open_loop_commands,
    rest_pair,
)
from softservo.plant import make_simulated_robot, no_mismatch_overrides

from .conftest import COARSE


@pytest.fixture(scope="module")
def commands(diamond):
    model = softservo.Robot(diamond)
    rest = model.effector_position()
    line = Line(rest, rest + np.array([0.004, 0.002, 0.006]), steps=8)
    return open_loop_commands(model, line, 12), line


def test_open_loop_commands_make_the_model_follow(diamond, commands):
    cmds, line = commands
    model = softservo.Robot(diamond)
    model.set_cable_displacement(cmds[-1])
    assert np.linalg.norm(model.effector_position() - line.position(12)) < 2e-5


def test_no_mismatch_means_zero_gamma_and_zero_error(diamond, commands):
    cmds, _ = commands
    robot = make_simulated_robot(diamond, overrides=no_mismatch_overrides(diamond))
    report = mismatch_report(softservo.Robot(diamond), robot, cmds, gamma_every=5)
    assert report.open_loop_error.max() < 1e-7  # m: both solved to rtol 1e-6, other paths
    assert report.gamma.max() < 1e-6
    assert list(report.gamma_steps) == [0, 5, 10, 11]


def test_default_mismatch_is_measured(diamond, commands, tmp_path):
    cmds, _ = commands
    model = softservo.Robot(diamond)
    robot = make_simulated_robot(diamond, overrides=COARSE)
    report = mismatch_report(model, robot, cmds, gamma_every=4)
    s = report.summary()
    # coarse-mesh plant: 20% stiffer, ν 0.47, Neo-Hookean, offset attachments (~1 mm apart)
    assert 0.5 < s["open_loop_error_mean_mm"] < 2.0
    assert 0.5 < s["rest_offset_mm"] < 2.0
    assert 0.0 < s["gamma_max"] < 0.2  # J is mostly kinematic: stiffness cancels in Wea Waa⁻¹
    assert s["kp_max"] == pytest.approx(2 / (1 + s["gamma_max"]))
    # γ is Theorem 1's quantity at the last step, from the plant's true J and the model's Ĵ
    assert report.gamma[-1] == pytest.approx(
        mismatch_gamma(robot.true_jacobian(), model.jacobian())
    )
    out = io.StringIO()
    Console(file=out, width=100).print(report.table())
    assert "open-loop error, mean (mm)" in out.getvalue()
    png = report.plot(tmp_path / "mismatch.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_commands(diamond):
    robot = make_simulated_robot(diamond, overrides=COARSE)
    with pytest.raises(ValueError, match=r"\(n_steps, 4\) array"):
        mismatch_report(softservo.Robot(diamond), robot, np.zeros((3, 2)))
    with pytest.raises(ValueError, match="gamma_every"):
        mismatch_report(softservo.Robot(diamond), robot, np.zeros((3, 4)), gamma_every=-1)


def test_rest_pair_is_model_and_plant_at_rest(diamond):
    model = softservo.Robot(diamond)
    pair = rest_pair(model, make_simulated_robot(diamond, overrides=COARSE))
    model.reset()
    at_rest = make_simulated_robot(diamond, overrides=COARSE)
    assert pair.label == "rest" and not pair.command.any()
    # equal up to the solver's tolerance (each reset solves the rest state again)
    np.testing.assert_allclose(
        pair.model_jacobian, model.jacobian(fresh=True), rtol=1e-3, atol=1e-6
    )
    np.testing.assert_allclose(pair.jacobian, at_rest.true_jacobian(), rtol=1e-3, atol=1e-6)
    assert pair.gamma == pytest.approx(mismatch_gamma(pair.jacobian, pair.model_jacobian))
    assert 1e-4 < pair.open_loop_error < 3e-3  # the coarse plant's offset at rest (m)


def test_pairs_at_trajectory_steps_need_a_trajectory(diamond):
    robot = make_simulated_robot(diamond, overrides=COARSE)
    with pytest.raises(ValueError, match="needs a trajectory"):
        jacobian_pairs(softservo.Robot(diamond), robot, None, [3])
