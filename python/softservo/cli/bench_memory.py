"""Memory of one model, measured in a process of its own (``softservo bench --reduced``).

Resident-set differences inside one process mislead: memory a freed model gave back to the
allocator is reused by the next one (the SOFA 4k model "grew" the benchmark by 0.5 MB after
the built-in one had been freed). So each model is loaded in a fresh child process, this
file run as a script (`child`: ``full|reduced SCENE.toml --mesh MESH [--basis FILE]``,
started by `measure_in_child`):
it imports softservo, reads the scene, resets the kernel's peak counter (VmHWM) and records
its resident set (`rss_bytes`), builds the
model (full: the model, one workspace and its factor; reduced: the basis file, its check
against the scene, the core), ramps to the benchmark circle and takes a few model steps, then
prints one JSON line: the resident set before and after and the peak since the reset, so
``resident_mb`` is what the model holds once running and ``peak_mb`` the most the process
took above its start while building it (the reduced one reads the mesh to check the basis).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from softservo.bench import commands, peak_rss_bytes, ramp_to_circle, rss_bytes, stale_step

#: Model steps the child takes after its ramp (its buffers and caches are then all in use).
STEPS = 5
#: Longest a child may take (s): the 70k-tet full model loads in well under a minute.
TIMEOUT = 900.0
#: Where the kernel keeps this process's peak resident set, and how it is reset (Linux).
STATUS, CLEAR_REFS = Path("/proc/self/status"), Path("/proc/self/clear_refs")


def measure_in_child(
    kind: str, scene: Any, basis_file: Path | None = None, timeout: float = TIMEOUT
) -> dict[str, Any]:
    """Run the child for one model of `scene` (a `softservo.Scene` read from a file).

    Returns
    -------
    dict
        ``resident_mb``, ``peak_mb``, ``rss_start_mb``, ``rss_end_mb``, ``peak_rss_mb``; or
        ``error`` (why it could not be measured: a scene without a file, the child's failure).
    """
    if scene.path is None:
        return {"error": "the scene has no file: memory not measured in a child process"}
    # This file run as a script (-P: its folder not on sys.path), so that the child does not
    # import the CLI package (Dask, plots...): its resident set at the start is softservo's.
    argv = [sys.executable, "-P", __file__, kind, str(scene.path)]
    argv += ["--mesh", str(scene.mesh_file), "--name", scene.name]
    if basis_file is not None:
        argv += ["--basis", str(basis_file)]
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    try:
        done = subprocess.run(
            argv, capture_output=True, text=True, timeout=timeout, env=env, check=False
        )
    except subprocess.TimeoutExpired:
        return {"error": f"the {kind} model's memory child took over {timeout:.0f} s"}
    lines = done.stdout.strip().splitlines()
    if done.returncode != 0 or not lines:
        last = (done.stderr.strip().splitlines() or ["no output"])[-1]
        return {"error": f"the {kind} model's memory child failed: {last}"}
    return json.loads(lines[-1])


def reset_peak() -> bool:
    """Reset the kernel's record of this process's peak resident set (VmHWM); False if not."""
    try:
        CLEAR_REFS.write_text("5")
    except OSError:
        return False
    return peak_since_reset() is not None


def peak_since_reset() -> int | None:
    """The peak resident set of this process (bytes) since `reset_peak` (VmHWM), or None."""
    try:
        for line in STATUS.read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    except (OSError, IndexError, ValueError):
        return None
    return None


def child(argv: list[str] | None = None) -> int:
    """The child process: build one model, step it, print its memory as one JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("kind", choices=("full", "reduced"))
    parser.add_argument("scene", type=Path)
    parser.add_argument("--mesh", type=Path, required=True)
    parser.add_argument("--name", default=None)
    parser.add_argument("--basis", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.kind == "reduced" and args.basis is None:
        parser.error("a reduced model needs --basis FILE.npz")
    import softservo
    from softservo.reduction import load_reduced

    scene = softservo.read_scene(args.scene, name=args.name).with_mesh(args.mesh)
    reset = reset_peak()  # else the peak may be the imports'
    start = rss_bytes()
    robot: Any = softservo.Robot(scene) if args.kind == "full" else load_reduced(scene, args.basis)
    ramp_to_circle(robot)
    step = stale_step(robot)
    for cmd in commands(robot.n_actuators, STEPS):
        step(cmd)
    end = rss_bytes()
    since = peak_since_reset() if reset else None
    peak = since if since is not None else peak_rss_bytes()
    peak = max(peak, end or 0)  # the kernel's counters and statm differ by a few pages
    if start is None or end is None:
        print(json.dumps({"error": "no /proc/self/statm: resident set not measured"}))
        return 0
    print(
        json.dumps(
            {
                "resident_mb": (end - start) / 1e6,
                "peak_mb": (peak - start) / 1e6,
                "rss_start_mb": start / 1e6,
                "rss_end_mb": end / 1e6,
                "peak_rss_mb": peak / 1e6,
                "steps": STEPS,
                "peak_since": "model load" if since is not None else "process start",
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(child())
