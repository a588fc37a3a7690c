"""``--view`` and ``--view-every``: addresses, a viewer that is not there, rerun-sdk missing."""

from __future__ import annotations

import socket

import numpy as np
import pytest

from softservo.cli import build_parser, main
from softservo.cli.common import CliError
from softservo.cli.view_options import view_options
from softservo.view import SPAWN, ViewError, ViewOptions, rerun_available, viewer_url
from softservo.view.options import paced_mesh_interval

needs_rerun = pytest.mark.skipif(not rerun_available(), reason="rerun-sdk is not installed")


def _closed_port() -> int:
    with socket.socket() as s:  # bound then closed: nothing listens there afterwards
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def parse(*argv):
    return build_parser().parse_args(["run", "diamond", *argv])


@needs_rerun
def test_view_alone_spawns_and_an_address_connects():
    assert view_options(parse()) == ViewOptions()
    assert view_options(parse("--view")).live == SPAWN
    options = view_options(
        parse("--view", "tcp://127.0.0.1:9000", "--view-every", "5"), check=False
    )
    assert options == ViewOptions(live="rerun+http://127.0.0.1:9000/proxy", every=5)


@pytest.mark.parametrize(
    ("address", "url"),
    [
        ("127.0.0.1:9876", "rerun+http://127.0.0.1:9876/proxy"),
        ("tcp://lab-pc:9000", "rerun+http://lab-pc:9000/proxy"),
        ("rerun+http://[::1]:9876/proxy", "rerun+http://[::1]:9876/proxy"),
    ],
)
def test_viewer_addresses(address, url):
    assert viewer_url(address) == url


@pytest.mark.parametrize("address", ["http://host:1", "tcp://host", "host:port", "tcp://:9876"])
def test_bad_addresses_are_named(address):
    with pytest.raises(ViewError, match="viewer address"):
        viewer_url(address)


def test_view_every_must_be_positive(capsys):
    with pytest.raises(SystemExit):
        parse("--view-every", "0")
    assert "--view-every" in capsys.readouterr().err
    with pytest.raises(ValueError, match="interval"):
        ViewOptions(every=0)


@needs_rerun
def test_no_viewer_at_a_loopback_address_fails_before_the_run(tmp_path, capsys):
    port = _closed_port()
    out = tmp_path / "run"
    code = main(
        ["run", "diamond", "--steps", "2", "--out", str(out), "--view", f"tcp://127.0.0.1:{port}"]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert f"no Rerun viewer answers at 127.0.0.1:{port}" in err and "Traceback" not in err
    assert not out.exists()


def test_view_without_rerun_names_the_extra(monkeypatch):
    monkeypatch.setattr("softservo.cli.view_options.rerun_available", lambda: False)
    with pytest.raises(CliError, match=r"softservo\[view\]"):
        view_options(parse("--view"))
    assert view_options(parse()) == ViewOptions()  # without --view the run goes on


def test_a_run_without_rerun_records_nothing_and_says_so(monkeypatch, tmp_path):
    import softservo
    from softservo.view import open_recorder

    monkeypatch.setattr("softservo.view.rerun_available", lambda: False)
    scene = softservo.find_scene("diamond")
    recorder = open_recorder(None, tmp_path, scene, None, None, None, 10)
    recorder.on_start()
    recorder.on_end("completed")
    assert recorder.summary() == {"file": None, "note": recorder.note}
    assert "the 'view' extra" in recorder.note and "pip install 'softservo[view]'" in recorder.note
    assert not list(tmp_path.iterdir())


@needs_rerun
def test_a_run_streams_live_to_a_viewer_at_an_address(tmp_path):
    """A Rerun relay on loopback (no window) stands for a viewer on another machine."""
    import os
    import shutil
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    rerun = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")
    if rerun is None:
        pytest.skip("the rerun command is not installed beside this Python")
    port = _closed_port()
    relay = subprocess.Popen(
        [rerun, "--serve-relay", "--bind", "127.0.0.1", "--port", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "CI": "1"},
        start_new_session=True,  # the command is a Python wrapper: stop its viewer child too
    )
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
                break
            except OSError:
                time.sleep(0.1)
        from softservo.experiments import ExperimentSpec, TrajectorySpec, run_experiment

        from .conftest import COARSE

        options = view_options(parse("--view", f"tcp://127.0.0.1:{port}"))  # checks it answers
        path = TrajectorySpec(lift=0.005, approach_steps=3)
        spec = ExperimentSpec(steps=3, settle_steps=2, trajectory=path, plant_overrides=COARSE)
        run = run_experiment(
            spec, "diamond", tmp_path / "run", progress=False, plots=False, view=options
        )
        recording = run.summary["recording"]
        assert recording["live"] == f"rerun+http://127.0.0.1:{port}/proxy"
        assert recording["error"] is None and (run.folder / "run.rrd").stat().st_size > 10_000
    finally:
        os.killpg(relay.pid, signal.SIGTERM)
        relay.wait(timeout=30)


@needs_rerun
def test_a_viewer_that_cannot_start_costs_the_live_view_not_the_file(tmp_path, monkeypatch):
    import rerun as rr

    import softservo
    from softservo.view import open_recorder

    def no_viewer(self, *args, **kwargs):
        raise RuntimeError("no display to open the viewer on")

    monkeypatch.setattr(rr.RecordingStream, "spawn", no_viewer)

    class Still:
        def position(self, k):
            return np.zeros(3)

    scene = softservo.find_scene("diamond")
    recorder = open_recorder(ViewOptions(live=SPAWN), tmp_path, scene, None, None, Still(), 4)
    recorder.on_start()
    recorder.on_end("completed")
    summary = recorder.summary()
    assert summary["file"] == str(tmp_path / "run.rrd") and (tmp_path / "run.rrd").exists()
    assert "no display" in summary["live_error"] and summary["error"] is None


def test_a_paced_run_records_meshes_at_most_30_times_a_second():
    assert paced_mesh_interval(None) == 1 and paced_mesh_interval(30.0) == 1
    assert paced_mesh_interval(120.0) == 4 and paced_mesh_interval(240.0) == 8
    assert paced_mesh_interval(100.0) == 4  # never more than 30 frames a second
    assert view_options(parse()).every is None  # the runner decides, from the rate
    assert view_options(parse("--view-every", "1")).every == 1
