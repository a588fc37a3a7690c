#!/usr/bin/env python3
"""Build (or check) the reduced bases shipped for the built-in robots, from their scenes.

    .venv/bin/python scripts/build_reduced_bases.py                 # every built-in robot
    .venv/bin/python scripts/build_reduced_bases.py diamond finger  # some of them
    .venv/bin/python scripts/build_reduced_bases.py --check         # fingerprints only
    .venv/bin/python scripts/build_reduced_bases.py --held-out 32   # shipped files' accuracy

Each basis is built by `softservo.reduction.reduce_scene` from the built-in scene with the
settings below (those of ``softservo reduce`` by default: 40 samples, the modes chosen by
the Jacobian check; `SHIPPED_OPTIONS` for a robot that needs others) and written, compressed,
to ``meshes/reduced/NAME.npz``, where a hardware run with the model order ``auto`` finds
it. A basis is not written, and the script says why and exits with status 1, when the file
would exceed ``--max-mb`` (the package ships only small files), when more than
`MAX_FAILED_FRACTION` of the samples found no equilibrium, or when at `HELD_OUT_POINTS`
held-out commands its J is farther than `MAX_HELD_OUT_J_ERROR` from the full model's (a
hardware run on ``auto`` takes a shipped basis, so it must be as good as the full model
for the controllers).

The Trunk's basis is trained on the commands of its default closed-loop run on the simulated
robot (`SHIPPED_TRAINING_RUNS`: the run is made first, with the full model, and every 10th
command the model was given is sampled): most commands of its 8-cable box [0,
max_displacement] fold the body (two attachments of a cable meet), and a basis of the box's
part within a tension bound had its J 100-200% off where runs go (docs/reduction.md, "The
Trunk"). Its held-out commands are the midpoints of consecutive training commands.

``--check`` builds nothing: it compares every shipped file's fingerprint with its scene's
(every shipped file by default) and exits with status 1 naming each stale or missing one.
``--held-out N`` builds nothing either: it compares each shipped basis with the full model at
N points of the workspace it sampled that its training never saw (`held_out_errors`).
"""

from __future__ import annotations

import argparse
import io
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import softservo
from softservo.builtin import BUILTIN_SCENES
from softservo.cli import main as cli_main
from softservo.reduction import load_reduced
from softservo.reduction.build import DEFAULT_SAMPLES, ReduceOptions, reduce_scene
from softservo.reduction.held_out import held_out_errors
from softservo.reduction.run_commands import read_run_commands
from softservo.reduction.shipped import (
    HELD_OUT_SEED,
    SHIPPED_FOLDER,
    SHIPPED_OPTIONS,
    SHIPPED_TRAINING_RUNS,
    match_basis,
)
from softservo.robot import Robot

#: Where the shipped bases are written and checked: the repository's ``meshes/reduced`` (an
#: install copies them into the package: ``bash scripts/bootstrap.sh`` after a rebuild).
SHIPPED_DIR = Path(__file__).resolve().parents[1] / "meshes" / SHIPPED_FOLDER
#: Largest file shipped (MB, compressed).
DEFAULT_MAX_MB = 3.0
#: Largest fraction of the samples allowed to find no equilibrium.
MAX_FAILED_FRACTION = 0.1
#: Held-out commands a basis is checked at before it is written, and the largest relative
#: error of its J there (the shipped Diamond's and Finger's: 0.64% and 2.18% at most).
HELD_OUT_POINTS = 8
MAX_HELD_OUT_J_ERROR = 0.05


def check(names: list[str]) -> int:
    bad = 0
    for name in names:
        path = SHIPPED_DIR / f"{name}.npz"
        if not path.is_file():
            print(f"{name}: no shipped basis ({path})")
            bad += 1
            continue
        match = match_basis(softservo.find_scene(name), path)
        if match.matches:
            print(f"{name}: {path.name} matches the scene ({path.stat().st_size / 1e6:.2f} MB)")
        else:
            print(f"{name}: {path.name} is stale (different {', '.join(match.differs)})")
            bad += 1
    return 1 if bad else 0


def held_out(names: list[str], n: int) -> int:
    for name in names:
        scene = softservo.find_scene(name)
        path = SHIPPED_DIR / f"{name}.npz"
        reduced = load_reduced(scene, path)
        info = reduced.basis.info
        tension = info.get("max_tension")
        t0 = time.perf_counter()
        err = held_out_errors(Robot(scene), reduced, n, HELD_OUT_SEED, tension)
        e_mm, j_pc = err.effector_error * 1e3, err.j_error * 100
        box = "the box" if tension is None else f"the box within {tension:g} N"
        if info.get("trained_on") == "commands":
            box = "midpoints of the training run's commands"
        print(
            f"{name}: {len(e_mm)} held-out points ({box}; {err.failed} without equilibrium, "
            f"{err.reduced_failed} reduced failed, {time.perf_counter() - t0:.0f} s): effector "
            f"median {np.median(e_mm):.3f} mm, max {e_mm.max():.3f} mm; "
            f"J median {np.median(j_pc):.2f}%, max {j_pc.max():.2f}%",
            flush=True,
        )
    return 0


