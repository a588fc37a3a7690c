"""`FrameWaitLimit`: the wait for a fresh frame leaves room for the period's work after it."""

from __future__ import annotations

import pytest

from softservo.hardware.frame_wait import MARGIN, REFRESH, WINDOW, FrameWaitLimit

PERIOD = 1 / 240


def test_the_limit_follows_every_period_at_first_then_every_refresh():
    limit = FrameWaitLimit(PERIOD, 0.5 * PERIOD)
    assert limit.seconds == 0.5 * PERIOD  # nothing booked: new_frame_wait
    limit.book(0.9 * PERIOD)  # a slow first period: the next read hardly waits
    assert limit.seconds == pytest.approx(0.05 * PERIOD)  # 95% of the period less the work
    for _ in range(WINDOW):
        limit.book(0.1 * PERIOD)
    assert limit.seconds == 0.5 * PERIOD  # the slow one left the window
    seen = []
    for _ in range(2 * REFRESH):  # now updated every REFRESH periods: seen once, then kept
        limit.book(0.9 * PERIOD)
        seen.append(limit.seconds)
    changed = [k for k in range(1, len(seen)) if seen[k] != seen[k - 1]]
    assert len(changed) <= 2  # at most one update per REFRESH periods
    assert seen.index(seen[-1]) < REFRESH and seen[-1] == pytest.approx(0.05 * PERIOD)


def test_the_limit_follows_the_99th_percentile_and_never_exceeds_new_frame_wait():
    limit = FrameWaitLimit(PERIOD, 0.5 * PERIOD)
    for k in range(WINDOW):  # 1 period in 100 takes 2.5 ms, the others 1 ms
        limit.book(2.5e-3 if k % 100 == 0 else 1e-3)
    assert limit.seconds < (1 - MARGIN) * PERIOD - 1e-3  # the slow ones count
    for _ in range(WINDOW):  # fast work: the limit is new_frame_wait again
        limit.book(1e-4)
    assert limit.seconds == 0.5 * PERIOD


def test_work_longer_than_the_period_leaves_no_wait():
    limit = FrameWaitLimit(PERIOD, 0.5 * PERIOD)
    for _ in range(REFRESH):
        limit.book(3 * PERIOD)
    assert limit.seconds == 0.0


@pytest.mark.parametrize(("period", "wait"), [(0.0, 0.001), (PERIOD, -1.0), (float("nan"), 0.0)])
def test_bad_settings_are_refused(period, wait):
    with pytest.raises(ValueError, match="must be > 0"):
        FrameWaitLimit(period, wait)
