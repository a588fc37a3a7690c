"""The tension-keeping QP's cost per solve, against the same QP set up row by row.

Run:  .venv/bin/python benchmarks/bench_allocation.py [--scene trunk] [--states 30]
      [--repeats 200] [--json]

At states along the scene's default closed-loop run (the built-in scene's shipped reduced
model solved at every 10th command of a run made here on the simulated robot with
``--model-order reduced``: its Ĵ, Waa and tensions), each allocator solves controller 1's
request of that step: `softservo.control.ConstrainedAllocation` as the controllers use it
(set up and solved in the C++ core), the same class with ``solver="quadprog"`` (NumPy's
set-up, quadprog's solve: what it did before), the same QP set up row by row in Python
(``baseline/allocation_rows.py``: the set-up before that) and, for scale, the paper's
pseudo-inverse (eq. (11), `PseudoInverseAllocation`). The four alternate at every repeat,
so a drifting load hits them alike; printed are the medians over all solves (µs, wall
time), the ratios to the core's QP, and the largest difference between the core's
increments and the other two QPs' (they solve the same problem). Run it with nothing else
on the machine to quote it.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

import softservo
from baseline.allocation_rows import allocate_rows
from softservo.cli import main as cli_main
from softservo.control import (
    ActuatorLimits,
    ActuatorLoadState,
    ConstrainedAllocation,
    PseudoInverseAllocation,
)
from softservo.reduction import load_reduced
from softservo.reduction.shipped import shipped_basis_path

State = tuple[np.ndarray, np.ndarray, ActuatorLoadState]


def run_states(scene_name: str, n_states: int) -> list[State]:
    """(Ĵ, request, state) at `n_states` steps of the scene's default closed-loop run."""
    scene = softservo.find_scene(scene_name)
    basis = shipped_basis_path(scene_name)
    if basis is None:
        raise SystemExit(f"{scene_name}: no shipped reduced basis")
    with tempfile.TemporaryDirectory() as tmp:
        argv = ["run", scene_name, "--controller", "closed-loop", "--steps", str(10 * n_states)]
        with contextlib.redirect_stdout(io.StringIO()):  # the run's own summary
            status = cli_main([*argv, "--model-order", "reduced", "--out", tmp, "--no-plots"])
        if status:
            raise SystemExit(f"{scene_name}: its default run failed")
        lines = [json.loads(t) for t in (Path(tmp) / "steps.jsonl").read_text().splitlines()]
    model = load_reduced(scene, basis)
    states = []
    for line in lines[::10]:  # every 10th step's command, measurement and desired point
        command = np.asarray(line["delta_a_model"], dtype=np.float64)
        model.set_cable_displacement(command)
        request = np.asarray(line["desired_next"]) - np.asarray(line["measured"])
        state = ActuatorLoadState(command, model.cable_tension(), model.compliance()[0])
        states.append((model.jacobian().copy(), 0.5 * request, state))
    return states


def measure(states: list[State], limits: ActuatorLimits, repeats: int) -> dict:
    core = ConstrainedAllocation(limits)
    numpy_qp = ConstrainedAllocation(limits, solver="quadprog")
    pinv = PseudoInverseAllocation()
    solvers: dict[str, Callable[[np.ndarray, np.ndarray, ActuatorLoadState], np.ndarray]] = {
        "core": lambda j, v, st: core.allocate(j, v, st).increment,
        "quadprog": lambda j, v, st: numpy_qp.allocate(j, v, st).increment,
        "rows": lambda j, v, st: allocate_rows(limits, j, v, st)[0],
        "pinv": lambda j, v, st: pinv.allocate(j, v, st).increment,
    }
    times: dict[str, list[float]] = {k: [] for k in solvers}
    worst = dict.fromkeys(("quadprog", "rows"), 0.0)
    for _ in range(repeats):
        for j, v, st in states:
            out = {}
            for name, solve in solvers.items():  # alternated: a drifting load hits all alike
                t0 = time.perf_counter()
                out[name] = solve(j, v, st)
                times[name].append(time.perf_counter() - t0)
            size = max(np.abs(out["rows"]).max(), 1e-12)
            for name in worst:
                diff = float(np.abs(out["core"] - out[name]).max() / size)
                worst[name] = max(worst[name], diff)
    med = {k: float(np.median(v) * 1e6) for k, v in times.items()}
    return {
        "median_us": med,
        "ratio_quadprog_to_core": med["quadprog"] / med["core"],
        "ratio_rows_to_core": med["rows"] / med["core"],
        "max_rel_diff": worst,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="trunk", help="built-in robot with a shipped basis")
    parser.add_argument("--states", type=int, default=30, help="states along the run (30)")
    parser.add_argument("--repeats", type=int, default=200, help="solves per state (200)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    scene = softservo.find_scene(args.scene)
    limits = ActuatorLimits(
        lower=np.array([c.min_displacement for c in scene.cables]),
        upper=np.array([c.max_displacement for c in scene.cables]),
        rate=1e-3,
        min_tension=1e-3,
        names=tuple(c.name for c in scene.cables),
    )
    result = measure(run_states(args.scene, args.states), limits, args.repeats)
    result.update(scene=args.scene, cables=len(scene.cables), states=args.states)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    t = Table(title=f"allocation per solve on the {args.scene} ({len(scene.cables)} cables; "
              f"{args.states} states x {args.repeats} repeats, µs median)")  # fmt: skip
    columns = ("QP in the core (default)", "QP: NumPy + quadprog", "QP set up row by row",
               "pseudo-inverse", "quadprog / core", "row by row / core")  # fmt: skip
    for name in columns:
        t.add_column(name, justify="right")
    m = result["median_us"]
    ratios = (result["ratio_quadprog_to_core"], result["ratio_rows_to_core"])
    t.add_row(*(f"{m[k]:.1f}" for k in ("core", "quadprog", "rows", "pinv")),
              *(f"{r:.2f}x" for r in ratios))  # fmt: skip
    Console().print(t)
    diff = result["max_rel_diff"]
    print("largest relative difference of the increments from the core's: "
          f"quadprog {diff['quadprog']:.1e}, row by row {diff['rows']:.1e}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
