"""Run folders: locked while in use, an earlier run kept aside, the summary before the figures."""

from __future__ import annotations

import json

import pytest

from softservo.experiments import ExperimentSpec, TrajectorySpec, run_experiment
from softservo.experiments.log import RUN_FILE, STEPS_FILE, SUMMARY_FILE
from softservo.experiments.run_folder import LOCK_FILE, RunFolder, RunFolderBusyError

from .conftest import make_standin


def test_a_folder_in_use_is_refused(tmp_path):
    with RunFolder(tmp_path / "run"):
        with pytest.raises(RunFolderBusyError, match=r"another softservo run \(pid \d+\)"):
            RunFolder(tmp_path / "run")
    RunFolder(tmp_path / "run").release()  # free again once released


def test_an_earlier_run_is_moved_to_a_folder_named_after_its_start(tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / RUN_FILE).write_text(json.dumps({"started": "2026-12-16T18:53:01"}))
    (folder / STEPS_FILE).write_text('{"step": 0}\n')
    (folder / SUMMARY_FILE).write_text("{}")
    (folder / "errors.png").write_bytes(b"png")
    (folder / "notes.txt").write_text("mine")
    with RunFolder(folder) as claim:
        kept = claim.keep_earlier_run()
    assert kept == tmp_path / "run-20261216-185301"
    assert sorted(p.name for p in kept.iterdir()) == sorted(
        [RUN_FILE, STEPS_FILE, SUMMARY_FILE, "errors.png"]
    )
    assert sorted(p.name for p in folder.iterdir()) == sorted([LOCK_FILE, "notes.txt"])
    # A second earlier run of the same second gets a numbered name.
    (folder / RUN_FILE).write_text(json.dumps({"started": "2026-12-16T18:53:01"}))
    with RunFolder(folder) as claim:
        assert claim.keep_earlier_run() == tmp_path / "run-20261216-185301-2"


def test_a_folder_without_a_run_is_left_alone_and_an_unused_new_one_removed(tmp_path):
    (tmp_path / "data.png").write_bytes(b"png")
    with RunFolder(tmp_path) as claim:
        assert claim.keep_earlier_run() is None
    assert (tmp_path / "data.png").is_file()
    RunFolder(tmp_path / "new").release()
    assert not (tmp_path / "new").exists()


def test_the_summary_is_on_disk_before_the_figures(scene_path, tmp_path, monkeypatch):
    import softservo.plots

    def ctrl_c_while_plotting(run_log, folder, summary):
        on_disk = json.loads((folder / SUMMARY_FILE).read_text())
        assert on_disk["steps"] == 4 and on_disk["figures"] == []
        raise KeyboardInterrupt

    monkeypatch.setattr(softservo.plots, "write_run_figures", ctrl_c_while_plotting)
    spec = ExperimentSpec(steps=4, trajectory=TrajectorySpec(lift=0.005, approach_steps=2))
    result = run_experiment(
        spec, scene_path, tmp_path, plant=make_standin(scene_path), progress=False
    )
    assert result.interrupted and result.figures == []
    summary = json.loads((tmp_path / SUMMARY_FILE).read_text())
    assert summary["steps"] == 4 and summary["interrupted"] is True
    assert summary["figures_note"] == "interrupted while drawing the figures"


def test_a_stop_signal_while_the_folder_is_claimed_leaves_no_folder(
    scene_path, tmp_path, monkeypatch
):
    """Ctrl-C (or SIGTERM under `StopSignals`) that lands inside the claim of a new folder, after
    its lock file exists: the run stops with KeyboardInterrupt and the folder is gone again (a
    signal raised inside RunFolder's constructor would leave it behind, unreleased)."""
    import os
    import signal

    import softservo.experiments.runner as runner

    class SignalledWhileClaiming(RunFolder):
        def __init__(self, folder):
            super().__init__(folder)
            os.kill(os.getpid(), signal.SIGINT)  # delivered before the constructor returns

    monkeypatch.setattr(runner, "RunFolder", SignalledWhileClaiming)
    out = tmp_path / "run"
    spec = ExperimentSpec(steps=4, trajectory=TrajectorySpec(lift=0.005, approach_steps=2))
    with pytest.raises(KeyboardInterrupt):
        run_experiment(spec, scene_path, out, plant=make_standin(scene_path), progress=False)
    assert not out.exists()
    RunFolder(out).release()  # and free: no lock held
