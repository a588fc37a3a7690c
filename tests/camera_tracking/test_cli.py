"""The softservo-track command line: end to end on synthetic data, and bad input."""

import json
import subprocess
import sys

import numpy as np
import pytest

from camera_tracking import Rig
from camera_tracking.csv_format import COLUMNS, read_positions


def sources(folder, rig_names):
    return [a for n in rig_names for a in ("--source", f"{n}={folder / n}")]


@pytest.fixture(scope="module")
def synth_run(tmp_path_factory):
    """40 frame sets of 3 markers on a circle, marker m2 hidden from 3 cameras in frames 10-20."""
    from camera_tracking.cli import main

    out = tmp_path_factory.mktemp("synth")
    occl = [a for cam in ("cam_0", "cam_1", "cam_2") for a in ("--occlude", f"{cam}:2:10-20")]
    assert (
        main(
            [
                "synth",
                "--out",
                str(out),
                "--frames",
                "40",
                "--trajectory",
                "circle",
                "--stray",
                "cam_0:60,50:3",
                *occl,
                "--json",
            ]
        )
        == 0
    )
    return out


def test_synth_writes_images_rig_and_ground_truth(synth_run):
    rig = Rig.load(synth_run / "rig.toml")
    assert rig.names == ("cam_0", "cam_1", "cam_2", "cam_3")
    assert len(list((synth_run / "cam_2").glob("*.png"))) == 40
    truth = read_positions(synth_run / "ground_truth.csv")
    assert truth.markers == ["m0", "m1", "m2"]
    views = truth.n_views[truth.marker == "m2"]
    assert views[5] == 4 and views[15] == 1


def test_track_matches_ground_truth_and_reports_loss(synth_run, run_cli, tmp_path):
    truth = read_positions(synth_run / "ground_truth.csv")
    start = ";".join(",".join(str(v) for v in truth.trajectory(m)[0]) for m in truth.markers)
    out = tmp_path / "positions.csv"
    status, stdout, stderr = run_cli(
        "track",
        "--calibration",
        synth_run / "rig.toml",
        *sources(synth_run, Rig.load(synth_run / "rig.toml").names),
        "--markers",
        "m0,m1,m2",
        "--initial",
        start,
        "--out",
        out,
        "--json",
        "--plot",
        tmp_path / "track.png",
        "--publish",
        "tcp://127.0.0.1:*",  # streams while tracking (nobody listens here)
    )
    assert status == 0, stderr
    summary = json.loads(stdout)
    assert summary["frames"] == 40 and summary["markers"] == ["m0", "m1", "m2"]
    assert summary["loss_events"] == [{"marker": "m2", "start": 0.1, "end": 0.2}]
    assert (tmp_path / "track.png").stat().st_size > 10_000
    lines = out.read_text().splitlines()
    assert tuple(lines[0].split(",")) == COLUMNS
    got = read_positions(out)
    for m in truth.markers:
        err = got.trajectory(m) - truth.trajectory(m)
        ok = np.isfinite(err[:, 0])
        assert np.sqrt(np.mean(np.sum(err[ok] ** 2, axis=1))) < 1e-4
    lost = got.marker == "m2"
    assert np.all(np.isnan(got.xyz[lost][10:20])) and np.all(got.n_views[lost][10:20] <= 1)
    assert got.frame[:4].tolist() == [0, 0, 0, 1] and got.time[3] == pytest.approx(0.01)


@pytest.mark.slow
def test_wand_then_lframe_calibration_recovers_the_rig(run_cli, tmp_path):
    wand = tmp_path / "wand"
    lf = tmp_path / "lframe"
    common = ["--frames", "120", "--seed", "4"]
    assert (
        run_cli(
            "synth",
            "--out",
            wand,
            "--trajectory",
            "wand",
            "--wand",
            "0,0.04,0.1",
            "--extent",
            "0.06",
            *common,
        )[0]
        == 0
    )
    assert run_cli("synth", "--out", lf, "--trajectory", "lframe", "--frames", "3")[0] == 0
    truth = Rig.load(wand / "rig.toml")
    out = tmp_path / "rig.toml"
    status, stdout, stderr = run_cli(
        "calibrate-wand",
        "--intrinsics",
        wand / "rig.toml",
        *sources(wand, truth.names),
        "--wand",
        "0,0.04,0.1",
        "--lframe-source",
        f"cam_0={lf / 'cam_0'}",
        "--lframe-source",
        f"cam_1={lf / 'cam_1'}",
        "--lframe-source",
        f"cam_2={lf / 'cam_2'}",
        "--lframe-source",
        f"cam_3={lf / 'cam_3'}",
        "--out",
        out,
        "--json",
        "--plot",
        tmp_path / "wand.png",
    )
    assert status == 0, stderr
    summary = json.loads(stdout)
    assert summary["rms_px"] < 0.15 and summary["wand_error_mm"] < 0.1
    assert summary["lframe_rms_mm"] < 0.2
    assert set(summary["per_camera_rank"]) == set(truth.names)
    rig = Rig.load(out)
    for a, b in zip(truth, rig, strict=True):
        assert np.linalg.norm(a.center - b.center) < 1e-3
    assert rig.metadata["overall"] == summary["overall"]


# ------------------------------------------------------------------------- bad input
def assert_one_line_error(result, *fragments):
    status, _, stderr = result
    assert status == 2, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("softservo-track: error: ")
    assert "Traceback" not in stderr
    for f in fragments:
        assert f in lines[0]


