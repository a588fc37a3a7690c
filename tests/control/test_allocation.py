import numpy as np
import pytest

from softservo.control import (
    ActuatorLimits,
    ActuatorLoadState,
    AnalyticRobot,
    ConstrainedAllocation,
    InfeasibleAllocationError,
    PseudoInverseAllocation,
    pseudo_inverse,
)

NAMES = ("north", "west", "south", "east")


@pytest.fixture
def robot_at_1mm(linear_robot) -> AnalyticRobot:
    robot = linear_robot()
    robot.set_cable_displacement(np.full(4, 1e-3))  # every cable at 0.0625 N
    return robot


def state_of(robot: AnalyticRobot) -> ActuatorLoadState:
    return ActuatorLoadState(
        robot.cable_displacement(), robot.cable_tension(), robot.compliance()[0]
    )


def test_pinv_matches_formula_and_documented_rcond():
    j = np.array([[1.0, 0.0, 0.0], [0.0, 1e-9, 0.0]])
    # The tiny singular value (1e-9 < RCOND) is cut: no 1e9 gain along it.
    np.testing.assert_allclose(pseudo_inverse(j), [[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    np.testing.assert_allclose(pseudo_inverse(j, rcond=1e-12)[1, 1], 1e9)


def test_pinv_would_push_a_cable_and_qp_keeps_it_taut(robot_at_1mm):
    robot = robot_at_1mm
    jac, v = robot.jacobian(), np.array([1.5e-3, 0.0, 0.0])
    st = state_of(robot)
    pinv = PseudoInverseAllocation().allocate(jac, v, st)
    np.testing.assert_allclose(pinv.increment, [0.75e-3, 0.0, -0.75e-3, 0.0], atol=1e-15)
    assert pinv.predicted_tension[2] == pytest.approx(0.0625 - 0.75e-3 / 0.008)  # -0.03125 N
    assert pinv.predicted_tension[2] < 0.0

    qp = ConstrainedAllocation(ActuatorLimits(names=NAMES)).allocate(jac, v, st)
    assert (qp.predicted_tension >= -1e-9).all()
    assert qp.residual < 1e-8  # the null space (pull north+south, release west+east) suffices
    assert any("south" in a and "tension" in a for a in qp.active)
    # Applied to the robot: the motion happens and no cable pushes.
    before = robot.effector_position()
    robot.set_cable_displacement(st.displacement + qp.increment)
    np.testing.assert_allclose(robot.effector_position() - before, v, atol=1e-8)
    assert (robot.cable_tension() >= -1e-9).all()


def test_qp_equals_pinv_when_no_constraint_binds(robot_at_1mm):
    st = state_of(robot_at_1mm)
    jac, v = robot_at_1mm.jacobian(), np.array([1e-5, -2e-5, 1e-5])
    qp = ConstrainedAllocation().allocate(jac, v, st)
    pinv = PseudoInverseAllocation().allocate(jac, v, st)
    np.testing.assert_allclose(qp.increment, pinv.increment, rtol=1e-5, atol=1e-10)
    assert qp.active == ()


def test_qp_gives_up_motion_rather_than_violate_rate_and_displacement(robot_at_1mm):
    st = state_of(robot_at_1mm)
    jac, v = robot_at_1mm.jacobian(), np.array([5e-3, 0.0, 0.0])
    limits = ActuatorLimits(lower=0.0, upper=2e-3, rate=0.4e-3, min_tension=None, names=NAMES)
    qp = ConstrainedAllocation(limits).allocate(jac, v, st)
    assert np.abs(qp.increment).max() <= 0.4e-3 + 1e-12
    new = st.displacement + qp.increment
    assert (new >= -1e-12).all() and (new <= 2e-3 + 1e-12).all()
    assert qp.residual > 0.0


def test_qp_without_tension_model_is_a_clear_error(linear_robot):
    jac = linear_robot().jacobian()
    with pytest.raises(ValueError, match=r"state\.tension and state\.actuator_compliance"):
        ConstrainedAllocation().allocate(jac, np.zeros(3), ActuatorLoadState(np.zeros(4)))


def test_infeasible_tension_names_the_cable(linear_robot):
    robot = linear_robot()  # all cables at 0 N
    limits = ActuatorLimits(rate=1e-6, min_tension=0.05, names=NAMES)
    with pytest.raises(InfeasibleAllocationError, match=r"cable \d \('\w+'\).*min_tension=0.05"):
        ConstrainedAllocation(limits).allocate(robot.jacobian(), np.zeros(3), state_of(robot))
    relaxed = ConstrainedAllocation(limits, relax_tension=True).allocate(
        robot.jacobian(), np.zeros(3), state_of(robot)
    )
    assert relaxed.relaxed and np.abs(relaxed.increment).max() <= 1e-6 + 1e-12
    assert (relaxed.increment > 0).all()  # tightens every cable as far as the rate allows


def test_infeasible_box_names_the_cable(linear_robot):
    robot = linear_robot()
    robot.set_cable_displacement(np.array([0.0, -1e-3, 0.0, 0.0]))
    limits = ActuatorLimits(lower=0.0, rate=1e-4, min_tension=None, names=NAMES)
    with pytest.raises(InfeasibleAllocationError, match=r"cable 1 \('west'\).*rate limit"):
        ConstrainedAllocation(limits).allocate(robot.jacobian(), np.zeros(3), state_of(robot))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"rate": 0.0}, "rate must be > 0"), ({"lower": 1.0, "upper": 0.0}, "lower > upper")],
)
def test_bad_limits(linear_robot, kwargs, match):
    robot = linear_robot()
    alloc = ConstrainedAllocation(ActuatorLimits(min_tension=None, **kwargs))
    with pytest.raises(ValueError, match=match):
        alloc.allocate(robot.jacobian(), np.zeros(3), state_of(robot))


def test_limits_for_robot(linear_robot):
    robot = linear_robot()
    robot.max_displacement = np.array([0.01, 0.02, 0.03, np.inf])
    limits = ActuatorLimits.for_robot(robot, rate=1e-3)
    lower, upper, rate = limits.bounds(4)
    assert lower.tolist() == [0.0] * 4
    assert upper.tolist() == [0.01, 0.02, 0.03, np.inf] and rate.tolist() == [1e-3] * 4
    assert limits.name(2) == "2 ('south')"


def test_bad_request_shape_and_nan(linear_robot):
    robot = linear_robot()
    for alloc in (PseudoInverseAllocation(), ConstrainedAllocation()):
        with pytest.raises(ValueError, match="request must have length 3"):
            alloc.allocate(robot.jacobian(), np.zeros(2), state_of(robot))
        with pytest.raises(ValueError, match="request holds a non-finite"):
            alloc.allocate(robot.jacobian(), np.array([0.0, np.nan, 0.0]), state_of(robot))
    with pytest.raises(ValueError, match="regularization must be > 0"):
        ConstrainedAllocation(regularization=0.0)


def test_active_rows_are_named_by_cable_and_side(robot_at_1mm):
    st = state_of(robot_at_1mm)
    jac, v = robot_at_1mm.jacobian(), np.array([5e-3, 0.0, 0.0])
    # north has no lower bound: its only box row is its upper one
    lower = np.array([-np.inf, 0.0, 0.0, 0.0])
    limits = ActuatorLimits(lower=lower, upper=1.2e-3, rate=1.0, min_tension=None, names=NAMES)
    qp = ConstrainedAllocation(limits).allocate(jac, v, st)
    assert "cable 0 ('north'): upper displacement limit" in qp.active
    assert all("lower" not in a for a in qp.active if "north" in a)
