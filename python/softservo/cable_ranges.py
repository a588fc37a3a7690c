"""What each cable may do: one range per cable, used by every part that commands cables.

A cable's range is [lower, upper] (m of shortening): the scene's ``[[cable]]
min_displacement`` / ``max_displacement``, narrowed by whatever else limits it (a robot
file's ``[actuators]`` limits, a simulated servo's ``position_min`` / ``position_max``):
the tighter bound wins. The path check, the constrained allocation's bounds, the
simulated robot's servos and the hardware clamp all take it from one `CableRanges`, so a
path that passes the check is one the robot can be commanded along.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: A command this close to a bound (m) counts as at it (a tick is 15 um on the Diamond).
AT_LIMIT_TOLERANCE = 1e-9


@dataclass(frozen=True)
class CableRanges:
    """Per-cable command range [lower, upper] (m), with where each bound comes from.

    Attributes
    ----------
    names : tuple of str
        Cable names, in the scene's order.
    lower, upper : numpy.ndarray
        Lowest and highest command of each cable (m; ``-inf`` / ``inf`` for none).
    lower_from, upper_from : tuple of str
        What set each bound ("scene", "robot file", ...), for messages.

    Examples
    --------
    >>> r = CableRanges(("a", "b"), np.array([-0.02, -0.02]), np.array([0.02, 0.02]))
    >>> r = r.narrowed(lower=0.0, why="robot file")
    >>> r.clamp(np.array([-0.001, 0.03])).tolist(), r.lower_from
    ([0.0, 0.02], ('robot file', 'robot file'))
    >>> r.clamped_names(np.array([-0.001, 0.01]), r.clamp(np.array([-0.001, 0.01])))
    ['a']
    """

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    lower_from: tuple[str, ...] = field(default=())
    upper_from: tuple[str, ...] = field(default=())
    #: Each input's unit: "m" (a cable), "Pa" or "m^3" (a cavity); all "m" when empty.
    units: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        n = len(self.names)
        for name in ("lower", "upper"):
            value = np.broadcast_to(np.asarray(getattr(self, name), dtype=np.float64), (n,))
            if np.isnan(value).any():
                raise ValueError(f"cable range {name} holds NaN")
            object.__setattr__(self, name, value.copy())
        for name in ("lower_from", "upper_from"):
            if len(getattr(self, name)) != n:
                object.__setattr__(self, name, ("scene",) * n)
        if len(self.units) != n:
            object.__setattr__(self, "units", ("m",) * n)
        bad = self.lower > self.upper
        if bad.any():
            i = int(np.argmax(bad))
            kind = "cable" if self.units[i] == "m" else "cavity"
            raise ValueError(
                f"{kind} {self.names[i]!r}: its range is empty: lower "
                f"{self._shown(i, self.lower[i])} ({self.lower_from[i]}) > upper "
                f"{self._shown(i, self.upper[i])} ({self.upper_from[i]})"
            )

    def _shown(self, i: int, value: float) -> str:
        """Input ``i``'s ``value`` with its unit (a cable's in mm)."""
        return f"{value * 1e3:g} mm" if self.units[i] == "m" else f"{value:g} {self.units[i]}"

    @classmethod
    def of_scene(cls, scene: Any) -> CableRanges:
        """The scene's ``[[cable]] min_displacement`` / ``max_displacement``, as commands (m).

        A scene with cavities has their input ranges after the cables' (``[[cavity]]``
        bounds: Pa, or m^3 of volume change).

        They limit the cable itself: a cable with a ``spool_scale`` s moves s times its
        command, so its command range is the cable's divided by s.
        """
        cables = scene.cables
        upper = np.array([float(c.max_displacement) for c in cables], dtype=np.float64)
        lower = np.array(
            [float(getattr(c, "min_displacement", -c.max_displacement)) for c in cables],
            dtype=np.float64,
        )
        # a default of -inf stands for "-max_displacement"
        lower = np.where(np.isneginf(lower), -upper, lower)
        spool = np.array([float(getattr(c, "spool_scale", 1.0)) for c in cables])
        # Cavities are actuators after the cables: their input's range (Pa or m^3) follows.
        cavities = tuple(getattr(scene, "cavities", ()))
        names = tuple(c.name for c in cables) + tuple(c.name for c in cavities)
        lower = np.concatenate([lower / spool, [float(c.min_input) for c in cavities]])
        upper = np.concatenate([upper / spool, [float(c.max_input) for c in cavities]])
        units = ("m",) * len(cables) + tuple(
            "Pa" if c.control == "pressure" else "m^3" for c in cavities
        )
        return cls(names, lower, upper, units=units)

    @property
    def n(self) -> int:
        """Number of cables."""
        return len(self.names)

    def narrowed(
        self, lower: Any = None, upper: Any = None, why: str = "", other: CableRanges | None = None
    ) -> CableRanges:
        """The tighter of these ranges and ``lower`` / ``upper`` (or ``other``'s bounds).

        Parameters
        ----------
        lower, upper : float or array_like, optional
            Further bounds (m), scalar or per cable; None: no further bound.
        why : str
            What sets them (kept where they win, for messages).
        other : CableRanges, optional
            Take ``lower``, ``upper`` and their sources from this one instead.
        """
        lo, hi = self.lower.copy(), self.upper.copy()
        lo_from, hi_from = list(self.lower_from), list(self.upper_from)
        pairs: tuple[tuple[np.ndarray | None, tuple[str, ...]], ...]
        if other is not None:
            pairs = ((other.lower, other.lower_from), (other.upper, other.upper_from))
        else:
            pairs = (
                (None if lower is None else self._broadcast(lower), (why,) * self.n),
                (None if upper is None else self._broadcast(upper), (why,) * self.n),
            )
        (new_lo, lo_why), (new_hi, hi_why) = pairs
        for i in range(self.n):
            if new_lo is not None and new_lo[i] > lo[i]:
                lo[i], lo_from[i] = new_lo[i], lo_why[i]
            if new_hi is not None and new_hi[i] < hi[i]:
                hi[i], hi_from[i] = new_hi[i], hi_why[i]
        return CableRanges(self.names, lo, hi, tuple(lo_from), tuple(hi_from), self.units)

    def _broadcast(self, value: Any) -> np.ndarray:
        return np.broadcast_to(np.asarray(value, dtype=np.float64), (self.n,)).copy()

    def clamp(self, command: np.ndarray) -> np.ndarray:
        """``command`` (m) within the ranges."""
        return np.clip(np.asarray(command, dtype=np.float64), self.lower, self.upper)

    def clamped_names(self, wanted: np.ndarray, sent: np.ndarray) -> list[str]:
        """Names of the cables where ``sent`` differs from ``wanted``."""
        diff = np.abs(np.asarray(wanted, float) - np.asarray(sent, float)) > AT_LIMIT_TOLERANCE
        return [name for name, d in zip(self.names, diff, strict=True) if d]

    def outside(self, command: np.ndarray, margin: float = 0.0) -> list[tuple[int, float, str]]:
        """Cables whose ``command`` lies outside [lower + margin, upper - margin].

        Returns (index, command, "lower" or "upper") for each.
        """
        c = np.asarray(command, dtype=np.float64)
        out = []
        for i in range(self.n):
            if c[i] < self.lower[i] + margin - AT_LIMIT_TOLERANCE:
                out.append((i, float(c[i]), "lower"))
            elif c[i] > self.upper[i] - margin + AT_LIMIT_TOLERANCE:
                out.append((i, float(c[i]), "upper"))
        return out

    def describe_bound(self, i: int, side: str) -> str:
        """E.g. ``"lower limit 0 mm (robot file)"``."""
        value = self.lower[i] if side == "lower" else self.upper[i]
        source = self.lower_from[i] if side == "lower" else self.upper_from[i]
        return f"{side} limit {value * 1e3:g} mm ({source})"

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """JSON-ready, in mm: ``{name: {"min_mm", "max_mm", "min_from", "max_from"}}``."""
        return {
            name: {
                "min_mm": float(self.lower[i] * 1e3),
                "max_mm": float(self.upper[i] * 1e3),
                "min_from": self.lower_from[i],
                "max_from": self.upper_from[i],
            }
            for i, name in enumerate(self.names)
        }
