"""``softservo bench``: a quick model-step benchmark of every factor policy on an installed scene.

Times the model step of docs/benchmarks.md (a new cable command on a taut circle, increments
≤ 0.5 mm, equilibrium to rtol 1e-6, effector, compliance and J with ``fresh=False``; a scene's
pressure cavities on circles of their own, `softservo.bench.cavity_circles`) for each
factor policy of the core, on its own workspace, after a ramp and untimed warm-up steps.
Reports the median and 90th-percentile step, the rate, the mean Newton iterations and
factorisations per step, the largest J error against a fresh tangent, and each policy's rate
over the plain Newton policy (``every_iteration``) measured in the same run. The full
benchmark, with a NumPy/SciPy baseline and more meshes, is ``benchmarks/bench_fem.py``.

With ``--reduced [FILE.npz]`` or ``--reduce-samples N`` it times instead the full-order step
(the baseline and the scene's policy) and the reduced-order step side by side on the same
commands (`softservo.cli.bench_reduced_main`).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any

import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.progress import Progress
from rich.table import Table

import softservo
from softservo import _fem
from softservo.bench import (
    BASELINE_POLICY,
    J_ERROR_BOUND,
    POLICIES,
    RTOL,
    SOFA_REFERENCE_HZ,
    PolicyUnavailable,
    cavity_circles,
    commands,
    input_increments,
    machine,
    max_increment,
    measure_policy,
    stale_step,
)
from softservo.cli.bench_reduced_main import (
    add_reduced_arguments,
    check_reduced_arguments,
    main_reduced,
    wants_reduced,
)
from softservo.cli.bench_steps import exact_jacobian_step
from softservo.cli.common import CliError, print_json
from softservo.solver_settings import factor_policy_choice

DEFAULT_STEPS = 200  # timed steps per policy and kind of step: ~30 s on the built-in diamond
DEFAULT_WARMUP = 25
SOFA_NOTE = "quoted from the paper (its SOFA model's update rate), not measured here"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``softservo bench``."""
    parser.add_argument(
        "scene", nargs="?", default=None, help="built-in name or .toml file (default diamond)"
    )
    parser.add_argument(
        "--scene", dest="scene_option", metavar="SCENE", default=None, help="same as SCENE"
    )
    parser.add_argument(
        "--steps",
        type=int,
        default=DEFAULT_STEPS,
        help=f"timed steps per policy, >= 2 (default {DEFAULT_STEPS})",
    )
    parser.add_argument(
        "--warmup",
        type=int,
        default=DEFAULT_WARMUP,
        help=f"untimed steps per policy before them (default {DEFAULT_WARMUP})",
    )
    parser.add_argument(
        "--policies",
        default=None,
        metavar="A,B",
        help=f"comma-separated factor policies, from {', '.join(POLICIES)} (default all); "
        f"the baseline {BASELINE_POLICY} is always measured",
    )
    parser.add_argument("--threads", type=int, default=1, help="CHOLMOD factor threads (default 1)")
    add_reduced_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--json", action="store_true", help="print one JSON summary on stdout")


def parse_policies(text: str) -> list[str]:
    """The policies to measure, the baseline first (raises CliError on an unknown one)."""
    names = [p.strip() for p in text.split(",") if p.strip()]
    if not names:
        raise CliError(f"--policies is empty (choose from {', '.join(POLICIES)})")
    unknown = [p for p in names if p not in POLICIES]
    if unknown:
        raise CliError(
            f"unknown policy {unknown[0]!r} in --policies (choose from {', '.join(POLICIES)})"
        )
    ordered = [BASELINE_POLICY] + [p for p in names if p != BASELINE_POLICY]
    return list(dict.fromkeys(ordered))


def _scene_name(args: argparse.Namespace) -> str:
    if args.scene is not None and args.scene_option is not None:
        if args.scene != args.scene_option:
            raise CliError(f"two scenes given: {args.scene!r} and --scene {args.scene_option!r}")
    return args.scene or args.scene_option or "diamond"


