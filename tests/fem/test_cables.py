"""Cables: unilateral complementarity, force and displacement modes, and J = Wea Waa^-1 as
the true derivative of the nonlinear equilibrium."""

from __future__ import annotations

import numpy as np
import pytest

import softservo
from softservo import _fem

L, B, H = 0.04, 0.01, 0.01


def top_cable(name="top", points=((L, B / 2, H),)):
    """A cable along the top face of the beam, pulled from near the clamp."""
    return (name, np.array([0.0, B / 2, H]), np.array(points, dtype=float), 0.02)


def beam(box_model, gravity=(0.0, 0.0, -9.81), cables=None, **kw):
    model, _, _ = box_model(
        cells=(8, 2, 2), size=(L, B, H), gravity=gravity, young_modulus=5e4,
        cables=cables if cables is not None else [top_cable()],
        effectors=[("tip", np.array([L, B / 2, H / 2]))], **kw,
    )  # fmt: skip
    ws = _fem.Workspace(model)
    ws.rtol = 1e-10
    return model, ws


def test_gravity_makes_a_cable_at_zero_taut(box_model):
    _, ws = beam(box_model)
    ws.set_cable_displacement(np.zeros(1))
    assert ws.cable_tension[0] > 0
    assert ws.cable_displacement[0] == pytest.approx(0.0, abs=1e-9)


def test_a_cable_goes_slack_rather_than_push(box_model):
    # Gravity up bends the beam up: the cable gets shorter than commanded, without tension.
    _, ws = beam(box_model, gravity=(0.0, 0.0, 9.81))
    ws.set_cable_displacement(np.zeros(1))
    assert ws.cable_tension[0] == 0.0
    assert ws.cable_displacement[0] > 1e-6
    # A released cable (negative command) under gravity down is slack too.
    _, ws = beam(box_model)
    ws.set_cable_displacement(np.array([-0.01]))
    assert ws.cable_tension[0] == 0.0
    assert ws.cable_displacement[0] > -0.01


def test_pulling_makes_it_taut_at_the_command(box_model):
    _, ws = beam(box_model)
    ws.set_cable_displacement(np.array([1e-3]))
    assert ws.cable_tension[0] > 0
    assert ws.cable_displacement[0] == pytest.approx(1e-3, rel=1e-8)


def test_force_and_displacement_modes_agree(box_model):
    _, ws = beam(box_model)
    ws.set_cable_displacement(np.array([1.5e-3]))
    tension, x = ws.cable_tension.copy(), ws.positions.copy()
    model = ws.model
    other = _fem.Workspace(model)
    other.rtol = 1e-10
    other.set_cable_force(tension)
    assert other.cable_modes == ["force"]
    assert other.cable_displacement[0] == pytest.approx(1.5e-3, rel=1e-7)
    assert np.abs(other.positions - x).max() < 1e-9
    # and back: commanding the reached displacement gives the same tension
    ws.set_cable_displacement(other.cable_displacement)
    assert ws.cable_tension[0] == pytest.approx(tension[0], rel=1e-7)


def test_multi_attachment_cable_jacobian_matches_finite_differences(box_model):
    cable = top_cable("routed", points=((L / 2, B / 2, H), (L, B / 2, H)))
    _, ws = beam(box_model, cables=[cable])
    ws.set_cable_displacement(np.array([2e-3]))
    J = ws.jacobian()
    h = 1e-6
    model = ws.model

    def tip(delta):
        other = _fem.Workspace(model)
        other.rtol = 1e-11
        other.set_cable_displacement(np.array([delta]))
        return other.effector_position

    fd = (tip(2e-3 + h) - tip(2e-3 - h)) / (2 * h)
    assert np.linalg.norm(J[:, 0] - fd) <= 1e-4 * np.linalg.norm(fd)


def complementarity_holds(robot, command, tol=1e-8):
    lam, delta = robot.cable_tension(), robot.cable_displacement()
    rest = robot.model.cable_rest_lengths
    assert np.all(lam >= 0)
    assert np.all(delta >= command - tol * rest)
    assert np.all(np.abs(lam * (delta - command)) <= tol * rest * np.maximum(lam, 1.0))


