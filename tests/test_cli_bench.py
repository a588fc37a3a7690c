"""``softservo bench``: the JSON summary of a tiny run, the table, and bad input as one line."""

import contextlib
import io
import json

import numpy as np
import pytest
from rich.console import Console

from softservo.bench import (
    BASELINE_POLICY,
    INCREMENT,
    J_ERROR_BOUND,
    POLICIES,
    RTOL,
    SOFA_REFERENCE_HZ,
)
from softservo.cli import COMMANDS, main
from softservo.cli.bench import print_table

STEPS = 3


@pytest.fixture(scope="module")
def summary():
    """``softservo bench --json`` on the built-in diamond with a tiny step count."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = main(["bench", "--json", "--steps", str(STEPS), "--warmup", "2"])
    assert status == 0
    return json.loads(out.getvalue())


def test_registered():
    assert "bench" in COMMANDS


def test_json_has_the_sizes_and_settings(summary):
    assert summary["scene"] == "diamond"
    assert summary["n_nodes"] > 0 and summary["n_elements"] > 0
    assert summary["steps"] == STEPS and summary["warmup"] == 2
    assert summary["rtol"] == RTOL
    assert summary["baseline_policy"] == BASELINE_POLICY == "every_iteration"
    assert 0 < summary["max_increment_mm"] <= 1e3 * INCREMENT + 1e-9
    assert summary["threads"] == 1
    assert summary["sofa_reference"]["rate_hz"] == SOFA_REFERENCE_HZ
    assert summary["sofa_reference"]["measured"] is False
    assert not [n for n in summary["notes"] if "skipped" in n or "failed" in n]
    machine = summary["machine"]
    for key in ("cpu", "cores", "python", "numpy", "load_average_start", "load_average_end"):
        assert key in machine


def test_every_policy_is_measured_with_sane_values(summary):
    assert list(summary["policies"]) == list(POLICIES)
    for policy, s in summary["policies"].items():
        assert s["policy"] == policy and s["steps"] == STEPS
        assert 0 < s["median_step_ms"] <= s["p90_step_ms"]
        assert s["rate_hz"] == pytest.approx(1e3 / s["median_step_ms"])
        assert s["iterations_per_step"] >= 0 and s["factorizations_per_step"] >= 0
        assert s["residual_max"] <= RTOL
        assert np.isfinite(s["ratio_vs_baseline"]) and s["ratio_vs_baseline"] > 0
    base = summary["policies"][BASELINE_POLICY]
    assert base["ratio_vs_baseline"] == 1.0
    # Plain Newton factorises the fresh tangent at every iteration.
    assert base["factorizations_per_step"] == base["iterations_per_step"] >= 1


def test_j_error_against_a_fresh_tangent(summary):
    policies = summary["policies"]
    # Plain Newton's last factor is one iteration old: J is nearly exact.
    assert policies["every_iteration"]["j_rel_error_max"] < 1e-4
    assert policies["every_step"]["j_rel_error_max"] < J_ERROR_BOUND
    # reuse and background may keep older factors (fresh=False): reported, flagged, not hidden.
    for policy, s in policies.items():
        assert np.isfinite(s["j_rel_error_max"]) and s["j_rel_error_max"] >= 0
        assert s["j_error_within_bound"] == (s["j_rel_error_max"] <= J_ERROR_BOUND)
        flagged = any(policy in n for n in summary["notes"] if n.startswith("J error above"))
        assert flagged == (not s["j_error_within_bound"])


def test_the_controllers_step_keeps_j_exact_and_the_scene_policy_is_named(summary):
    exact = summary["exact_jacobian"]
    assert list(exact) == list(POLICIES)
    for s in exact.values():  # the predictor's rule: Ĵ within the bound whatever the policy
        assert s["j_rel_error_max"] <= J_ERROR_BOUND and s["residual_max"] <= RTOL
    choice = summary["scene_policy"]
    assert choice["policy"] == "reuse" and "set by the scene" in choice["reason"]
    assert choice["fastest_within_bound"] in POLICIES
    assert choice["agrees"] == (choice["fastest_within_bound"] == "reuse")


def test_table_shows_every_policy_and_the_sofa_reference(summary):
    out = io.StringIO()
    print_table(summary, Console(file=out, width=160))
    text = out.getvalue()
    for policy in POLICIES:
        assert policy in text
    assert "SOFA (reference)" in text and "not measured" in text
    assert "exact-Ĵ rule" in text and "diamond gets factor_policy 'reuse'" in text
    assert "set by the scene's [solver] table" in text


def test_the_baseline_is_added_to_a_policy_subset(capsys):
    assert main(["bench", "diamond", "--json", "--steps", "2", "--warmup", "0",
                 "--policies", "reuse"]) == 0  # fmt: skip
    result = json.loads(capsys.readouterr().out)
    assert list(result["policies"]) == [BASELINE_POLICY, "reuse"]


@pytest.mark.parametrize(
    ("argv", "reason"),
    [
        (["--policies", "newton"], "unknown policy 'newton' in --policies"),
        (["--policies", ","], "--policies is empty"),
        (["--steps", "1"], "--steps must be >= 2"),
        (["--warmup", "-1"], "--warmup must be >= 0"),
        (["--threads", "0"], "--threads must be >= 1"),
        (["nowhere"], "unknown scene 'nowhere'"),
        (["--scene", "nowhere.toml"], "nowhere.toml"),
        (["diamond", "--scene", "other"], "two scenes given"),
    ],
)
def test_bad_input_is_one_line(capsys, argv, reason):
    status = main(["bench", "--json", *argv])
    captured = capsys.readouterr()
    assert status == 2
    assert captured.out == ""
    assert "Traceback" not in captured.err
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("softservo bench: error: ") and reason in lines[0], captured.err


def test_non_integer_steps_is_an_argparse_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["bench", "--steps", "ten"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "argument --steps" in err.strip().splitlines()[-1]


def test_help(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["bench", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for option in ("--json", "--steps", "--policies", "--threads", "--scene"):
        assert option in out
