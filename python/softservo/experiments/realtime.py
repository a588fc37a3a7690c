"""Wall-clock pacing of the servo loop (`ExperimentSpec.realtime_hz`, HZ below).

Step k starts at its tick t_0 + k/HZ (the pacer sleeps until then). Its *compute* is what
a real system must fit in one period: reading the measurement and the controller's step
(model solve, Ĵ, allocation). A *deadline miss* is a step whose compute took longer than
the period. Sending the command advances the simulated robot by one period, which takes
wall-clock time here but not on hardware (the physics runs by itself there); a step whose
whole loop, the simulated robot included, outlasted the period is an *overrun* and makes
later ticks start late.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

#: A paced loop's thread switch interval (s). A recording job still running when a period
#: starts holds the interpreter's lock; at the default 5 ms the loop's bus write and marker
#: read waited that long for it to come back, longer than a 240 Hz period.
PACED_SWITCH_INTERVAL_S = 2e-4


@contextmanager
def short_switch_interval(seconds: float = PACED_SWITCH_INTERVAL_S) -> Iterator[None]:
    """Lower the interpreter's thread switch interval to ``seconds`` for the block.

    >>> before = sys.getswitchinterval()
    >>> with short_switch_interval(1e-4):
    ...     sys.getswitchinterval() <= 1e-4
    True
    >>> sys.getswitchinterval() == before
    True
    """
    before = sys.getswitchinterval()
    sys.setswitchinterval(min(before, float(seconds)))
    try:
        yield
    finally:
        sys.setswitchinterval(before)


class Pacer:
    """Sleeps until each step's tick and counts deadline misses.

    Parameters
    ----------
    hz : float
        Control rate (steps per second), > 0.
    clock, sleep : callables
        Time source and sleep (for tests); ``time.perf_counter`` and ``time.sleep``.
    """

    def __init__(
        self,
        hz: float,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not hz > 0:
            raise ValueError(f"realtime rate must be > 0 Hz, got {hz:g}")
        self.hz = float(hz)
        self.period = 1.0 / self.hz
        self._clock, self._sleep = clock, sleep
        self._t0: float | None = None
        self.k = 0
        self.compute: list[float] = []
        self.loop: list[float] = []
        self.late: list[float] = []

    def wait(self) -> float:
        """Sleep until the next step's tick; return the seconds slept."""
        now = self._clock()
        if self._t0 is None:
            self._t0 = now
        tick = self._t0 + self.k * self.period
        if now < tick:
            self._sleep(tick - now)
            slept = tick - now
        else:
            slept = 0.0
        self.late.append(max(0.0, now - tick))
        return slept

    def finish(self, compute_s: float, loop_s: float) -> bool:
        """Book step k's compute and whole-loop time; True when its compute missed the deadline."""
        self.compute.append(float(compute_s))
        self.loop.append(float(loop_s))
        self.k += 1
        return compute_s > self.period

    def summary(self) -> dict[str, Any]:
        """Deadline misses, overruns, compute-time percentiles (ms) and the rate achieved."""
        compute = np.array(self.compute) * 1e3
        loop = np.array(self.loop) * 1e3
        n = len(compute)
        if n == 0:
            return {"realtime_hz": self.hz, "steps": 0}
        wall = (self._clock() - self._t0) if self._t0 is not None else 0.0
        period_ms = self.period * 1e3

        def pct(values: np.ndarray) -> dict[str, float]:
            p50, p90, p99 = np.percentile(values, [50, 90, 99])
            return {"p50": p50, "p90": p90, "p99": p99, "max": float(values.max())}

        misses = int((compute > period_ms).sum())
        return {
            "realtime_hz": self.hz,
            "period_ms": period_ms,
            "deadline_misses": misses,
            "deadline_miss_fraction": misses / n,
            "loop_overruns": int((loop > period_ms).sum()),
            "compute_ms": {k: float(v) for k, v in pct(compute).items()},
            "loop_ms": {k: float(v) for k, v in pct(loop).items()},
            "max_start_delay_ms": float(max(self.late) * 1e3),
            "wall_time_s": wall,
            "achieved_hz": n / wall if wall > 0 else None,
        }
