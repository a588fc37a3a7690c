"""The reduced model's eight-lane (AVX-512) element passes against the four-lane ones, paired.

Two robots on one reduced model in one process, ``state.avx512 = True`` (eight lanes where the
CPU has AVX-512) and ``False`` (four lanes, AVX2), step the benchmark's circle (the step of
``softservo bench --reduced``: a new command solved to rtol 1e-6, then the effector, Waa, Wea
and J) alternately, the order swapped every step so that a change of the machine's speed hits
both alike. Printed per repetition: the median CPU time (``time.thread_time``) and wall time of
each robot's step, the ratio of the medians, the median of the per-step ratios, and the largest
relative differences of the effector and J between the two robots along the circle.

    .venv/bin/python benchmarks/bench_reduced_lanes.py MODEL.npz [--scene TOML] [--steps N]
        [--repeat R] [--warmup W]

On a loaded machine only the ratios mean something (both robots see the same load).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from softservo.bench import RTOL, commands, ramp_to_circle
from softservo.reduction import load_reduced
from softservo.scene import read_scene

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("SOFTSERVO_SHARED", REPO.parent / "shared"))
DEFAULT_SCENE = SHARED / "meshes" / "diamond_sofa.toml"


def step(robot, command: np.ndarray) -> tuple[float, float]:
    """One benchmark step; its CPU and wall time (s)."""
    c0, w0 = time.thread_time(), time.perf_counter()
    robot.set_cable_displacement(command)
    robot.effector_position()
    robot.compliance()
    robot.jacobian()
    return time.thread_time() - c0, time.perf_counter() - w0


def relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("model", type=Path)
    parser.add_argument("--scene", type=Path, default=DEFAULT_SCENE)
    parser.add_argument("--steps", type=int, default=700)
    parser.add_argument("--warmup", type=int, default=50)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    first = load_reduced(read_scene(args.scene), args.model)
    robots = {"8 lanes": first, "4 lanes": first.spawn()}
    robots["8 lanes"].state.avx512 = True
    robots["4 lanes"].state.avx512 = False
    if not robots["8 lanes"].state.avx512:
        raise SystemExit("this CPU has no AVX-512: nothing to compare")
    for robot in robots.values():
        robot.state.rtol = RTOL
        ramp_to_circle(robot)
    cmds = commands(first.n_actuators, args.repeat * (args.steps + args.warmup))
    names = list(robots)
    print(f"model {args.model.name}: {first.modes} modes, {first.n_sampled_elements} elements")
    for rep in range(args.repeat):
        cpu = {n: [] for n in names}
        wall = {n: [] for n in names}
        d_eff = d_j = 0.0
        chunk = cmds[rep * (args.steps + args.warmup) : (rep + 1) * (args.steps + args.warmup)]
        load = os.getloadavg()[0]
        for k, c in enumerate(chunk):
            order = names if k % 2 == 0 else names[::-1]
            for n in order:
                tc, tw = step(robots[n], c)
                if k >= args.warmup:
                    cpu[n].append(tc)
                    wall[n].append(tw)
            a, b = (robots[n] for n in names)
            d_eff = max(d_eff, relative(a.effector_position(), b.effector_position()))
            d_j = max(d_j, relative(a.jacobian(), b.jacobian()))
        c8, c4 = (np.array(cpu[n]) * 1e6 for n in names)
        w8, w4 = (np.array(wall[n]) * 1e6 for n in names)
        print(
            f"rep {rep + 1} (load {load:.2f} -> {os.getloadavg()[0]:.2f}, {len(c8)} steps each): "
            f"cpu median 8 lanes {np.median(c8):.1f} us, 4 lanes {np.median(c4):.1f} us, "
            f"ratio {np.median(c8) / np.median(c4):.3f} (per-step {np.median(c8 / c4):.3f}); "
            f"wall {np.median(w8):.1f} / {np.median(w4):.1f} us, "
            f"ratio {np.median(w8) / np.median(w4):.3f}; "
            f"p10 cpu {np.percentile(c8, 10):.1f} / {np.percentile(c4, 10):.1f} us; "
            f"max rel diff effector {d_eff:.1e}, J {d_j:.1e}"
        )


if __name__ == "__main__":
    main()
