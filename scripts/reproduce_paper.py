"""Reproduce the paper's experiments on the simulated robot and write docs/paper-results.md.

Run:  .venv/bin/python scripts/reproduce_paper.py [--quick] [--runs KEY,...] [--no-sweep]

The paper's settings (Zhang et al., IROS 2017, section VI): a circle of radius 15 mm with
191 steps per period, kp = kps = 0.5; the switched run with kpo = p = 0.5 and the markers
lost at steps 100-120, 180-220 and 350-600. Every run goes through `run_experiment` on the
built-in Diamond and its default simulated robot (fine Neo-Hookean plant, servos, sensor
σ = 0.1 mm), as ``softservo run`` does. The theorem check sweeps kp and latency in closed
loop (`softservo.experiments.sweep`). Run folders go to ``runs/paper/``; the page and its
figures to ``docs/`` (overwritten; with ``--quick`` to ``runs/paper-quick/`` instead). Takes
about 10 minutes on a 2-core machine.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

import softservo
from softservo.control import ControllerConfig
from softservo.experiments import (
    PAPER_LOSS,
    ExperimentSpec,
    TrajectorySpec,
    format_loss,
    run_experiment,
)
from softservo.experiments.plant_factory import build_plant
from softservo.experiments.sweep import gain_sweep
from softservo.plots import plot_gain_sweep

ROOT = Path(__file__).resolve().parents[1]
SCENE = "diamond"
CIRCLE = TrajectorySpec(radius=0.015, period_steps=191)
CLOSED_STEPS = 400  # two revolutions after the approach
SWITCHED_STEPS = 700  # past the last loss interval (350-600)


@dataclass(frozen=True)
class Run:
    """One experiment of the page: its label, settings, the paper's figures, its plots."""

    key: str
    label: str
    controller: str
    steps: int
    config: ControllerConfig = field(default_factory=ControllerConfig)
    sensor: str = "ideal"
    loss: tuple[tuple[int, int], ...] = ()
    paper: str = "—"
    figures: tuple[str, ...] = ()


IDEAL_SERVOS = {
    "ticks_per_turn": 0,
    "time_constant": 0.0,
    "max_speed": float("inf"),
    "backlash": 0.0,
}
FEEDFORWARD = ControllerConfig(model_feedforward="robot-increment")
RUNS = (
    Run("open_loop", "open loop (Fig. 1)", "open-loop", CLOSED_STEPS, figures=("errors",)),
    Run(
        "closed_loop",
        "closed loop, paper's law (Fig. 2)",
        "closed-loop",
        CLOSED_STEPS,
        paper="robot 0.34, model 0.89",
        figures=("trajectory_3d", "inputs", "errors"),
    ),
    Run(
        "closed_loop_ff",
        "closed loop + controller-2 feed-forward (ours)",
        "closed-loop",
        CLOSED_STEPS,
        FEEDFORWARD,
        figures=("errors",),
    ),
    Run(
        "closed_loop_camera",
        "closed loop, camera sensor (ours)",
        "closed-loop",
        CLOSED_STEPS,
        sensor="camera",
        figures=("errors",),
    ),
    Run(
        "switched",
        "switched, paper's law (converge while lost)",
        "switched",
        SWITCHED_STEPS,
        ControllerConfig(switch_bound=False),  # eq. (25) and the fade-in, unbounded
        loss=PAPER_LOSS,
        figures=("switched", "trajectory_3d"),
    ),
    Run(
        "switched_carry",
        "switched, carry the correction + feed-forward (ours)",
        "switched",
        SWITCHED_STEPS,
        ControllerConfig(loss_mode="carry", model_feedforward="robot-increment"),
        loss=PAPER_LOSS,
        figures=("switched",),
    ),
)


