"""Identification benchmark: does a model fitted to a short run make the open loop better?

Run:  .venv/bin/python benchmarks/bench_identify.py [--scene diamond] [--quick] [--json]

On the scene's simulated robot made stiffer and offset (``--modulus-scale 1.3
--attach-offset 1,0,0`` over its ``[plant]``), the procedure of docs/identification.md:

1. one open-loop run on the excitation path (``--path excite``: one period and its approach);
2. ``softservo identify`` on it (default groups, the last 20% of the run for validation);
3. held-out runs with the scene's model and with the calibrated one (``--model``): an
   open-loop circle, and the switched controller on the paper's circle with its loss
   schedule, with eq. (25)'s blend, with the feed-forward one and in carry mode.

It prints the identification's table figures and, per held-out run, robot − desired
(mean; for the switched run also while the markers are lost) and model − robot, before and
after, with the ratios the procedure should reach (open loop 3x smaller, lost-marker error
2x smaller). ``--quick`` shortens every run (a check that the script works, not figures).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import tempfile
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

from softservo.cli import main as softservo_main

ROBOT = ["--modulus-scale", "1.3", "--attach-offset", "1,0,0", "--no-plots", "--quiet"]
HELD_OUT = {
    "circle": ["--controller", "open-loop"],
    "switched": ["--controller", "switched"],
    "switched_ff": ["--controller", "switched", "--switch-blend", "feedforward"],
    "switched_carry": ["--controller", "switched", "--loss-mode", "carry"],
}
KEYS = ("mean_error_mm", "max_error_mm", "model_mean_error_mm", "mean_error_mm_lost")


def cli_json(args: list[str]) -> dict:
    """Run one softservo command with --json in this process; its summary."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = softservo_main([*args, "--json"])
    summary = json.loads(out.getvalue())
    if code != 0:
        raise SystemExit(f"softservo {' '.join(args)} failed: {summary.get('error')}")
    return summary


def procedure(scene: str, folder: Path, quick: bool) -> dict:
    """Record, identify, run held out; every summary."""
    steps = {"excite": 230, "period": 191, "circle": 300, "switched": 700}
    if quick:  # one short period of the excitation
        steps = {"excite": 60, "period": 36, "circle": 40, "switched": 60}
    runs = folder / "runs"
    t0 = time.perf_counter()
    record = ["run", scene, "--controller", "open-loop", *ROBOT]
    cli_json([*record, "--path", "excite", "--period", str(steps["period"]), "--steps",
              str(steps["excite"]), "--out", str(runs / "excite")])  # fmt: skip
    cal = folder / "cal.toml"
    ident = cli_json(["identify", str(runs / "excite"), "--scene", scene, "--out", str(cal),
                      "--quiet", "--no-plots"])  # fmt: skip
    held: dict[str, dict] = {}
    for name, controller in HELD_OUT.items():
        for label, extra in (("scene", []), ("calibrated", ["--model", str(cal)])):
            held[f"{name}_{label}"] = cli_json(
                ["run", scene, *controller, *ROBOT, "--steps", str(steps[name.split("_")[0]]),
                 "--out", str(runs / f"{name}-{label}"), *extra]
            )  # fmt: skip
    return {"identify": ident, "held_out": held, "wall_s": time.perf_counter() - t0}


def report(result: dict, console: Console) -> None:
    ident = result["identify"]
    r, g = ident["residual_mm"], ident["gamma"]
    console.print(
        f"validation RMS residual {r['validation_before']['rms']:.3f} -> "
        f"{r['validation_after']['rms']:.3f} mm; γ {g['before_max']:.4f} -> "
        f"{g['after_max']:.4f}; "
        + ", ".join(f"{p['name']} {p['after']:.4g} {p['unit']}" for p in ident["parameters"])
    )
    table = Table(title="held-out runs, scene's model vs calibrated (mm)")
    for col in ("run", "metric", "scene's", "calibrated", "ratio"):
        table.add_column(col, justify="left" if col in ("run", "metric") else "right")
    for name in HELD_OUT:
        before, after = (
            result["held_out"][f"{name}_scene"],
            result["held_out"][f"{name}_calibrated"],
        )
        for key in KEYS:
            if before.get(key) is None or after.get(key) is None:
                continue
            ratio = before[key] / after[key] if after[key] else float("inf")
            table.add_row(name, key, f"{before[key]:.3f}", f"{after[key]:.3f}", f"{ratio:.2f}x")
    console.print(table)
    console.print(f"wall time {result['wall_s']:.0f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--scene", default="diamond")
    parser.add_argument("--quick", action="store_true", help="short runs: a smoke test")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        result = procedure(args.scene, Path(tmp), args.quick)
    if args.json:
        print(json.dumps(result, indent=2, default=str))
    else:
        report(result, Console(width=120))


if __name__ == "__main__":
    main()
