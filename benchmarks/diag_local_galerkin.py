"""Where the local bases' J error comes from: the Galerkin J of each basis at exact full states.

At given commands (the worst held-out ones of bench_local_bases.py's evaluate output) the full
model is solved (rtol 1e-8 as the held-out reference; snapshots via `sample_workspace`), and
at each exact state the Galerkin J (every element, no hyper-reduction, no reduced solve;
`compliance.check_compliance`) is computed for
- the single basis of a built variant, at its modes and at fewer leading modes;
- the basis of the region a set of local bases solves that command in (its modes);
- a POD of the k training samples nearest the command itself (scaled commands: the
  diagnostic of docs/reduction.md), at a few ranks.
The held-out J error of the reduced model at the same command is printed beside them.

    .venv/bin/python benchmarks/diag_local_galerkin.py sofa-34k --evaluate out.json \\
        --variants single:48,regions:8:28:12 --json diag.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_local_bases as blb
import softservo
from softservo.reduction.basis_file import load_basis
from softservo.reduction.blas_threads import single_blas_thread
from softservo.reduction.build import pod_basis
from softservo.reduction.compliance import check_compliance
from softservo.reduction.fingerprint import scene_fingerprint
from softservo.reduction.local_build import subset
from softservo.reduction.local_file import load_local
from softservo.reduction.sampling import sample_workspace
from softservo.reduction.snapshot_file import load_snapshots


def main(argv: list[str] | None = None) -> int:
    """Run the diagnostic (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("mesh", choices=tuple(blb.SAMPLING))
    p.add_argument("--cache", default=str(blb.DEFAULT_CACHE))
    p.add_argument("--evaluate", required=True, help="JSON of bench_local_bases.py evaluate")
    p.add_argument("--variants", required=True, help="variants of that file to diagnose")
    p.add_argument("--nearest", default="8,10,12", help="k of the command-centred POD")
    p.add_argument("--ranks", default="20,24,28,32")
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    args.samples = args.faces = None
    scene = blb.scene_of(args.mesh)
    opts = blb.options_of(args.mesh, args)
    snap, _ = load_snapshots(
        blb.snapshot_file(args.mesh, opts, Path(args.cache)),
        scene_fingerprint(scene, scene.load_mesh()),
        blb.sampling_of(opts),
        args.mesh,
    )
    results = json.loads(Path(args.evaluate).read_text())["variants"]
    names = args.variants.split(",")
    worst: dict[tuple, dict] = {}
    for name in names:
        for w in results[name]["held_out"]["worst_j"]:
            worst.setdefault(tuple(w["command_mm"]), {})[name] = w["j"]
    cmds = np.array([np.array(c) * 1e-3 for c in worst])
    robot = softservo.Robot(scene)
    robot.workspace.rtol = 1e-8
    with single_blas_thread():
        exact = sample_workspace(robot, cmds)
    scale = np.asarray(robot.max_displacement)
    ranks = [int(r) for r in args.ranks.split(",")]
    out = []
    for s in range(len(exact.commands)):
        key = tuple(round(1e3 * c, 1) for c in exact.commands[s])
        one = subset(exact, np.array([s]))
        row: dict = {"command_mm": list(key), "held_out_j": worst.get(key, {})}
        for name in names:
            file = blb.model_file(args.mesh, blb.parse_variant(name), Path(args.cache))
            if name.startswith("single"):
                basis = load_basis(file).basis
                rs = sorted({*[r for r in ranks if r < basis.shape[1]], basis.shape[1]})
                chk = check_compliance(robot, one, basis, np.array(rs))
                row[name] = dict(zip(rs, chk.j_errors[:, 0].tolist(), strict=True))
            else:
                local = load_local(file)
                k = local.region_of(exact.commands[s])
                basis = local.parts[k].basis
                chk = check_compliance(robot, one, basis, np.array([basis.shape[1]]))
                row[name] = {"region": k, basis.shape[1]: float(chk.j_errors[0, 0])}
        dist = np.linalg.norm(snap.commands / scale - exact.commands[s] / scale, axis=1)
        for k in (int(t) for t in args.nearest.split(",")):
            near = np.argsort(dist, kind="stable")[:k]
            basis, _ = pod_basis(subset(snap, near), min(max(ranks), 5 * k))
            rs = [r for r in ranks if r <= basis.shape[1]]
            chk = check_compliance(robot, one, basis, np.array(rs))
            row[f"nearest {k}"] = dict(zip(rs, chk.j_errors[:, 0].tolist(), strict=True))
        out.append(row)
        print(json.dumps(row), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
