import numpy as np
import pytest

from softservo.control import (
    ActuatorLimits,
    AdaptiveGain,
    AnalyticPlant,
    AnalyticRobot,
    Circle,
    ClosedLoopController,
    ConstrainedAllocation,
    ControllerConfig,
    Line,
    OpenLoopController,
    ServoLoop,
    SwitchedController,
    make_controller,
)
from softservo.interface import Measurement

CIRCLE = Circle(0.005, 191, centre=[0.0, 0.0, 0.095])
LOSS = [(100, 120), (180, 220), (350, 450)]


def mismatched_plant(**kwargs) -> AnalyticPlant:
    """The robot: the model's map rotated by 10°, 20% more lateral motion, softer."""
    return AnalyticPlant(AnalyticRobot(rotation_deg=10.0, lateral=1.2, softening=0.015), **kwargs)


def run(controller, plant, steps, trajectory=CIRCLE):
    """Run the loop; return records and the true error |y_{k+1} − d_{k+1}| after each step."""
    loop = ServoLoop(plant, controller, trajectory)
    records, errors = [], []
    for rec in loop.steps(steps):
        records.append(rec)
        errors.append(np.linalg.norm(plant.truth().effector - rec.desired_next))
    return records, np.array(errors)


class InterfaceOnly:
    """Exposes exactly RobotInterface, and counts the calls."""

    def __init__(self, plant):
        self._plant = plant
        self.calls = {"read": 0, "send": 0}

    n_actuators = property(lambda self: self._plant.n_actuators)
    n_effector_dofs = property(lambda self: self._plant.n_effector_dofs)
    dt = property(lambda self: self._plant.dt)

    def send(self, cable_displacement):
        self.calls["send"] += 1
        self._plant.send(cable_displacement)

    def read(self):
        self.calls["read"] += 1
        return self._plant.read()


def test_open_loop_error_is_exactly_the_model_mismatch():
    plant = mismatched_plant()
    records, errors = run(OpenLoopController(AnalyticRobot()), plant, 300)
    last = records[-1]
    np.testing.assert_allclose(last.delta_a, last.delta_a_model)  # same input
    # The model tracks d in closed loop on itself (its own exact Jacobian)...
    model = AnalyticRobot()
    model.set_cable_displacement(last.delta_a_model)
    model_error = np.linalg.norm(model.effector_position() - last.desired_next)
    assert model_error < 2e-5
    # ...so the robot's error is the difference of the two maps at that input.
    mismatch = np.linalg.norm(plant.truth().effector - model.effector_position())
    assert errors[-1] == pytest.approx(mismatch, abs=model_error)
    assert errors[-1] > 1e-3  # 1.3 mm: the mismatch is real


def test_closed_loop_beats_open_loop_and_model_follows_robot():
    _, open_err = run(OpenLoopController(AnalyticRobot()), mismatched_plant(), 400)
    records, closed_err = run(ClosedLoopController(AnalyticRobot()), mismatched_plant(), 400)
    assert closed_err[200:].mean() < 0.1 * open_err[200:].mean()
    assert closed_err[200:].mean() < 1e-4
    lag = np.mean([np.linalg.norm(r.model_effector - r.measured) for r in records[200:]])
    # Paper's simplification: the model lags one step of motion / kps behind the robot.
    step = 2 * 0.005 * np.sin(np.pi / 191)
    assert lag == pytest.approx(step / 0.5, rel=0.15)
    assert {r.mode for r in records} == {"closed-loop"}


def test_model_feedforward_removes_the_model_lag():
    cfg = ControllerConfig(model_feedforward="robot-increment")
    records, _ = run(ClosedLoopController(AnalyticRobot(), cfg), mismatched_plant(), 400)
    lag = np.mean([np.linalg.norm(r.model_effector - r.measured) for r in records[200:]])
    assert lag < 0.35 * (2 * 0.005 * np.sin(np.pi / 191) / 0.5)


def test_loop_reaches_the_robot_only_through_the_interface():
    robot = InterfaceOnly(mismatched_plant())
    loop = ServoLoop(robot, SwitchedController(AnalyticRobot()), CIRCLE)
    loop.run(5)
    assert robot.calls == {"read": 5, "send": 5}


