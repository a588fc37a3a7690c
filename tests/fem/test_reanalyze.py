"""Symbolic re-analysis: the orderings CHOLMOD offers give the same solution, and an ordering
or relaxation it cannot use is a named error that keeps the previous analysis."""

from __future__ import annotations

import numpy as np
import pytest

from softservo import _fem


def beam_ws(box_model) -> _fem.Workspace:
    cable = ("top", np.array([0.0, 0.005, 0.01]), np.array([[0.04, 0.005, 0.01]]), 0.02)
    model, _, _ = box_model(
        cells=(8, 2, 2), size=(0.04, 0.01, 0.01), gravity=(0.0, 0.0, -9.81),
        young_modulus=5e4, cables=[cable], effectors=[("tip", np.array([0.04, 0.005, 0.005]))],
    )  # fmt: skip
    ws = _fem.Workspace(model)
    ws.rtol = 1e-10
    return ws


@pytest.mark.parametrize("ordering", [0, 2, 3, 4])
def test_orderings_give_the_same_solution(box_model, ordering):
    reference, ws = beam_ws(box_model), beam_ws(box_model)
    ws.reanalyze(ordering, 2.0)
    # The natural ordering comes back postordered (CHOLMOD_POSTORDERED, 6).
    assert ws.factor_ordering == (6 if ordering == 0 else ordering)
    for w in (reference, ws):
        w.set_cable_displacement(np.array([1e-3]))
    assert np.allclose(ws.effector_position, reference.effector_position, rtol=0, atol=1e-12)
    assert np.allclose(ws.jacobian(True), reference.jacobian(True), rtol=1e-8)


@pytest.mark.parametrize(
    ("ordering", "relax", "message"),
    [
        (1, 1.0, "ordering must be -1 .* got 1"),
        (7, 1.0, "ordering must be .* got 7"),
        (-1, 0.0, "relax must be in"),
        (-1, float("nan"), "relax must be in"),
    ],
)
def test_an_unusable_analysis_is_named_and_the_previous_one_kept(
    box_model, ordering, relax, message
):
    ws = beam_ws(box_model)
    before = ws.factor_ordering
    with pytest.raises(_fem.InputError, match=message):
        ws.reanalyze(ordering, relax)
    assert ws.factor_ordering == before
    ws.set_cable_displacement(np.array([1e-3]))  # the workspace still solves
    assert ws.stats.residual <= 1e-10