def run_all(runs: tuple[Run, ...], steps_scale: float, out: Path, console: Console) -> dict:
    """Every run through the experiment runner; summaries by key."""
    summaries = {}
    for run in runs:
        steps = max(60, int(run.steps * steps_scale))
        loss = tuple((a, b) for a, b in run.loss if a < steps)
        spec = ExperimentSpec(
            controller=run.controller,
            steps=steps,
            config=run.config,
            loss=loss,
            sensor=run.sensor,
            trajectory=CIRCLE,
        )
        result = run_experiment(spec, SCENE, out / run.key, console=console)
        if result.error or result.interrupted:
            raise SystemExit(f"{run.key}: stopped early: {result.error or 'interrupted'}")
        summaries[run.key] = result.summary
        s = result.summary
        console.print(
            f"{run.label}: robot {s['mean_error_mm']:.3f} mm, "
            f"model-robot {s['model_mean_error_mm']:.3f} mm, {s['wall_time_s']:.0f} s"
        )
    return summaries


def theorem_check(steps: int, console: Console) -> Any:
    """The kp x latency sweep in closed loop on the default simulated robot, noise off."""
    scene = softservo.find_scene(SCENE)
    model = softservo.Robot(scene)

    def plant_for(latency: int) -> Any:
        # Theorem 1's robot reaches its commanded input within a period: ideal servos here
        # (the default servos' 50 mm/s limit saturates at high kp and hides instability).
        overrides = {
            "plant": {"actuator": IDEAL_SERVOS},
            "sensor": {"latency": latency, "noise": 0.0},
        }
        return build_plant(scene, overrides=overrides)

    return gain_sweep(
        model,
        plant_for,
        latencies=(0, 1, 2),
        steps=steps,
        extra_gains=(0.5,),
        progress=lambda text: console.print(f"  {text}"),
    )


def mm(value: float | None) -> str:
    """A length in mm for the table ('—' when absent)."""
    return "—" if value is None else f"{value:.3f}"


