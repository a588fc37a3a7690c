"""``softservo reduce --regions K``: one reduced basis per region of the command box.

The workspace is sampled once (`sampling`); the samples are split into `K` overlapping regions
(`regions`), and each region gets its own POD basis, compliance check and ECSW element set
from its samples only (`build.build_from_snapshots`), so few modes hold the shapes and the
compliance of the states nearby. The result is a `LocalBasis` (`local_file`); the online
model switches between the regions' bases (`local_robot`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from softservo.reduction.blas_threads import single_blas_thread
from softservo.reduction.build import (
    Progress,
    ReduceOptions,
    build_from_snapshots,
    pod_basis,
    sample_scene,
)
from softservo.reduction.local_file import LocalBasis
from softservo.reduction.regions import region_centres, region_members
from softservo.reduction.sampling import Snapshots
from softservo.robot import Robot
from softservo.scene import Scene

#: Default hysteresis of the online region choice (scaled units: 5% of the cables' ranges).
DEFAULT_HYSTERESIS = 0.05
#: Default training samples per region, as a multiple of samples / regions (overlap).
DEFAULT_OVERLAP = 2.0


@dataclass(frozen=True)
class LocalOptions:
    """How the command box is split into regions."""

    regions: int = 8
    #: Training samples per region (the nearest to its centre, and its own cell's); 0: the
    #: overlap DEFAULT_OVERLAP times samples / regions.
    per_region: int = 0
    hysteresis: float = DEFAULT_HYSTERESIS
    #: Leading modes every region shares: the global POD of all samples (then each region's
    #: own POD of what they leave of its samples).
    shared_modes: int = 0

    def __post_init__(self) -> None:
        if self.regions < 1:
            raise ValueError(f"--regions must be >= 1, got {self.regions}")
        if self.per_region < 0:
            raise ValueError(f"--region-samples must be >= 0, got {self.per_region}")
        if self.shared_modes < 0:
            raise ValueError(f"--shared-modes must be >= 0, got {self.shared_modes}")
        if not self.hysteresis >= 0:
            raise ValueError(f"--hysteresis must be >= 0, got {self.hysteresis}")

    def samples_per_region(self, samples: int) -> int:
        """Training samples per region for `samples` in all."""
        if self.per_region:
            return min(self.per_region, samples)
        return min(samples, math.ceil(DEFAULT_OVERLAP * samples / self.regions))


def subset(snap: Snapshots, rows: np.ndarray) -> Snapshots:
    """The snapshots of the given rows."""
    return Snapshots(
        commands=snap.commands[rows],
        displacements=snap.displacements[rows],
        responses=snap.responses[rows],
        effectors=snap.effectors[rows],
        tensions=snap.tensions[rows],
        failed=0,
    )


def reduce_scene_local(
    scene: Scene,
    options: ReduceOptions | None = None,
    local: LocalOptions | None = None,
    progress: Progress | None = None,
    snapshots: str | Path | None = None,
) -> LocalBasis:
    """Sample a scene once and build one reduced basis per region (see the module docstring).

    `snapshots`: a snapshot file read when it exists (no full solve), else written after the
    sampling (`build.reduce_scene`).

    Raises
    ------
    SceneError
        If the scene cannot be reduced (another law, an unbounded cable), or `snapshots` was
        sampled for another model or with other sampling settings.
    """
    options = options if options is not None else ReduceOptions()
    local = local if local is not None else LocalOptions()
    with single_blas_thread():
        robot, snap, info = sample_scene(scene, options, progress, snapshots)
        out = build_local(scene, robot, snap, options, local, progress, info["sample_seconds"])
        out.info.update(info)
        return out


def build_local(
    scene: Scene,
    robot: Robot,
    snap: Snapshots,
    options: ReduceOptions,
    local: LocalOptions,
    progress: Progress | None = None,
    sample_seconds: float = 0.0,
) -> LocalBasis:
    """The regions' bases from sampled snapshots (the second half of `reduce_scene_local`).

    Raises
    ------
    ValueError
        If there are more regions than distinct samples, or a region's samples hold fewer
        columns than the modes asked.
    """
    t0 = time.perf_counter()
    scale = np.asarray(robot.max_displacement, dtype=np.float64)
    centres = region_centres(snap.commands, scale, local.regions)
    per_region = local.samples_per_region(len(snap.commands))
    members = region_members(snap.commands, centres, scale, per_region)
    shared = pod_basis(snap, local.shared_modes)[0] if local.shared_modes else None
    parts = []
    for k, rows in enumerate(members):
        stage = f"region {k + 1}/{local.regions}"
        part = build_from_snapshots(
            scene,
            robot,
            subset(snap, rows),
            replace(options, samples=len(rows)),
            (lambda s, i, n, stage=stage: progress(f"{stage}: {s}", i, n)) if progress else None,
            leading=shared,
        )
        part.info.update(region=k, failed_samples_all=int(snap.failed))
        parts.append(part)
    info = {
        "samples": len(snap.commands),
        "samples_failed": int(snap.failed),
        "region_samples": [len(m) for m in members],
        "shared_modes": int(local.shared_modes),
        "modes": [p.modes for p in parts],
        "ecsw_elements": [len(p.elements) for p in parts],
        "sample_seconds": float(sample_seconds),
        "build_seconds": float(time.perf_counter() - t0),
        "reduce_seconds": float(sample_seconds + time.perf_counter() - t0),
    }
    return LocalBasis(parts, centres, scale, local.hysteresis, info)
