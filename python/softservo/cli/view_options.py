"""``softservo run``'s options of the 3-D recording and the live view (``--view``)."""

from __future__ import annotations

import argparse

from softservo.cli.common import CliError, positive_int
from softservo.view import SPAWN, ViewError, ViewOptions, rerun_available, viewer_url
from softservo.view.options import check_viewer, missing_view


def add_view_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare ``--view [ADDRESS]`` and ``--view-every N``."""
    parser.add_argument(
        "--view",
        nargs="?",
        const=SPAWN,
        default=None,
        metavar="ADDRESS",
        help="show the run live in the Rerun viewer: spawned here, or the one at ADDRESS "
        "(tcp://HOST:PORT or rerun+http://HOST:PORT/proxy); every run writes run.rrd anyway "
        "(docs/view.md)",
    )
    parser.add_argument(
        "--view-every",
        type=positive_int,
        default=None,
        metavar="N",
        help="log the meshes and cables of the recording every N steps (default: every "
        "step; on a paced run, at most 30 mesh frames a second: every 8th step at 240 Hz)",
    )


def view_options(args: argparse.Namespace, check: bool = True) -> ViewOptions:
    """The `ViewOptions` of the parsed options.

    Raises
    ------
    CliError
        ``--view`` without rerun-sdk installed (naming the extra), a malformed address, or
        (with ``check``) an address where no viewer answers.
    """
    live = getattr(args, "view", None)
    every = getattr(args, "view_every", None)
    if live is None:
        return ViewOptions(every=every)
    if not rerun_available():
        raise CliError(str(missing_view("--view")))
    if live == SPAWN:
        return ViewOptions(live=SPAWN, every=every)
    try:
        url = viewer_url(live)
        if check:
            check_viewer(url)
    except ViewError as exc:
        raise CliError(f"--view: {exc}; or give --view alone to spawn a viewer here") from None
    return ViewOptions(live=url, every=every)
