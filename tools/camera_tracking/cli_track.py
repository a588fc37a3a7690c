"""``softservo-track track``: 3-D marker positions from a calibrated rig's frames."""

from __future__ import annotations

import argparse
import time as _time
from typing import Any

import numpy as np
from rich.table import Table

from .boards import read_grey
from .cli_common import console, emit, name_value, options, parse_points, progress_bar
from .csv_format import PositionsWriter, read_positions
from .detection import DetectorSettings
from .errors import UsageError
from .pipeline import Tracker
from .rig import Rig
from .sources import FrameSetReader, open_source


def _track_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--calibration", required=True, help="rig calibration file (anipose TOML)")
    p.add_argument(
        "--source",
        action="append",
        required=True,
        metavar="NAME=PATH",
        help="frames of camera NAME: folder, video, camera index or URL; repeat",
    )
    p.add_argument("--out", default="positions.csv", help="positions CSV to write")
    p.add_argument("--markers", help="marker count, or comma-separated names (default: any)")
    p.add_argument("--initial", help="starting positions x,y,z;... (m) for the named markers")
    p.add_argument("--threshold", type=float, default=40.0, help="marker grey-level threshold")
    p.add_argument(
        "--mask",
        action="append",
        default=[],
        metavar="NAME=IMAGE",
        help="image whose bright pixels camera NAME ignores; repeat",
    )
    p.add_argument("--tolerance", type=float, default=2.0, help="matching tolerance (px)")
    p.add_argument("--fps", type=float, default=100.0, help="frame rate of image folders")
    p.add_argument("--max-frames", type=int, help="stop after this many frame sets")
    p.add_argument(
        "--publish", metavar="ADDRESS", help="stream frames over ZeroMQ, e.g. tcp://127.0.0.1:5555"
    )
    p.add_argument("--plot", help="PNG of the tracked coordinates over time")


def _markers(text: str | None) -> int | list[str] | None:
    if text is None:
        return None
    if text.strip().isdigit():
        return int(text)
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise UsageError("--markers needs a count or names")
    return names


def _track_run(args: argparse.Namespace) -> int:
    rig = Rig.load(args.calibration)
    masks = {}
    for spec in args.mask:
        name, path = name_value(spec, "--mask")
        with options():
            rig[name]
        masks[name] = read_grey(path) > 0
    sources = {}
    for spec in args.source:
        name, path = name_value(spec, "--source")
        if name not in rig:
            raise UsageError(
                f"--source names unknown camera {name!r} (cameras in {args.calibration}: "
                f"{', '.join(rig.names)})"
            )
        sources[name] = open_source(path, name, args.fps)
    reader = FrameSetReader(sources, rig)
    markers = _markers(args.markers)
    initial = parse_points(args.initial, "--initial") if args.initial else None
    with options():
        tracker = Tracker(
            rig.subset(list(sources)),
            markers,
            initial,
            detector=DetectorSettings(threshold=args.threshold),
            masks=masks,
            match_tolerance_px=args.tolerance,
        )
    publisher = None
    if args.publish:
        from .streaming import MarkerPublisher

        with options():
            publisher = MarkerPublisher(args.publish)
    n_frames, reproj, valid_counts, rows = 0, [], {}, 0
    started = _time.perf_counter()
    try:
        with PositionsWriter(args.out) as out, progress_bar("tracking", reader.length) as advance:
            for index, stamp, images in reader:
                if args.max_frames is not None and index >= args.max_frames:
                    break
                result = tracker.process(images, stamp)
                out.write(result.frame, result.time, result.markers)
                if publisher is not None:
                    publisher.publish(result)
                for m in result.markers:
                    valid_counts.setdefault(m.name, [0, 0])
                    valid_counts[m.name][0] += int(m.valid)
                    valid_counts[m.name][1] += 1
                    if m.valid:
                        reproj.append(m.reproj_px)
                    rows += 1
                n_frames += 1
                advance()
    finally:
        reader.close()
        if publisher is not None:
            publisher.close()
    elapsed = _time.perf_counter() - started
    summary: dict[str, Any] = {
        "frames": n_frames,
        "rows": rows,
        "markers": list(valid_counts),
        "valid_fraction": {k: v[0] / max(v[1], 1) for k, v in valid_counts.items()},
        "mean_reproj_px": float(np.mean(reproj)) if reproj else None,
        "max_reproj_px": float(np.max(reproj)) if reproj else None,
        "loss_events": [
            {"marker": e.marker, "start": e.start, "end": e.end} for e in tracker.loss_events
        ],
        "frames_per_second": n_frames / elapsed if elapsed > 0 else None,
        "out": str(args.out),
    }
    if args.plot:
        from .plots import plot_tracking

        summary["plot"] = str(plot_tracking(read_positions(args.out), args.plot))

    def human() -> None:
        t = Table(title=f"{n_frames} frame sets tracked ({summary['frames_per_second']:.0f} per s)")
        for col in ("marker", "valid", "losses"):
            t.add_column(col, justify="right")
        for name, (ok, total) in valid_counts.items():
            losses = [e for e in tracker.loss_events if e.marker == name]
            t.add_row(name, f"{100 * ok / max(total, 1):.1f} %", str(len(losses)))
        console.print(t)
        for e in tracker.loss_events:
            end = "still lost" if e.end is None else f"{e.end:.3f} s"
            console.print(f"lost {e.marker}: {e.start:.3f} s → {end}")
        console.print(f"written {args.out}")

    emit(args, summary, human)
    return 0


COMMANDS = {
    "track": (
        "detect, match, triangulate and track markers; write positions.csv",
        _track_args,
        _track_run,
    ),
}
