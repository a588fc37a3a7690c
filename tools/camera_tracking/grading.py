"""Grading a calibration the way Motive presents one: a rank per camera and overall.

Motive shows, after wanding, each camera's error and an overall result on the ladder
Exceptional, Excellent, Great, Good, Fair, Poor. We grade the same two quantities a user
can check: each camera's reprojection RMS (px) and the wand-length error (mm, the RMS of
the freely triangulated end-to-end length minus the true length). The thresholds below
are ours (OptiTrack does not publish its own); the overall rank is the worse of the wand
rank and the rank of the worst camera.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:
    from .bundle import WandObservations
    from .rig import Rig


class WandLength(Protocol):
    """What grading needs of a wand (`camera_tracking.wand.Wand`): its end-to-end length."""

    @property
    def length(self) -> float:
        """Distance between the end markers (m)."""
        ...


RANKS = ("Exceptional", "Excellent", "Great", "Good", "Fair", "Poor")
# Upper bounds of each rank but the last.
REPROJECTION_PX = (0.10, 0.20, 0.30, 0.50, 1.00)
WAND_ERROR_MM = (0.10, 0.20, 0.40, 0.80, 1.50)


def rank(value: float, bounds: tuple[float, ...]) -> str:
    """Return the rank of ``value`` on a ladder of upper bounds (NaN is Poor)."""
    if not np.isfinite(value):
        return RANKS[-1]
    for name, bound in zip(RANKS, bounds, strict=False):
        if value <= bound:
            return name
    return RANKS[-1]


def worse(a: str, b: str) -> str:
    """Return the lower of two ranks."""
    return RANKS[max(RANKS.index(a), RANKS.index(b))]


@dataclass(frozen=True)
class CalibrationGrade:
    """Errors and ranks of a wand calibration.

    Attributes
    ----------
    per_camera_rms_px : dict
        Camera → reprojection RMS (px).
    per_camera_rank : dict
        Camera → rank of its reprojection RMS.
    per_camera_world_error_mm : dict
        Camera → its reprojection RMS expressed at the median wand distance (mm).
    rms_px : float
        Reprojection RMS over all observations (px).
    wand_error_mm : float
        RMS of measured minus true wand length (mm).
    wand_mean_error_mm : float
        Mean of measured minus true wand length (mm), the scale bias.
    wand_max_error_mm : float
        Largest absolute wand-length error (mm).
    overall : str
        Overall rank.
    """

    per_camera_rms_px: dict[str, float]
    per_camera_rank: dict[str, str]
    per_camera_world_error_mm: dict[str, float]
    rms_px: float
    wand_error_mm: float
    wand_mean_error_mm: float
    wand_max_error_mm: float
    overall: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "rms_px": self.rms_px,
            "per_camera_rms_px": self.per_camera_rms_px,
            "per_camera_rank": self.per_camera_rank,
            "per_camera_world_error_mm": self.per_camera_world_error_mm,
            "wand_error_mm": self.wand_error_mm,
            "wand_mean_error_mm": self.wand_mean_error_mm,
            "wand_max_error_mm": self.wand_max_error_mm,
            "overall": self.overall,
        }


def grade_calibration(
    rig: Rig,
    obs: WandObservations,
    residuals: np.ndarray,
    wand: WandLength,
    lengths: np.ndarray,
    centers: np.ndarray,
) -> CalibrationGrade:
    """Grade a fitted rig.

    Parameters
    ----------
    rig : Rig
        The fitted rig.
    obs : WandObservations
        The observations kept by the fit.
    residuals : numpy.ndarray
        (n, 2) their reprojection residuals (px).
    wand : Wand
        The wand (true length).
    lengths : numpy.ndarray
        Freely triangulated wand lengths per frame (m).
    centers : numpy.ndarray
        (f, 3) fitted wand centres per frame (m), for the world-error scale.
    """
    err2 = np.sum(np.asarray(residuals) ** 2, axis=1)
    per_cam, ranks, world = {}, {}, {}
    for c, cam in enumerate(rig):
        sel = obs.camera == c
        value = float(np.sqrt(np.mean(err2[sel]))) if sel.any() else float("nan")
        per_cam[cam.name] = value
        ranks[cam.name] = rank(value, REPROJECTION_PX)
        frames = np.unique(obs.frame[sel])
        depth = np.median(np.linalg.norm(centers[frames] - cam.center, axis=1)) if sel.any() else 0
        world[cam.name] = float(value / cam.focal_px * depth * 1e3)
    errors = (np.asarray(lengths) - wand.length) * 1e3
    wand_rms = float(np.sqrt(np.mean(errors**2))) if len(errors) else float("nan")
    overall = rank(wand_rms, WAND_ERROR_MM)
    for r in ranks.values():
        overall = worse(overall, r)
    return CalibrationGrade(
        per_cam,
        ranks,
        world,
        float(np.sqrt(np.mean(err2))) if len(err2) else float("nan"),
        wand_rms,
        float(np.mean(errors)) if len(errors) else float("nan"),
        float(np.max(np.abs(errors))) if len(errors) else float("nan"),
        overall,
    )
