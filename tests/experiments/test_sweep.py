"""The theorem check's estimator, and a sweep on the analytic pair with a known exact bound."""

import math

import numpy as np
import pytest

from softservo.control import AnalyticPlant, AnalyticRobot
from softservo.experiments.sweep import gain_sweep, observed_rate
from softservo.plots import plot_gain_sweep


def test_observed_rate_of_an_oscillating_decay_and_a_delay():
    k = np.arange(60)
    # |complex pole| 0.9 with a period of 6 steps, after 2 steps of dead time
    e = np.abs(np.cos(2 * math.pi * k / 6)) * 0.9**k + 1e-9
    e = np.concatenate([[1.0, 1.0], e])
    assert observed_rate(e, latency=2) == pytest.approx(0.9, abs=0.01)
    assert observed_rate(np.full(30, 0.003)) == pytest.approx(1.0)


def test_sweep_on_the_analytic_pair_finds_the_exact_bound(tmp_path):
    theta = 20.0
    model = AnalyticRobot(softening=1e3)  # linear: the frozen-Jacobian analysis is exact

    def plant_for(latency):
        return AnalyticPlant(AnalyticRobot(softening=1e3, rotation_deg=theta), latency=latency)

    result = gain_sweep(
        model,
        plant_for,
        latencies=(0, 1),
        fractions=(0.5, 0.85, 1.15, 1.3),
        steps=60,
        offset=(0.002, 0.0, 0.0),
    )
    assert result.gamma == pytest.approx(2 * math.sin(math.radians(theta) / 2), rel=1e-9)
    assert result.exact_bounds[0] == pytest.approx(2 * math.cos(math.radians(theta)), rel=1e-4)
    assert result.agreement() == 1.0
    for p in result.points:
        if not p.diverged:
            assert p.observed_rate == pytest.approx(p.predicted_rate, abs=0.03)
    for d, (stable_max, unstable_min) in result.observed_bounds().items():
        assert stable_max < result.exact_bounds[d] < unstable_min
    path = plot_gain_sweep(result, tmp_path / "sweep.png")
    assert path.read_bytes().startswith(b"\x89PNG")
