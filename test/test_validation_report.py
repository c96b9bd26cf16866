"""The validation report cannot drift from the code: its headline numbers are recomputed and compared."""

import json
import pathlib

import numpy as np
import pytest

from trainbridge_ros import api
from trainbridge_ros.model.partition import run_partitioned
from trainbridge_ros.model.system import build_system
from trainbridge_ros.tools.report import count_peaks, dominant_wavelength
from trainbridge_ros.tools.validation_text import render

DOCS = pathlib.Path(__file__).resolve().parents[1] / "docs"
NUMBERS = json.loads((DOCS / "validation" / "numbers.json").read_text())
S = NUMBERS["single_span"]


def test_page_is_the_rendering_of_the_numbers():
    assert (DOCS / "validation.md").read_text() == render(NUMBERS)


def test_bridge_numbers():
    bs = api.bridge_summary(api.load("single_span"))
    assert bs["f1_closed_form_hz"] == pytest.approx(S["f1_closed_form_hz"], rel=1e-9)
    assert bs["f1_fe_hz"] == pytest.approx(S["f1_fe_hz"], rel=1e-9)
    assert bs["critical_speed_eq9_kmh"]["adjacent_bogies"] == pytest.approx(
        S["critical_speed_eq9_kmh"]["adjacent_bogies"], rel=1e-9)


def test_headline_numbers_at_310():
    res = api.run(api.load("single_span", {"train.speed_kmh": 310.0}))
    m = res.metrics
    assert m["static_deflection_m"] == pytest.approx(S["static_model_m"], rel=1e-9)
    assert m["impact_factor"] == pytest.approx(S["impact_factor_at_310"], rel=1e-6)
    assert m["dynamic_factor"] == pytest.approx(S["dynamic_factor_at_310"], rel=1e-6)
    assert m["unloading_rate"] == pytest.approx(S["unloading_at_310"], abs=1e-9)
    lam, f = dominant_wavelength(res, 310 / 3.6)
    assert lam == pytest.approx(S["histories"]["310.0"]["wavelength_m"], rel=1e-9)


def test_sweep_peaks_are_peaks():
    """The reported peak speed beats its sweep neighbours, recomputed now."""
    sc = api.load("single_span")
    for key, speed_key in (("impact_factor", "peak_impact_factor_speed_kmh"),
                           ("dynamic_factor", "peak_dynamic_factor_speed_kmh")):
        v = S[speed_key]
        rows = api.sweep(sc, [v - 2.0, v, v + 2.0], workers=1)
        assert rows[1][key] == pytest.approx(S[f"peak_{key}"], rel=1e-6)
        assert rows[1][key] >= max(rows[0][key], rows[2][key])


def test_two_span_numbers():
    sy = build_system(api.load("two_span"))
    deck = run_partitioned(sy, 40)["deck"]
    assert deck[:, :, 0].max() == pytest.approx(NUMBERS["two_span"]["max_deflection_m"], rel=1e-9)
    x_rel = sy.structure.deck_x - sy.structure.bridge_start
    mids = [int(np.argmin(abs(x_rel - c))) for c in (3.285 / 2, 3.285 * 1.5)]
    assert [count_peaks(deck[:, j, 0]) for j in mids] == NUMBERS["two_span"]["peaks_per_span"]
