"""Which model a run uses: the shipped reduced bases, their fingerprints, the model order."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import softservo
from softservo.builtin import BUILTIN_SCENES, meshes_dir
from softservo.control.background_model import BackgroundModel
from softservo.experiments.model_order import (
    BACKGROUND_FRACTION,
    ModelChoice,
    choose_model,
    in_background,
)
from softservo.reduction import ReducedRobot
from softservo.reduction.shipped import match_basis, shipped_basis_path
from softservo.toml_check import SceneError

REPO = Path(__file__).resolve().parents[2]


def _copy_of_diamond(
    folder: Path, name: str = "diamond", replace: dict[str, str] | None = None
) -> softservo.Scene:
    text = (meshes_dir() / "diamond.toml").read_text()
    text = text.replace('file = "diamond.vtu"', f'file = "{meshes_dir() / "diamond.vtu"}"')
    text = text.replace('name = "diamond"', f'name = "{name}"')
    for old, new in (replace or {}).items():
        assert old in text
        text = text.replace(old, new)
    path = folder / f"{name}.toml"
    path.write_text(text)
    return softservo.find_scene(path)


#: The built-in robots with a shipped basis (the pneumatic finger has none: the reduction
#: knows cables only).
SHIPPED = ("diamond", "finger", "trunk")


def test_which_built_in_robots_ship_a_basis():
    assert {n for n in BUILTIN_SCENES if shipped_basis_path(n) is not None} == set(SHIPPED)
    for name in set(BUILTIN_SCENES) - set(SHIPPED):
        choice = choose_model(softservo.find_scene(name), "auto", hardware=True)
        assert choice.order == "full" and "no reduced basis" in choice.why


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_basis_matches_its_scene(name):
    path = shipped_basis_path(name)
    assert path is not None and path.stat().st_size < 3e6
    match = match_basis(softservo.find_scene(name), path)
    assert match.matches, match.differs
    assert match.built_from == name


def test_the_build_script_checks_the_fingerprints():
    script = REPO / "scripts" / "build_reduced_bases.py"
    done = subprocess.run(
        [sys.executable, str(script), "--check"], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert all(f"{name}: {name}.npz matches" in done.stdout for name in SHIPPED)


def test_hardware_auto_takes_the_shipped_basis_and_says_why():
    scene = softservo.find_scene("diamond")
    choice = choose_model(scene, "auto", hardware=True)
    assert choice.order == "reduced" and choice.warning is None
    assert choice.basis == shipped_basis_path("diamond")
    assert "shipped" in choice.why and "fingerprint" in choice.why
    assert isinstance(choice.build(scene), ReducedRobot)
    assert choice.to_dict()["order"] == "reduced"


def test_simulated_auto_keeps_the_scene_model_and_full_is_full():
    scene = softservo.find_scene("finger")
    sim = choose_model(scene, "auto", hardware=False)
    assert sim.order == "full" and "simulated" in sim.why
    full = choose_model(scene, "full", hardware=True)
    assert full.order == "full" and full.basis is None
    assert isinstance(full.build(scene), softservo.Robot)
    assert choose_model(scene, "reduced", hardware=False).order == "reduced"


def test_a_changed_scene_falls_back_to_full_order_naming_the_rebuild(tmp_path):
    scene = _copy_of_diamond(tmp_path, replace={"young_modulus = 180e3": "young_modulus = 200e3"})
    choice = choose_model(scene, "auto", hardware=True)
    assert choice.order == "full"
    assert "(different material)" in choice.warning
    assert "python scripts/build_reduced_bases.py diamond" in choice.warning
    with pytest.raises(SceneError, match="different material"):
        choose_model(scene, "reduced", hardware=True)


def test_a_scene_without_a_basis(tmp_path):
    scene = _copy_of_diamond(tmp_path, name="my_diamond")
    choice = choose_model(scene, "auto", hardware=True)
    assert choice.order == "full" and "no reduced basis" in choice.why and choice.warning is None
    with pytest.raises(SceneError, match="no reduced basis"):
        choose_model(scene, "reduced", hardware=True)
    with pytest.raises(ValueError, match="model order must be one of"):
        choose_model(scene, "half")


class _SlowModel:
    """A model whose every solve takes `seconds`."""

    n_actuators, n_effector_dofs = 2, 3

    def __init__(self, seconds: float) -> None:
        self.seconds, self.command = seconds, np.zeros(2)

    def reset(self) -> None:
        self.command = np.zeros(2)

    def set_cable_displacement(self, delta: np.ndarray) -> None:
        time.sleep(self.seconds)
        self.command = np.asarray(delta, float).copy()

    def effector_position(self) -> np.ndarray:
        return np.array([self.command[0], self.command[1], 0.0])

    def jacobian(self) -> np.ndarray:
        return np.eye(3, 2)

    def compliance(self) -> tuple[np.ndarray, np.ndarray]:
        return np.eye(2), np.eye(3, 2)

    def cable_tension(self) -> np.ndarray:
        return np.ones(2)

    def cable_displacement(self) -> np.ndarray:
        return self.command.copy()


def test_the_full_order_model_goes_to_the_background_only_when_too_slow():
    period = 0.01
    fast = ModelChoice("full", "auto", "asked")
    model, worker = in_background(_SlowModel(0.0), fast, period)
    assert worker is None and fast.to_dict()["background"] is False
    slow = ModelChoice("full", "auto", "asked")
    model, worker = in_background(_SlowModel(period), slow, period)
    try:
        assert isinstance(worker, BackgroundModel) and model is worker
        assert slow.extra["background"] is True
        assert slow.extra["probe_step_ms"] > BACKGROUND_FRACTION * period * 1e3
        assert "background" in slow.why
    finally:
        worker.close()
    reduced = ModelChoice("reduced", "auto", "matches")
    same = _SlowModel(period)
    assert in_background(same, reduced, period) == (same, None)


def test_a_simulated_run_reports_the_model_order_asked(tmp_path):
    from softservo.experiments import ExperimentSpec, run_experiment

    spec = ExperimentSpec(controller="closed-loop", steps=3, settle_steps=0, model_order="reduced")
    result = run_experiment(spec, "finger", tmp_path / "run", progress=False, plots=False)
    model = result.summary["model"]
    assert model["order"] == "reduced" and model["basis"].endswith("finger.npz")
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert run["model"]["order"] == "reduced"
    assert "budget" not in result.summary.get("realtime", {})  # simulated: no bus