def results_table(summaries: dict) -> list[str]:
    """The Markdown table of every run beside the paper."""
    rows = [
        "| run | robot mean error (mm) | robot max (mm) | model − robot mean (mm) "
        "| mean / max while lost (mm) | largest switch jump (mm) | model step (Hz) | paper (mm) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for run in RUNS:
        s = summaries.get(run.key)
        if s is None:
            continue
        lost = (
            f"{mm(s['mean_error_mm_lost'])} / {mm(s['max_error_mm_lost'])}"
            if "mean_error_mm_lost" in s
            else "—"
        )
        rows.append(
            f"| {run.label} | {mm(s['mean_error_mm'])} | {mm(s['max_error_mm'])} "
            f"| {mm(s['model_mean_error_mm'])} | {lost} | {mm(s.get('max_switch_jump_mm'))} "
            f"| {s['model_step_hz']:.0f} | {run.paper} |"
        )
    return rows


#: What the reproduction aims at: label, run, metric, largest value allowed (mm).
TARGETS = (
    ("closed loop: robot mean error", "closed_loop", "mean_error_mm", 0.2),
    ("closed loop: model − robot, paper's law", "closed_loop", "model_mean_error_mm", 0.5),
    ("closed loop: model − robot, with feed-forward", "closed_loop_ff", "model_mean_error_mm", 0.5),
    ("switched: largest jump at a switch", "switched", "max_switch_jump_mm", 0.5),
    ("switched: largest error while lost", "switched", "max_error_mm_lost", 2.0),
)


def verdict(ok: bool | None) -> str:
    """A target's verdict cell."""
    return "not run" if ok is None else ("met" if ok else "**not met**")


def target_rows(summaries: dict) -> list[str]:
    """The targets, each with the measured value and whether it is met."""
    rows = ["| target | measured (mm) | required | verdict |", "|---|---|---|---|"]
    for label, run, metric, limit in TARGETS:
        value = summaries.get(run, {}).get(metric)
        ok = None if value is None else value <= limit
        rows.append(f"| {label} | {mm(value)} | ≤ {limit:g} mm | {verdict(ok)} |")
    open_loop = summaries.get("open_loop", {}).get("mean_error_mm")
    closed = summaries.get("closed_loop", {}).get("mean_error_mm")
    ok = None if open_loop is None or closed is None else open_loop > 2 * closed
    label = "open loop: robot mean error (> 2x closed loop)"
    rows.append(f"| {label} | {mm(open_loop)} | clearly worse | {verdict(ok)} |")
    return rows


def sweep_rows(sweep: Any) -> list[str]:
    """Predicted and observed stability bounds by latency."""
    rows = [
        "| latency (steps) | exact bound kp (predicted) | largest kp observed stable "
        "| smallest kp observed unstable | Theorem 1: 2/(1+γ) |",
        "|---|---|---|---|---|",
    ]
    for d, (stable, unstable) in sweep.observed_bounds().items():
        rows.append(
            f"| {d} | {sweep.exact_bounds[d]:.3f} | {'—' if stable is None else f'{stable:.3f}'} "
            f"| {'—' if unstable is None else f'{unstable:.3f}'} "
            f"| {sweep.theorem_bound:.3f} |"
        )
    return rows


def copy_figures(summaries: dict, out: Path, figures: Path) -> list[str]:
    """Copy each run's chosen figures into docs/figures; Markdown image lines."""
    figures.mkdir(parents=True, exist_ok=True)
    lines = []
    for run in RUNS:
        if run.key not in summaries:
            continue
        for name in run.figures:
            source = out / run.key / f"{name}.png"
            if source.exists():
                target = figures / f"paper_{run.key}_{name}.png"
                shutil.copyfile(source, target)
                lines.append(f"![{run.label}: {name}](figures/{target.name})")
    return lines


def write_page(
    path: Path,
    summaries: dict,
    sweep: Any,
    figure_lines: list[str],
    took: float,
    quick: bool = False,
) -> None:
    """docs/paper-results.md (or a quick run's page, marked as such)."""
    machine = (
        f"{platform.machine()}, {platform.processor() or 'cpu'}, Python {platform.python_version()}"
    )
    lines = [
        "# The paper's experiments on the simulated robot",
        "",
        f"Generated by `scripts/reproduce_paper.py` on {dt.date.today().isoformat()} "
        f"({machine}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the "
        f"end: the rates (Hz) move with the load, the errors do not; {took / 60:.0f} min). "
        "Do not edit by hand: re-run the script.",
        "",
        *(
            ["**A quick smoke run (`--quick`): a fifth of the steps; not the results.**", ""]
            if quick
            else []
        ),
        "Settings as in the paper: circle of radius 15 mm, 191 steps per period, kp = kps = 0.5; "
        "switched with kpo = p = 0.5 and markers lost at steps "
        f"{summaries.get('switched', {}).get('loss', format_loss(PAPER_LOSS))}. "
        "The robot is the built-in Diamond's default simulated robot (`docs/plant.md`: fine "
        "Neo-Hookean plant, E 216 kPa against the model's 180 kPa, attachments offset by 1 mm, "
        "servos with encoder and lag, sensor σ = 0.1 mm per axis); the model is the scene's "
        "coarse corotational FEM. Errors are from the plant's ground truth, averaged from "
        "step 40 (after the 20-step approach and 20 steps of settling). The paper's robot "
        "was real; its numbers are quoted, not comparable to the digit.",
        "",
        "## Results",
        "",
        *results_table(summaries),
        "",
        "## Targets",
        "",
        *target_rows(summaries),
        "",
        "The model − robot error of the paper's controller 2 (no feed-forward, "
        "u^s = −kps Ĵ⁺ e^s) is a lag: the robot moves 2π · 15 mm / 191 = 0.49 mm per step and a "
        "proportional tracker with gain kps lags a ramp by v/kps = 0.99 mm. The paper's "
        "0.89 mm is consistent with the same effect. Feeding the robot's measured increment "
        "forward (`--model-feedforward robot-increment`) removes the lag.",
        "",
    ]
    if sweep is not None:
        agreement = sweep.agreement()
        sweep_steps = min((p.errors.size for p in sweep.points if not p.diverged), default=0)
        lines += [
            "## Theorem check",
            "",
            f"γ = {sweep.gamma:.4f} at rest (plant J against model Ĵ), so Theorem 1 "
            f"certifies kp < {sweep.theorem_bound:.3f}. Closed-loop regulation to a point "
            f"3 mm away on the default plant with its sensor noise off and ideal servos (the "
            f"theorem assumes the commanded input is reached within a period; the default "
            f"servos' 50 mm/s limit saturates at high kp), {sweep_steps} to "
            f"{max(p.errors.size for p in sweep.points)} steps per run (longer near the bound, "
            f"`softservo.experiments.sweep.run_length`); observed and predicted "
            f"stability agree on {agreement:.0%} of {len(sweep.points)} runs.",
            "",
            *sweep_rows(sweep),
            "",
            "![theorem check](figures/paper_theorem_check.png)",
            "",
        ]
    lines += ["## Figures", "", *figure_lines, ""]
    path.write_text("\n".join(lines))


def print_summary(summaries: dict, console: Console) -> None:
    """The results as a terminal table."""
    table = Table(title="paper experiments on the simulated Diamond (mm)")
    for column in ("run", "robot mean", "robot max", "model−robot", "lost max", "jump"):
        table.add_column(column, justify="left" if column == "run" else "right")
    for run in RUNS:
        s = summaries.get(run.key)
        if s is not None:
            table.add_row(
                run.label,
                mm(s["mean_error_mm"]),
                mm(s["max_error_mm"]),
                mm(s["model_mean_error_mm"]),
                mm(s.get("max_error_mm_lost")),
                mm(s.get("max_switch_jump_mm")),
            )
    console.print(table)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="a fifth of the steps (smoke run)")
    parser.add_argument(
        "--runs",
        default=",".join(r.key for r in RUNS),
        help="comma-separated runs (default all: %(default)s); 'none' for the sweep alone",
    )
    parser.add_argument("--no-sweep", action="store_true", help="skip the theorem check")
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "paper", help="run folders")
    parser.add_argument(
        "--page", type=Path, help="default docs/paper-results.md; runs/paper-quick/ with --quick"
    )
    args = parser.parse_args(argv)
    if args.page is None:
        quick_dir = ROOT / "runs" / "paper-quick"
        args.page = (quick_dir if args.quick else ROOT / "docs") / "paper-results.md"
        if args.quick and args.out == ROOT / "runs" / "paper":
            args.out = quick_dir
    console = Console(stderr=True)
    started = time.perf_counter()
    wanted = set() if args.runs == "none" else set(args.runs.split(","))
    unknown = wanted - {r.key for r in RUNS}
    if unknown:
        parser.error(f"unknown run(s) {sorted(unknown)}; known: {[r.key for r in RUNS]}")
    runs = tuple(r for r in RUNS if r.key in wanted)
    summaries = run_all(runs, 0.2 if args.quick else 1.0, args.out, console)
    figures = args.page.parent / "figures"
    sweep = None
    if not args.no_sweep:
        console.print("theorem check (kp x latency):")
        sweep = theorem_check(30 if args.quick else 60, console)
        figures.mkdir(parents=True, exist_ok=True)
        plot_gain_sweep(sweep, figures / "paper_theorem_check.png")
    figure_lines = copy_figures(summaries, args.out, figures)
    took = time.perf_counter() - started
    args.page.parent.mkdir(parents=True, exist_ok=True)
    write_page(args.page, summaries, sweep, figure_lines, took, quick=args.quick)
    print_summary(summaries, console)
    console.print(f"wrote {args.page}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
