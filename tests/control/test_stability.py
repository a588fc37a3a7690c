import json

import numpy as np
import pytest

from softservo.control import (
    analyse,
    analyse_worst,
    loop_gain_matrix,
    loop_matrix,
    loop_system,
    max_stable_gain,
    mismatch_gamma,
    spectral_radius,
    theorem1_bound,
)
from softservo.plots import plot_stable_region

B = np.array([[1.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, -1.0], [-0.5, -0.5, -0.5, -0.5]])


def rot_z(deg):
    r = np.radians(deg)
    return np.array([[np.cos(r), -np.sin(r), 0.0], [np.sin(r), np.cos(r), 0.0], [0.0, 0.0, 1.0]])


def simulate(m, kp, latency, steps=3000):
    """Iterate e_{k+1} = e_k - kp M e_{k-d} from e_0 = (1, 1, 1); return |e| at the end."""
    hist = [np.ones(m.shape[0])] * (latency + 1)
    for _ in range(steps):
        hist.append(hist[-1] - kp * m @ hist[-1 - latency])
    return float(np.linalg.norm(hist[-1]))


def test_gamma_and_theorem_bound_for_a_rotation():
    # J = R Ĵ: M = R, γ = ‖I − R‖ = 2 sin(θ/2).
    j = rot_z(10.0) @ B
    assert mismatch_gamma(j, B) == pytest.approx(2 * np.sin(np.radians(5.0)), rel=1e-12)
    assert theorem1_bound(0.2) == pytest.approx(2 / 1.2)
    assert theorem1_bound(1.0) is None


def test_exact_bound_for_a_rotation_is_two_cos_theta():
    # Eigenvalues of R are 1, e^{±iθ}; |1 − kp e^{iθ}| < 1 iff kp < 2 cos θ.
    for deg in (0.0, 10.0, 40.0, 70.0):
        m = loop_gain_matrix(rot_z(deg) @ B, B)
        assert max_stable_gain(m, 0) == pytest.approx(2 * np.cos(np.radians(deg)), rel=1e-5)


def test_theorem1_is_sufficient_inside_its_interval():
    for deg in (5.0, 20.0, 45.0):
        r = analyse(rot_z(deg) @ B, B, kp=0.5)
        assert r.theorem_applies
        assert r.kp_max <= r.kp_max_exact + 1e-9
        for kp in np.linspace(0.01, r.kp_max * 0.999, 25):
            assert spectral_radius(loop_gain_matrix(rot_z(deg) @ B, B), kp) < 1.0


def test_loop_stable_inside_and_divergent_where_spectral_radius_exceeds_one():
    m = loop_gain_matrix(rot_z(30.0) @ (1.3 * B), B)
    for latency in (0, 1, 2):
        kp_max = max_stable_gain(m, latency)
        inside, outside = 0.97 * kp_max, 1.03 * kp_max
        assert spectral_radius(m, inside, latency) < 1.0 < spectral_radius(m, outside, latency)
        assert simulate(m, inside, latency) < 1e-2
        assert simulate(m, outside, latency) > 1e2


def test_one_step_of_latency_halves_the_stable_range():
    # Exactly for M = I: z² − z + kp = 0 is stable iff kp < 1 (vs 2); d = 2: kp < (√5 − 1)/2.
    m = np.eye(3)
    assert max_stable_gain(m, 0) == pytest.approx(2.0, rel=1e-5)
    assert max_stable_gain(m, 1) == pytest.approx(1.0, rel=1e-5)
    assert max_stable_gain(m, 2) == pytest.approx((np.sqrt(5) - 1) / 2, rel=1e-5)
    # Roughly for mismatched models.
    for deg, scale in ((10.0, 1.0), (20.0, 0.8), (0.0, 1.25)):
        m = loop_gain_matrix(rot_z(deg) @ (scale * B), B)
        ratio = max_stable_gain(m, 1) / max_stable_gain(m, 0)
        assert 0.4 < ratio < 0.6, (deg, scale, ratio)


