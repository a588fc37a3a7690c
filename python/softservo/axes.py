"""Names of effector coordinates: which entries of the effector vector a controller servos.

The effector vector holds x, y, z of each effector point in turn. A coordinate is named by
its axis letter and, for scenes with several effector points, the point's index: ``"y"``
(``"y0"``) is entry 1, ``"z1"`` entry 5.
"""

from __future__ import annotations

import re

_NAME = re.compile(r"^\s*([xyz])(\d*)\s*$")


def parse_axes(value: object, n_dofs: int) -> tuple[int, ...]:
    """Entries of the effector vector named by ``value``.

    Parameters
    ----------
    value : str or list of str
        ``"y"``, ``"x,z"``, ``["x", "y"]``, ``"z1"``; ``"all"`` for every entry.
    n_dofs : int
        Length of the effector vector (3 per effector point).

    Returns
    -------
    tuple of int
        Sorted, without repeats; () for "all".

    Raises
    ------
    ValueError
        Naming the coordinate that is malformed, repeated or beyond the effector points.

    Examples
    --------
    >>> parse_axes("y", 3)
    (1,)
    >>> parse_axes(["x", "z1"], 6)
    (0, 5)
    """
    if isinstance(value, str):
        if value.strip().lower() == "all":
            return ()
        names = [part for part in value.split(",")]
    elif isinstance(value, list | tuple):
        names = list(value)
    else:
        raise ValueError(f"expected coordinate names such as 'y' or ['x', 'z'], got {value!r}")
    if not names:
        raise ValueError("no coordinate named (expected e.g. 'y' or 'x,z')")
    out: list[int] = []
    for name in names:
        match = _NAME.match(name) if isinstance(name, str) else None
        if match is None:
            raise ValueError(
                f"{name!r} is not a coordinate name (x, y, z, or x1, y1, ... for effector 1)"
            )
        axis, point = "xyz".index(match.group(1)), int(match.group(2) or 0)
        index = 3 * point + axis
        if index >= n_dofs:
            raise ValueError(
                f"{name.strip()!r}: the scene has {n_dofs // 3} effector point(s) "
                f"(coordinates up to {axis_name(n_dofs - 1, n_dofs)})"
            )
        if index in out:
            raise ValueError(f"coordinate {name.strip()!r} is named twice")
        out.append(index)
    if len(out) == n_dofs:
        return ()
    return tuple(sorted(out))


def axis_name(index: int, n_dofs: int) -> str:
    """The name of entry ``index`` of an effector vector of length ``n_dofs``.

    >>> axis_name(1, 3), axis_name(5, 6)
    ('y', 'z1')
    """
    letter = "xyz"[index % 3]
    return letter if n_dofs <= 3 else f"{letter}{index // 3}"
