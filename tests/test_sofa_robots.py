"""SOFA's Trunk and Finger as built-in scenes: they load, settle under gravity, and the core's
globalised Newton reaches commands on the Trunk."""

import numpy as np
import pytest

import softservo


@pytest.fixture(scope="module")
def trunk():
    return softservo.load_scene("trunk")


@pytest.fixture(scope="module")
def finger():
    return softservo.load_scene("finger")


def test_trunk_settles_sagging_under_gravity(trunk):
    # 8 cables, the tip at (0, 0, 195) mm sags across the trunk (gravity -y) by ~50 mm
    assert (trunk.n_actuators, trunk.n_effector_dofs) == (8, 3)
    tip = trunk.effector_position() * 1e3
    assert -70.0 < tip[1] < -40.0 and tip[2] < 195.0
    tension = trunk.cable_tension()
    # the two cables on the upper (+y) side are stretched by the sag, the others slack
    assert tension[0] > 0.1 and tension[4] > 0.1
    assert np.all(tension[[1, 2, 3, 5, 6, 7]] < 1e-9)
    assert trunk.max_displacement.tolist() == pytest.approx([0.07] * 4 + [0.04] * 4)


def test_finger_settles_and_its_cable_lifts_the_tip(finger):
    assert (finger.n_actuators, finger.n_effector_dofs) == (1, 3)
    rest_y = finger.effector_position()[1]
    assert rest_y < 0.0075 - 0.005  # the 100 mm finger droops under its weight
    J = finger.jacobian()
    assert J[1, 0] > 1.0  # pulling the cable curls the tip up (+y)
    finger.set_cable_displacement(np.array([0.004]))
    assert finger.effector_position()[1] > rest_y + 0.004
    finger.reset()


def test_finger_scene_controls_its_tip_y():
    scene = softservo.find_scene("finger")
    assert scene.control_axes == (1,)


@pytest.mark.slow
def test_trunk_cable_pulls_reach_equilibrium(trunk):
    # Pulls of one short cable from rest: the exact tangent is indefinite on the way (the
    # blended stand-in and its Anderson acceleration carry Newton through).
    trunk.reset()
    for d in (0.003, 0.006):
        trunk.set_cable_displacement(np.array([0, 0, 0, 0, d, 0, 0, 0], dtype=float))
        assert trunk.stats.residual <= trunk.workspace.rtol or trunk.stats.roundoff_accepted
    assert trunk.cable_tension()[4] > 0.5
    trunk.reset()


@pytest.mark.slow
def test_trunk_command_at_every_limit_is_a_clear_error(trunk):
    # All eight antagonistic cables at their limits (70 and 40 mm): no equilibrium is found
    # (docs/fem.md, "Globalised Newton"); the error names every cable's command, and the robot
    # stays at its last equilibrium.
    trunk.reset()
    settled = trunk.effector_position().copy()
    ws = trunk.workspace
    ws.globalization = "off"
    ws.max_bisections = 1
    try:
        with pytest.raises(
            softservo._fem.ConvergenceError,
            match=r"no equilibrium.*command: cable 'cableL0' 70 mm, .*cable 'cableS3' 40 mm",
        ):
            trunk.set_cable_displacement(trunk.max_displacement)
        assert np.allclose(trunk.effector_position(), settled, atol=1e-9)
    finally:
        ws.globalization = "on_failure"
        ws.max_bisections = 8
        trunk.reset()
