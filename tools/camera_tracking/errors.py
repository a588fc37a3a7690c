"""Exceptions of camera_tracking: each message says what was wrong and where."""

from __future__ import annotations


class TrackingError(Exception):
    """Base class of every error camera_tracking raises on bad input.

    The CLI prints the message of these errors on one line and exits non-zero; anything else
    escaping is a bug.
    """


class CalibrationFileError(TrackingError):
    """A calibration (rig) file is missing, unreadable, or has a missing or malformed key."""


class ImageError(TrackingError):
    """An image file is missing or cannot be decoded."""


class BoardNotFoundError(TrackingError):
    """A calibration board was found in none (or too few) of the images."""


class SourceError(TrackingError):
    """A frame source cannot be opened, names an unknown camera, or runs out of step."""


class CalibrationFailedError(TrackingError):
    """A calibration could not be computed from the data given (too few views, degenerate)."""


class UsageError(TrackingError):
    """A command-line option is malformed, out of range or names something that is not there."""
