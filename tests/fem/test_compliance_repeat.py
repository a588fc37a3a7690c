"""Waa, Wea and J computed once per state and factor: a repeated call (compliance, then
jacobian) returns the same matrices without new solves, and anything that changes them (a new
state, a new factor) is seen."""

from __future__ import annotations

import numpy as np

from softservo import _fem

L, B, H = 0.04, 0.01, 0.01


def beam(box_model, policy: str) -> _fem.Workspace:
    """A clamped beam with two cables and a tip effector, under gravity."""
    cables = [
        ("top", np.array([0.0, B / 2, H]), np.array([[L, B / 2, H]]), 0.02),
        ("side", np.array([0.0, B, H / 2]), np.array([[L, B, H / 2]]), 0.02),
    ]
    model, _, _ = box_model(
        cells=(8, 2, 2), size=(L, B, H), gravity=(0.0, 0.0, -9.81), young_modulus=5e4,
        cables=cables, effectors=[("tip", np.array([L, B / 2, H / 2]))],
    )  # fmt: skip
    ws = _fem.Workspace(model)
    ws.rtol = 1e-10
    ws.factor_policy = policy
    return ws


COMMANDS = [np.array([0.4e-3, 0.2e-3]) * (1 + 0.3 * k) for k in range(5)]


def test_a_repeated_call_returns_the_same_matrices(box_model):
    ws = beam(box_model, "reuse")
    for cmd in COMMANDS:
        ws.set_cable_displacement(cmd)
    Waa, Wea = (np.array(a) for a in ws.compliance(False))
    spent = ws.stats.t_compliance
    J = np.array(ws.jacobian(False))
    assert ws.stats.t_compliance == spent  # nothing was solved again
    again = ws.compliance(False)
    assert np.array_equal(again[0], Waa) and np.array_equal(again[1], Wea)
    assert np.allclose(J @ Waa, Wea, rtol=1e-12, atol=1e-12 * np.abs(Wea).max())


def test_a_new_state_or_factor_is_seen(box_model):
    """The same commands on a workspace that asks once per step, and on one that asks twice:
    the same J at every step; a fresh factor at the same state changes the stale J."""
    once, twice = beam(box_model, "reuse"), beam(box_model, "reuse")
    for cmd in COMMANDS:
        once.set_cable_displacement(cmd)
        twice.set_cable_displacement(cmd)
        twice.compliance(False)
        assert np.array_equal(np.array(twice.jacobian(False)), np.array(once.jacobian(False)))
    assert once.factor_age > 0  # the reuse policy kept an older factor
    stale = np.array(once.jacobian(False))
    fresh = np.array(once.jacobian(True))  # refactorises at this state
    assert np.abs(fresh - stale).max() > 1e-9 * np.abs(fresh).max()
    checker = beam(box_model, "every_iteration")
    checker.positions = once.positions
    checker.set_cable_displacement(COMMANDS[-1])
    assert np.allclose(fresh, checker.jacobian(True), rtol=1e-6, atol=1e-9)
