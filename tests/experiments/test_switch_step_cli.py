"""``softservo run --switch-step``: the switch bound's limit from the command line."""

import argparse

import pytest

from softservo.cli import main
from softservo.cli.run import switch_step
from softservo.experiments import RunLog


def test_switch_step_values():
    assert switch_step("path") == "path" and switch_step("off") == "off"
    assert switch_step("0.2") == pytest.approx(0.2)
    for bad in ("0", "-1", "nan", "inf", "fast"):
        with pytest.raises(argparse.ArgumentTypeError, match="expected path, off or a limit"):
            switch_step(bad)


def test_a_bad_switch_step_is_one_line(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run", "diamond", "--switch-step", "fast"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "Traceback" not in err
    assert "argument --switch-step: expected path, off or a limit in mm > 0" in err


@pytest.mark.parametrize(("value", "bound", "limit"), [("off", False, None), ("0.2", True, 0.2)])
def test_switch_step_reaches_the_controller(
    capsys, tmp_path, scene_path, standin_plant, value, bound, limit
):
    argv = ["run", str(scene_path), "--controller", "switched", "--steps", "6", "--loss", "3:5"]
    argv += ["--switch-step", value, "--settle", "2", "--out", str(tmp_path)]
    assert main([*argv, "--quiet", "--no-plots"]) == 0
    capsys.readouterr()
    config = RunLog.read(tmp_path).metadata["spec"]["config"]
    assert config["switch_bound"] is bound
    assert config["switch_step_limit"] == (None if limit is None else pytest.approx(limit * 1e-3))
