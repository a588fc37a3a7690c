"""How long a period's marker read may wait for a frame from after the last command.

A read waits up to ``[markers] new_frame_wait`` for a fresh frame (docs/hardware.md), but a
frame that comes late must not cost the period its deadline: the wait also ends where the
rest of the period's work (from the read's end to the send's end: model, control, bus), as
the last `WINDOW` periods took it at their `PERCENTILE`, would no longer fit before the next
tick with `MARGIN` of a period to spare. The limit starts at ``new_frame_wait`` and follows
every period booked until `REFRESH` are, then every `REFRESH`. A read cut short takes the
newest frame it has (a period older); the step line logs the limit of every read
(``marker_wait_limit_s``).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

#: Periods of the rest-of-period record the limit is taken from (2 s at 240 Hz).
WINDOW = 480
#: The percentile of that record the limit leaves room for.
PERCENTILE = 99.0
#: Periods booked between two updates of the limit (its percentile costs ~20 µs).
REFRESH = 24
#: The part of a period kept free after the work (the pacer's wake-up, the step log).
MARGIN = 0.05


class FrameWaitLimit:
    """The longest wait of the next read for a fresh frame.

    Parameters
    ----------
    period_s : float
        The control period (s), > 0.
    longest_s : float
        ``new_frame_wait`` (s), >= 0: the limit never exceeds it.

    Examples
    --------
    >>> limit = FrameWaitLimit(period_s=0.004, longest_s=0.002)
    >>> limit.seconds  # nothing booked yet: new_frame_wait
    0.002
    >>> limit.book(0.0029)  # the rest of the period took 2.9 ms
    >>> round(limit.seconds * 1e3, 3)  # 4 ms x 0.95 - 2.9 ms
    0.9
    """

    def __init__(self, period_s: float, longest_s: float) -> None:
        if not period_s > 0 or not longest_s >= 0:
            raise ValueError(f"period {period_s!r} s must be > 0 and wait {longest_s!r} s >= 0")
        self.period_s, self.longest_s = float(period_s), float(longest_s)
        self.seconds = self.longest_s
        self._rest: deque[float] = deque(maxlen=WINDOW)
        self._since_update = 0

    def book(self, rest_s: float) -> None:
        """Book one period's work after its read (s); a new limit every `REFRESH` periods.

        Over the first `REFRESH` periods the limit is updated at each: the run's first
        periods are its slowest (caches cold, the first solves far from the last).
        """
        if not math.isfinite(rest_s):  # a clock that failed: nothing to learn from
            return
        self._rest.append(float(rest_s))
        self._since_update += 1
        if self._since_update >= REFRESH or len(self._rest) < REFRESH:
            self._since_update = 0
            rest = float(np.percentile(np.fromiter(self._rest, float), PERCENTILE))
            room = self.period_s * (1.0 - MARGIN) - rest
            self.seconds = min(self.longest_s, max(0.0, room))
