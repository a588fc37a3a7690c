"""softservo-track: nonsense values refused naming the option, names shared with synth,
the 3-D error against the ground truth, and no partial output after a failure."""

from __future__ import annotations

import json
import re

import cv2
import numpy as np
import pytest

from camera_tracking import Rig
from camera_tracking.cli import main

from .test_cli import assert_one_line_error, sources


@pytest.fixture(scope="module")
def small_synth(tmp_path_factory):
    """6 frame sets of the default 3 markers, 4 cameras of 320x240 px."""
    out = tmp_path_factory.mktemp("small") / "synth"
    argv = ["synth", "--out", str(out), "--frames", "6", "--size", "320x240", "--focal", "400"]
    assert main(argv) == 0
    return out


def refused_by_argparse(capsys, argv, option, reason):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert f"argument {option}: {reason}" in last, err


@pytest.mark.parametrize(
    ("command", "option", "value", "reason"),
    [
        ("track", "--fps", "0", "must be > 0, got 0"),
        ("track", "--fps", "nan", "must be a finite number, got nan"),
        ("track", "--fps", "-30", "must be > 0, got -30"),
        ("track", "--threshold", "300", "must be < 255, got 300"),
        ("track", "--max-frames", "0", "must be >= 1, got 0"),
        ("synth", "--fps", "0", "must be > 0, got 0"),
        ("synth", "--size", "0x0", "each side must be 16 to 4096 px, got 0x0"),
        ("synth", "--size", "100000x100000", "each side must be 16 to 4096 px"),
        ("synth", "--frames", "-5", "must be >= 1, got -5"),
    ],
)
def test_nonsense_values_name_their_option(capsys, tmp_path, command, option, value, reason):
    out = tmp_path / "out"
    if command == "track":
        argv = ["track", "--calibration", "rig.toml", "--source", "a=b", "--out", str(out)]
    else:
        argv = ["synth", "--out", str(out)]
    refused_by_argparse(capsys, [*argv, option, value], option, reason)
    assert not out.exists()


def track_args(folder, *extra):
    names = Rig.load(folder / "rig.toml").names
    return ["track", "--calibration", folder / "rig.toml", *sources(folder, names), *extra]


def test_negative_marker_count(run_cli, small_synth, tmp_path):
    out = tmp_path / "p.csv"
    assert_one_line_error(
        run_cli(*track_args(small_synth, "--markers", "-2", "--out", out)),
        "--markers must be a count >= 1",
    )
    assert not out.exists()


def test_reversed_occlusion_range(run_cli, tmp_path):
    out = tmp_path / "synth"
    assert_one_line_error(
        run_cli("synth", "--out", out, "--occlude", "cam_0:0:20-10"),
        "--occlude cam_0:0:20-10",
        "0 <= START < STOP",
    )
    assert not out.exists()


def test_one_camera_cannot_triangulate(run_cli, small_synth, tmp_path):
    assert_one_line_error(
        run_cli(
            "track",
            "--calibration",
            small_synth / "rig.toml",
            "--source",
            f"cam_0={small_synth / 'cam_0'}",
            "--out",
            tmp_path / "p.csv",
        ),
        "--source: triangulation needs at least two cameras, got cam_0",
    )


def test_images_of_another_size_than_calibrated(run_cli, small_synth, tmp_path):
    rig = Rig.load(small_synth / "rig.toml")
    big = tmp_path / "vga.toml"
    text = (small_synth / "rig.toml").read_text()
    big.write_text(re.sub(r"size = \[\s*320,\s*240,?\s*\]", "size = [640, 480]", text))
    assert Rig.load(big)["cam_0"].size == (640, 480), "the test could not rewrite the size"
    out = tmp_path / "p.csv"
    result = run_cli("track", "--calibration", big, *sources(small_synth, rig.names), "--out", out)
    assert_one_line_error(result, "camera cam_0: images are 320x240 px", "at 640x480 px")
    assert not out.exists() and not list(tmp_path.glob(".p.csv*"))


def test_track_keeps_synth_names_and_reports_the_error_against_the_truth(
    run_cli, small_synth, tmp_path
):
    truth = small_synth / "ground_truth.csv"
    status, stdout, stderr = run_cli(
        *track_args(small_synth, "--truth", truth, "--out", tmp_path / "p.csv", "--json")
    )
    assert status == 0, stderr
    summary = json.loads(stdout)
    assert summary["markers"] == ["m0", "m1", "m2"]
    for name in ("m0", "m1", "m2"):
        error = summary["error_mm"][name]
        assert error["frames"] == 6 and error["max"] < 0.5, (name, error)
    # The human report has the 3-D error column too.
    status, stdout, _ = run_cli(
        *track_args(small_synth, "--truth", truth, "--out", tmp_path / "q.csv")
    )
    assert status == 0 and "max 3-D error" in stdout and " mm" in stdout


def test_a_synth_that_fails_midway_leaves_nothing(run_cli, tmp_path, monkeypatch):
    calls = []

    def failing_imwrite(path, image):
        calls.append(path)
        return len(calls) < 6  # the 6th image cannot be written

    monkeypatch.setattr(cv2, "imwrite", failing_imwrite)
    out = tmp_path / "synth"
    status, _, err = run_cli("synth", "--out", out, "--frames", "4")
    assert status == 1 and err.count("\n") == 1 and "Traceback" not in err
    assert (
        err.startswith(f"softservo-track: failed: {out / 'cam_1'}") and "cannot write image" in err
    )
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_initial_positions_without_names_name_the_markers_as_synth_does(
    run_cli, small_synth, tmp_path
):
    from camera_tracking.csv_format import read_positions

    truth = read_positions(small_synth / "ground_truth.csv")
    # In synth's order, which is not the order by x (m2 has a smaller x than m1).
    start = ";".join(",".join(str(v) for v in truth.trajectory(m)[0]) for m in truth.markers)
    out = tmp_path / "p.csv"
    status, _, stderr = run_cli(*track_args(small_synth, "--initial", start, "--out", out))
    assert status == 0, stderr
    got = read_positions(out)
    assert got.markers == ["m0", "m1", "m2"]
    for name in got.markers:
        assert np.nanmax(np.abs(got.trajectory(name) - truth.trajectory(name))) < 5e-4


def test_sigterm_while_tracking_keeps_the_frames_tracked(
    run_cli, small_synth, tmp_path, monkeypatch
):
    import os
    import signal

    from camera_tracking.csv_format import read_positions
    from camera_tracking.pipeline import Tracker

    process = Tracker.process
    frames = []

    def process_then_terminate(self, images, time):
        frames.append(time)
        if len(frames) == 4:
            os.kill(os.getpid(), signal.SIGTERM)  # as `kill` does to a live capture
        return process(self, images, time)

    monkeypatch.setattr(Tracker, "process", process_then_terminate)
    out = tmp_path / "p.csv"
    status, _, err = run_cli(*track_args(small_synth, "--markers", "3", "--out", out))
    assert status == 130 and "interrupted after 3 frame sets" in err
    assert sorted(set(read_positions(out).frame.tolist())) == [0, 1, 2]
    assert [p.name for p in tmp_path.iterdir()] == ["p.csv"]  # no temporary file left


def test_a_marker_count_the_truth_does_not_have(run_cli, small_synth, tmp_path):
    truth = small_synth / "ground_truth.csv"
    assert_one_line_error(
        run_cli(*track_args(small_synth, "--truth", truth, "--markers", "5")),
        "--markers 5, but --truth",
        "has 3 markers (m0, m1, m2)",
    )
