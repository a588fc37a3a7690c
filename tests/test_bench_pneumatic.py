"""``softservo bench`` on a pneumatic robot: every input driven, the cavities' commands reported."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest
from rich.console import Console

import softservo
from softservo.bench import (
    BASELINE_POLICY,
    CAVITY_CENTRE,
    CAVITY_RADIUS,
    INCREMENT,
    RADIUS,
    RTOL,
    cavity_circles,
    input_increments,
    measure_policy,
    ramp_to_circle,
    robot_commands,
)
from softservo.cli import main
from softservo.cli.bench import print_table

MAX_PRESSURE = 80e3  # the built-in pneunet's [[cavity]] max_pressure


def bench_json(*argv: str) -> dict:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = main(["bench", *argv, "--json"])
    assert status == 0
    return json.loads(out.getvalue())


@pytest.fixture(scope="module")
def summary():
    """``softservo bench pneunet`` with the baseline and the scene's policy, a few steps."""
    return bench_json("pneunet", "--steps", "3", "--warmup", "1", "--policies", "lagged")


def test_bench_drives_the_cavity_and_reports_its_commands(summary):
    assert summary["scene"] == "pneunet" and summary["n_cavities"] == summary["n_actuators"] == 1
    (cavity,) = summary["inputs"]
    assert cavity["name"] == "chambers" and cavity["kind"] == "cavity (pressure)"
    assert cavity["unit"] == "Pa"
    low = (CAVITY_CENTRE - CAVITY_RADIUS) * MAX_PRESSURE
    high = (CAVITY_CENTRE + CAVITY_RADIUS) * MAX_PRESSURE
    assert low - 1e-6 <= cavity["low"] < cavity["high"] <= high + 1e-6
    # the angle step of the cables' circle: the cavity moves the same fraction of its radius
    assert 0 < cavity["max_increment"] <= INCREMENT / RADIUS * CAVITY_RADIUS * MAX_PRESSURE
    assert summary["max_increment_mm"] == 0.0  # no cable
    assert list(summary["policies"]) == [BASELINE_POLICY, "lagged"]
    for s in [*summary["policies"].values(), *summary["exact_jacobian"].values()]:
        assert s["rate_hz"] > 0 and s["residual_max"] <= RTOL and s["iterations_per_step"] >= 1
        assert s["j_error_within_bound"], s
    assert not [n for n in summary["notes"] if "skipped" in n or "failed" in n]
    text = io.StringIO()
    print_table(summary, Console(file=text, width=160))
    low, high = cavity["low"] / 1e3, cavity["high"] / 1e3
    assert f"Cavity chambers {low:.3g}-{high:.3g} kPa, at most" in text.getvalue()
    assert "Largest cable increment" not in text.getvalue()


def test_the_commands_move_the_finger_along_its_circle():
    robot = softservo.load_scene("pneunet")
    centre, radius = cavity_circles(robot)
    np.testing.assert_allclose([centre[0], radius[0]], [20e3, 10e3])
    cmds = robot_commands(robot, 30)  # more than a lap: 25 steps
    step = INCREMENT / RADIUS * CAVITY_RADIUS * MAX_PRESSURE
    assert 0.99 * step < input_increments(cmds, 0, (centre, radius))[0] <= step * (1 + 1e-9)
    run = measure_policy(robot, "every_iteration", cmds[:10], 2)
    tip = np.array([run.effector[k][1] for k in sorted(run.effector)])
    # 30 kPa down to 12 kPa: the tip moves about 3.5 mm (docs/pneumatic.md)
    assert tip.max() - tip.min() > 2e-3, tip
    assert max(run.j_error) < 1e-2
    # the same commands on a fresh robot: the pressure is the command
    again = robot.spawn()
    ramp_to_circle(again)
    again.set_cable_displacement(cmds[5])
    assert again.cavity_pressure()[0] == pytest.approx(cmds[5][0])
    assert again.effector_position()[1] == pytest.approx(run.effector[5][1], abs=1e-5)


def test_reduced_is_refused_with_cavities(capsys):
    status = main(["bench", "pneunet", "--reduce-samples", "4", "--json"])
    err = capsys.readouterr().err
    assert status == 2 and "pressure cavities" in err and "Traceback" not in err
