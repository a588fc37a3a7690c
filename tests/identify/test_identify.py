"""softservo identify on synthetic runs of a small beam: recovery, refusals, the written scene."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import softservo
from softservo.cli import main
from softservo.identify import (
    DegenerateExcitation,
    FitNotConverged,
    IdentificationError,
    Parameters,
    Samples,
    Settings,
    identify,
)
from softservo.identify.evaluate import ModelEvaluator
from softservo.identify.writer import transformed, write_scene

TRUE_SCALE = 1.25
TRUE_OFFSET_MM = (0.6, 0.4, -0.5)
NOISE = 5e-6  # m: a 5 µm marker noise, so that the fit is not handed exact data


def noisy(y: np.ndarray, seed: int = 1) -> np.ndarray:
    return y + np.random.default_rng(seed).normal(0.0, NOISE, y.shape)


@pytest.fixture(scope="module")
def beam_run(beam, synth, tmp_path_factory) -> Path:
    commands = synth.rich_commands(45)
    measured = noisy(synth.true_effector(beam, commands, TRUE_SCALE, TRUE_OFFSET_MM))
    return synth.write_run(tmp_path_factory.mktemp("runs") / "rich", beam, commands, measured)


def run_cli(args: list[str], capsys) -> tuple[int, str, str]:
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_modulus_scale_is_a_load_scale(beam) -> None:
    """Equilibrium at modulus c·E under g equals that at E under g/c (a law linear in E)."""
    cmd = np.array([1.5e-3, 0.5e-3, 0.0, 1e-3])
    stiff = softservo.Robot(replace(beam, young_modulus=1.3 * beam.young_modulus))
    stiff.set_cable_displacement(cmd)
    scaled = softservo.Robot(beam)
    scaled.workspace.set_load_scale(1 / 1.3)
    scaled.set_cable_displacement(cmd)
    assert np.abs(stiff.effector_position() - scaled.effector_position()).max() < 1e-8


def test_modulus_sensitivity_is_the_finite_difference(beam) -> None:
    """dy/dE (analytic, taut cables only) against a central difference, slack cables too."""
    commands = np.array([[1.5e-3, 0.0, 0.0, 0.0], [1e-3, 1e-3, 0.5e-3, 1.2e-3]])
    params = Parameters(beam, ("young_modulus",))
    samples = Samples(commands, np.zeros((2, 3)), np.arange(2), np.zeros(2), (Path("x"),))
    ev = ModelEvaluator(params, samples)
    _, dy = ev.effector(np.array([1.1]), with_modulus=True)
    h = 1e-4
    yp, _ = ev.effector(np.array([1.1 + h]))
    ym, _ = ev.effector(np.array([1.1 - h]))
    fd = (yp - ym) / (2 * h * beam.young_modulus)
    assert np.abs(dy - fd).max() < 1e-3 * np.abs(fd).max()


def test_recovers_modulus_and_offset(beam, synth, beam_path, beam_run, tmp_path, capsys) -> None:
    out = tmp_path / "cal" / "CAL.toml"
    code, stdout, err = run_cli(
        ["identify", str(beam_run), "--scene", str(beam_path), "--out", str(out), "--json",
         "--samples", "24"], capsys,
    )  # fmt: skip
    assert code == 0, err
    summary = json.loads(stdout)
    values = {p["name"]: p for p in summary["parameters"]}
    e_true = TRUE_SCALE * 200e3
    assert abs(values["young_modulus"]["after"] / e_true - 1) < 0.02
    offset = np.array([values[f"attach_{a}"]["after"] for a in "xyz"])
    assert np.linalg.norm(offset - TRUE_OFFSET_MM) < 0.02 * np.linalg.norm(TRUE_OFFSET_MM)
    r = summary["residual_mm"]
    assert r["validation_after"]["rms"] < 0.1 * r["validation_before"]["rms"]
    g = summary["gamma"]
    assert 0.0 < g["after_max"] < 0.5 * g["before_max"] and g["before_rest"] <= g["before_max"]
    assert all(p["standard_error"] > 0 for p in summary["parameters"])

    # The written scene loads, says where it comes from and is the identified model.
    text = out.read_text()
    assert "young_modulus, attach" in text and "training run ../../" in text
    cal = softservo.read_scene(out)
    assert cal.young_modulus == pytest.approx(values["young_modulus"]["after"])
    for c0, c1 in zip(beam.cables, cal.cables, strict=True):
        assert np.allclose(c1.attach - c0.attach, offset * 1e-3)
    cmd = np.array([1e-3, 0.5e-3, 0.2e-3, 0.8e-3])
    robot = softservo.load_scene(out)
    robot.set_cable_displacement(cmd)
    want = synth.true_effector(beam, [cmd], TRUE_SCALE, TRUE_OFFSET_MM)[0]
    assert np.linalg.norm(robot.effector_position() - want) < 2e-5


def test_written_scene_round_trips(beam, tmp_path) -> None:
    """Every table comes back the same, also after a frame correction moved the scene."""
    rot = np.array([[1.0, -0.002, 0.0], [0.002, 1.0, 0.0], [0.0, 0.0, 1.0]])
    rot, _ = np.linalg.qr(rot)
    rot *= np.sign(np.diag(rot))
    t = np.array([1e-3, -0.5e-3, 0.2e-3])
    for scene in (beam, transformed(beam, rot, t)):
        path = write_scene(scene, tmp_path / "sub" / "again.toml", ["a header"])
        back = softservo.read_scene(path)
        assert back.mesh_file.resolve() == scene.mesh_file.resolve()
        assert np.allclose(back.rotation_deg, scene.rotation_deg)
        assert np.allclose(back.translation, scene.translation)
        assert np.allclose(back.gravity, scene.gravity)
        assert back.young_modulus == scene.young_modulus and back.plant == scene.plant
        for a, b in zip(back.cables, scene.cables, strict=True):
            assert a.name == b.name and np.allclose(a.attach, b.attach)
            assert np.allclose(a.pull_point, b.pull_point)
    moved = softservo.load_scene(path)
    assert np.allclose(
        moved.effector_position(), rot @ softservo.Robot(beam).effector_position() + t, atol=1e-9
    )


def test_refuses_runs_of_another_scene_or_cable_count(beam, synth, beam_path, tmp_path, capsys):
    commands = synth.rich_commands(20)
    y = synth.true_effector(beam, commands)
    other = synth.write_run(tmp_path / "other", beam, commands, y, scene_name="diamond")
    with pytest.raises(IdentificationError, match="scene 'diamond', not 'beam'"):
        identify([other], beam)
    three = synth.write_run(tmp_path / "three", beam, commands[:, :3], y)
    code, _, err = run_cli(
        ["identify", str(three), "--scene", str(beam_path), "--out", str(tmp_path / "c.toml")],
        capsys,
    )
    assert code == 2 and "3 cables" in err and not (tmp_path / "c.toml").exists()


def test_refuses_too_few_valid_markers(beam, synth, tmp_path) -> None:
    commands = synth.rich_commands(20)
    valid = np.zeros(21, bool)
    valid[:5] = True
    run = synth.write_run(
        tmp_path / "lost", beam, commands, synth.true_effector(beam, commands), valid
    )
    with pytest.raises(IdentificationError, match="too few valid marker samples"):
        identify([run], beam)


def test_refuses_degenerate_excitation(beam, synth, tmp_path) -> None:
    """Every sample at the same command: the offset and E cannot be told apart."""
    commands = np.tile([1e-3, 0.0, 0.5e-3, 0.0], (30, 1))
    run = synth.write_run(tmp_path / "still", beam, commands, synth.true_effector(beam, commands))
    with pytest.raises(DegenerateExcitation, match="not identifiable") as info:
        identify([run], beam, Settings(samples=12))
    named = str(info.value).split(" is not identifiable")[0].rsplit(": ", 1)[1]
    assert named in ("young_modulus", "attach_x", "attach_y", "attach_z"), str(info.value)


def test_refuses_a_spool_the_runs_never_pull(beam, synth, tmp_path) -> None:
    """A cable never commanded: its spool scale has no effect on the markers, named."""
    commands = synth.rich_commands(30)
    commands[:, 3] = 0.0
    run = synth.write_run(tmp_path / "three", beam, commands, synth.true_effector(beam, commands))
    with pytest.raises(DegenerateExcitation, match="spool_right do"):
        identify([run], beam, Settings(groups=("spool",), samples=12))


def test_no_convergence_writes_nothing(beam_path, beam_run, tmp_path, capsys) -> None:
    out = tmp_path / "CAL.toml"
    with pytest.raises(FitNotConverged) as info:
        identify([beam_run], softservo.read_scene(beam_path), Settings(max_evaluations=1))
    assert len(info.value.state["x"]) == 4
    code, _, err = run_cli(
        ["identify", str(beam_run), "--scene", str(beam_path), "--out", str(out),
         "--max-evaluations", "1", "--samples", "12"], capsys,
    )  # fmt: skip
    assert code == 1 and "did not converge" in err and "last state" in err
    assert not out.exists()


def test_unknown_parameter_group(beam_path, beam_run, tmp_path, capsys) -> None:
    code, _, err = run_cli(
        ["identify", str(beam_run), "--scene", str(beam_path), "--out", str(tmp_path / "c.toml"),
         "--fit", "young_modulus,spring"], capsys,
    )  # fmt: skip
    assert (
        code == 2
        and "spring" in err
        and "--fit" in err
        and "known: young_modulus, attach, spool, frame" in err
    )


def test_written_scene_keeps_the_control_table(tmp_path) -> None:
    """The pneumatic finger's [control] table (axes, radius, lift, loss mode) round-trips."""
    scene = softservo.find_scene("pneunet")
    back = softservo.read_scene(write_scene(scene, tmp_path / "again.toml", ["a header"]))
    assert back.control_axes == scene.control_axes
    assert back.control_radius == pytest.approx(scene.control_radius)
    assert back.control_lift == pytest.approx(scene.control_lift)
    assert back.control_loss_mode == scene.control_loss_mode == "carry"
