"""The equilibrium solver's last resort, the body's damped motion to rest (docs/fem.md, "Damped
dynamics"): it solves where plain Newton fails, reaches plain Newton's equilibrium where both
do, and a command that folds the Trunk at a cable is an error that says so."""

from __future__ import annotations

import numpy as np
import pytest

import softservo
from softservo import _fem
from softservo.box_mesh import box_mesh


def beam() -> _fem.Workspace:
    points, tets = box_mesh((6, 2, 2), (0.06, 0.01, 0.01))
    fixed = [i for i, p in enumerate(points) if p[0] < 1e-9]
    model = _fem.Model(
        nodes=points, tets=tets, law="corotational", young_modulus=2e5, poisson_ratio=0.3,
        density=1000.0, gravity=np.array([0.0, 0.0, -9.81]), fixed_nodes=fixed,
        cables=[("top", np.array([0.0, 0.005, 0.009]), np.array([[0.06, 0.005, 0.009]]), 0.02)],
        effectors=[("tip", np.array([0.06, 0.005, 0.005]))],
    )  # fmt: skip
    return _fem.Workspace(model)


def test_the_damped_motion_reaches_plain_newtons_equilibrium():
    # One Newton iteration is not enough for plain Newton, and no sub-steps: the damped
    # dynamics (not bound by max_iterations) comes to rest at the equilibrium plain Newton
    # finds with its full budget; with globalization off the failure stands.
    plain = beam()
    plain.globalization = "off"
    plain.set_cable_displacement(np.array([0.004]))
    assert not plain.stats.globalized
    ws = beam()
    ws.max_iterations = 1
    ws.max_bisections = 0
    stats = ws.set_cable_displacement(np.array([0.004]))
    assert stats.globalized
    assert stats.residual <= ws.rtol and stats.constraint <= ws.rtol
    assert np.allclose(ws.effector_position, plain.effector_position, atol=1e-8)
    assert np.allclose(ws.cable_tension, plain.cable_tension, rtol=1e-5)
    again = beam()
    again.max_iterations = 1
    again.max_bisections = 0
    again.globalization = "off"
    with pytest.raises(_fem.ConvergenceError, match="no equilibrium after 1 Newton iterations"):
        again.set_cable_displacement(np.array([0.004]))
    # the fast path never reaches it
    again.max_iterations = 40
    again.globalization = "on_failure"
    assert not again.set_cable_displacement(np.array([0.004])).globalized


@pytest.fixture(scope="module")
def trunk():
    return softservo.load_scene("trunk")


def large_command(trunk) -> np.ndarray:
    # The first of the random large commands of docs/fem.md (uniform(0, 0.5) x the limits).
    limits = np.asarray(trunk.max_displacement)
    return np.random.default_rng(0).uniform(0, 0.5, 8) * limits


@pytest.mark.slow
def test_a_trunk_snap_through_that_plain_newton_fails(trunk):
    # Ramped in small steps, the lifted Trunk leans to +x; near 10% of the command that branch
    # ends (a limit point) and plain Newton, with or without sub-steps, finds nothing at 10.5%.
    # The damped motion snaps through to the -x branch and comes to rest there.
    ws = trunk.workspace
    command = large_command(trunk)
    trunk.reset()
    try:
        ws.globalization = "off"
        ws.max_bisections = 0
        ws.max_iterations = 60
        for t in (0.02, 0.04, 0.06, 0.08, 0.09, 0.095, 0.1):
            trunk.set_cable_displacement(t * command)
        leaning = trunk.effector_position().copy()
        assert leaning[0] > 0.5e-3
        with pytest.raises(_fem.ConvergenceError, match="no equilibrium"):
            trunk.set_cable_displacement(0.105 * command)
        ws.globalization = "on_failure"
        trunk.set_cable_displacement(0.105 * command)
        stats = ws.stats
        assert stats.globalized
        assert stats.residual <= ws.rtol and stats.constraint <= ws.rtol
        tip = trunk.effector_position()
        assert tip[0] < -5e-3  # snapped across
        # it is an equilibrium: plain Newton stays put
        ws.globalization = "off"
        trunk.set_cable_displacement(0.105 * command)
        assert ws.stats.iterations <= 1
        assert np.allclose(trunk.effector_position(), tip, atol=1e-7)
    finally:
        ws.globalization = "on_failure"
        ws.max_bisections = 8
        ws.max_iterations = 40
        trunk.reset()


@pytest.mark.slow
def test_a_command_that_folds_the_trunk_is_a_clear_error(trunk):
    # At half of that command the motion brings two attachments of cable L0 (6 mm apart at
    # rest; S0 runs through the same two) together, the body folding at the cable; the error
    # says so and names the command, and the robot stays at its last equilibrium.
    ws = trunk.workspace
    trunk.reset()
    settled = trunk.effector_position().copy()
    try:
        ws.max_bisections = 0
        with pytest.raises(
            _fem.ConvergenceError,
            match=r"attachment 6 and attachment 7 of cable 'cable[LS]0' together .*folds.*"
            r"command: cable 'cableL0' 22.29\d* mm",
        ):
            trunk.set_cable_displacement(large_command(trunk))
        assert np.allclose(trunk.effector_position(), settled, atol=1e-9)
    finally:
        ws.max_bisections = 8
        trunk.reset()