def test_missing_and_unreadable_images(run_cli, tmp_path):
    assert_one_line_error(
        run_cli(
            "calibrate-intrinsics", "--chessboard", "9x6", "--square", "0.025", tmp_path / "no.jpg"
        ),
        "no.jpg",
        "not found",
    )
    bad = tmp_path / "bad.jpg"
    bad.write_bytes(b"\x00garbage")
    assert_one_line_error(
        run_cli("calibrate-intrinsics", "--chessboard", "9x6", "--square", "0.025", bad),
        "bad.jpg",
        "cannot read image",
    )


def test_board_found_in_no_image_lists_those_tried(run_cli, tmp_path, synth_run):
    images = sorted((synth_run / "cam_0").glob("*.png"))[:3]
    assert_one_line_error(
        run_cli(
            "calibrate-intrinsics",
            "--chessboard",
            "9x6",
            "--square",
            "0.025",
            "--out",
            tmp_path / "x.toml",
            *images,
        ),
        "9x6 chessboard found in none of the images tried",
        *(p.name for p in images),
    )


def test_cameras_with_different_frame_counts(run_cli, tmp_path, synth_run):
    short = tmp_path / "short"
    short.mkdir()
    for p in sorted((synth_run / "cam_1").glob("*.png"))[:7]:
        (short / p.name).write_bytes(p.read_bytes())
    assert_one_line_error(
        run_cli(
            "track",
            "--calibration",
            synth_run / "rig.toml",
            "--source",
            f"cam_0={synth_run / 'cam_0'}",
            "--source",
            f"cam_1={short}",
            "--out",
            tmp_path / "p.csv",
        ),
        "different frame counts",
        "cam_0: 40",
        "cam_1: 7",
    )
    assert_one_line_error(
        run_cli(
            "calibrate-rig",
            "--chessboard",
            "9x6",
            "--square",
            "0.025",
            "--camera",
            f"a={synth_run / 'cam_0'}/*.png",
            "--camera",
            f"b={short}/*.png",
            "--out",
            tmp_path / "r.toml",
        ),
        "different frame counts",
        "a: 40",
        "b: 7",
    )


def test_calibration_file_missing_keys(run_cli, tmp_path, synth_run):
    bad = tmp_path / "bad.toml"
    bad.write_text(
        '[cam_0]\nname = "cam_0"\nsize = [640, 480]\n'
        "matrix = [[800.0, 0, 320], [0, 800, 240], [0, 0, 1]]\n"
    )
    assert_one_line_error(
        run_cli("track", "--calibration", bad, "--source", f"cam_0={synth_run / 'cam_0'}"),
        "bad.toml",
        "[cam_0]",
        "'distortions'",
        "'rotation'",
        "'translation'",
    )


def test_source_naming_an_unknown_camera(run_cli, synth_run):
    assert_one_line_error(
        run_cli(
            "track",
            "--calibration",
            synth_run / "rig.toml",
            "--source",
            f"left={synth_run / 'cam_0'}",
        ),
        "unknown camera 'left'",
        "cam_0, cam_1, cam_2, cam_3",
    )


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["calibrate-intrinsics", "--chessboard", "9by6", "--square", "0.02", "x.png"], "9x6"),
        (["calibrate-intrinsics", "--charuco", "5x7", "--square", "0.04", "x.png"], "--marker"),
        (["synth", "--out", "OUT", "--occlude", "cam_0:zero"], "--occlude must look like"),
        (["synth", "--out", "OUT", "--occlude", "cam_9:0:1-2"], "no camera named 'cam_9'"),
        (["synth", "--out", "OUT", "--markers", "1,2"], "x,y,z"),
    ],
)
def test_malformed_arguments(run_cli, tmp_path, args, fragment):
    args = [str(tmp_path / "out") if a == "OUT" else a for a in args]
    assert_one_line_error(run_cli(*args), fragment)


def test_installed_command_prints_no_traceback(tmp_path):
    exe = [sys.executable, "-m", "camera_tracking.cli"]
    proc = subprocess.run(
        [*exe, "track", "--calibration", str(tmp_path / "none.toml"), "--source", "a=b"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "Traceback" not in proc.stderr
    assert "none.toml: calibration file not found" in proc.stderr
    help_text = subprocess.run([*exe, "--help"], capture_output=True, text=True, timeout=60)
    for command in ("calibrate-intrinsics", "calibrate-rig", "calibrate-wand", "track", "synth"):
        assert command in help_text.stdout


def test_a_bug_is_an_internal_error_not_bad_input(run_cli, monkeypatch, tmp_path):
    # A ValueError from inside the tracker (not from building objects from the options) is a
    # bug: exit status 1, "internal error", and the traceback to report.
    from camera_tracking import cli_track

    def broken(path):
        raise ValueError("index out of step")

    monkeypatch.setattr(cli_track.Rig, "load", broken)
    status, _, stderr = run_cli("track", "--calibration", tmp_path / "r.toml", "--source", "a=b")
    assert status == 1
    assert "Traceback" in stderr and "ValueError: index out of step" in stderr
    assert "internal error" in stderr.strip().splitlines()[-1]


def test_bad_option_values_refused_by_the_library_are_bad_input(run_cli, tmp_path):
    # The wand's own check (spacings must differ) speaks for the --wand option.
    result = run_cli("synth", "--out", tmp_path / "o", "--trajectory", "wand", "--wand", "0,1,2")
    assert_one_line_error(result, "wand spacings must differ")
