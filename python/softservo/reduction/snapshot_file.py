"""The sampled snapshots in one ``.npz`` file: solve the full model once, build many bases.

Sampling is the offline cost (SOFA's 34k Diamond: ~20 s of full solves per sample); the POD,
the compliance check and ECSW from the snapshots take a few minutes. A reduction given a
snapshot file (``softservo reduce`` with one) writes the snapshots there the first time and
reads them back afterwards, so bases with other modes, ECSW tolerances or regions come from
the same solves. The
file holds the arrays of `Snapshots`, what sampled them (samples, seed, corners, faces) and
the fingerprint of the model (`fingerprint`); a file sampled for another model or with other
sampling settings is refused, naming what differs.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from softservo.errors import KeyedError, SettingError
from softservo.reduction.basis_file import npz_path, read_arrays
from softservo.reduction.fingerprint import mismatches, scene_fingerprint
from softservo.reduction.sampling import Snapshots, sample_workspace, workspace_commands
from softservo.robot import Robot
from softservo.scene import Scene
from softservo.toml_check import SceneError

SNAPSHOT_FORMAT = "softservo-snapshots-1"
#: The sampling settings a file must match (`ReduceOptions` fields).
SAMPLING_KEYS = ("samples", "seed", "corners", "faces", "max_tension", "commands_digest")
ARRAYS = ("commands", "displacements", "responses", "effectors", "tensions")


class SnapshotMismatchError(KeyedError, SceneError):
    """A snapshot file sampled for another model or with other settings (names the keys)."""


def save_snapshots(
    path: str | Path,
    snap: Snapshots,
    fingerprint: dict[str, str],
    sampling: dict[str, Any],
    sample_seconds: float,
) -> Path:
    """Write the snapshots (``.npz`` appended if missing); `sampling` maps `SAMPLING_KEYS`."""
    path = npz_path(path)
    meta = {
        "fingerprint": fingerprint,
        "sampling": {k: sampling.get(k) for k in SAMPLING_KEYS},
        "failed": int(snap.failed),
        "sample_seconds": float(sample_seconds),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(
        path,
        format=np.array(SNAPSHOT_FORMAT),
        meta=np.array(json.dumps(meta)),
        **{name: getattr(snap, name) for name in ARRAYS},
    )
    return path


def load_snapshots(
    path: str | Path, fingerprint: dict[str, str], sampling: dict[str, Any], scene: str
) -> tuple[Snapshots, float]:
    """Read snapshots sampled for this model with these settings.

    Returns
    -------
    snapshots : Snapshots
    sample_seconds : float
        What sampling them cost when they were written (wall time).

    Raises
    ------
    SceneError
        If the file is not a snapshot file, or was sampled for another model (naming the parts
        that differ) or with other sampling settings (naming them).
    """
    path = Path(path)
    arrays = read_arrays(path)
    if str(arrays.get("format", "")) != SNAPSHOT_FORMAT:
        raise SceneError(f"{path}: not a snapshot file ({SNAPSHOT_FORMAT!r} expected)")
    try:
        meta = json.loads(str(arrays["meta"]))
        snap = Snapshots(**{name: arrays[name] for name in ARRAYS}, failed=int(meta["failed"]))
        found_fp, found = meta["fingerprint"], meta["sampling"]
        seconds = float(meta["sample_seconds"])
    except (KeyError, TypeError, ValueError) as err:
        raise SceneError(f"{path}: incomplete snapshot file ({err})") from None
    bad = mismatches(fingerprint, found_fp)
    if bad:
        raise SnapshotMismatchError.naming(
            "snapshots",
            f"{path}: these snapshots were sampled for another model than scene {scene} "
            f"(different {', '.join(bad)}); give another {{snapshots}} file or delete this one",
        )
    differ = [
        f"{k} {found.get(k)!r} (asked {sampling.get(k)!r})"
        for k in SAMPLING_KEYS
        if found.get(k) != sampling.get(k)
    ]
    if differ:
        raise SnapshotMismatchError.naming(
            ("snapshots", "samples", "faces", "seed"),
            f"{path}: these snapshots were sampled with other settings: {', '.join(differ)}; "
            "give the same {samples}, {faces} and {seed} or another {snapshots} file",
        )
    return snap, seconds


def sample_options(
    robot: Robot,
    options: Any,
    seed: int,
    progress: Callable[[int, int], None] | None = None,
) -> Snapshots:
    """Sample the workspace `options` describe (a `ReduceOptions`) with `seed`.

    The box of cable displacements [0, max_displacement]; with ``options.max_tension`` its
    part the cables reach within that tension (`sampling.sample_workspace`). With
    ``options.train_commands``, the zero command and those instead of the box.
    """
    given = getattr(options, "train_commands", None)
    if given is not None:
        given = np.asarray(given, dtype=np.float64)
        if given.shape[1] != robot.n_cables:
            raise SettingError(
                "train_commands",
                f"has {given.shape[1]} values per command, the scene {robot.n_cables} cables",
            )
        points = np.vstack([np.zeros((1, robot.n_cables)), given])
    else:
        points = workspace_commands(
            robot.max_displacement,
            options.samples,
            seed,
            robot.cable_names,
            options.corners,
            options.faces,
        )
    return sample_workspace(robot, points, progress, getattr(options, "max_tension", None))


def sampled_snapshots(
    scene: Scene,
    robot: Robot,
    options: Any,
    path: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[Snapshots, float, bool]:
    """The snapshots `options` asks for: read from `path` if it exists, else sampled now.

    Sampled snapshots are written to `path` when given. `options` is a `ReduceOptions`
    (samples, seed, corners, faces).

    Returns
    -------
    snapshots : Snapshots
    sample_seconds : float
        Wall time of the sampling (now, or when the file was written).
    loaded : bool
        Whether they were read from `path`.

    Raises
    ------
    SceneError
        If `path` holds snapshots of another model or other sampling settings.
    """
    fingerprint = scene_fingerprint(scene, scene.load_mesh())
    sampling = {k: getattr(options, k) for k in SAMPLING_KEYS}
    label = str(scene.path or scene.name)
    if path is not None and npz_path(path).is_file():
        snap, seconds = load_snapshots(npz_path(path), fingerprint, sampling, label)
        return snap, seconds, True
    t0 = time.perf_counter()
    snap = sample_options(robot, options, options.seed, progress)
    seconds = time.perf_counter() - t0
    if path is not None:
        save_snapshots(path, snap, fingerprint, sampling, seconds)
    return snap, seconds, False
