#!/usr/bin/env python3
"""Closed-loop and switched runs on built-in scenes with the simulated robot's defaults.

Prints, per scene and controller, the mean error robot − desired, model − robot, the model
step rate and the model's Newton iterations per control step (docs/experiments.md quotes it).

    .venv/bin/python scripts/measure_scenes.py finger diamond --steps 700
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

import softservo
from softservo.control import ControllerConfig
from softservo.experiments import PAPER_LOSS, ExperimentSpec, run_experiment


class CountingRobot(softservo.Robot):
    """The FEM model, counting the Newton iterations of each solve."""

    iterations: list[int]

    def set_cable_displacement(self, delta_a: np.ndarray) -> None:
        super().set_cable_displacement(delta_a)
        self.iterations.append(int(self.stats.iterations))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("scenes", nargs="+")
    parser.add_argument("--steps", type=int, default=700)
    args = parser.parse_args()
    table = Table(title=f"{args.steps} steps, default simulated robot, robot-increment ff")
    for col in ("scene", "controller", "error mm", "model−robot mm", "model Hz", "Newton/step"):
        table.add_column(col, justify="right")
    for name in args.scenes:
        scene = softservo.find_scene(name)
        for controller in ("closed-loop", "switched"):
            model = CountingRobot(scene)
            model.iterations = []
            spec = ExperimentSpec(
                controller=controller,
                steps=args.steps,
                loss=PAPER_LOSS if controller == "switched" else (),
                config=ControllerConfig(model_feedforward="robot-increment"),
            )
            with tempfile.TemporaryDirectory() as out:
                result = run_experiment(
                    spec, scene, Path(out) / "run", model=model, progress=False, plots=False
                )
            s = result.summary
            its = model.iterations[-args.steps :]
            row = (
                name,
                controller,
                f"{s['mean_error_mm']:.3f}",
                f"{s['model_mean_error_mm']:.3f}",
                f"{s['model_step_hz']:.0f}",
                f"{np.mean(its):.2f}" + (f" ({result.error})" if result.error else ""),
            )
            print(" | ".join(row), flush=True)
            table.add_row(*row)
    Console().print(table)


if __name__ == "__main__":
    main()
