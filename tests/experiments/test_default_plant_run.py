"""`softservo run` end to end on the built-in Diamond's default simulated robot (no stand-in)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from softservo.cli import main
from softservo.experiments import RunLog


@pytest.mark.slow
def test_switched_run_on_the_default_plant(capsys, tmp_path):
    out = tmp_path / "run"
    argv = ["run", "diamond", "--controller", "switched", "--steps", "45", "--loss", "28:36"]
    argv += ["--settle", "22", "--out", str(out), "--json", "--quiet"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["steps"] == 45 and summary["sensor"] == "ideal"
    assert summary["lost_steps"] == 8
    for key in ("mean_error_mm_tracked", "mean_error_mm_lost", "max_switch_jump_mm"):
        assert np.isfinite(summary[key])
    # the fine plant is not the model, but the loop holds it near the path
    assert 0.0 < summary["mean_error_mm"] < 1.0
    assert summary["max_switch_jump_mm"] < 1.0
    log = RunLog.read(out)
    assert len(log.step) == 45
    assert not log.valid[28:36].any() and log.valid[:28].all()
    assert {p.name for p in out.glob("*.png")} >= {"switched.png", "errors.png"}


@pytest.mark.slow
def test_camera_sensor_run_on_the_default_plant(capsys, tmp_path):
    argv = ["run", "diamond", "--steps", "25", "--settle", "20", "--sensor", "camera"]
    argv += ["--out", str(tmp_path / "cam"), "--json", "--quiet", "--no-plots"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["sensor"] == "camera"
    assert 0.0 < summary["mean_error_mm"] < 1.0


def test_run_on_a_scene_without_plant_table(capsys, tmp_path):
    # the Finger has no [plant] table: its simulated robot is built from the documented
    # defaults (docs/plant.md), settles at once and steps
    argv = ["run", "finger", "--steps", "30", "--settle", "10", "--out", str(tmp_path / "f")]
    assert main([*argv, "--json", "--quiet", "--no-plots"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["steps"] == 30
    assert np.isfinite(summary["mean_error_mm"]) and summary["mean_error_mm"] < 5.0
    assert summary["plant_step_hz_cpu"] > 0 and 0.5 < summary["plant_newton_per_step"] < 5