def check_arguments(args: argparse.Namespace) -> list[str]:
    """Validate the options before any work; returns the policies to measure.

    With ``--reduced`` or ``--reduce-samples`` the policies are the baseline and the scene's
    own (``--policies`` is refused there).
    """
    if args.steps < 2:
        raise CliError(f"--steps must be >= 2 (a median and a p90 need steps), got {args.steps}")
    if args.warmup < 0:
        raise CliError(f"--warmup must be >= 0, got {args.warmup}")
    if args.threads < 1:
        raise CliError(f"--threads must be >= 1, got {args.threads}")
    if wants_reduced(args):
        check_reduced_arguments(args)
        return []
    return parse_policies(args.policies if args.policies is not None else ",".join(POLICIES))


def benchmark(
    robot: softservo.Robot,
    policies: list[str],
    steps: int,
    warmup: int,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Measure each policy on `robot`'s model; the summary ``softservo bench --json`` prints.

    Parameters
    ----------
    robot : softservo.Robot
        The robot whose model is benchmarked (its state is not changed).
    policies : list of str
        Keys of `softservo.bench.POLICIES`; ratios are to `BASELINE_POLICY` if measured.
    steps, warmup : int
        Timed and untimed steps per policy.
    progress : rich.progress.Progress, optional
        Shows a bar while it runs.

    Returns
    -------
    dict
        JSON-ready: sizes, ``policies`` (a summary per measured policy), ``baseline_policy``,
        ``sofa_reference``, ``notes`` (policies skipped or failed and why, J errors above
        `J_ERROR_BOUND`).
    """
    circles = cavity_circles(robot)
    cmds = commands(robot.n_cables, warmup + steps, cavities=circles)
    out: dict[str, Any] = {
        "n_nodes": robot.n_nodes,
        "n_elements": robot.n_elements,
        "n_free": int(robot.model.n_free),
        "n_actuators": robot.n_actuators,
        "n_cavities": robot.n_cavities,
        "inputs": describe_inputs(robot, cmds, circles),
        "rtol": RTOL,
        "j_error_bound": J_ERROR_BOUND,
        "steps": steps,
        "warmup": warmup,
        "max_increment_mm": 1e3 * max_increment(cmds, robot.n_cables),
        "baseline_policy": BASELINE_POLICY,
        "sofa_reference": {"rate_hz": SOFA_REFERENCE_HZ, "measured": False, "note": SOFA_NOTE},
        "policies": {},
        "notes": [],
    }
    progress = progress if progress is not None else Progress(disable=True)
    # One tick per warm-up step, timed step and J check, for both kinds of step.
    task = progress.add_task("", total=2 * len(policies) * (warmup + 2 * steps))

    def advance() -> None:
        progress.advance(task)

    out["exact_jacobian"] = {}
    for exact, where in ((False, out["policies"]), (True, out["exact_jacobian"])):
        for policy in policies:
            label = f"{policy}{' (exact Ĵ)' if exact else ''}"
            progress.update(task, description=label)
            try:
                step = exact_jacobian_step if exact else stale_step
                run = measure_policy(robot, policy, cmds, warmup, on_step=advance, model_step=step)
            except PolicyUnavailable as err:
                out["notes"].append(f"{label} skipped: {err}")
                continue
            except _fem.FemError as err:
                out["notes"].append(f"{label} failed: {err}")
                continue
            summary = run.summary()
            summary["j_error_within_bound"] = summary["j_rel_error_max"] <= J_ERROR_BOUND
            where[policy] = summary
    out["scene_policy"] = scene_policy(robot, out["exact_jacobian"])
    _compare_to_baseline(out)
    return out


def describe_inputs(
    robot: softservo.Robot, cmds: np.ndarray, circles: tuple[np.ndarray, np.ndarray]
) -> list[dict[str, Any]]:
    """Each actuator the benchmark drives: name, kind, unit, range of its commands, step."""
    nc = robot.n_cables
    kinds = ["cable"] * nc + [f"cavity ({c})" for c in robot.cavity_controls]
    units = ["m"] * nc + ["Pa" if c == "pressure" else "m^3" for c in robot.cavity_controls]
    steps = input_increments(cmds, nc, circles)
    return [
        {
            "name": name,
            "kind": kind,
            "unit": unit,
            "low": float(cmds[:, i].min()),
            "high": float(cmds[:, i].max()),
            "max_increment": float(steps[i]),
        }
        for i, (name, kind, unit) in enumerate(zip(robot.cable_names, kinds, units, strict=True))
    ]


def _compare_to_baseline(out: dict[str, Any]) -> None:
    """Note the J errors above the bound; add each summary's rate over the baseline's."""
    above = [p for p, s in out["policies"].items() if not s["j_error_within_bound"]]
    if above:
        out["notes"].append(
            f"J error above the {100 * J_ERROR_BOUND:g}% bound (fresh=False): {', '.join(above)}"
        )
    base = out["policies"].get(BASELINE_POLICY)
    if base is None:
        out["notes"].append(f"the baseline {BASELINE_POLICY} was not measured: no ratios")
        return
    for s in [*out["policies"].values(), *out["exact_jacobian"].values()]:
        s["ratio_vs_baseline"] = s["rate_hz"] / base["rate_hz"]
        s["ratio_vs_baseline_cpu"] = s["rate_cpu_hz"] / base["rate_cpu_hz"]


def scene_policy(robot: softservo.Robot, exact: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Which factor policy the scene gets and why, beside the fastest one measured here.

    ``exact`` holds the summaries of the controllers' step (exact-Ĵ rule) by policy.
    """
    policy, reason = factor_policy_choice(robot.scene.solver)
    within = {p: s["rate_hz"] for p, s in exact.items() if s["j_error_within_bound"]}
    within_cpu = {p: s["rate_cpu_hz"] for p, s in exact.items() if s["j_error_within_bound"]}
    fastest = max(within, key=within.__getitem__) if within else None
    fastest_cpu = max(within_cpu, key=within_cpu.__getitem__) if within_cpu else None
    return {
        "policy": policy,
        "reason": reason,
        "fastest_within_bound": fastest,
        "rates_hz": within,
        "agrees": fastest == policy,
        # CPU time (all threads): far less stretched by other jobs on a shared machine, but
        # it counts a worker thread's factorisations too.
        "fastest_within_bound_cpu": fastest_cpu,
        "rates_cpu_hz": within_cpu,
    }


def print_table(result: dict[str, Any], console: Console) -> None:
    """The result as a terminal table, with the SOFA reference and the machine below it."""
    table = Table(
        title=f"Model step on {result['scene']} ({result['n_nodes']} nodes, "
        f"{result['n_elements']} tetrahedra), rtol {result['rtol']:g}, "
        f"median of {result['steps']} steps"
    )
    table.add_column("policy")
    for col in ("step ms", "p90 ms", "Hz", "cpu ms", "it/step", "fact/step", "J err"):
        table.add_column(col, justify="right")
    table.add_column(f"vs {result['baseline_policy']}", justify="right")
    _add_rows(table, result, result["policies"])
    sofa = result["sofa_reference"]
    table.add_row("[dim]SOFA (reference)[/]", "", "", f"[dim]{sofa['rate_hz']:.0f}[/]", *[""] * 5)
    console.print(table)
    if result["exact_jacobian"]:
        exact = Table(
            title="The same step as the controllers take it: Ĵ by the predictor's exact-Ĵ rule "
            "(the solve's own factor only one Newton update from convergence, else a fresh one)"
        )
        for column in table.columns:
            exact.add_column(column.header, justify=column.justify)
        _add_rows(exact, result, result["exact_jacobian"])
        console.print(exact)
    _print_scene_policy(result, console)
    console.print(
        f"SOFA reference {sofa['rate_hz']:g} Hz: {sofa['note']}. {_increments_text(result)}; "
        f"{result['warmup']} warm-up steps per policy; "
        f"J err = largest ‖J − J_fresh‖/‖J_fresh‖ (red: above "
        f"{100 * result['j_error_bound']:g}%); {result['threads']} factor thread(s)."
    )
    for note in result["notes"]:
        console.print(f"[yellow]{note}")
    mc = result["machine"]
    console.print(
        f"{mc['cpu']}, {mc['cores']} cores; load average {mc['load_average_start'][0]:.2f} at "
        f"start, {mc['load_average_end'][0]:.2f} at end; {result['elapsed_s']:.1f} s. "
        "Timings on a loaded machine stretch; compare ratios, not absolute rates."
    )


def _increments_text(result: dict[str, Any]) -> str:
    """The commands' steps: the cables' largest, and each cavity's range and largest step."""
    parts = []
    if result["n_actuators"] > result["n_cavities"]:
        parts.append(f"Largest cable increment {result['max_increment_mm']:.3f} mm")
    for item in result["inputs"]:
        if item["kind"].startswith("cavity"):
            scale, unit = (1e-3, "kPa") if item["unit"] == "Pa" else (1e9, "mm^3")
            parts.append(
                f"cavity {item['name']} {item['low'] * scale:.3g}-{item['high'] * scale:.3g} "
                f"{unit}, at most {item['max_increment'] * scale:.3g} {unit} a step"
            )
    text = "; ".join(parts)
    return text[:1].upper() + text[1:]


def _print_scene_policy(result: dict[str, Any], console: Console) -> None:
    choice = result["scene_policy"]
    console.print(
        f"[bold]{result['scene']} gets factor_policy {choice['policy']!r}[/]: "
        f"{escape(choice['reason'])}."
    )
    rates = ", ".join(f"{p} {hz:.1f} Hz" for p, hz in choice["rates_hz"].items())
    if choice["fastest_within_bound"] is None:
        console.print("[yellow]No policy kept Ĵ within the bound in this run.")
        return
    cpu = ", ".join(f"{p} {hz:.1f} Hz" for p, hz in choice["rates_cpu_hz"].items())
    style = "" if choice["agrees"] else "[yellow]"
    console.print(
        f"{style}Measured here with the exact-Ĵ rule, the fastest with J within "
        f"{100 * result['j_error_bound']:g}%: {choice['fastest_within_bound']} by wall time "
        f"({rates}); {choice['fastest_within_bound_cpu']} by CPU time ({cpu})."
        + ("" if choice["agrees"] else " The wall-time winner differs from the scene's policy.")
    )


def _add_rows(table: Table, result: dict[str, Any], summaries: dict[str, Any]) -> None:
    for policy, s in summaries.items():
        ratio = s.get("ratio_vs_baseline")
        table.add_row(
            policy + (" (baseline)" if policy == result["baseline_policy"] else ""),
            f"{s['median_step_ms']:.2f}",
            f"{s['p90_step_ms']:.2f}",
            f"{s['rate_hz']:.1f}",
            f"{s['median_cpu_ms']:.2f}",
            f"{s['iterations_per_step']:.2f}",
            f"{s['factorizations_per_step']:.2f}",
            ("" if s["j_error_within_bound"] else "[red]") + f"{100 * s['j_rel_error_max']:.3f}%",
            "" if ratio is None else f"{ratio:.2f}x",
        )


def main(args: argparse.Namespace) -> int:
    """Run ``softservo bench``."""
    policies = check_arguments(args)
    started = time.perf_counter()
    scene = softservo.find_scene(_scene_name(args))
    if wants_reduced(args) and scene.cavities:
        raise CliError(
            f"{scene.name} has pressure cavities; the reduced-order model has cables only "
            "(softservo bench without --reduced times the full-order model with them)"
        )
    if wants_reduced(args):
        return main_reduced(args, scene, started)
    info = machine()
    threads = _fem.factor_threads()
    _fem.set_factor_threads(args.threads)
    try:
        robot = softservo.Robot(scene)
        err = Console(stderr=True)  # the bar only on a terminal, never with --json
        quiet = args.quiet or args.json or not err.is_terminal
        with Progress(console=err, transient=True, disable=quiet) as progress:
            result = benchmark(robot, policies, args.steps, args.warmup, progress)
    finally:
        _fem.set_factor_threads(threads)
    info["load_average_end"] = list(os.getloadavg())
    result = {"scene": scene.name, **result, "threads": args.threads, "machine": info}
    result["elapsed_s"] = time.perf_counter() - started
    if args.json:
        print_json(result)
    else:
        print_table(result, Console(width=None if sys.stdout.isatty() else 140))
    if not result["policies"]:
        print("softservo bench: failed: no policy could be measured", file=sys.stderr)
        return 1
    return 0
