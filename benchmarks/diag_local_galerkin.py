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

With ``--command MM`` (cable displacements in mm, comma-separated; repeat for more) and one
set ``--variants regions:...``, a breakdown of one command instead (`region_breakdown`): the
region the held-out path solved it in (with the hysteresis) and the nearest centre's, then for
the ``--neighbours`` regions of the nearest centres, at the exact full state: the Galerkin J
of the region's basis on every element (the basis), the same with the region's ECSW tangent
in place of every element's (the hyper-reduced tangent at the exact projected state), the
ECSW force error there against every element's, and the reduced model's own solve at the
command (ECSW, and on every element for the region the path chose): J, effector, q.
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

from dataclasses import replace

import bench_local_bases as blb
import softservo
from softservo.reduction.basis_file import ReducedBasis, load_basis
from softservo.reduction.blas_threads import single_blas_thread
from softservo.reduction.build import pod_basis
from softservo.reduction.compliance import check_compliance, reduced_jacobian, symmetric_product
from softservo.reduction.fingerprint import scene_fingerprint
from softservo.reduction.kinematics import (
    corotational_forces,
    element_chunks,
    element_maps,
    node_basis,
)
from softservo.reduction.local_build import subset
from softservo.reduction.local_file import load_local
from softservo.reduction.local_robot import LocalReducedRobot
from softservo.reduction.regions import SampleDistance
from softservo.reduction.robot import ReducedRobot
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
    p.add_argument(
        "--command",
        action="append",
        default=[],
        metavar="MM",
        help="breakdown of this command (mm, comma-separated) in one set of --variants",
    )
    p.add_argument("--neighbours", type=int, default=6, help="regions of the breakdown")
    p.add_argument("--held-out", type=int, default=100, help="the held-out set --command is in")
    p.add_argument("--held-out-seed", type=int, default=0, help="as bench_local_bases'")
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
    if args.command:
        out = [
            region_breakdown(scene, snap, args, [float(c) for c in t.split(",")])
            for t in args.command
        ]
        if args.json:
            Path(args.json).write_text(json.dumps(out, indent=2))
        return 0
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


def element_tangent(
    maps: np.ndarray, weights: np.ndarray, q: np.ndarray, mu: float, lam: float
) -> tuple[np.ndarray, np.ndarray]:
    """(Σ_e w_e g_e(q), its tangent by central differences), the elements in chunks."""
    r = len(q)
    h = 1e-6 * max(float(np.linalg.norm(q)), 1e-9)
    force, tangent = np.zeros(r), np.zeros((r, r))
    for chunk in element_chunks(len(maps)):
        m, w = maps[chunk], weights[chunk]
        force += corotational_forces(m, q, w, mu, lam).sum(axis=0)
        for j in range(r):
            dq = np.zeros(r)
            dq[j] = h
            plus = corotational_forces(m, q + dq, w, mu, lam).sum(axis=0)
            minus = corotational_forces(m, q - dq, w, mu, lam).sum(axis=0)
            tangent[:, j] += (plus - minus) / (2 * h)
    return force, 0.5 * (tangent + tangent.T)


def every_element(robot: softservo.Robot, part: ReducedBasis) -> ReducedBasis:
    """The region's basis with every mesh element at weight 1 (no hyper-reduction)."""
    model = robot.model
    return replace(
        part,
        elements=np.arange(int(model.n_elements)),
        element_weights=np.asarray(model.volumes, dtype=np.float64).copy(),
        element_maps=element_maps(model, node_basis(model, part.basis)),
    )


def solve_reduced(
    scene: softservo.Scene, part: ReducedBasis, cmd: np.ndarray, ref: tuple, q_exact: np.ndarray
) -> dict:
    """The reduced model of one basis solved at `cmd` from rest: errors against the full one."""
    red = ReducedRobot(scene, part)
    red.state.rtol = 1e-8
    red.set_cable_displacement(cmd)
    e_full, j_full, t_full = ref
    return {
        "j": float(np.linalg.norm(red.jacobian() - j_full) / np.linalg.norm(j_full)),
        "effector_mm": float(1e3 * np.linalg.norm(red.effector_position() - e_full)),
        "q_error": float(np.linalg.norm(red.state.q - q_exact) / np.linalg.norm(q_exact)),
        "tensions_n": [round(float(t), 3) for t in red.cable_tension()],
        "full_tensions_n": [round(float(t), 3) for t in t_full],
    }


def path_regions(
    scene: softservo.Scene,
    file: Path,
    args: argparse.Namespace,
    cmd: np.ndarray,
    choice: str | None,
) -> dict:
    """The region the held-out path (bench_local_bases' evaluate) solves `cmd` in."""
    held, _, _ = blb.held_reference(args.mesh, scene, args)
    local = load_local(file)
    if choice is not None:
        local = replace(local, choice=choice)
    robot = LocalReducedRobot(scene, local)
    robot.reset()
    i = int(np.argmin(np.linalg.norm(held - cmd, axis=1)))
    for c in held[: i + 1]:
        robot.set_cable_displacement(c)
    return {"path_index": i, "path_region": int(robot.region), "local": local, "held": held[i]}


