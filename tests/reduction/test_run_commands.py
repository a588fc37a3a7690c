"""A basis trained on logged runs' commands: reading them, the refusals, and what it fits."""

from __future__ import annotations

import json

import numpy as np
import pytest

import softservo
from softservo import SceneError
from softservo.cli import main
from softservo.reduction import load_basis, load_reduced
from softservo.reduction.held_out import basis_held_out_points, held_out_errors
from softservo.reduction.run_commands import midpoint_commands, read_run_commands
from softservo.robot import Robot


def write_run(folder, commands, extra=None):
    folder.mkdir(exist_ok=True)
    lines = [json.dumps({"step": k, "delta_a_model": list(c)}) for k, c in enumerate(commands)]
    (folder / "steps.jsonl").write_text("\n".join([*lines, *(extra or [])]) + "\n")
    return folder


def finger_arc(n=40):
    """Commands of a made-up run: the Finger's one cable pulled 0-8 mm and back."""
    return (8e-3 * np.sin(np.linspace(0.0, np.pi, n)) ** 2)[:, None]


def test_every_nth_command_is_read_in_order(tmp_path):
    run = write_run(tmp_path / "run", [[0.001 * k, 0.0] for k in range(25)])
    got = read_run_commands(run, 2, every=10)
    np.testing.assert_allclose(got, [[0.0, 0.0], [0.01, 0.0], [0.02, 0.0]])
    np.testing.assert_allclose(read_run_commands(run / "steps.jsonl", 2, every=1)[-1], [0.024, 0])


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("{not json", "steps.jsonl:3: not a JSON line"),
        ('{"step": 2}', "steps.jsonl:3: no delta_a_model list"),
        ('{"delta_a_model": [0.1]}', "steps.jsonl:3: delta_a_model has 1 values, the scene 2"),
        ('{"delta_a_model": [0.1, NaN]}', "steps.jsonl:3: delta_a_model holds a value that is not"),
        ('{"delta_a_model": [0.1, "x"]}', "steps.jsonl:3: delta_a_model holds a value that is not"),
        ("[1, 2]", "steps.jsonl:3: no delta_a_model list"),
    ],
)
def test_a_bad_line_is_named_with_its_number(tmp_path, line, message):
    run = write_run(tmp_path / "run", [[0.0, 0.0], [0.0, 0.0]], extra=[line])
    with pytest.raises(SceneError, match=message):
        read_run_commands(run, 2, every=1)


def test_a_missing_or_empty_log_is_named(tmp_path):
    with pytest.raises(SceneError, match="no such run log"):
        read_run_commands(tmp_path, 2)
    (tmp_path / "steps.jsonl").write_text("\n")
    with pytest.raises(SceneError, match="the run logged no step"):
        read_run_commands(tmp_path, 2)


def test_midpoints_lie_between_consecutive_commands():
    cmds = np.arange(10.0)[:, None]
    np.testing.assert_allclose(midpoint_commands(cmds, 3), [[0.5], [4.5], [8.5]])
    assert midpoint_commands(cmds[:1], 3).shape == (0, 1)


def test_a_basis_trained_on_a_run_fits_between_its_commands(tmp_path, capsys):
    run = write_run(tmp_path / "run", finger_arc())
    out = tmp_path / "finger.npz"
    argv = ["reduce", "finger", "--out", str(out), "--from-run", str(run), "--every", "4"]
    assert main([*argv, "--modes", "6", "--ecsw-tangent-states", "3", "--quiet", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["trained_on"] == "commands" and info["samples"] == 11  # zero + 10 commands
    assert info["ecsw_tangent_states"] == 3
    scene = softservo.find_scene("finger")
    basis = load_basis(out)
    full = Robot(scene)
    points = basis_held_out_points(full, basis, 6, seed=1)
    trained = np.asarray(basis.train_commands)[1:]
    assert len(points) == 6 and not any(np.isclose(trained, p).all(axis=1).any() for p in points)
    err = held_out_errors(full, load_reduced(scene, out), 6, 1, points=points)
    assert err.failed == 0 and err.reduced_failed == 0
    by_default = held_out_errors(full, load_reduced(scene, out), 6, 1)  # the basis' own points
    np.testing.assert_array_equal(by_default.commands, err.commands)
    assert err.effector_error.max() < 1e-4  # 0.1 mm between the training commands


def test_run_commands_of_another_robot_or_with_regions_are_refused(tmp_path, capsys):
    run = write_run(tmp_path / "run", [[0.0, 0.001]] * 3)
    argv = ["reduce", "finger", "--out", str(tmp_path / "x.npz"), "--from-run", str(run)]
    assert main(argv) == 2
    assert "delta_a_model has 2 values, the scene 1 cables" in capsys.readouterr().err
    assert main([*argv[:-2], "--from-run", str(tmp_path / "nowhere"), "--quiet"]) == 2
    assert "no such run log" in capsys.readouterr().err
    run1 = write_run(tmp_path / "run1", finger_arc(8))
    assert main([*argv[:-2], "--from-run", str(run1), "--regions", "2"]) == 2
    assert "--from-run trains one basis" in capsys.readouterr().err
    assert not (tmp_path / "x.npz").exists()


def test_snapshots_of_other_run_commands_are_refused(tmp_path, capsys):
    snaps = tmp_path / "snaps.npz"
    base = ["reduce", "finger", "--modes", "4", "--snapshots", str(snaps), "--quiet"]
    first = write_run(tmp_path / "a", finger_arc(20))
    assert main([*base, "--out", str(tmp_path / "a.npz"), "--from-run", str(first)]) == 0
    other = write_run(tmp_path / "b", 0.5 * finger_arc(20))
    assert main([*base, "--out", str(tmp_path / "b.npz"), "--from-run", str(other)]) == 2
    assert "commands_digest" in capsys.readouterr().err
