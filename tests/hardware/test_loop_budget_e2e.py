"""``softservo run --robot`` on ``softservo emulate --exact``: the model chosen, the budget logged.

The exact emulated robot is the scene's reduced model behind emulated servos on a pty and a
ZeroMQ marker stream; the runs check which model the controller used and why, the budget
fields of every step line and the summary's realtime table, ``--rate`` and the full-order
model stepped in the background. Timings are not asserted (the machine may be loaded).
"""

from __future__ import annotations

import argparse
import json
import subprocess

import pytest

from softservo.cli import run as run_cli
from softservo.cli.common import CliError
from softservo.experiments.loop_budget import BUDGET_FIELDS
from softservo.view import rerun_available
from softservo.view.threads import idle_priority_refused

from .conftest import Emulator, assert_safe_end, quick_scene, run_argv

pytestmark = pytest.mark.slow

EMULATOR_RATE = 50.0


def _run(scene, emulator, out, *extra):
    argv = run_argv(scene, emulator.robot_file, out, "--controller", "closed-loop", *extra)
    done = subprocess.run(argv, capture_output=True, text=True, timeout=180)
    assert done.stdout.strip().startswith("{"), done.stderr
    lines = [json.loads(line) for line in (out / "steps.jsonl").read_text().splitlines()]
    return done, json.loads(done.stdout), lines


def test_reduced_model_chosen_and_every_period_budgeted(tmp_path):
    scene = quick_scene(tmp_path)
    emulator = Emulator(tmp_path, scene, EMULATOR_RATE, "--exact")
    try:
        steps = ["--steps", "40", "--settle", "10", "--rate", "40", "--kp", "0.3"]
        done, summary, lines = _run(scene, emulator, tmp_path / "auto", *steps)
        assert done.returncode == 0, done.stderr
        assert_safe_end(emulator, 1e9)
        # the full-order model asked for, at a rate its step cannot hold: in the background
        fast = ["--steps", "30", "--settle", "10", "--rate", "200", "--kp", "0.05"]
        done_full, full, full_lines = _run(
            scene, emulator, tmp_path / "full", *fast, "--model-order", "full"
        )
        assert done_full.returncode == 0, done_full.stderr
        assert_safe_end(emulator, 1e9)
    finally:
        emulator.close()
    model = summary["model"]
    assert model["order"] == "reduced" and model["asked"] == "auto"
    assert "shipped" in model["why"] and "fingerprint" in model["why"]
    assert model["basis"].endswith("diamond.npz")
    assert summary["realtime"]["realtime_hz"] == 40.0  # --rate over the file's 50 Hz
    assert summary["hardware"]["shutdown"]["torque_off"]
    for line in lines:
        assert set(BUDGET_FIELDS) <= set(line) and isinstance(line["deadline_miss"], bool)
        assert line["bus_write_s"] > 0 and line["bus_read_s"] > 0
        assert line["slack_s"] <= 1 / 40
        assert "model_age_periods" not in line
        # the wait for a fresh frame: at most new_frame_wait (half a period), and at most
        # what the period's work after it leaves (the first limits: new_frame_wait itself)
        assert 0 <= line["marker_wait_limit_s"] <= 0.5 / 40 + 1e-12
        assert line["marker_wait_s"] <= line["marker_wait_limit_s"] + 0.01
    budget = summary["realtime"]["budget"]
    assert budget["steps"] == 40 and budget["period_ms"] == pytest.approx(25.0)
    assert budget["deadline_misses"] == sum(line["deadline_miss"] for line in lines)
    assert "never queued" in budget["miss_policy"]
    for key in ("marker_read_ms", "model_ms", "control_ms", "bus_write_ms", "bus_read_ms"):
        assert 0 <= budget[key]["p50"] <= budget[key]["p99"] <= budget[key]["max"]
    assert full["model"]["order"] == "full" and full["model"]["background"] is True
    assert "background" in full["model"]["why"]
    ages = [line["model_age_periods"] for line in full_lines]
    assert all(isinstance(a, int) and a >= 0 for a in ages)
    assert full["realtime"]["budget"]["model_age_periods"]["max"] == max(ages)
    if rerun_available():  # meshes at most 30 times a second of a paced run
        assert summary["recording"]["every"] == 2 and full["recording"]["every"] == 7
        if not idle_priority_refused():  # the recording's threads, below the loop's
            assert summary["recording"]["threads_at_idle_priority"] >= 2


def test_rate_without_a_robot_is_refused(tmp_path):
    parser = argparse.ArgumentParser()
    run_cli.add_arguments(parser)
    args = parser.parse_args(["diamond", "--rate", "240", "--out", str(tmp_path / "run")])
    with pytest.raises(CliError, match="--rate sets the control rate of a --robot run"):
        run_cli.execute(args, progress=False)
    assert not (tmp_path / "run").exists()
