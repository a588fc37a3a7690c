"""``softservo reduce``: writes a loadable model, and names every bad option or scene."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

import softservo
from softservo import SceneError
from softservo.cli import main
from softservo.reduction import load_basis, load_reduced, reduce_scene
from softservo.reduction.local_robot import LocalReducedRobot


def test_reduce_writes_a_model_and_reports_its_cost(tmp_path, capsys):
    out = tmp_path / "small.npz"
    args = ["reduce", "diamond", "--out", str(out), "--samples", "6", "--modes", "6", "--quiet"]
    assert main([*args, "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["samples"] == 6 and info["modes"] == 6
    assert info["ecsw_error"] <= info["ecsw_tol"]
    assert 0 < info["ecsw_elements"] < info["n_elements"]
    assert load_basis(out).modes == 6


def test_auto_modes_keep_the_fewest_meeting_j_tol_at_the_training_states(tmp_path, capsys):
    out = tmp_path / "auto.npz"
    base = ["reduce", "diamond", "--out", str(out), "--samples", "8", "--quiet", "--json"]
    assert main([*base, "--max-modes", "16", "--j-tol", "1e-9"]) == 0
    strict = json.loads(capsys.readouterr().out)
    check = strict["training_j_error"]
    assert check["ranks"] == [8, 12, 16]
    assert strict["modes"] == 16  # none meets 1e-9: the most modes allowed
    assert strict["modes_asked"] == "auto" and min(check["j_max"]) > 1e-9
    loose = 1.01 * check["j_max"][1]  # the 12-mode basis meets it (the 8-mode one may too)
    assert main([*base, "--max-modes", "16", "--j-tol", str(loose)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["modes"] == (8 if check["j_max"][0] <= loose else 12)
    assert load_basis(out).modes == info["modes"]
    # A fixed rank: its own check only.
    assert main([*base, "--modes", "12"]) == 0
    fixed = json.loads(capsys.readouterr().out)
    assert fixed["modes"] == 12 and fixed["training_j_error"]["ranks"] == [12]
    assert fixed["training_j_error"]["j_max"][0] == pytest.approx(check["j_max"][1], rel=1e-6)
    for bad, message in (
        (["--j-tol", "0"], "--j-tol: must be a finite number > 0, got 0"),
        (["--modes", "0"], "--modes: must be > 0, got 0"),
        (["--modes", "many"], "--modes: expected an integer, got 'many'"),
        (["--max-modes", "0"], "--max-modes: must be > 0, got 0"),
    ):
        with pytest.raises(SystemExit) as exc:
            main([*base, *bad])
        assert exc.value.code == 2
        assert message in capsys.readouterr().err


def test_reduce_tells_the_scene_table_to_add(tmp_path, capsys):
    out = tmp_path / "table.npz"
    args = ["reduce", "diamond", "--out", str(out), "--samples", "4", "--modes", "4", "--quiet"]
    assert main(args) == 0
    assert f'[reduction] file = "{out}"' in capsys.readouterr().out.replace("\n", "")


def test_regions_write_local_bases_the_scene_loads(tmp_path, capsys):
    out = tmp_path / "local.npz"
    args = ["reduce", "diamond", "--out", str(out), "--samples", "8", "--modes", "6"]
    assert main([*args, "--regions", "2", "--quiet", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["regions"] == 2 and info["modes"] == [6, 6] and info["samples"] == 8
    robot = load_reduced(softservo.find_scene("diamond"), out)
    assert isinstance(robot, LocalReducedRobot) and robot.regions == 2
    with pytest.raises(SceneError, match="a set of local bases"):
        load_basis(out)
    with pytest.raises(SystemExit):
        main([*args, "--regions", "2", "--hysteresis", "-1"])
    assert "--hysteresis: must be a finite number >= 0, got -1" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--out", "x.txt"], "--out must name a .npz file"),
        (["--out", "/no/such/dir/x.npz"], "folder /no/such/dir does not exist"),
        (["--out", "x.npz", "--samples", "1"], "--samples must be >= 2"),
        (["--out", "x.npz", "--samples", "8", "--regions", "9"], "--regions 9 is more than"),
    ],
)
def test_bad_options_are_named(extra, message, capsys):
    assert main(["reduce", "diamond", *extra]) == 2
    assert message in capsys.readouterr().err


def test_an_unbounded_cable_is_named():
    scene = softservo.find_scene("diamond")
    cables = list(scene.cables)
    cables[1] = replace(cables[1], max_displacement=float("inf"))
    with pytest.raises(SceneError, match="cable 'west' has no max_displacement"):
        reduce_scene(replace(scene, cables=tuple(cables)))


def test_the_hint_for_a_built_in_scene_does_not_point_into_the_package(
    tmp_path, capsys, monkeypatch
):
    monkeypatch.setenv("COLUMNS", "1000")  # a long temporary path stays on one line
    out = tmp_path / "small.npz"
    assert main(["reduce", "diamond", "--out", str(out), "--samples", "6", "--modes", "6"]) == 0
    hint = " ".join(capsys.readouterr().out.split())
    assert f"softservo bench diamond --reduced {out}" in hint
    assert "Add to the scene file" not in hint and f'file = "{out.resolve()}"' in hint


def test_max_tension_reaches_the_basis(tmp_path, capsys):
    out = tmp_path / "finger.npz"
    argv = ["reduce", "finger", "--out", str(out), "--samples", "6", "--modes", "6"]
    assert main([*argv, "--max-tension", "0.5", "--json", "--quiet"]) == 0
    assert json.loads(capsys.readouterr().out)["max_tension"] == 0.5
    with pytest.raises(SystemExit):
        main([*argv, "--max-tension", "0"])
    assert "--max-tension: must be a finite number > 0" in capsys.readouterr().err
