"""A paced run's recording threads run at ``SCHED_IDLE`` until the run ends (Linux)."""

from __future__ import annotations

import os
import threading

import pytest

from softservo.view.threads import native_threads, restore_normal, started_at_idle

pytestmark = pytest.mark.skipif(
    not hasattr(os, "SCHED_IDLE") or not native_threads(), reason="Linux scheduling policies"
)


def test_threads_started_are_lowered_and_restored_and_others_left_alone():
    stop = threading.Event()
    others = native_threads()

    def start() -> list[threading.Thread]:
        threads = [threading.Thread(target=stop.wait) for _ in range(2)]
        for thread in threads:
            thread.start()
        return threads

    threads, lowered = started_at_idle(start)
    try:
        assert sorted(lowered) == sorted(t.native_id for t in threads)
        assert all(os.sched_getscheduler(tid) == os.SCHED_IDLE for tid in lowered)
        assert all(os.sched_getscheduler(tid) == os.SCHED_OTHER for tid in others)
        assert restore_normal(lowered) == lowered
        assert all(os.sched_getscheduler(tid) == os.SCHED_OTHER for tid in lowered)
    finally:
        stop.set()
        for thread in threads:
            thread.join()


def test_a_thread_gone_is_skipped():
    thread = threading.Thread(target=lambda: None)
    thread.start()
    thread.join()
    assert thread.native_id is not None
    assert restore_normal([thread.native_id]) == []


def test_a_paced_recorder_lowers_its_threads_until_the_run_ends(tmp_path):
    pytest.importorskip("rerun")
    import numpy as np

    import softservo
    from softservo.view import open_recorder

    class Still:
        def position(self, k):
            return np.zeros(3)

    scene = softservo.find_scene("diamond")
    recorder = open_recorder(None, tmp_path, scene, None, None, Still(), 4, rate_hz=240.0)
    lowered = list(recorder.idle_threads)
    assert len(lowered) >= 2  # Rerun's threads and the recorder's worker
    assert recorder.summary()["threads_at_idle_priority"] == len(lowered)
    alive = [tid for tid in lowered if tid in native_threads()]
    assert all(os.sched_getscheduler(tid) == os.SCHED_IDLE for tid in alive)
    recorder.on_start()
    recorder.on_end("completed")
    still = [tid for tid in lowered if tid in native_threads()]
    assert all(os.sched_getscheduler(tid) == os.SCHED_OTHER for tid in still)
    assert (tmp_path / "run.rrd").exists() and recorder.summary()["error"] is None
