"""The hardware loop at the tracker's rates: reduced and full-order model, on the exact emulator.

Run:  .venv/bin/python benchmarks/bench_loop_rate.py [--scene diamond] [--rates 120,240,360]
      [--orders reduced,full] [--steps N] [--run-args '--view-every 8'] [--pin] [--json]

Per rate and model order, starts ``softservo emulate diamond --exact`` (the built-in
Diamond's reduced model behind emulated Dynamixel servos on a pty and a ZeroMQ marker
stream; its bus record timestamps every write) and drives it with ``softservo run diamond
--robot emulated.toml --rate R --model-order O`` (closed loop). The circle keeps the paper's
speed (191 steps per revolution at 15 Hz) and the gain its bandwidth (kp = 0.5 · 15 / R).
Reported per run: the median period of the goal writes the emulated bus saw (and how far it
is from 1/R), the deadline misses and periods skipped, p50 / p99 of the marker read, model,
control, bus write, bus read and slack (the run's ``realtime.budget``), whether the
full-order model ran in the background and its age, and the tracking error (measured, after
the first second: the approach to the circle runs at the cables' speed limit).

The emulator runs on the same machine and competes with the loop for its cores (a real
servo bus does not); the load average before and after each run is printed with the
figures: run it with nothing else running to quote them. With ``--pin`` the emulator keeps
the last core and the loop the others, as on hardware where the servos and the tracker
compute on their own processors.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from bench_hardware import start_emulator as start_hardware_emulator
from bench_hardware import stop

SOFTSERVO = str(Path(sys.executable).parent / "softservo")
console = Console(width=160)
#: Start-up left out of the tracking error (s): the approach at the cables' speed limit.
SETTLE_S = 1.0


def start_emulator(
    scene: str, folder: Path, rate: float, cpus: set[int] | None = None
) -> subprocess.Popen:
    """The exact emulated robot, its bus record in ``bus.jsonl``."""
    return start_hardware_emulator(
        scene, folder, rate, ("--exact", "--record", str(folder / "bus.jsonl")), cpus
    )


def core_split(pin: bool) -> tuple[set[int] | None, set[int] | None]:
    """The cores of the loop and of the emulator: apart with ``pin`` (the last core for the
    emulator, as a servo bus has its own processors), else both anywhere."""
    cores = sorted(os.sched_getaffinity(0))
    if not pin or len(cores) < 2:
        return None, None
    return set(cores[:-1]), {cores[-1]}


def goal_periods(record: Path, steps: int) -> np.ndarray:
    """Intervals (s) between the run's sync writes of goals as the emulated bus received them."""
    lines = [json.loads(line) for line in record.read_text().splitlines() if line]
    goals = [r["t"] for r in lines if r["instruction"] == "sync_write" and any(r["torque"])]
    return np.diff(np.array(goals[:steps]))


