"""Track irregularity: the random profile honours its PSD and seed; the dip has its shape; both excite the run."""

import numpy as np
import pytest
from scipy.integrate import quad

from trainbridge_ros import api
from trainbridge_ros.model.irregularity import cosine_dip, german_psd, random_profile


def test_random_profile_variance_matches_the_psd_band():
    x = np.arange(0.0, 2000.0, 0.05)
    r = random_profile(x, "german_high", seed=3, lam_min=1.0, lam_max=50.0)
    expected, _ = quad(lambda w: german_psd(np.array([w]), "german_high")[0], 2 * np.pi / 50.0, 2 * np.pi / 1.0)
    assert np.var(r) == pytest.approx(expected, rel=0.10)
    assert np.array_equal(r, random_profile(x, "german_high", 3, 1.0, 50.0))  # seeded
    assert not np.allclose(r, random_profile(x, "german_high", 4, 1.0, 50.0))
    low = random_profile(x, "german_low", 3, 1.0, 50.0)
    assert np.var(low) < np.var(r)  # the low-disturbance spectrum is smaller


def test_cosine_dip_shape():
    x = np.linspace(0, 10, 1001)
    d = cosine_dip(x, 4.0, 2.0, 0.003)
    assert d.max() == pytest.approx(0.003) and x[np.argmax(d)] == pytest.approx(5.0)
    assert d[(x < 4.0) | (x > 6.0)].max() == 0.0


def test_dip_on_the_span_raises_the_wheel_loads():
    smooth = api.run(api.load("single_span", {"train.speed_kmh": 120.0})).metrics
    dip = api.run(api.load("single_span", {"train.speed_kmh": 120.0, "irregularity.dip_depth_m": 0.002,
                                           "irregularity.dip_length_m": 1.0,
                                           "irregularity.dip_position_m": 3.0})).metrics
    assert dip["dynamic_factor"] > smooth["dynamic_factor"] + 0.1


def test_random_profile_runs_are_reproducible():
    over = {"train.speed_kmh": 120.0, "irregularity.random": True, "irregularity.seed": 5}
    a = api.run(api.load("single_span", over)).wheel_loads
    b = api.run(api.load("single_span", over)).wheel_loads
    c = api.run(api.load("single_span", {**over, "irregularity.seed": 6})).wheel_loads
    assert np.array_equal(a, b) and not np.allclose(a, c)