def region_breakdown(
    scene: softservo.Scene, snap, args: argparse.Namespace, cmd_mm: list[float]
) -> dict:
    """Basis, hyper-reduction and reduced solve of the regions near one command (docstring)."""
    (name,) = args.variants.split(",")
    variant = blb.parse_variant(name)
    file = blb.model_file(args.mesh, variant, Path(args.cache))
    cmd = np.array(cmd_mm) * 1e-3
    path = path_regions(scene, file, args, cmd, variant["choice"])
    local = path.pop("local")
    cmd = path.pop("held")  # the held-out command itself (`cmd_mm` is rounded)
    robot = softservo.Robot(scene)
    robot.workspace.rtol = 1e-8
    with single_blas_thread():
        exact = sample_workspace(robot, cmd[None, :])
        one = subset(exact, np.array([0]))
        model, ws = robot.model, robot.workspace
        dof = np.asarray(model.dof_index)
        x = np.asarray(model.rest_positions).copy()
        x[dof >= 0] += exact.displacements[0][dof[dof >= 0]]
        ws.positions = x
        robot.set_cable_displacement(exact.commands[0])
        hat, het = np.asarray(ws.cable_projection), np.asarray(ws.effector_projection)
        upper = ws.assemble_tangent("consistent")
        y = exact.responses[0]
        waa = hat.T @ y.T
        j_full = (het.T @ y.T) @ np.linalg.inv(waa)
        ref = (exact.effectors[0], j_full, exact.tensions[0])
        scale = np.asarray(robot.max_displacement)
        dist = np.linalg.norm(local.centres / scale - cmd / scale, axis=1)
        samples = SampleDistance(local.members, scale)(cmd)
        # The neighbours by the set's own choice of distance.
        chosen = samples if local.choice == "samples" else dist
        order = [int(k) for k in np.argsort(chosen, kind="stable")]
        picks = list(dict.fromkeys([path["path_region"], *order[: args.neighbours]]))
        volumes = np.asarray(model.volumes, dtype=np.float64)
        sample_dist = np.linalg.norm(snap.commands / scale - cmd / scale, axis=1)
        row = {
            "command_mm": cmd_mm,
            **path,
            "choice": local.choice,
            "nearest_region": int(np.argmin(dist)),
            "nearest_samples_region": int(np.argmin(samples)),
            "nearest_samples_scaled_distance": np.sort(sample_dist)[:4].round(3).tolist(),
            "full_tensions_n": [round(float(t), 3) for t in exact.tensions[0]],
            "regions": [],
        }
        for k in picks:
            part = local.parts[k]
            v = part.basis
            r = v.shape[1]
            kr = v.T @ symmetric_product(upper, v)
            ha, he = hat.T @ v, het.T @ v
            j_gal = reduced_jacobian(kr, ha, he, r)[1]
            q = v.T @ exact.displacements[0]
            maps_all = element_maps(model, node_basis(model, v))
            f_all, g_all = element_tangent(maps_all, volumes, q, part.mu, part.lame_lambda)
            del maps_all
            f_ecsw, g_ecsw = element_tangent(
                part.element_maps, part.element_weights, q, part.mu, part.lame_lambda
            )
            j_hyp = reduced_jacobian(kr - g_all + g_ecsw, ha, he, r)[1]
            rel = lambda j: float(np.linalg.norm(j - j_full) / np.linalg.norm(j_full))  # noqa: E731
            fit = part.train_commands
            entry = {
                "region": k,
                "centre_scaled_distance": round(float(dist[k]), 3),
                "samples_scaled_distance": round(float(samples[k]), 3),
                "train_samples": len(fit),
                "elements": len(part.elements),
                "projection_error_u": float(
                    np.linalg.norm(exact.displacements[0] - v @ q)
                    / np.linalg.norm(exact.displacements[0])
                ),
                "galerkin_j_every_element": rel(j_gal),
                "galerkin_j_ecsw_tangent": rel(j_hyp),
                "ecsw_force_error": float(np.linalg.norm(f_ecsw - f_all) / np.linalg.norm(f_all)),
                "ecsw_tangent_error": float(np.linalg.norm(g_ecsw - g_all) / np.linalg.norm(g_all)),
                "cable_part_of_tangent": float(np.linalg.norm(kr - g_all) / np.linalg.norm(kr)),
                "reduced_ecsw": solve_reduced(scene, part, cmd, ref, q),
            }
            if k == path["path_region"]:
                entry["reduced_every_element"] = solve_reduced(
                    scene, every_element(robot, part), cmd, ref, q
                )
            row["regions"].append(entry)
            print(json.dumps(entry), flush=True)
        for n in (10, 16):
            near = np.argsort(sample_dist, kind="stable")[:n]
            basis, _ = pod_basis(subset(snap, near), 28)
            chk = check_compliance(robot, one, basis, np.array([28]))
            row[f"nearest {n} POD, 28 modes"] = float(chk.j_errors[0, 0])
    print(json.dumps({k: v for k, v in row.items() if k != "regions"}), flush=True)
    return row


if __name__ == "__main__":
    sys.exit(main())
