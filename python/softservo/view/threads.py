"""The recording's threads below the control loop's: Linux's ``SCHED_IDLE`` policy.

A paced run's recorder (its Python worker and Rerun's own threads: batcher, encoder, file
writer) shares the loop's cores. Under the default policy a recording thread that is running
when the loop's period starts keeps the core for up to a scheduler slice (milliseconds)
before the woken loop gets it. At ``SCHED_IDLE`` a thread runs only on time the others leave,
and a waking loop thread preempts it at once. Any process may lower its own threads so
(no privilege), and the threads keep all the idle time of the period: the recording is not
slower where the loop leaves room. Elsewhere than Linux this does nothing.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")

_TASKS = Path("/proc/self/task")


def native_threads() -> set[int]:
    """The kernel ids of this process's threads (empty where ``/proc`` has none)."""
    try:
        return {int(name) for name in os.listdir(_TASKS)}
    except OSError:
        return set()


def lower_to_idle(threads: Iterable[int]) -> list[int]:
    """Set ``SCHED_IDLE`` on the given threads of this process; return those that took it."""
    return _set_policy(threads, getattr(os, "SCHED_IDLE", None))


def restore_normal(threads: Iterable[int]) -> list[int]:
    """Put the given threads back to the normal policy (``SCHED_OTHER``).

    At the run's end, before the recording is written out: on a machine busy with other
    work an idle-priority thread would hardly run, and the run waits for it there.
    """
    return _set_policy(threads, getattr(os, "SCHED_OTHER", None))


def _set_policy(threads: Iterable[int], policy: int | None) -> list[int]:
    if policy is None:
        return []
    done = []
    for tid in threads:
        try:
            os.sched_setscheduler(tid, policy, os.sched_param(0))
            done.append(tid)
        except OSError:  # ended meanwhile, or a policy the system refuses
            continue
    return done


def started_at_idle(start: Callable[[], T]) -> tuple[T, list[int]]:
    """Call ``start`` and lower every thread it started to ``SCHED_IDLE``.

    Returns what ``start`` returned and the threads lowered.

    Examples
    --------
    >>> import threading
    >>> stop = threading.Event()
    >>> def start():
    ...     thread = threading.Thread(target=stop.wait)
    ...     thread.start()
    ...     return thread
    >>> thread, lowered = started_at_idle(start)
    >>> len(lowered) == (1 if hasattr(os, "SCHED_IDLE") and native_threads() else 0)
    True
    >>> restore_normal(lowered) == lowered
    True
    >>> stop.set(); thread.join()
    """
    before = native_threads()
    started = start()
    return started, lower_to_idle(native_threads() - before)
