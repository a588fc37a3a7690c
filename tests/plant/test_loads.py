"""External loads: work-equivalent nodal forces, a payload over a time window, its effect."""

from __future__ import annotations

import numpy as np
import pytest

from softservo import _fem
from softservo.plant import LoadConfig, LoadSchedule, embed_point, make_simulated_robot

from .conftest import COARSE


def test_embedding_and_nodal_forces_are_work_equivalent(box_model):
    model, points, tets = box_model()  # 0.04 x 0.01 x 0.01 m
    p = np.array([0.013, 0.004, 0.006])
    emb = embed_point(model, p)
    assert emb.weights.min() >= 0 and set(emb.nodes) == set(tets[emb.element])
    assert np.allclose(emb.weights @ points[emb.nodes], p)
    force = np.array([0.3, -0.2, -1.0])
    sched = LoadSchedule((LoadConfig(force),), [emb], len(points))
    f = sched.nodal_forces(0.0)
    assert np.allclose(f.sum(axis=0), force)  # same resultant
    assert np.allclose(points.T @ f, np.outer(p, force))  # same first moment (torque)


def test_a_point_outside_is_embedded_as_the_core_embeds_effectors(box_model):
    outside = np.array([0.041, 0.005, 0.011])  # 1 mm past the corner edge of the box
    model, points, _ = box_model(effectors=[("tip", outside)])
    emb = embed_point(model, outside)
    core = model.effector_embedding(0)
    assert emb.element == core["element"] and np.array_equal(emb.weights, core["weights"])
    assert emb.weights.min() < 0 and np.allclose(emb.weights @ points[emb.nodes], outside)


def test_a_load_point_far_from_the_mesh_is_named(box_model):
    model, _, _ = box_model()
    with pytest.raises(_fem.InputError, match=r"\[plant.load\] #2 point .* farther than"):
        embed_point(model, np.array([1.0, 0.0, 0.0]), "[plant.load] #2 point")


def test_window_and_ramp():
    load = LoadConfig(np.array([0.0, 0.0, -1.0]), start=1.0, stop=3.0, ramp=0.5)
    assert [load.scale(t) for t in (0.9, 1.0, 1.25, 1.5, 2.0, 2.75, 3.0)] == pytest.approx(
        [0.0, 0.0, 0.5, 1.0, 1.0, 0.5, 0.0]
    )
    step = LoadConfig(np.zeros(3), start=1.0, stop=2.0)
    assert (step.scale(0.99), step.scale(1.0), step.scale(1.99), step.scale(2.0)) == (0, 1, 1, 0)


def test_payload_sinks_the_effector_during_its_window(diamond):
    dt = 0.1
    payload = {"force": [0.0, 0.0, -0.49], "start": 0.3, "stop": 0.6}  # 50 g on the effector
    robot = make_simulated_robot(
        diamond, dt=dt, overrides={"plant": {**COARSE["plant"], "load": [payload]}}
    )
    z, load = [], []
    for _ in range(8):
        robot.send(np.full(4, 0.002))
        z.append(robot.truth().effector[2])
        load.append(robot.truth().load[2])
    z, load = np.array(z), np.array(load)
    loaded = np.isclose(load, -0.49)
    assert list(np.flatnonzero(loaded)) == [2, 3, 4]  # steps 3..5: t = 0.3, 0.4, 0.5 s
    sink = z[1] - z[2]
    assert 0.5e-3 < sink < 5e-3  # millimetres under half a newton
    assert np.allclose(z[2:5], z[2], atol=1e-5)  # steady while loaded (servos settled)
    assert z[5] == pytest.approx(z[1], abs=1e-6)  # back when the payload is gone
    # the sink is what the plant's own compliance predicts, to first order
    fem = robot.plant.robot
    robot.reset()
    for _ in range(2):
        robot.send(np.full(4, 0.002))
    emb = robot.plant.loads.embeddings[0]
    dof = fem.model.dof_index[emb.nodes, 2]
    ws = fem.workspace
    fem.jacobian(fresh=True)  # factor at this state
    rhs = np.zeros(fem.model.n_free)
    rhs[dof] = emb.weights * -0.49
    # displacement under the load with the cables held (taut cables act as constraints)
    u = ws.factor_solve(rhs)
    hat = ws.cable_projection  # (n_free, n_a)
    k_inv_hat = np.column_stack([ws.factor_solve(hat[:, i]) for i in range(4)])
    u -= k_inv_hat @ np.linalg.solve(hat.T @ k_inv_hat, hat.T @ u)
    predicted = -(emb.weights @ u[dof])
    assert sink == pytest.approx(predicted, rel=0.05)
