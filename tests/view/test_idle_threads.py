"""A paced run's recording threads run at ``SCHED_IDLE``, and go back for the write-out."""

from __future__ import annotations

import os
import resource
import threading
import time

import numpy as np
import pytest

from softservo.view import threads as threads_module
from softservo.view.threads import (
    idle_priority_refused,
    lower_to_idle,
    native_threads,
    restore_normal,
    started_at_idle,
)

pytestmark = pytest.mark.skipif(
    not hasattr(os, "SCHED_IDLE") or not native_threads(), reason="Linux scheduling policies"
)


def test_threads_are_lowered_and_put_back_and_a_gone_one_is_skipped():
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)
    thread.start()
    try:
        tid = thread.native_id
        assert tid is not None and lower_to_idle([tid]) == [tid]
        assert os.sched_getscheduler(tid) == os.SCHED_IDLE
        assert os.sched_getscheduler(threading.main_thread().native_id) == os.SCHED_OTHER
        assert restore_normal([tid]) == [tid]
        assert os.sched_getscheduler(tid) == os.SCHED_OTHER
    finally:
        stop.set()
        thread.join()
    for _ in range(100):  # the kernel's thread may outlive the join by a moment
        if tid not in native_threads():
            break
        time.sleep(0.01)
    assert restore_normal([tid]) == []  # it has ended


def test_only_the_threads_started_are_lowered():
    if idle_priority_refused():
        pytest.skip(idle_priority_refused())
    stop = threading.Event()
    others = native_threads()

    def start() -> threading.Thread:
        thread = threading.Thread(target=stop.wait)
        thread.start()
        return thread

    thread, lowered = started_at_idle(start)
    try:
        assert lowered == [thread.native_id]
        assert os.sched_getscheduler(thread.native_id) == os.SCHED_IDLE
        assert all(os.sched_getscheduler(t) == os.SCHED_OTHER for t in others & native_threads())
    finally:
        restore_normal(lowered)
        stop.set()
        thread.join()


def test_without_the_right_to_put_them_back_none_is_lowered(monkeypatch):
    monkeypatch.setattr(threads_module.os, "geteuid", lambda: 1000)
    monkeypatch.setattr(resource, "getrlimit", lambda which: (0, 0))
    assert "RLIMIT_NICE is 0" in idle_priority_refused()
    monkeypatch.setattr(resource, "getrlimit", lambda which: (20, 20))
    assert idle_priority_refused() == ""


def test_a_paced_recorder_lowers_rerun_threads_until_the_run_ends(tmp_path):
    pytest.importorskip("rerun")
    if idle_priority_refused():
        pytest.skip(idle_priority_refused())
    import softservo
    from softservo.view import open_recorder

    class Still:
        def position(self, k):
            return np.zeros(3)

    scene = softservo.find_scene("diamond")
    recorder = open_recorder(None, tmp_path, scene, None, None, Still(), 4, rate_hz=240.0)
    lowered = list(recorder.idle_threads)
    assert lowered and recorder.summary()["threads_at_idle_priority"] == len(lowered)
    assert recorder.worker._thread.native_id in lowered  # the recorder's own thread too
    alive = [tid for tid in lowered if tid in native_threads()]
    assert all(os.sched_getscheduler(tid) == os.SCHED_IDLE for tid in alive)
    recorder.on_start()
    recorder.on_end("completed")
    still = [tid for tid in lowered if tid in native_threads()]
    assert all(os.sched_getscheduler(tid) == os.SCHED_OTHER for tid in still)
    assert (tmp_path / "run.rrd").exists() and recorder.summary()["error"] is None
