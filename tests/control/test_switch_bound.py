"""The switch bound: a switch's transition moves the robot no more than the path's step a period."""

import numpy as np
import pytest

from softservo.control import (
    AnalyticPlant,
    AnalyticRobot,
    Circle,
    ControllerConfig,
    ServoLoop,
    SwitchedController,
)
from softservo.control.switching import (
    MIN_SWITCH_STEP,
    bounded_correction,
    bounded_feedback_gain,
    switch_limit,
)

CIRCLE = Circle(0.005, 191, centre=[0.0, 0.0, 0.095])
PATH_STEP = 2 * 0.005 * np.sin(np.pi / 191)  # 0.164 mm a period
LOSS = [(100, 120), (180, 260)]
SWITCHES = (100, 120, 180, 260)


def far_off_plant() -> AnalyticPlant:
    """A robot its model predicts badly: open loop 2.5-3 mm off the path (a sag, a twist)."""
    robot = AnalyticRobot(rest=(0.002, 0.002, 0.1), rotation_deg=5.0)
    return AnalyticPlant(robot, loss=LOSS)


def unwanted_motion(config: ControllerConfig, steps: int = 300):
    """Records, and ‖(x_{k+1} − x_k) − (d_{k+1} − d_k)‖ for every step k (the jump metric)."""
    plant = far_off_plant()
    loop = ServoLoop(plant, SwitchedController(AnalyticRobot(), config), CIRCLE)
    xs, records = [plant.truth().effector], []
    for rec in loop.steps(steps):
        records.append(rec)
        xs.append(plant.truth().effector)
    x = np.array(xs)
    d = np.array([r.desired for r in records] + [records[-1].desired_next])
    return records, np.linalg.norm(np.diff(x, axis=0) - np.diff(d, axis=0), axis=1)


def test_default_switches_move_no_more_than_the_path_step():
    records, unbounded = unwanted_motion(ControllerConfig(switch_bound=False))
    # eq. (25) and the fade alone: the first step of a transition is p of a gap of millimetres
    assert max(unbounded[s] for s in SWITCHES) > 4 * PATH_STEP
    records, motion = unwanted_motion(ControllerConfig())
    assert [(r.step, r.event) for r in records if r.event] == [
        (100, "lost"),
        (120, "regained"),
        (180, "lost"),
        (260, "regained"),
    ]
    # every step of every transition, not only the first (the bound is on the motion the
    # model's Ĵ predicts: the robot's differs by their mismatch)
    for s in SWITCHES:
        assert motion[s : s + 15].max() < 1.15 * PATH_STEP, s

    # the transitions still end: in open loop after the long loss, closed loop after it
    def gap(k):
        return np.linalg.norm(records[k].delta_a_model - records[k].delta_a)

    assert gap(259) < 0.5 * gap(181)
    assert records[-1].mode == "closed-loop" and records[-1].kp == 0.5
    error = np.linalg.norm(records[-1].measured - records[-1].desired)
    assert error < 1e-4


def test_the_bound_leaves_eq25_and_the_fade_where_their_steps_are_small():
    def records(config):
        robot = AnalyticRobot(rotation_deg=2.0)  # open loop 0.1 mm off: steps within the path's
        loop = ServoLoop(
            AnalyticPlant(robot, loss=LOSS), SwitchedController(AnalyticRobot(), config), CIRCLE
        )
        return loop.run(280)

    bounded, plain = records(ControllerConfig()), records(ControllerConfig(switch_bound=False))
    for a, b in zip(bounded, plain, strict=True):
        assert a.mode == b.mode and a.kp == pytest.approx(b.kp, nan_ok=True)
        np.testing.assert_allclose(a.delta_a, b.delta_a, rtol=0, atol=1e-15)


def test_a_fixed_limit_and_its_checks():
    _, motion = unwanted_motion(ControllerConfig(switch_step_limit=5e-5))
    # the limit, and the robot's own error on the path's step (the model's 5° twist)
    assert max(motion[s : s + 15].max() for s in SWITCHES) < 5e-5 + 0.1 * PATH_STEP
    with pytest.raises(ValueError, match="switch_step_limit must be > 0"):
        ControllerConfig(switch_step_limit=0.0)
    assert not ControllerConfig().is_paper_law
    assert ControllerConfig(switch_bound=False).is_paper_law


def test_limit_helpers():
    d = np.zeros(3)
    assert switch_limit(ControllerConfig(), d, np.array([0.0, 2e-3, 0.0])) == pytest.approx(2e-3)
    assert switch_limit(ControllerConfig(), d, d) == MIN_SWITCH_STEP
    assert switch_limit(ControllerConfig(switch_bound=False), d, d) == np.inf
    jac = np.array([[2.0, 0.0], [0.0, 1.0]])
    r, scaled = bounded_correction(jac, np.array([1e-3, 0.0]), 5e-4)
    assert scaled and np.linalg.norm(jac @ r) == pytest.approx(5e-4)
    r, scaled = bounded_correction(jac, np.array([1e-4, 0.0]), np.inf)
    assert not scaled and r.tolist() == [1e-4, 0.0]
    assert bounded_feedback_gain(0.5, 0.0, 1e-4) == (0.5, False)


def test_a_bounded_return_ends_after_as_many_periods_as_the_loss_lasted():
    """Noise keeps kp‖e‖ above the bound's limit: the return must not keep a lowered gain."""
    plant = AnalyticPlant(AnalyticRobot(), noise=0.5e-3, loss=[(100, 110)], seed=3)
    loop = ServoLoop(plant, SwitchedController(AnalyticRobot(), ControllerConfig()), CIRCLE)
    modes = [rec.mode for rec in loop.steps(200)]
    assert modes[100:110] == ["open-loop"] * 10
    assert "blending" in modes[110:125]
    # after the loss's own length and the fade-in (19 periods at p = 0.5), the closed loop
    # has its whole gain back
    assert set(modes[130:]) == {"closed-loop"}