@pytest.mark.shared
def test_complementarity_on_the_sofa_diamond(sofa_scene):
    robot = softservo.load_scene(sofa_scene)
    rng = np.random.default_rng(3)
    for _ in range(6):
        command = rng.uniform(-2e-3, 6e-3, size=4)
        robot.set_cable_displacement(command)
        complementarity_holds(robot, command)


def central_difference_jacobian(robot, delta0, h=2e-5):
    J = np.zeros((robot.n_effector_dofs, robot.n_actuators))
    for j in range(robot.n_actuators):
        step = np.zeros(robot.n_actuators)
        step[j] = h
        ends = []
        for sign in (1, -1):
            other = robot.spawn()
            other.workspace.rtol = 1e-10
            other.set_cable_displacement(delta0 + sign * step)
            ends.append(other.effector_position())
        J[:, j] = (ends[0] - ends[1]) / (2 * h)
    return J


@pytest.fixture(params=["diamond", "sofa"])
def any_diamond(request):
    """The built-in Diamond and SOFA's (the latter needs ../shared)."""
    if request.param == "diamond":
        return softservo.load_scene("diamond")
    return softservo.load_scene(request.getfixturevalue("sofa_scene"))


def test_jacobian_is_the_derivative_of_the_equilibrium_on_the_diamond(any_diamond):
    robot = any_diamond
    robot.workspace.rtol = 1e-10
    delta0 = np.full(4, 3e-3)
    robot.set_cable_displacement(delta0)
    assert np.all(robot.cable_tension() > 0)
    fd = central_difference_jacobian(robot, delta0)
    J = robot.jacobian()
    assert robot.stats.tangent_consistent
    assert np.linalg.norm(J - fd) <= 0.01 * np.linalg.norm(fd)
    assert np.abs(J - fd).max() <= 1e-4 * np.abs(fd).max()
    # SOFA's tangent drops the rotation derivative: its J is visibly off.
    robot.workspace.tangent = "fixed_rotation"
    J_sofa = robot.jacobian()
    assert np.linalg.norm(J_sofa - fd) > 0.02 * np.linalg.norm(fd)


@pytest.mark.shared
def test_compliance_is_consistent_with_the_jacobian(sofa_scene):
    robot = softservo.load_scene(sofa_scene)
    robot.set_cable_displacement(np.full(4, 2e-3))
    Waa, Wea = robot.compliance()
    assert np.allclose(Waa, Waa.T, rtol=1e-10, atol=0)
    assert np.linalg.eigvalsh(Waa).min() > 0
    assert np.allclose(robot.jacobian(), Wea @ np.linalg.inv(Waa), rtol=1e-10, atol=1e-14)
    # Waa = Ha K^-1 Ha^T computed with a full solve agrees with the reach-limited forward solves.
    ws = robot.workspace
    HaT = ws.cable_projection
    Z = np.column_stack([ws.factor_solve(HaT[:, j]) for j in range(4)])
    assert np.allclose(HaT.T @ Z, Waa, rtol=1e-9, atol=0)


def test_a_routed_cable_adds_one_block_per_segment_to_the_pattern(box_model, tangent_check):
    # The geometric stiffness of a cable couples the two ends of each segment only, so K's
    # pattern holds one block per segment (at most (3 * 8)^2 / 2 new upper entries each), not
    # a dense block over all the cable's nodes; and K stays the residual's derivative there.
    n = 16
    points = [((i + 1) * 4 * L / n, B / 2, 0.9 * H) for i in range(n)]
    cells, size = (n, 2, 2), (4 * L, B, H)
    bare, _, _ = box_model(cells=cells, size=size)
    routed, _, _ = box_model(
        cells=cells, size=size, gravity=(0.0, 0.0, -9.81), young_modulus=5e4,
        cables=[("routed", np.array([0.0, B / 2, 0.9 * H]), np.array(points), 0.02)],
    )  # fmt: skip
    assert routed.K_nnz - bare.K_nnz <= n * 24 * 25 // 2
    ws = _fem.Workspace(routed)
    ws.set_cable_displacement(np.array([1e-3]))
    assert ws.cable_tension[0] > 0
    assert tangent_check(ws, np.asarray(routed.fixed, dtype=bool), 1e-7, seed=1) <= 1e-6
