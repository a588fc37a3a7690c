"""``softservo run pneunet --robot F`` against ``softservo emulate pneunet``: pressures over the
serial bridge, across processes, on a pty and loopback."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

import softservo
from softservo.experiments import ExperimentSpec, run_experiment
from softservo.hardware import read_robot_file
from softservo.plant import make_simulated_robot

from .conftest import Emulator, run_argv

pytestmark = pytest.mark.slow

# slow enough that the emulated finger (on a busy 2-core machine) finishes each period's
# solve before the next read, as the in-process robot does
RATE = 2.5
STEPS = 12
SETTLE = 4


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """The built-in pneunet without sensor noise (the hardware run's metrics, from
    measurements, are then the simulated run's, from the truth)."""
    path = softservo.builtin_scene_path("pneunet")
    folder = path.parent
    text = path.read_text().replace('file = "pneunet.vtu"', f'file = "{folder / "pneunet.vtu"}"')
    text = text.replace(
        'surface = "pneunet_cavity.vtu"', f'surface = "{folder / "pneunet_cavity.vtu"}"'
    )
    out = tmp_path_factory.mktemp("scene") / "pneunet.toml"
    out.write_text(text + "\n[sensor]\nnoise = 0.0\n")
    return out


def test_closed_loop_over_the_bridge_matches_the_in_process_finger(scene, tmp_path):
    emulator = Emulator(tmp_path, scene, RATE)
    try:
        channel = read_robot_file(emulator.robot_file).actuators.cavities[0]
        argv = run_argv(scene, emulator.robot_file, tmp_path / "hw", "--steps", str(STEPS),
                        "--settle", str(SETTLE), "--controller", "closed-loop")  # fmt: skip
        done = subprocess.run(argv, capture_output=True, text=True, timeout=180)
        assert done.returncode == 0, done.stderr
        hw = json.loads(done.stdout)
        records = emulator.records()
    finally:
        emulator.close()
    assert hw["ended"] == "completed" and hw["steps"] == STEPS
    assert hw["hardware"]["shutdown"]["final_command"] == [0.0]
    # the board received the pressures: up to the path's, within the rate, vented at the end
    sent = np.array([r["command"][0] for r in records if r["instruction"] == "packet"])
    assert sent.max() > 5e3 and sent[-1] == 0.0, sent
    code = (channel.pressure_range[1] - channel.pressure_range[0]) / 16383
    assert np.abs(np.diff(sent)).max() <= channel.max_rate / RATE + code
    lines = (tmp_path / "hw" / "steps.jsonl").read_text().splitlines()
    logged = [json.loads(line)["command_sent"][0] for line in lines]
    assert max(abs(a - b) for a, b in zip(logged, sent[: len(logged)], strict=False)) <= code
    # the same closed loop on the in-process simulated finger, same period and seed
    spec = ExperimentSpec(controller="closed-loop", steps=STEPS, settle_steps=SETTLE)
    plant = make_simulated_robot(scene, sensor="ideal", dt=1.0 / RATE, seed=0)
    sim = run_experiment(spec, scene, tmp_path / "sim", plant=plant, progress=False, plots=False)
    sim = sim.summary
    print(f"mean error: over the bridge {hw['mean_error_mm']:.4f} mm, in process "
          f"{sim['mean_error_mm']:.4f} mm")  # fmt: skip
    assert hw["mean_error_mm"] < 0.3 and abs(hw["mean_error_mm"] - sim["mean_error_mm"]) < 0.1
