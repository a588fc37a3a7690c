#!/usr/bin/env python3
"""Closed-loop and switched runs on built-in scenes with the simulated robot's defaults.

Prints, per scene and controller, the mean error robot − desired, model − robot, the model
step rate (wall and CPU time), the simulated robot's step rate from CPU time and the Newton
iterations per step of the model and of the simulated robot, all from the run's summary
(docs/experiments.md quotes it), and the load average at the start and end.

    .venv/bin/python scripts/measure_scenes.py trunk finger diamond --steps 400
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

from rich.console import Console
from rich.table import Table

import softservo
from softservo.control import ControllerConfig
from softservo.experiments import PAPER_LOSS, ExperimentSpec, run_experiment

COLUMNS = (
    ("error mm", "mean_error_mm", "{:.3f}"),
    ("model−robot mm", "model_mean_error_mm", "{:.3f}"),
    ("model Hz", "model_step_hz", "{:.0f}"),
    ("control Hz (CPU)", "control_step_hz_cpu", "{:.0f}"),
    ("robot Hz (CPU)", "plant_step_hz_cpu", "{:.1f}"),
    ("model Newton/step", "model_newton_per_step", "{:.2f}"),
    ("robot Newton/step", "plant_newton_per_step", "{:.2f}"),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("scenes", nargs="+")
    parser.add_argument("--steps", type=int, default=700)
    parser.add_argument("--json", type=Path, default=None, help="write the summaries here")
    args = parser.parse_args()
    table = Table(title=f"{args.steps} steps, default simulated robot, robot-increment ff")
    for col in ("scene", "controller", *(c[0] for c in COLUMNS)):
        table.add_column(col, justify="right")
    print(f"load average at start: {os.getloadavg()}", flush=True)
    summaries = []
    for name in args.scenes:
        scene = softservo.find_scene(name)
        for controller in ("closed-loop", "switched"):
            spec = ExperimentSpec(
                controller=controller,
                steps=args.steps,
                loss=PAPER_LOSS if controller == "switched" else (),
                config=ControllerConfig(model_feedforward="robot-increment"),
            )
            with tempfile.TemporaryDirectory() as out:
                result = run_experiment(spec, scene, Path(out) / "run", progress=False, plots=False)
            s = result.summary
            summaries.append(s)
            row = [name, controller]
            for _, key, fmt in COLUMNS:
                value = s.get(key)
                row.append("-" if value is None else fmt.format(value))
            if result.error:
                row[-1] += f" ({result.error})"
            print(" | ".join(row), flush=True)
            table.add_row(*row)
    Console().print(table)
    print(f"load average at end: {os.getloadavg()}", flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps(summaries, indent=2) + "\n")


if __name__ == "__main__":
    main()
