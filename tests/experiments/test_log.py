"""The run log is written step by step and survives an interruption."""

import json

import numpy as np
import pytest

from softservo.control import AnalyticPlant, AnalyticRobot, Circle, ClosedLoopController, ServoLoop
from softservo.experiments import RunLog, StepLog
from softservo.experiments.log import STEPS_FILE, check_writable


def records(n):
    plant = AnalyticPlant(AnalyticRobot(rotation_deg=10.0))
    loop = ServoLoop(plant, ClosedLoopController(AnalyticRobot()), Circle(0.005, 50, [0, 0, 0.095]))
    for _ in range(n):
        truth = plant.truth().effector
        yield loop.step(), truth


def test_each_step_is_on_disk_before_the_next(tmp_path):
    with StepLog(tmp_path, {"controller": "closed-loop"}) as log:
        for i, (record, truth) in enumerate(records(5)):
            log.write(record, truth)
            lines = (tmp_path / STEPS_FILE).read_text().splitlines()
            assert len(lines) == i + 1  # flushed, readable while the run goes on
            assert json.loads(lines[-1])["step"] == i
    back = RunLog.read(tmp_path)
    assert len(back) == 5
    assert back["truth"].shape == (5, 3) and back["delta_a"].shape == (5, 4)
    assert np.isnan(back["robot_tension"]).all() or back["robot_tension"].size == 0
    assert back.metadata["controller"] == "closed-loop"


def test_cut_off_last_line_is_skipped_but_a_bad_line_inside_is_an_error(tmp_path):
    with StepLog(tmp_path, {}) as log:
        for record, truth in records(3):
            log.write(record, truth)
    path = tmp_path / STEPS_FILE
    text = path.read_text()
    path.write_text(text + text.splitlines()[0][:40])  # interrupted mid-line
    assert len(RunLog.read(tmp_path)) == 3
    lines = text.splitlines()
    path.write_text("\n".join([lines[0], "{oops", lines[1]]) + "\n")
    with pytest.raises(ValueError, match=r"steps.jsonl:2: not a JSON object"):
        RunLog.read(tmp_path)


def test_lost_measurement_is_null_in_the_log(tmp_path):
    plant = AnalyticPlant(AnalyticRobot(), loss=[(1, 2)])
    loop = ServoLoop(plant, ClosedLoopController(AnalyticRobot()), Circle(0.005, 50, [0, 0, 0.1]))
    with StepLog(tmp_path, {}) as log:
        for _ in range(3):
            truth = plant.truth().effector
            log.write(loop.step(), truth)
    line = json.loads((tmp_path / STEPS_FILE).read_text().splitlines()[1])
    assert line["valid"] is False and line["measured"] == [None, None, None]
    assert all(v is not None for v in line["truth"])
    assert not RunLog.read(tmp_path).valid[1]


def test_unwritable_folder_is_named(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    with pytest.raises(OSError, match=r"cannot write to the output folder '.*a-file/run'"):
        check_writable(blocker / "run")


def test_not_a_run_folder(tmp_path):
    with pytest.raises(FileNotFoundError, match="not a softservo run folder"):
        RunLog.read(tmp_path)