def measure(
    scene: str,
    work: Path,
    rate: float,
    order: str,
    steps: int,
    extra: list[str] | None = None,
    pin: bool = False,
) -> dict:
    folder = work / f"{scene}-{order}-{rate:g}"
    folder.mkdir()
    load_before = os.getloadavg()[0]
    loop_cpus, emulator_cpus = core_split(pin)
    emulator = start_emulator(scene, folder, rate, emulator_cpus)
    try:
        period, kp = round(191 * rate / 15.0), 0.5 * 15.0 / rate
        argv = [SOFTSERVO, "run", scene, "--robot", str(folder / "emulated.toml")]
        argv += ["--out", str(folder / "run"), "--controller", "closed-loop"]
        argv += ["--rate", f"{rate:g}", "--model-order", order, "--steps", str(steps)]
        # the approach to the circle is paced by the cables' speed limit: the first second
        # of every run is start-up, whatever the rate, and stays out of the error
        settle = max(40, round(SETTLE_S * rate))
        argv += ["--settle", str(settle), "--period", str(period), "--kp", f"{kp:.5f}"]
        argv += ["--json", "--quiet", "--no-plots", *(extra or [])]
        done = subprocess.run(
            argv,
            capture_output=True,
            text=True,
            timeout=1800,
            preexec_fn=None if loop_cpus is None else lambda: os.sched_setaffinity(0, loop_cpus),
        )
        if not done.stdout.strip().startswith("{"):
            raise RuntimeError(f"{' '.join(argv)} failed: {done.stderr[-2000:]}")
        summary = json.loads(done.stdout)
    finally:
        stop(emulator)
    intervals = goal_periods(folder / "bus.jsonl", int(summary.get("steps", 0)))
    budget = summary.get("realtime", {}).get("budget", {})
    model = summary.get("model", {"order": f"{order} (did not start)"})
    return {
        "scene": scene,
        "rate_hz": rate,
        "order": model["order"],
        "background": model.get("background", False),
        "error": summary.get("error"),
        "steps": summary.get("steps"),
        "ended": summary.get("ended", summary.get("error")),
        "goal_period_ms_p50": float(np.median(intervals) * 1e3) if intervals.size else None,
        "budget": budget,
        "mean_error_mm": summary.get("mean_error_mm"),
        "max_error_mm": summary.get("max_error_mm"),
        "load_before_after": [load_before, os.getloadavg()[0]],
        "pinned": loop_cpus is not None,
    }


def _two(part: dict | None) -> str:
    return "-" if not part else f"{part['p50']:.2f} / {part['p99']:.2f}"


def table(results: list[dict]) -> Table:
    scene = results[0]["scene"]
    pinned = ", loop and emulator on separate cores" if results[0].get("pinned") else ""
    t = Table(title=f"hardware loop on the exact emulated {scene} ({os.cpu_count()} cores{pinned}, "
              "load average before → after in the last column; ms: p50 / p99)")  # fmt: skip
    for name in ("rate", "model", "goal period p50", "misses", "skipped", "marker read",
                 "model step", "control", "bus write", "bus read", "slack", "model age",
                 "mean error", "load"):  # fmt: skip
        t.add_column(name, justify="right")
    for r in results:
        b = r["budget"]
        model = r["order"] + (" (background)" if r["background"] else "")
        age = b.get("model_age_periods")
        t.add_row(
            f"{r['rate_hz']:g} Hz", model,
            "-" if r["goal_period_ms_p50"] is None else f"{r['goal_period_ms_p50']:.3f} ms",
            f"{b.get('deadline_misses')} / {b.get('steps')}", str(b.get("periods_skipped")),
            _two(b.get("marker_read_ms")), _two(b.get("model_ms")), _two(b.get("control_ms")),
            _two(b.get("bus_write_ms")), _two(b.get("bus_read_ms")), _two(b.get("slack_ms")),
            "-" if not age else f"{age['p50']:.0f} / {age['max']:.0f}",
            "-" if r["mean_error_mm"] is None else f"{r['mean_error_mm']:.3f} mm",
            "{:.1f} → {:.1f}".format(*r["load_before_after"]),
        )  # fmt: skip
    return t


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="diamond", help="built-in robot (diamond)")
    parser.add_argument("--rates", default="120,240,360", help="Hz, comma-separated")
    parser.add_argument("--orders", default="reduced,full", help="model orders to run")
    parser.add_argument("--steps", type=int, default=1200, help="steps per run (1200)")
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument(
        "--run-args", default="", help="more `softservo run` options, e.g. '--view-every 8'"
    )
    parser.add_argument(
        "--pin",
        action="store_true",
        help="the emulator on the last core, the loop on the others (as on hardware, where "
        "the servos compute on their own processors)",
    )
    args = parser.parse_args()
    extra = args.run_args.split()
    rates = [float(v) for v in args.rates.split(",")]
    orders = args.orders.split(",")
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        results = [
            measure(args.scene, work, r, o, args.steps, extra, args.pin)
            for r in rates
            for o in orders
        ]
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        console.print(table(results))
        console.print(f"{args.steps} steps per run; {time.perf_counter() - started:.0f} s in all")
    return 0


if __name__ == "__main__":
    sys.exit(main())
