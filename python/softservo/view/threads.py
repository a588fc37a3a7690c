"""A paced run's recording threads below the control loop's: Linux's ``SCHED_IDLE``.

A paced run's recording shares the loop's cores: its Python thread encodes, Rerun's native
threads compress, batch and write. Under the default policy one of them running when the
loop's period starts keeps the core for up to a scheduler slice (milliseconds), and the
woken loop's work (its model step, which runs without the interpreter's lock) shares the
core with it; at ``SCHED_IDLE`` it runs only on time the others leave, and a waking loop
thread preempts it at once. The cost: the recorder's Python thread holds the interpreter's
lock between its calls, so where another busy process shares its core (a loop pinned beside
a CPU hog) the loop may wait for a starved recorder; on a core of its own (or any free one:
the kernel moves a runnable thread to an idle core) it does not.

Lowering is always allowed, raising back is not: Linux needs ``CAP_SYS_NICE`` or an
``RLIMIT_NICE`` of at least 20 to put a thread back to ``SCHED_OTHER``. Threads are lowered
only where they can be put back for the end of the run (the recording is written out at the
normal priority, so that a busy machine does not starve it); `idle_priority_refused` says
why not otherwise. Elsewhere than Linux nothing is done.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")

_TASKS = Path("/proc/self/task")
#: An RLIMIT_NICE that lets a thread at nice 0 leave SCHED_IDLE (Linux: 20 - rlim_cur <= nice).
_RESTORE_RLIMIT_NICE = 20


def native_threads() -> set[int]:
    """The kernel ids of this process's threads (empty where ``/proc`` has none)."""
    try:
        return {int(name) for name in os.listdir(_TASKS)}
    except OSError:
        return set()


def idle_priority_refused() -> str:
    """Why threads are not lowered here ("" when they are)."""
    if not hasattr(os, "SCHED_IDLE") or not native_threads():
        return "no SCHED_IDLE here (not Linux)"
    if os.geteuid() == 0:
        return ""
    import resource

    soft = resource.getrlimit(resource.RLIMIT_NICE)[0]
    if soft == resource.RLIM_INFINITY or soft >= _RESTORE_RLIMIT_NICE:
        return ""
    return (
        f"RLIMIT_NICE is {soft}: threads lowered to SCHED_IDLE could not be put back for the "
        f"recording's write-out (needs {_RESTORE_RLIMIT_NICE}, or root)"
    )


def lower_to_idle(threads: Iterable[int]) -> list[int]:
    """Set ``SCHED_IDLE`` on the given threads of this process; return those that took it."""
    return _set_policy(threads, getattr(os, "SCHED_IDLE", None))


def restore_normal(threads: Iterable[int]) -> list[int]:
    """Put those of the given threads that still run back to the normal policy."""
    alive = native_threads()
    return _set_policy((t for t in threads if t in alive), getattr(os, "SCHED_OTHER", None))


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

    Returns what ``start`` returned and the threads lowered (none where
    `idle_priority_refused` says why).

    Examples
    --------
    >>> import threading
    >>> stop = threading.Event()
    >>> def start():
    ...     thread = threading.Thread(target=stop.wait)
    ...     thread.start()
    ...     return thread
    >>> thread, lowered = started_at_idle(start)
    >>> lowered == ([thread.native_id] if not idle_priority_refused() else [])
    True
    >>> restore_normal(lowered) == lowered
    True
    >>> stop.set(); thread.join()
    """
    before = native_threads()
    started = start()
    if idle_priority_refused():
        return started, []
    return started, lower_to_idle(native_threads() - before)