def test_python_control_poles_equal_the_loop_eigenvalues():
    m = loop_gain_matrix(rot_z(15.0) @ B, B)
    for latency in (0, 1, 3):
        sys = loop_system(m, 0.6, latency, dt=0.02)
        assert sys.dt == 0.02 and sys.nstates == 3 * (latency + 1)
        poles = np.sort_complex(np.asarray(sys.poles()))
        eig = np.sort_complex(np.linalg.eigvals(loop_matrix(m, 0.6, latency)))
        np.testing.assert_allclose(poles, eig, atol=1e-10)


def test_gamma_at_least_one_is_reported_not_raised():
    # 70° rotation: γ = 2 sin 35° ≈ 1.15, yet kp = 0.5 < 2 cos 70° ≈ 0.68 is stable.
    r = analyse(rot_z(70.0) @ B, B, kp=0.5)
    assert r.gamma > 1.0 and not r.theorem_applies and not r.certified and r.kp_max is None
    assert r.stable and "certifies nothing" in r.message
    doc = json.loads(json.dumps(r.to_dict()))
    assert doc["kp_max"] is None
    assert {"gamma", "kp_max", "spectral_radius", "stable"} <= doc.keys()


def test_report_with_latency_and_recommended_gain():
    r = analyse(B, B, latency=1)  # perfect model, one step of delay
    assert r.gamma == pytest.approx(0.0, abs=1e-12)
    assert r.kp_max_exact == pytest.approx(1.0, rel=1e-5)
    assert r.recommended_kp == pytest.approx(0.5, rel=1e-5)  # the paper's gain
    assert r.kp == r.recommended_kp and r.stable and not r.certified  # theorem ignores delay
    assert r.kp_max_exact_by_latency[0] == pytest.approx(2.0, rel=1e-5)
    assert len(r.poles) == 6


def test_unstable_gain_is_reported():
    r = analyse(B, B, kp=2.5)
    assert not r.stable and r.spectral_radius == pytest.approx(1.5)
    assert "UNSTABLE" in r.message


def test_worst_case_over_configurations():
    pairs = [(rot_z(deg) @ B, B) for deg in (0.0, 10.0, 30.0)]
    r = analyse_worst(pairs, kp=0.5)
    assert r.gamma == pytest.approx(2 * np.sin(np.radians(15.0)))
    assert r.kp_max_exact == pytest.approx(2 * np.cos(np.radians(30.0)), rel=1e-5)
    # the verdict quotes the set's numbers, not one configuration's
    assert f"stable for kp < {r.kp_max_exact:.4g}" in r.message
    assert f"gamma = {r.gamma:.3g}" in r.message


def test_worst_case_with_an_unstable_configuration_is_reported_not_refused():
    flipped = np.diag([1.0, 1.0, -1.0])  # the model gets one direction backwards
    r = analyse_worst([(np.eye(3), np.eye(3)), (flipped, np.eye(3))])
    assert r.kp_max_exact == 0.0 and r.recommended_kp == 0.0
    assert not r.stable and "UNSTABLE" in r.message


def test_singular_loop_gain_has_no_stable_gain():
    assert max_stable_gain(np.diag([1.0, 1.0, 0.0]), 0) == 0.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kp": 0.0}, "kp must be > 0"),
        ({"kp": float("nan")}, "kp must be finite"),
        ({"latency": -1}, "latency must be >= 0"),
    ],
)
def test_bad_input_is_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        analyse(B, B, **kwargs)


def test_shape_mismatch_is_named():
    with pytest.raises(ValueError, match="model_jacobian must have shape"):
        analyse(B, B[:, :3])


def test_plot_writes_a_png(tmp_path):
    out = plot_stable_region(rot_z(20.0) @ B, B, tmp_path / "sub" / "stability.png", kp=0.5)
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
