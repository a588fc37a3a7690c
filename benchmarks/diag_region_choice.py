"""Every region of a set of local bases at every command: the region choices compared offline.

For one built set of local bases (bench_local_bases.py's cache) this solves **every** region's
reduced model at the commands of the held-out sets (their full-model J cached by
bench_local_bases.py held-out) and at the states of snapshot files (the full J from their
static responses, `region_errors.sample_jacobians`), and saves the tables: J error of region
k at command i. A region's equilibrium does not depend on where its solve starts (the local
bases' test), so the error of any choice rule on a held-out set is the table's entry at the
region it picks: the centre, samples and error choices (`region_errors.ErrorIndicator` on the
tables of given snapshot files) and the best region (the oracle) are compared without one more
solve. Hysteresis and path effects are left to bench_local_bases.py evaluate.

    .venv/bin/python benchmarks/diag_region_choice.py sofa-34k --cache DIR \\
        --variant regions:56:28:10+16@2e-3 --held-out-seeds 0,2026 \\
        --snapshots snap-sofa-34k-56s-16f.npz,snap-sofa-34k-192s-64f.npz --out tables.npz
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_local_bases as blb
import bench_reduction as br
import softservo
from softservo.bench import RTOL
from softservo.reduction.basis_file import read_arrays
from softservo.reduction.blas_threads import single_blas_thread
from softservo.reduction.local_file import load_local
from softservo.reduction.region_errors import ErrorIndicator, region_error_table, sample_jacobians
from softservo.reduction.regions import region_distances
from softservo.reduction.robot import ReducedRobot


def snapshot_states(file: Path) -> tuple[np.ndarray, object]:
    """A snapshot file's commands and its Snapshots (no settings check: read as stored)."""
    from softservo.reduction.sampling import Snapshots

    a = read_arrays(file)
    snap = Snapshots(
        commands=a["commands"],
        displacements=a["displacements"],
        responses=a["responses"],
        effectors=a["effectors"],
        tensions=a["tensions"],
        failed=0,
    )
    return a["commands"], snap


def tables(args: argparse.Namespace) -> dict[str, np.ndarray]:
    """Compute (or extend) the tables in args.out."""
    scene = blb.scene_of(args.mesh)
    cache = Path(args.cache)
    out = dict(np.load(args.out)) if Path(args.out).is_file() else {}
    local = load_local(blb.model_file(args.mesh, blb.parse_variant(args.variant), cache))
    robots = [ReducedRobot(scene, p) for p in local.parts]
    for r in robots:
        r.state.rtol = RTOL
    out["centres"], out["scale"] = local.centres, local.scale
    out["member_counts"] = np.array([len(m) for m in local.members])
    out["member_commands"] = np.vstack(local.members)
    for seed in [int(s) for s in args.held_out_seeds.split(",")]:
        name = f"held{seed}"
        if f"{name}_table" in out:
            continue
        cmds, ref, _ = br.held_out_reference(
            args.mesh, scene, 100, cache, seed=seed or br.HELD_OUT_SEED
        )
        t0 = time.perf_counter()
        jac = np.array([r[1] for r in ref])
        out[f"{name}_commands"], out[f"{name}_jacobians"] = cmds, jac
        out[f"{name}_table"] = region_error_table(robots, cmds, jac)
        print(f"{name}: {time.perf_counter() - t0:.0f} s", flush=True)
    full = None
    for file in args.snapshots.split(","):
        name = "snap_" + Path(file).stem
        if f"{name}_table" in out:
            continue
        cmds, snap = snapshot_states(cache / file)
        full = full or softservo.Robot(scene)
        t0 = time.perf_counter()
        jac = sample_jacobians(full, snap)  # type: ignore[arg-type]
        t1 = time.perf_counter()
        out[f"{name}_commands"], out[f"{name}_jacobians"] = cmds, jac
        out[f"{name}_table"] = region_error_table(robots, cmds, jac)
        print(f"{name}: full J {t1 - t0:.0f} s, table {time.perf_counter() - t1:.0f} s", flush=True)
        np.savez(args.out, **out)
    np.savez(args.out, **out)
    return out


def summary(errs: np.ndarray) -> dict[str, float]:
    """Median / p90 / max in %."""
    return {
        "median": round(100 * float(np.median(errs)), 2),
        "p90": round(100 * float(np.percentile(errs, 90)), 2),
        "max": round(100 * float(errs.max()), 2),
    }


def compare(out: dict[str, np.ndarray], args: argparse.Namespace) -> dict[str, object]:
    """Each rule's J error on each held-out set (the table entry at the region it picks)."""
    scale, centres = out["scale"], out["centres"]
    from softservo.reduction.regions import SampleDistance

    members = np.split(out["member_commands"], np.cumsum(out["member_counts"])[:-1])
    samples = SampleDistance(members, scale)
    snaps = [k[: -len("_table")] for k in out if k.startswith("snap_") and k.endswith("_table")]
    result: dict[str, object] = {}
    for key in [k for k in out if k.startswith("held") and k.endswith("_table")]:
        name = key[: -len("_table")]
        a, cmds = out[key], out[f"{name}_commands"]
        rules: dict[str, np.ndarray] = {
            "oracle": np.nanargmin(a, axis=0),
            "centre": np.array([np.argmin(region_distances(c, centres, scale)) for c in cmds]),
            "samples": np.array([np.argmin(samples(c)) for c in cmds]),
        }
        for combo in args.tables.split(";"):
            use = [s for s in snaps if any(s.endswith(p) for p in combo.split("+"))]
            c = np.vstack([out[f"{s}_commands"] for s in use])
            t = np.hstack([out[f"{s}_table"] for s in use])
            for m in [int(x) for x in args.neighbours.split(",")]:
                ind = ErrorIndicator(c, t, scale, m)
                rules[f"error[{combo}] m={m}"] = np.array([np.argmin(ind(x)) for x in cmds])
        cols = np.arange(a.shape[1])
        result[name] = {}
        for rule, pick in rules.items():
            errs = a[pick, cols]
            worst = int(np.argmax(errs))
            result[name][rule] = {  # type: ignore[index]
                **summary(errs),
                "worst_mm": (1e3 * cmds[worst]).round(1).tolist(),
            }
            print(f"{name} {rule}: {result[name][rule]}", flush=True)  # type: ignore[index]
    return result


def main(argv: list[str] | None = None) -> int:
    """Compute the tables and compare the choices (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("mesh", choices=tuple(blb.SAMPLING))
    p.add_argument("--cache", default=str(blb.DEFAULT_CACHE))
    p.add_argument("--variant", required=True)
    p.add_argument("--held-out-seeds", default="0,2026")
    p.add_argument("--snapshots", required=True, help="snapshot files in --cache, comma-separated")
    p.add_argument("--out", required=True, help="the tables (.npz; extended if it exists)")
    p.add_argument(
        "--tables", default="56s-16f", help="';'-separated snapshot combos ('+') for the rule"
    )
    p.add_argument("--neighbours", default="2,3,4,6,8")
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    with single_blas_thread():
        out = tables(args)
    result = compare(out, args)
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
