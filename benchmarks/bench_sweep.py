"""Sweep benchmark: runs per minute on Dask with 1 and 2 workers, and what 64 cores would do.

Run:  .venv/bin/python benchmarks/bench_sweep.py [--quick] [--steps S] [--json]

On the built-in Diamond, one grid (3 kp × 2 run lengths × ``--seeds``, closed loop, the
default plant and sensor, γ at rest and 8 circle points as ``softservo stability``):

* baseline, measured in the same run: the grid's points one after the other in this
  process (`softservo.cli.campaign.point.run_point`, no Dask): the cost of a run itself;
* the same grid through ``run_sweep`` on a local cluster of 1 and of 2 worker processes
  (started before the clock, startup timed apart): runs per minute, speed-up over 1 worker;
* the serial costs a campaign cannot spread over workers: Dask's round trip per task (500
  empty tasks through the same client loop) and the client's Parquet part write per row.

From these, the time of a campaign of N runs on W workers is, on paper,

    T(N, W) = startup + max(N · t_run / W, N · (t_task + t_write)) + t_run

(the workers are busy N · t_run / W; the client and scheduler handle one task at a time,
overlapped with the runs; the last run is the tail). The script prints it for 10,000 runs
of the paper's length (700 steps) on 64 workers, t_run from the fitted per-run setup and
per-step cost. Timings are medians, wall clock, one BLAS thread per process.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core per worker, before NumPy loads BLAS

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from softservo.cli.campaign.execute import local_cluster, run_sweep  # noqa: E402
from softservo.cli.campaign.point import run_point  # noqa: E402
from softservo.cli.campaign.spec import read_spec  # noqa: E402
from softservo.cli.campaign.store import ResultStore, read_results  # noqa: E402

console = Console(width=120)
N_EMPTY_TASKS = 500


def spec_text(steps: int, kps: int, seeds: int) -> str:
    kp = ", ".join(f"{0.3 + 0.2 * i:.1f}" for i in range(kps))
    return (
        'scene = "diamond"\ncontroller = "closed-loop"\nlift = 5.0\n[axes]\n'
        f"kp = [{kp}]\nsteps = [{steps // 2}, {steps}]\nseed = {list(range(seeds))}\n"
    )


def serial_baseline(spec) -> list[dict]:
    """Every point in this process, one after the other (no Dask)."""
    rows = []
    for point in spec.points():
        rows.append(run_point(point, spec.settings))
        console.print(f"  serial: {point.label()}: {rows[-1]['wall_time_s']:.2f} s")
    return rows


def on_cluster(spec, workers: int, folder: Path) -> dict:
    """The grid through run_sweep on a fresh local cluster of ``workers`` processes."""
    t0 = time.perf_counter()
    cluster = local_cluster(workers)
    startup = time.perf_counter() - t0
    try:
        report = run_sweep(spec, folder, scheduler=cluster.scheduler_address, progress=True)
        task_s = empty_task_cost(cluster.scheduler_address) if workers == 1 else None
    finally:
        cluster.close()
    rows = read_results(folder).to_pylist()
    assert len(rows) == spec.size and report.failed == 0, "a benchmark run failed"
    return {
        "workers": workers,
        "startup_s": startup,
        "wall_s": report.wall_time_s,
        "runs_per_min": 60.0 * spec.size / report.wall_time_s,
        "rows": rows,
        "task_s": task_s,
    }


def empty_task_cost(address: str) -> float:
    """Seconds per task of Dask alone: submit, run nothing, gather in the client's loop."""
    from distributed import Client, as_completed

    with Client(address) as client:
        start = time.perf_counter()
        futures = [client.submit(dict, i=i, pure=False) for i in range(N_EMPTY_TASKS)]
        for f in as_completed(futures):
            f.result()
        return (time.perf_counter() - start) / N_EMPTY_TASKS


def write_cost(row: dict, n: int = 200) -> float:
    """Seconds per row of the client's part write (a real row, fresh ids)."""
    with tempfile.TemporaryDirectory() as tmp:
        store = ResultStore(tmp)
        start = time.perf_counter()
        for i in range(n):
            store.write({**row, "point_id": f"bench{i:06d}"})
        return (time.perf_counter() - start) / n


def fit_run_cost(rows: list[dict]) -> tuple[float, float]:
    """(setup s, s per step) of a run: a line through the median run time at each length."""
    by_steps: dict[int, list[float]] = {}
    for r in rows:
        by_steps.setdefault(int(r["steps"]), []).append(float(r["wall_time_s"]))
    steps = sorted(by_steps)
    medians = [statistics.median(by_steps[s]) for s in steps]
    per_step, setup = np.polyfit(steps, medians, 1)
    return float(setup), float(per_step)


