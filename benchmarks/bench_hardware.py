"""Hardware-path benchmark: the control period's budget on the emulated robot.

Run:  .venv/bin/python benchmarks/bench_hardware.py [--quick] [--steps N] [--json]

Starts ``softservo emulate`` (the built-in Diamond's simulated robot behind emulated
Dynamixel servos on a pty and a ZeroMQ marker stream) and drives it with ``softservo run
--robot`` (closed loop, dynamixel-sdk, real-time loop) at 100 Hz, the paper's mocap rate,
and at the loop's top rate (1 / the median whole period, marker read + model + control +
bus, measured in the 100 Hz run: a hardware run takes the reduced model when one matches,
so the model step alone no longer bounds the rate). Per
rate it prints the model step (solve + Ĵ + compliance), the bus round trip (one sync write
+ one sync read of 4 servos), the marker age when the controller used it (median and 99th
percentile) and the deadline misses per 1,000 steps (a step whose read + control + bus
outlasted its period). The circle keeps the paper's speed (191 steps per revolution at 15 Hz)
and the gain its bandwidth (kp = 0.5 · 15 Hz / rate): at 100 Hz the servos' lag and the
marker latency span more periods, and kp = 0.5 makes the loop diverge. Baseline in the same
run: the same controller paced at the same rate
on the in-process simulated robot, also on the model's mesh (``softservo run --realtime``:
no bus, no stream; its compute excludes the plant step, which hardware does by itself).

The emulated robot's plant runs on the model's mesh (``softservo emulate``'s default; the
scene's fine plant, ``--full-plant``, needs tens of ms per step, so at 100 Hz it, not the
control loop, would set the marker age). Everything runs on this machine: the emulator's
plant competes with the controller for the same cores, and other work on a shared machine
shows as misses.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

import softservo
from softservo.control import ControllerConfig
from softservo.experiments import ExperimentSpec, TrajectorySpec, run_experiment
from softservo.plant import make_simulated_robot

SOFTSERVO = str(Path(sys.executable).parent / "softservo")
console = Console(width=120)


def start_emulator(
    scene: str,
    folder: Path,
    rate: float,
    extra: tuple[str, ...] = (),
    cpus: set[int] | None = None,
) -> subprocess.Popen:
    """``softservo emulate`` (with ``extra`` options), started once its robot file is written.

    ``cpus``: the cores it may run on (all by default).
    """
    argv = [SOFTSERVO, "emulate", scene, "--rate", f"{rate:g}", "--sensor", "ideal", *extra]
    argv += ["--publish", "tcp://127.0.0.1:*"]  # the port bound is in the robot file
    argv += ["--robot-file", str(folder / "emulated.toml")]
    process = subprocess.Popen(
        argv,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        preexec_fn=None if cpus is None else lambda: os.sched_setaffinity(0, cpus),
    )
    for line in process.stdout:
        if line.startswith("robot file:"):
            return process
    raise RuntimeError("softservo emulate did not start")


def stop(process: subprocess.Popen) -> None:
    process.send_signal(signal.SIGTERM)
    process.wait(timeout=30)
    process.stdout.close()


def step_lines(folder: Path) -> list[dict]:
    return [json.loads(line) for line in (folder / "steps.jsonl").read_text().splitlines()]


def pct(values: list[float]) -> tuple[float, float]:
    arr = np.array([v for v in values if v is not None], dtype=np.float64) * 1e3
    p50, p99 = np.percentile(arr, [50, 99])
    return float(p50), float(p99)


def figures(folder: Path, summary: dict) -> dict:
    lines = step_lines(folder)
    model = [sum(line["times"].get(k, 0.0) for k in ("model_solve", "jacobian", "compliance"))
             for line in lines]  # fmt: skip
    row = {
        "steps": len(lines),
        "model_ms": pct(model),
        "loop_ms": pct([line["times"]["loop"] for line in lines]),
        "misses_per_1000": 1000.0
        * sum(bool(line.get("deadline_miss")) for line in lines)
        / len(lines),
        "mean_error_mm": summary.get("mean_error_mm"),
    }
    if "bus_s" in lines[0]:
        row["bus_ms"] = pct([line["bus_s"] for line in lines])
        row["marker_age_ms"] = pct([line["marker_age_s"] for line in lines])
    return row


def run(argv: list[str]) -> dict:
    done = subprocess.run(argv, capture_output=True, text=True, timeout=900)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed: {done.stderr[-2000:]}")
    return json.loads(done.stdout)


def measure(scene: str, work: Path, rate: float, steps: int) -> dict:
    # the paper's circle speed (191 steps per revolution at 15 Hz) and loop bandwidth (kp 0.5
    # per step at 15 Hz) at every rate: servo lag and latency are more periods at 100 Hz
    period, kp = round(191 * rate / 15.0), 0.5 * 15.0 / rate
    common = ["--controller", "closed-loop", "--steps", str(steps), "--settle", "20"]
    common += ["--period", str(period), "--kp", f"{kp:.4f}"]
    common += ["--json", "--quiet", "--no-plots"]
    emulator = start_emulator(scene, work, rate)
    try:
        out = work / f"hw-{rate:g}"
        hw = run([SOFTSERVO, "run", scene, "--robot", str(work / "emulated.toml"),
                  "--out", str(out), *common])  # fmt: skip
        hardware = figures(out, hw)
    finally:
        stop(emulator)
    out = work / f"sim-{rate:g}"
    scene_obj = softservo.find_scene(scene)
    coarse = {"plant": {"mesh": str(scene_obj.mesh_file)}}  # as softservo emulate's
    plant = make_simulated_robot(scene_obj, "ideal", 1.0 / rate, 0, overrides=coarse)
    spec = ExperimentSpec(
        controller="closed-loop",
        steps=steps,
        config=ControllerConfig(kp=round(kp, 4)),
        settle_steps=20,
        realtime_hz=rate,
        trajectory=TrajectorySpec(period_steps=period),
    )
    sim = run_experiment(spec, scene_obj, out, plant=plant, progress=False, plots=False)
    return {"rate_hz": rate, "emulated": hardware, "baseline_in_process": figures(out, sim.summary)}


def table(results: list[dict]) -> Table:
    t = Table(title="control period budget on the emulated Diamond (ms: median / p99)")
    for name in ("rate", "robot", "model step", "bus round trip", "marker age at use",
                 "whole period", "misses / 1000", "mean error"):  # fmt: skip
        t.add_column(name, justify="right")
    for r in results:
        for label, row in (("emulated", r["emulated"]), ("in-process", r["baseline_in_process"])):

            def two(key: str, row: dict = row) -> str:
                return f"{row[key][0]:.2f} / {row[key][1]:.2f}" if key in row else "-"

            t.add_row(
                f"{r['rate_hz']:.0f} Hz", label, two("model_ms"), two("bus_ms"),
                two("marker_age_ms"), two("loop_ms"), f"{row['misses_per_1000']:.0f}",
                f"{row['mean_error_mm']:.3f} mm",
            )  # fmt: skip
    return t


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1000, help="steps per run (1000)")
    parser.add_argument("--quick", action="store_true", help="300 steps per run")
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    args = parser.parse_args()
    steps = 300 if args.quick else args.steps
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        scene = "diamond"
        started = time.perf_counter()
        first = measure(scene, work, 100.0, steps)
        top = 1e3 / first["emulated"]["loop_ms"][0]
        results = [first, measure(scene, work, round(top), steps)]
        results[1]["top_rate_from_loop_ms"] = first["emulated"]["loop_ms"][0]
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        console.print(table(results))
        console.print(
            f"the loop's top rate = 1 / median whole period at 100 Hz = {top:.0f} Hz; "
            f"{steps} steps per run; {time.perf_counter() - started:.0f} s in all"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
