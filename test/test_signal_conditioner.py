"""The strain gauges' streaming low-pass: one sample at a time, equal to scipy.signal.sosfilt over the record."""

import numpy as np
import pytest
import scipy.signal as sig

from trainbridge_ros.model.errors import ConfigError
from trainbridge_ros.model.strain import SignalConditioner, sos_sample


@pytest.mark.parametrize("order", [1, 2, 4])
def test_sample_by_sample_equals_sosfilt_bitwise(order):
    x = np.random.default_rng(7).normal(size=(400, 3)) + np.linspace(0.0, 5.0, 400)[:, None]
    conditioner = SignalConditioner(3, 250.0, 30.0, 0.0, 0, order=order)
    streamed = np.array([conditioner(row) for row in x])
    zi = sig.sosfilt_zi(conditioner.sos)[:, :, None] * x[0][None, None, :]
    whole, _ = sig.sosfilt(conditioner.sos, x, axis=0, zi=zi)
    np.testing.assert_array_equal(streamed, whole)


def test_starts_settled_and_passes_a_constant():
    conditioner = SignalConditioner(2, 250.0, 30.0, 0.0, 0)
    out = [conditioner(np.array([1e-4, -2e-4])) for _ in range(50)]
    np.testing.assert_allclose(out, [[1e-4, -2e-4]] * 50, rtol=1e-12)


def test_sos_sample_filters_in_place():
    sos = sig.butter(2, 0.2, output="sos")
    state = np.zeros((len(sos), 2, 1))
    y = sos_sample(sos, state, np.array([1.0]))
    assert y[0] == pytest.approx(sos[0, 0]) and np.any(state != 0.0)  # the impulse response starts at b0


def test_cutoff_at_nyquist_is_refused():
    with pytest.raises(ConfigError, match="gauges.lowpass_hz"):
        SignalConditioner(1, 250.0, 125.0, 0.0, 0)
