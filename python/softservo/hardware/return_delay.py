"""The servos' Return Delay Time against the control period.

In a sync read each servo answers in turn, each after its Return Delay Time (control table
address 9, in 2 µs units; ROBOTIS ships X-series servos at 250, 0.5 ms). The loop requests
its read after the goal write and collects it at the next period's start
(`softservo.hardware.dynamixel`), so the answers must all be in within that period: a
factory-set bus of four servos spends 2 ms of a 4.17 ms (240 Hz) period waiting.
"""

from __future__ import annotations

from collections.abc import Mapping

#: Control table address of the Return Delay Time (1 byte, 2 µs units).
ADDR_RETURN_DELAY = 9
#: One unit of the Return Delay Time (s).
RETURN_DELAY_UNIT_S = 2e-6
#: Warn when the servos' delays together exceed this fraction of the period.
RETURN_DELAY_FRACTION = 0.25


def return_delay_warning(delays: Mapping[int, int], period_s: float) -> str | None:
    """A warning when the servos' Return Delay Times take much of the period (None otherwise).

    Parameters
    ----------
    delays : mapping
        Each servo id's Return Delay Time as read (units of 2 µs).
    period_s : float
        The control period (s).

    Examples
    --------
    >>> return_delay_warning({1: 0, 2: 0}, 1 / 240) is None
    True
    >>> print(return_delay_warning({1: 250, 2: 250, 3: 250, 4: 250}, 1 / 240))
    ... # doctest: +ELLIPSIS
    servos 1, 2, 3, 4 wait 500 µs each before they answer (Return Delay Time 250, ...
    """
    total_s = sum(delays.values()) * RETURN_DELAY_UNIT_S
    if total_s <= RETURN_DELAY_FRACTION * period_s:
        return None
    slow = {i: d for i, d in delays.items() if d > 0}
    values = sorted(set(slow.values()))
    each = (
        f"{values[0] * RETURN_DELAY_UNIT_S * 1e6:.0f} µs each"
        if len(values) == 1
        else "up to " + f"{max(values) * RETURN_DELAY_UNIT_S * 1e6:.0f} µs"
    )
    codes = ", ".join(str(v) for v in values)
    return (
        f"servos {', '.join(str(i) for i in slow)} wait {each} before they answer (Return "
        f"Delay Time {codes}, address {ADDR_RETURN_DELAY}): {total_s * 1e3:.2f} ms of each "
        f"sync read in a {period_s * 1e3:.2f} ms period; set it to 0 on each servo (with "
        f"torque off: a write of 0 to address {ADDR_RETURN_DELAY}, or DYNAMIXEL Wizard)"
    )