def campaign_time(n: int, w: int, t_run: float, t_serial: float, startup: float) -> float:
    """T(N, W) of the module docstring."""
    return startup + max(n * t_run / w, n * t_serial) + t_run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="4 shorter runs instead of 6")
    parser.add_argument("--steps", type=int, default=60, help="longer run length of the grid")
    parser.add_argument("--seeds", type=int, default=1, help="seeds per (kp, length)")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args()
    steps = 40 if args.quick else args.steps
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "spec.toml"
        path.write_text(spec_text(steps, 2 if args.quick else 3, args.seeds))
        spec = read_spec(path)
        console.print(f"grid: {spec.size} runs of {steps // 2} and {steps} steps")
        t0 = time.perf_counter()
        serial = serial_baseline(spec)
        serial_wall = time.perf_counter() - t0
        clusters = [on_cluster(spec, w, Path(tmp) / f"w{w}") for w in (1, 2)]
    one = clusters[0]
    t_write = write_cost(one["rows"][0])
    t_task = float(one["task_s"])
    setup, per_step = fit_run_cost(serial)
    predict_first = max(r["prediction_time_s"] for r in one["rows"])
    predict_cached = statistics.median(r["prediction_time_s"] for r in one["rows"])
    t_run_700 = setup + 700 * per_step + predict_cached
    startup = max(c["startup_s"] for c in clusters)
    t_10k = campaign_time(10_000, 64, t_run_700, t_task + t_write, startup)

    table = Table(title="softservo sweep on the built-in Diamond (this machine, shared: noisy)")
    table.add_column("")
    table.add_column("runs", justify="right")
    table.add_column("wall (s)", justify="right")
    table.add_column("runs / min", justify="right")
    table.add_column("vs 1 worker", justify="right")
    table.add_row(
        "baseline: serial, no Dask",
        str(spec.size),
        f"{serial_wall:.1f}",
        f"{60 * spec.size / serial_wall:.1f}",
        f"{one['wall_s'] / serial_wall:.2f}",
    )
    for c in clusters:
        table.add_row(
            f"Dask, {c['workers']} worker{'s' if c['workers'] > 1 else ''} "
            f"(startup {c['startup_s']:.1f} s apart)",
            str(spec.size),
            f"{c['wall_s']:.1f}",
            f"{c['runs_per_min']:.1f}",
            f"{one['wall_s'] / c['wall_s']:.2f}",
        )
    console.print(table)
    costs = Table(title="measured costs (medians)")
    costs.add_column("cost")
    costs.add_column("value", justify="right")
    for label, value in (
        ("run setup (model, plant, circle)", f"{setup:.2f} s"),
        ("run, per step", f"{1e3 * per_step:.1f} ms"),
        ("prediction, first on a worker (9 Jacobian pairs)", f"{predict_first:.2f} s"),
        ("prediction, cached pairs", f"{1e3 * predict_cached:.1f} ms"),
        ("Dask round trip per task (empty tasks)", f"{1e3 * t_task:.2f} ms"),
        ("client Parquet part write per row", f"{1e3 * t_write:.2f} ms"),
        ("local cluster startup", f"{startup:.1f} s"),
        ("run of 700 steps (setup + steps + prediction)", f"{t_run_700:.1f} s"),
        ("10,000 runs of 700 steps on 64 workers, on paper", f"{t_10k / 3600:.2f} h"),
        ("  of which the serial client + scheduler share", f"{1e4 * (t_task + t_write):.0f} s"),
        ("  efficiency against 10,000 t_run / 64", f"{1e4 * t_run_700 / 64 / t_10k:.1%}"),
    ):
        costs.add_row(label, value)
    console.print(costs)
    if args.json:
        figures = {
            "grid": spec.size,
            "serial_wall_s": serial_wall,
            "clusters": [{k: v for k, v in c.items() if k != "rows"} for c in clusters],
            "setup_s": setup,
            "per_step_s": per_step,
            "prediction_first_s": predict_first,
            "prediction_cached_s": predict_cached,
            "task_s": t_task,
            "write_s": t_write,
            "t_run_700_s": t_run_700,
            "campaign_10k_64_s": t_10k,
        }
        print(json.dumps(figures, indent=2))


if __name__ == "__main__":
    main()
