"""``softservo-track synth``: render a synthetic rig's IR images and their ground truth."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from . import trajectories as traj
from .cli_common import (
    MAX_IMAGE_SIDE,
    MIN_IMAGE_SIDE,
    console,
    emit,
    frame_rate,
    image_size,
    integer,
    number,
    options,
    parse_floats,
    parse_points,
    positive,
    progress_bar,
    staged_folder,
)
from .csv_format import PositionsWriter, read_positions
from .errors import UsageError
from .rig import Rig
from .sources import SyntheticSource
from .synthetic import RenderSettings, StrayReflection, SyntheticRig, ring_rig
from .tracking import MarkerEstimate
from .wand import Wand

TRAJECTORIES = ("static", "circle", "random", "wand", "lframe")


def _synth_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="folder to write (one sub-folder per camera)")
    p.add_argument("--rig", help="calibration file to render for (default: a ring of cameras)")
    p.add_argument("--cameras", type=integer(minimum=1), default=4, help="cameras in the ring")
    p.add_argument("--distance", type=positive, default=0.75, help="camera distance to target (m)")
    p.add_argument("--elevation", type=float, default=30.0, help="camera elevation (degrees)")
    p.add_argument("--target", default="0,0,0.1", help="point the ring looks at (m)")
    p.add_argument(
        "--size",
        type=image_size,
        default=(640, 480),
        help=f"image size WxH (px, {MIN_IMAGE_SIDE} to {MAX_IMAGE_SIDE} a side)",
    )
    p.add_argument("--focal", type=positive, default=800.0, help="focal length (px)")
    p.add_argument("--frames", type=integer(minimum=1), default=100, help="frame sets to render")
    p.add_argument("--fps", type=frame_rate, default=100.0, help="frame rate (time stamps)")
    p.add_argument(
        "--trajectory", choices=TRAJECTORIES, default="circle", help="built-in marker motion"
    )
    p.add_argument("--trajectory-csv", help="marker positions to render (positions.csv format)")
    p.add_argument("--markers", help="marker positions x,y,z;... (m) for static/circle/random")
    p.add_argument("--wand", default="0,0.1,0.25", help="wand marker offsets (m)")
    p.add_argument(
        "--extent", type=float, default=0.1, help="half-size of the cube the wand is waved in (m)"
    )
    p.add_argument(
        "--occlude",
        action="append",
        default=[],
        metavar="CAMERA:MARKER:START-STOP",
        help="hide a marker from a camera in frames START <= f < STOP; repeat",
    )
    p.add_argument(
        "--stray",
        action="append",
        default=[],
        metavar="CAMERA:X,Y[:R[:PEAK[:ELONG[:ANGLE]]]]",
        help="a fixed reflection in a camera; repeat",
    )
    p.add_argument("--marker-radius", type=positive, default=0.003, help="marker radius (m)")
    p.add_argument("--blur", type=number(minimum=0.0), default=0.7, help="optical blur (px)")
    p.add_argument("--no-noise", action="store_true", help="render without noise")
    p.add_argument("--seed", type=int, default=0, help="noise seed")


def parse_occlusion(text: str) -> tuple[str, int, int, int]:
    """``cam_1:0:10-20`` → ("cam_1", 0, 10, 20)."""
    parts = text.rsplit(":", 2)
    try:
        cam, marker, span = parts
        start, stop = (int(v) for v in span.split("-"))
        index = int(marker)
    except ValueError:
        raise UsageError(f"--occlude must look like cam_1:0:10-20, got {text!r}") from None
    if not 0 <= start < stop:
        raise UsageError(f"--occlude {text}: frames START-STOP need 0 <= START < STOP")
    return cam, index, start, stop


def parse_stray(text: str) -> StrayReflection:
    """``cam_0:100,200:4:255:3:30`` → a StrayReflection."""
    parts = text.split(":")
    try:
        x, y = (float(v) for v in parts[1].split(","))
        extra = [float(v) for v in parts[2:]]
    except (ValueError, IndexError):
        raise UsageError(
            f"--stray must look like cam_0:100,200[:R[:PEAK[:ELONG[:ANGLE]]]], got {text!r}"
        ) from None
    names = ("radius_px", "peak", "elongation", "angle_deg")
    return StrayReflection(parts[0], (x, y), **dict(zip(names, extra, strict=False)))


def _trajectory(args: argparse.Namespace) -> np.ndarray:
    if args.trajectory_csv:
        table = read_positions(args.trajectory_csv)
        arrays = [table.trajectory(m) for m in table.markers]
        if len({len(a) for a in arrays}) != 1:
            raise UsageError(f"{args.trajectory_csv}: markers have different frame counts")
        out = np.stack(arrays, axis=1)
        if not np.all(np.isfinite(out)):
            raise UsageError(f"{args.trajectory_csv}: trajectory has empty positions")
        return out
    markers = parse_points(args.markers, "--markers") if args.markers else traj.DEFAULT_MARKERS
    n = args.frames
    if args.trajectory == "static":
        return traj.static(markers, n)
    if args.trajectory == "circle":
        return traj.circle(markers, n)
    if args.trajectory == "random":
        return traj.random_walk(markers, n, seed=args.seed)
    if args.trajectory == "wand":
        target = parse_points(args.target, "--target")[0]
        with options():
            wand = Wand(parse_floats(args.wand, "--wand"))
        return traj.waved_wand(n, wand, center=target, extent=args.extent, seed=args.seed)
    return traj.lframe(n, markers if args.markers else traj.DEFAULT_LFRAME)


def _synth_run(args: argparse.Namespace) -> int:
    with options():
        if args.rig:
            rig = Rig.load(args.rig)
        else:
            rig = ring_rig(
                args.cameras,
                distance=args.distance,
                elevation_deg=args.elevation,
                target=parse_points(args.target, "--target")[0],
                image_size=args.size,
                focal_px=args.focal,
            )
        settings = RenderSettings(
            marker_radius=args.marker_radius, psf_sigma_px=args.blur, noise=not args.no_noise
        )
        strays = [parse_stray(s) for s in args.stray]
        synth = SyntheticRig(rig, settings, strays, seed=args.seed)
        trajectory = _trajectory(args)
        source = SyntheticSource(
            synth, trajectory, args.fps, [parse_occlusion(o) for o in args.occlude]
        )
    out = Path(args.out)
    names = [f"m{i}" for i in range(trajectory.shape[1])]
    # Rendered beside --out and moved in whole: a failed render leaves nothing behind.
    with staged_folder(out) as stage:
        for cam in rig:
            (stage / cam.name).mkdir()
        rig.save(stage / "rig.toml")
        _render(source, synth, trajectory, names, stage, out)
    rig_path = out / "rig.toml"
    summary: dict[str, Any] = {
        "out": str(out),
        "rig": str(rig_path),
        "ground_truth": str(out / "ground_truth.csv"),
        "cameras": list(rig.names),
        "frames": source.length,
        "markers": names,
    }
    emit(
        args,
        summary,
        lambda: console.print(
            f"rendered {source.length} frame sets of {len(rig)} cameras to {out} "
            f"(rig {rig_path.name}, ground_truth.csv)"
        ),
    )
    return 0


def _render(
    source: SyntheticSource,
    synth: SyntheticRig,
    trajectory: np.ndarray,
    names: list[str],
    out: Path,
    shown: Path,
) -> None:
    """Write every frame set's images and the ground truth into ``out`` (named ``shown``)."""
    with (
        PositionsWriter(out / "ground_truth.csv") as truth,
        progress_bar("rendering", source.length) as advance,
    ):
        for f, stamp, images in source:
            for name, image in images.items():
                path = out / name / f"frame_{f:06d}.png"
                if not cv2.imwrite(str(path), image):
                    raise OSError(f"{shown / name / path.name}: cannot write image")
            seen = synth.visibility(trajectory[f], source.hidden(f)).sum(axis=0)
            truth.write(
                f,
                stamp,
                [
                    MarkerEstimate(n, p, int(v), 0.0, True, stamp)
                    for n, p, v in zip(names, trajectory[f], seen, strict=False)
                ],
            )
            advance()


COMMANDS = {
    "synth": (
        "render IR marker images of a synthetic rig, with ground truth",
        _synth_args,
        _synth_run,
    ),
}