def test_switched_equals_closed_loop_while_markers_are_seen():
    rec_c, err_c = run(ClosedLoopController(AnalyticRobot()), mismatched_plant(), 150)
    rec_s, err_s = run(SwitchedController(AnalyticRobot()), mismatched_plant(), 150)
    np.testing.assert_allclose(err_c, err_s, atol=1e-15)
    np.testing.assert_allclose(rec_c[-1].delta_a, rec_s[-1].delta_a, atol=1e-15)


def _expected_blend(blend, prev, model_inc, p):
    if blend == "paper":  # eq. (25) as printed
        return prev.delta_a + p * (prev.delta_a_model + model_inc - prev.delta_a)
    return prev.delta_a + model_inc + p * (prev.delta_a_model - prev.delta_a)


@pytest.mark.parametrize("blend", ["paper", "feedforward"])
def test_switch_to_open_loop_follows_eq25_and_inputs_stay_continuous(blend):
    p = 0.3
    cfg = ControllerConfig(p=p, switch_blend=blend, switch_bound=False)  # (25) unbounded
    records, _ = run(SwitchedController(AnalyticRobot(), cfg), mismatched_plant(loss=LOSS), 460)
    events = [(r.step, r.event) for r in records if r.event]
    assert events == [
        (100, "lost"),
        (120, "regained"),
        (180, "lost"),
        (220, "regained"),
        (350, "lost"),
        (450, "regained"),
    ]
    increments = []
    for k in [*range(101, 120), *range(351, 450)]:
        prev, cur = records[k - 1], records[k]
        assert cur.mode == "open-loop" and not cur.valid
        model_inc = cur.delta_a_model - prev.delta_a_model
        increments.append(np.linalg.norm(model_inc))
        expect = _expected_blend(blend, prev, model_inc, p)
        np.testing.assert_allclose(cur.delta_a, expect, atol=1e-15)
    # At the switch the input moves by the fraction p of the gap, not the whole gap.
    prev, cur = records[99], records[100]
    gap = np.linalg.norm(prev.delta_a_model - prev.delta_a)
    jump = np.linalg.norm(cur.delta_a - prev.delta_a)
    model_step = np.linalg.norm(cur.delta_a_model - prev.delta_a_model)
    assert gap > 2 * model_step  # the inputs really differ at the switch
    assert jump <= p * gap + model_step + 1e-15
    # After a long loss the robot's input has converged to the model's (pure open loop):
    # exactly with the feed-forward blend, within the trail (1 − p)/p Δδ^s with the paper's.
    final_gap = np.linalg.norm(records[449].delta_a - records[449].delta_a_model)
    if blend == "feedforward":
        assert final_gap < 1e-12
    else:
        assert final_gap <= (1 - p) / p * max(increments[-30:]) * 1.01
        assert final_gap > 0.1 * (1 - p) / p * min(increments[-30:])


def test_switch_jump_shrinks_with_p():
    def largest_jump(p):
        plant = mismatched_plant(loss=LOSS)
        cfg = ControllerConfig(p=p, switch_bound=False)  # eq. (25)'s own first step
        loop = ServoLoop(plant, SwitchedController(AnalyticRobot(), cfg), CIRCLE)
        ys = [plant.truth().effector]
        for _ in range(230):
            loop.step()
            ys.append(plant.truth().effector)
        steps = np.linalg.norm(np.diff(ys, axis=0), axis=1)
        return steps[[100, 101, 120, 121, 180, 181, 220, 221]].max()

    # Normal motion 0.16 mm/step; the open-loop error the robot converges to is 1.3 mm; the
    # model, lagging the robot by 0.33 mm, also catches up kpo x 0.33 mm at the switch.
    normal = 2 * 0.005 * np.sin(np.pi / 191)
    small, large = largest_jump(0.1), largest_jump(0.9)
    assert small < 0.6 * large
    assert small < normal + 0.5 * 0.33e-3 + 0.1 * 1.32e-3 + 1e-5