def build(name: str, options: ReduceOptions, max_mb: float) -> bool:
    scene = softservo.find_scene(name)
    t0 = time.perf_counter()
    basis = reduce_scene(scene, options)
    seconds = time.perf_counter() - t0
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **basis.arrays())
    size_mb = buffer.tell() / 1e6
    what = f"{basis.modes} modes, {basis.elements.size} elements, {seconds:.0f} s"
    failed = int(basis.info.get("samples_failed", 0))
    asked = failed + int(basis.info.get("samples", 0))
    if failed > MAX_FAILED_FRACTION * asked:
        print(f"{name}: {failed} of {asked} samples found no equilibrium ({what}): not written")
        return False
    if size_mb > max_mb:
        print(f"{name}: {size_mb:.2f} MB ({what}) exceeds {max_mb:g} MB: not written")
        return False
    with tempfile.TemporaryDirectory() as tmp:  # the basis as a file, loaded as a run would
        candidate = Path(tmp) / f"{name}.npz"
        candidate.write_bytes(buffer.getvalue())
        reduced = load_reduced(scene, candidate)
        err = held_out_errors(
            Robot(scene), reduced, HELD_OUT_POINTS, HELD_OUT_SEED, options.max_tension
        )
    if err.j_error.size == 0 or err.j_error.max() > MAX_HELD_OUT_J_ERROR:
        worst = f"{err.j_error.max() * 100:.1f}%" if err.j_error.size else "no point solved"
        print(
            f"{name}: J at {HELD_OUT_POINTS} held-out commands up to {worst} from the full "
            f"model's (more than {MAX_HELD_OUT_J_ERROR * 100:g}%; {what}): not written"
        )
        return False
    path = SHIPPED_DIR / f"{name}.npz"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(buffer.getvalue())
    print(f"{name}: {path} {size_mb:.2f} MB ({what}); reinstall to ship it", flush=True)
    return True


def robot_options(name: str, samples: int | None) -> ReduceOptions:
    """The options of robot `name`'s basis (`samples`, when given, overrides its count)."""
    settings = {"samples": DEFAULT_SAMPLES, **SHIPPED_OPTIONS.get(name, {})}
    if samples is not None:
        settings["samples"] = samples
    if name in SHIPPED_TRAINING_RUNS:
        return ReduceOptions(**settings, train_commands=default_run_commands(name))
    return ReduceOptions(**settings)


def default_run_commands(name: str) -> np.ndarray:
    """The model's commands of built-in `name`'s default closed-loop run (`read_run_commands`)."""
    steps = SHIPPED_TRAINING_RUNS[name]
    with tempfile.TemporaryDirectory() as tmp:
        argv = ["run", name, "--controller", "closed-loop", "--steps", str(steps)]
        status = cli_main([*argv, "--model-order", "full", "--out", tmp, "--no-plots", "--quiet"])
        if status != 0:
            raise SystemExit(f"{name}: its default run failed (status {status})")
        return read_run_commands(tmp, len(softservo.find_scene(name).cables))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help=f"built-in robots ({', '.join(BUILTIN_SCENES)})")
    parser.add_argument("--check", action="store_true", help="compare fingerprints only")
    parser.add_argument(
        "--samples", type=int, help=f"default {DEFAULT_SAMPLES} (or SHIPPED_OPTIONS)"
    )
    parser.add_argument("--max-mb", type=float, default=DEFAULT_MAX_MB)
    parser.add_argument("--held-out", type=int, default=0, metavar="N", help="accuracy only")
    args = parser.parse_args()
    shipped = [n for n in sorted(BUILTIN_SCENES) if (SHIPPED_DIR / f"{n}.npz").is_file()]
    names = args.names or (shipped if args.check or args.held_out else sorted(BUILTIN_SCENES))
    unknown = [name for name in names if name not in BUILTIN_SCENES]
    if unknown:
        parser.error(f"not a built-in robot: {', '.join(unknown)}")
    if args.check:
        return check(names)
    if args.held_out:
        return held_out(names, args.held_out)
    written = [build(name, robot_options(name, args.samples), args.max_mb) for name in names]
    return 0 if all(written) else 1


if __name__ == "__main__":
    sys.exit(main())
