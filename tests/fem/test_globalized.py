"""The globalised Newton (docs/fem.md, "Globalised Newton"): its exact tangent is the residual's
derivative on the built-in Trunk, it solves by itself for both material laws, it stays off the
Diamond's fast path, and a residual at round-off is accepted instead of iterating on. The last
resort of a failing solve, the damped dynamics, is tested in test_damped_dynamics.py."""

from __future__ import annotations

import numpy as np
import pytest

import softservo
from softservo import _fem
from softservo.box_mesh import box_mesh


def beam_args(law: str = "corotational") -> dict:
    points, tets = box_mesh((6, 2, 2), (0.06, 0.01, 0.01))
    fixed = [i for i, p in enumerate(points) if p[0] < 1e-9]
    return dict(
        nodes=points, tets=tets, law=law, young_modulus=2e5, poisson_ratio=0.3,
        density=1000.0, gravity=np.array([0.0, 0.0, -9.81]), fixed_nodes=fixed,
        cables=[("top", np.array([0.0, 0.005, 0.009]), np.array([[0.06, 0.005, 0.009]]), 0.02)],
        effectors=[("tip", np.array([0.06, 0.005, 0.005]))],
    )  # fmt: skip


@pytest.fixture(scope="module")
def trunk():
    return softservo.load_scene("trunk")


def test_exact_tangent_is_the_residual_derivative_on_the_trunk(trunk, tangent_check):
    # Under a cable pull (several cables taut): K v against central differences of the
    # residual at fixed tensions; the error falls with the step as eps^2.
    trunk.reset()
    trunk.set_cable_displacement(np.array([0.0, 0.006, 0, 0, 0, 0, 0, 0]))
    ws = trunk.workspace
    assert np.count_nonzero(ws.cable_tension > 0) >= 3
    fixed = np.asarray(trunk.model.fixed, dtype=bool)
    errors = [tangent_check(ws, fixed, eps, seed=3) for eps in (1e-6, 1e-7)]
    assert errors[1] < 1e-7 and errors[1] < 0.05 * errors[0]
    trunk.reset()


@pytest.mark.parametrize("law", ["corotational", "neohookean"])
def test_globalised_newton_solves_alone_for_both_laws(law):
    plain = _fem.Workspace(_fem.Model(**beam_args(law)))
    plain.globalization = "off"
    plain.set_cable_displacement(np.array([0.004]))
    ws = _fem.Workspace(_fem.Model(**beam_args(law)))
    ws.globalization = "always"
    stats = ws.set_cable_displacement(np.array([0.004]))
    assert stats.globalized
    assert stats.residual <= ws.rtol and stats.constraint <= ws.rtol
    assert np.allclose(ws.effector_position, plain.effector_position, atol=1e-8)
    assert np.allclose(ws.cable_tension, plain.cable_tension, rtol=1e-5)


def test_globalization_setting_is_checked():
    ws = _fem.Workspace(_fem.Model(**beam_args()))
    assert ws.globalization == "on_failure"
    with pytest.raises(_fem.InputError, match=r"unknown globalization 'sometimes'.*'always'"):
        ws.globalization = "sometimes"
    assert ws.globalization == "on_failure"


def test_a_residual_at_round_off_is_accepted():
    # A tolerance below round-off: the stagnation test accepts the round-off residual long
    # before max_iterations, for plain and globalised Newton.
    for mode in ("off", "always"):
        ws = _fem.Workspace(_fem.Model(**beam_args()))
        ws.globalization = mode
        ws.rtol = 1e-17
        ws.max_iterations = 200
        stats = ws.set_cable_displacement(np.array([0.002]))
        assert stats.roundoff_accepted, mode
        assert stats.iterations < 40, mode
        assert stats.residual < 1e-12, mode


def test_the_diamond_never_reaches_the_globalised_newton():
    diamond = softservo.load_scene("diamond")
    other = diamond.spawn()
    other.workspace.globalization = "off"
    for robot in (diamond, other):
        robot.reset()
    for k in range(1, 4):
        command = np.array([0.002, 0.0, 0.001, 0.0]) * k
        diamond.set_cable_displacement(command)
        other.set_cable_displacement(command)
        assert not diamond.stats.globalized
        assert diamond.stats.iterations == other.stats.iterations
        assert np.allclose(diamond.effector_position(), other.effector_position(), atol=1e-12)
