"""What keeps a soft robot from tearing: command limits, the way back to zero, loss timing."""

from __future__ import annotations

import math

import numpy as np


class CommandLimits:
    """Clamps cable commands to [min_displacement, max_displacement] and to ``max_speed``.

    Parameters
    ----------
    max_displacement : numpy.ndarray
        Per cable (m); ``inf`` where the scene gives none.
    max_speed : float or numpy.ndarray
        Largest cable speed (m/s), scalar or per actuator (a pressure cavity's largest
        pressure rate, Pa/s, after the cables').
    period : float
        Control period (s).
    min_displacement : float or numpy.ndarray
        Lowest command (m), scalar or per cable; 0: a cable is never released past where
        it started. (A run passes its `softservo.cable_ranges.CableRanges` bounds.)

    Examples
    --------
    >>> limits = CommandLimits(np.array([0.02, 0.02]), max_speed=0.05, period=0.1)
    >>> limits.clamp(np.array([0.03, -0.01]), np.zeros(2))
    array([0.005, 0.   ])
    """

    def __init__(
        self,
        max_displacement: np.ndarray,
        max_speed: float | np.ndarray,
        period: float,
        min_displacement: float | np.ndarray = 0.0,
    ) -> None:
        self.min_displacement = np.asarray(min_displacement, dtype=np.float64)
        self.max_displacement = np.asarray(max_displacement, dtype=np.float64)
        self.max_speed = (
            float(max_speed) if np.ndim(max_speed) == 0 else np.asarray(max_speed, dtype=float)
        )
        self.period = float(period)

    @property
    def max_step(self) -> float | np.ndarray:
        """Largest change of a cable per period (m; per actuator when the speeds are)."""
        return self.max_speed * self.period

    def clamp(self, command: np.ndarray, previous: np.ndarray) -> np.ndarray:
        """The command within range and within one period's travel of ``previous``."""
        inside = np.clip(
            np.asarray(command, dtype=np.float64), self.min_displacement, self.max_displacement
        )
        step = self.max_step
        return np.clip(inside, previous - step, previous + step)

    def path_to_zero(self, current: np.ndarray) -> list[np.ndarray]:
        """Commands, one per period, that bring every cable from ``current`` to 0 at max speed."""
        current = np.asarray(current, dtype=np.float64)
        return self.path_to(current, np.zeros_like(current))

    def path_to(self, current: np.ndarray, target: np.ndarray) -> list[np.ndarray]:
        """Commands, one per period, from ``current`` to ``target`` at max speed (straight).

        >>> limits = CommandLimits(np.array([0.02]), 0.01, 0.1)  # 1 mm a period
        >>> [round(float(c[0]) * 1e3, 3) for c in limits.path_to(np.zeros(1), np.array([2.5e-3]))]
        [0.833, 1.667, 2.5]
        """
        current = np.asarray(current, dtype=np.float64)
        target = np.asarray(target, dtype=np.float64)
        gap = target - current
        periods = float(np.max(np.abs(gap) / self.max_step)) if gap.size else 0.0
        n = max(1, math.ceil(periods - 1e-9)) if periods > 0 else 1
        return [current + gap * (k + 1) / n for k in range(n - 1)] + [target.copy()]


class LossTimer:
    """How long the markers have been lost (s), from a clock the caller passes in."""

    def __init__(self) -> None:
        self.since: float | None = None

    def update(self, valid: bool, now: float) -> float:
        """Book one reading; return the time lost so far (0 while valid)."""
        if valid:
            self.since = None
            return 0.0
        if self.since is None:
            self.since = now
        return now - self.since