def test_regain_fades_the_feedback_in():
    cfg = ControllerConfig(kp=0.5, p=0.5, switch_bound=False)  # the fade alone
    records, _ = run(SwitchedController(AnalyticRobot(), cfg), mismatched_plant(loss=LOSS), 150)
    assert [round(r.kp, 6) for r in records[120:123]] == [0.25, 0.375, 0.4375]
    assert np.isnan(records[110].kp) and records[110].model_gain == cfg.kpo
    # the fade is its own mode: blending until the gain is back, closed loop after
    modes = [r.mode for r in records[119:]]
    fading = modes.index("closed-loop", 1) - 1
    assert modes[0] == "open-loop" and fading > 3 and set(modes[1 : fading + 1]) == {"blending"}
    assert all(r.kp < 0.5 for r in records[120 : 120 + fading])
    assert records[120 + fading].kp == 0.5 and set(modes[fading + 1 :]) == {"closed-loop"}
    no_fade = ControllerConfig(kp=0.5, p=0.5, return_blend=False, switch_bound=False)
    records, _ = run(SwitchedController(AnalyticRobot(), no_fade), mismatched_plant(loss=LOSS), 150)
    assert records[120].kp == 0.5 and records[120].mode == "closed-loop"


def test_carry_mode_applies_the_model_increments_to_the_robot():
    cfg = ControllerConfig(loss_mode="carry")
    ctrl = SwitchedController(AnalyticRobot(), cfg)
    records, errors = run(ctrl, mismatched_plant(loss=LOSS), 125)
    for k in range(101, 120):
        prev, cur = records[k - 1], records[k]
        np.testing.assert_allclose(
            cur.delta_a - prev.delta_a, cur.delta_a_model - prev.delta_a_model, atol=1e-15
        )
    # Keeps the closed-loop offset instead of converging to the model's input.
    gap = records[119].delta_a_model - records[119].delta_a
    assert np.linalg.norm(gap) > 1e-4
    # For a short loss it stays closer to d than the paper's mode.
    _, err_conv = run(SwitchedController(AnalyticRobot()), mismatched_plant(loss=LOSS), 125)
    assert errors[100:110].mean() < err_conv[100:110].mean()


def test_closed_loop_holds_without_markers():
    ctrl = ClosedLoopController(AnalyticRobot())
    records, _ = run(ctrl, mismatched_plant(loss=[(50, 60)]), 60)
    assert records[55].mode == "hold"
    np.testing.assert_allclose(records[55].delta_a, records[49].delta_a)


def test_constrained_allocation_keeps_robot_cables_taut_in_the_loop():
    circle = Circle(0.006, 191, centre=[0.0, 0.0, 0.09])  # pinv asks south to push at θ = 0
    tensions = {}
    for name, alloc in (
        ("pinv", None),
        ("qp", ConstrainedAllocation(ActuatorLimits(lower=-np.inf, min_tension=0.0))),
    ):
        plant = mismatched_plant()
        loop = ServoLoop(plant, ClosedLoopController(AnalyticRobot(), allocator=alloc), circle)
        lam, err = [], []
        for rec in loop.steps(400):
            lam.append(plant.robot.cable_tension())
            err.append(np.linalg.norm(plant.truth().effector - rec.desired_next))
        tensions[name] = np.min(lam[100:])
        assert np.mean(err[100:]) < 1.5e-4
    assert tensions["pinv"] < -0.02
    assert tensions["qp"] > -1e-9


def test_options_beyond_the_paper_still_track():
    base = run(ClosedLoopController(AnalyticRobot()), mismatched_plant(noise=5e-5), 400)[1]
    options = [
        ControllerConfig(adaptive_gain=AdaptiveGain(0.8, 0.3, 200.0), kp_limit=0.7),
        ControllerConfig(ki=0.05),
        ControllerConfig(jacobian_correction=0.1),
    ]
    for cfg in options:
        err = run(ClosedLoopController(AnalyticRobot(), cfg), mismatched_plant(noise=5e-5), 400)[1]
        assert err[200:].mean() < 1.5 * base[200:].mean(), cfg
    # Integral action removes most of the feed-forward residual of the moving target.
    err_i = run(ClosedLoopController(AnalyticRobot(), options[1]), mismatched_plant(), 600)[1]
    err_p = run(ClosedLoopController(AnalyticRobot()), mismatched_plant(), 600)[1]
    assert err_i[400:].mean() < 0.7 * err_p[400:].mean()


