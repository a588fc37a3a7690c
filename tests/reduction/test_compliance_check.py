"""The Galerkin compliance check of a basis at the training states (how many modes J needs)."""

from __future__ import annotations

import numpy as np
import pytest

import softservo
from softservo.reduction.build import pod_basis
from softservo.reduction.compliance import check_compliance, symmetric_product
from softservo.reduction.sampling import sample_workspace

COMMANDS = np.array([[0.0, 0.0, 0.0, 0.0], [8e-3, 2e-3, 0.0, 4e-3], [3e-3, 9e-3, 6e-3, 1e-3]])


@pytest.fixture(scope="module")
def sampled(diamond_scene):
    robot = softservo.Robot(diamond_scene)
    return robot, sample_workspace(robot, COMMANDS)


def test_symmetric_product_of_the_upper_triangle(sampled):
    robot, _ = sampled
    ws = robot.workspace
    v = np.random.default_rng(0).standard_normal((int(robot.model.n_free), 2))
    kv = symmetric_product(ws.assemble_tangent("consistent"), v)
    assert np.allclose(kv[:, 0], ws.tangent_product(v[:, 0]), rtol=1e-10, atol=1e-9)


def test_a_basis_holding_the_responses_reproduces_the_full_jacobian(sampled):
    robot, snap = sampled
    # Every displacement and response of the three states: the Galerkin compliance is exact.
    cols = np.hstack([snap.displacements.T, snap.responses.reshape(-1, snap.responses.shape[-1]).T])
    full_rank, _ = np.linalg.qr(cols)
    pod, _ = pod_basis(snap, 6)
    check = check_compliance(robot, snap, full_rank, np.array([6, full_rank.shape[1]]))
    assert check.states == 3
    assert check.j_errors.shape == (2, 3)
    assert np.max(check.j_errors[1]) < 1e-6, check.j_errors
    # Six QR columns hold the first displacements only: J is far off.
    assert np.min(check.j_errors[0]) > 1e-2, check.j_errors
    few = check_compliance(robot, snap, pod, np.array([2, 6]))
    assert np.all(few.j_errors[1] < few.j_errors[0])
    worst = few.j_errors.max(axis=1)
    assert few.smallest_rank(worst[1]) == 6 and few.smallest_rank(worst[0]) == 2
    assert few.smallest_rank(0.5 * worst[1]) is None
    assert few.summary()["ranks"] == [2, 6]


def test_ranks_outside_the_basis_are_refused(sampled):
    robot, snap = sampled
    pod, _ = pod_basis(snap, 4)
    with pytest.raises(ValueError, match=r"ranks must lie in \[1, 4\]"):
        check_compliance(robot, snap, pod, np.array([2, 5]))