def test_adaptive_gain_is_clamped():
    cfg = ControllerConfig(adaptive_gain=AdaptiveGain(1.5, 0.3, 100.0), kp_limit=0.6)
    records, _ = run(ClosedLoopController(AnalyticRobot(), cfg), mismatched_plant(), 100)
    assert max(r.kp for r in records) == 0.6


def test_records_are_json_ready():
    import json

    records, _ = run(SwitchedController(AnalyticRobot()), mismatched_plant(loss=[(2, 4)]), 5)
    doc = json.loads(json.dumps([r.to_dict() for r in records]))
    assert doc[2]["measured"] == [None, None, None] and doc[2]["mode"] == "open-loop"
    assert set(doc[0]["times"]) >= {"control", "model_solve", "jacobian", "allocation", "loop"}


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kp": 0.0}, "kp must be > 0"),
        ({"kp": -1.0}, "kp must be > 0"),
        ({"kps": float("nan")}, "kps must be finite"),
        ({"kpo": 0.0}, "kpo must be > 0"),
        ({"p": 1.0}, r"p must lie in the open interval \(0, 1\)"),
        ({"p": 0.0}, r"p must lie in the open interval"),
        ({"loss_mode": "coast"}, "loss_mode must be one of"),
        ({"model_feedforward": "yes"}, "model_feedforward must be one of"),
        ({"jacobian_correction": 2.0}, "jacobian_correction must be in"),
        ({"ki": -0.1}, "ki must be >= 0"),
    ],
)
def test_bad_config_is_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ControllerConfig(**kwargs)


def test_bad_step_input_is_named():
    ctrl = SwitchedController(AnalyticRobot())
    good = np.array([0.0, 0.0, 0.1])
    with pytest.raises(ValueError, match=r"measurement\.position holds a non-finite"):
        ctrl.step(Measurement(0.0, np.array([0.0, np.nan, 0.1]), True), good, good)
    with pytest.raises(ValueError, match=r"measurement\.position must have length 3"):
        ctrl.step(Measurement(0.0, np.zeros(2), True), good, good)
    with pytest.raises(ValueError, match="desired must have length 3"):
        ctrl.step(Measurement(0.0, good, True), good[:2], good)
    with pytest.raises(ValueError, match="desired_next holds a non-finite"):
        ctrl.step(Measurement(0.0, good, True), good, [0.0, np.inf, 0.0])
    with pytest.raises(ValueError, match="controller must be one of"):
        make_controller("pid", AnalyticRobot())
    with pytest.raises(ValueError, match="robot has n_actuators = 4 but the model has 3"):
        ServoLoop(mismatched_plant(), ClosedLoopController(ThreeCablesModel()), CIRCLE)


class ThreeCablesModel(AnalyticRobot):
    """A model whose size disagrees with the plant's (4 cables)."""

    n_actuators = 3

    def jacobian(self):
        return super().jacobian()[:, :3]


def test_records_are_not_changed_after_they_are_made():
    import dataclasses

    from softservo.control import StepTimes

    plant = mismatched_plant()
    ctrl = ClosedLoopController(AnalyticRobot())
    direct = ctrl.step(plant.read(), plant.truth().effector, plant.truth().effector)
    assert isinstance(direct.times, StepTimes) and direct.times.read is None
    assert "read" not in direct.to_dict()["times"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        direct.times.read = 0.0  # type: ignore[misc]
    loop = ServoLoop(
        plant, ClosedLoopController(AnalyticRobot()), Line([0, 0, 0.1], [0, 0, 0.1], 5)
    )
    record = loop.step()
    assert record.times["read"] >= 0.0 and record.times["loop"] >= record.times["control"]
    later = record.with_times(wait=0.25)
    assert later.times["wait"] == 0.25 and record.times.wait is None
    with pytest.raises(KeyError, match="no time 'wait'"):
        record.times["wait"]
