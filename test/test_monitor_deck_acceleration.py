"""The monitor's EN 1990 deck acceleration check, from below: the split's sub-step accelerations, the modal
cut-off, the limit, every status (NaN and missing input are ERROR), the message."""

import numpy as np
import pytest
import test_faults_monitor
from rclpy.serialization import serialize_message
from std_msgs.msg import Header

from trainbridge_ros import api
from trainbridge_ros.model import deck_acceleration as da
from trainbridge_ros.model import en1991, modal
from trainbridge_ros.model.beam import simply_supported_frequency
from trainbridge_ros.model.partition import run_partitioned
from trainbridge_ros.model.system import build_system
from trainbridge_ros.nodes import topics
from trainbridge_ros.nodes.messages import (
    DeckAcceleration,
    ProtocolError,
    deck_acceleration_msg,
    deck_acceleration_of,
)

DT = 1e-4
monitor = test_faults_monitor.monitor  # fixture: the monitor node alone, fed messages directly in this process


def test_the_split_hands_out_the_monolithic_deck_acceleration():
    """The bridge side's sub-step deck accelerations are the integrator's own, as the monolithic solver records
    them: equal to round-off (the structure states agree to round-off, test_partition.py)."""
    sc = api.load("single_span", {"train.n_cars": 1, "train.speed_kmh": 310.0})
    ref = api.run(sc)
    out = run_partitioned(build_system(sc), 40)
    peak = np.abs(ref.deck_acceleration).max()
    assert peak > 100.0  # the span near resonance: a demanding signal
    assert np.abs(out["deck_acceleration"] - ref.deck_acceleration).max() < 1e-9 * peak


@pytest.fixture(scope="module")
def span():
    return api.load("single_span")


@pytest.fixture(scope="module")
def modes(span):
    return modal.deck_modes(span, da.cutoff_hz(span))


def test_cutoff_is_f3_of_the_paper_span(span):
    f1 = simply_supported_frequency(1, 6.57, span["bridge.youngs_modulus_pa"] * span["bridge.second_moment_m4"],
                                    span["bridge.mass_per_length_kg_per_m"])
    # simply supported: f3 = 9 f1 = 94.9 Hz > 1.5 f1 and 30 Hz; the 10-element FE deck is 0.1 % stiffer
    assert da.cutoff_hz(span) == pytest.approx(9 * f1, rel=2e-3)


def check_of(modes, limit=5.0):
    return da.DeckAccelerationCheck(DT, modes, 94.96, limit, "test limit")


def deck_shape(modes, mode: int) -> np.ndarray:
    """Mode `mode` (0-based, retained) at the deck nodes, scaled to a peak of 1."""
    st = modes.structure
    w = modes.phi[st.node_dofs[st.deck_nodes, 0].clip(0), mode] * (st.node_dofs[st.deck_nodes, 0] >= 0)
    return w / np.abs(w).max()


def test_a_retained_mode_passes_whole_and_the_peak_is_located(modes):
    check = check_of(modes)
    t = DT * np.arange(1, 201)
    amplitude = 2.0 * np.sin(2 * np.pi * 42.2 * t)  # mode 2 at its own frequency
    check.add(t[:100], amplitude[:100, None] * deck_shape(modes, 1))
    check.add(t[100:], amplitude[100:, None] * deck_shape(modes, 1))
    s = check.status()
    i = int(np.argmax(np.abs(amplitude)))
    assert s.peak_ms2 == pytest.approx(np.abs(amplitude).max(), rel=1e-9)
    assert s.peak_time_s == pytest.approx(t[i]) and s.samples == 200
    assert s.current_ms2 == pytest.approx(abs(amplitude[-1]), rel=1e-9)
    assert s.peak_x_m in set(modes.structure.deck_x - modes.structure.bridge_start)
    assert (s.level, s.verdict) == (0, "OK")


def test_a_mode_above_the_cutoff_is_left_out(span, modes):
    every = modal.deck_modes(span, np.inf)
    assert every.frequencies_hz[3] > da.cutoff_hz(span)  # mode 4, 169 Hz
    check = check_of(modes)
    check.add(np.array([DT]), 10.0 * deck_shape(every, 3)[None, :])
    # the uniform span's FE modes are near-sines, orthogonal on the equally spaced deck nodes
    assert check.status().peak_ms2 < 0.01 * 10.0


@pytest.mark.parametrize(("limit", "verdict"), [(2.3, "OK"), (2.1, "WARN"), (1.9, "ERROR")])
def test_levels_against_the_limit(modes, limit, verdict):
    check = check_of(modes, limit)
    check.add(np.array([DT]), 2.0 * deck_shape(modes, 0)[None, :])
    s = check.status()
    assert s.verdict == verdict and f"limit {limit:g}" in s.message and s.limit_ms2 == limit


def test_nan_gap_and_silence_are_errors_naming_the_reason(modes):
    assert "no deck acceleration received" in check_of(modes).status().message
    shape = deck_shape(modes, 0)[None, :]
    nan = check_of(modes)
    nan.add(np.array([DT]), shape * np.nan)
    nan.add(np.array([2 * DT]), shape)  # a good sample after it does not make the peak a verdict
    s = nan.status()
    assert s.verdict == "ERROR" and "nan" in s.message and "t = 0.0001 s" in s.message
    gap = check_of(modes)
    gap.add(np.array([DT]), shape)
    gap.add(np.array([3 * DT]), shape)  # the sample at 2 dt is missing
    assert gap.status().verdict == "ERROR" and "lost or repeated" in gap.status().message
    wrong = check_of(modes)
    wrong.add(np.array([DT]), shape[:, :3])
    assert wrong.status().verdict == "ERROR" and "shape" in wrong.status().message


def test_limit_from_the_scenario(span):
    assert da.limit_of(span)[0] is None and "en1991.track_form" in da.limit_of(span)[1]
    hslm = api.load("hslm_20m")
    assert da.limit_of(hslm) == (en1991.ACCEL_LIMIT_BALLASTED_MS2, "EN 1990 A2.4.4.2.1, ballasted track")
    direct = hslm.with_overrides({"en1991.track_form": "direct_fastening"})
    assert da.limit_of(direct)[0] == en1991.ACCEL_LIMIT_DIRECT_FASTENING_MS2
    owner = hslm.with_overrides({da.LIMIT_KEY: 2.0})
    assert da.limit_of(owner) == (2.0, da.LIMIT_KEY)
    with pytest.raises(api.ConfigError, match="en1991.deck_acceleration_limit_ms2"):
        hslm.with_overrides({da.LIMIT_KEY: 0.0})


def test_no_limit_is_an_error_with_the_keys_to_set(span):
    check = da.DeckAccelerationCheck.of_scenario(span)
    check.add(np.array([DT]), np.ones((1, 11)))
    assert check.status().verdict == "ERROR" and "neither en1991.track_form" in check.status().message


def test_deck_acceleration_message_round_trip():
    names = ["deck_00_x0.000", "deck_01_x0.657"]
    d = DeckAcceleration(8_000_000, np.array([0.0079, 0.008]), np.array([[1.0, -2.0], [3.5, 4.0]]))
    back = deck_acceleration_of(deck_acceleration_msg(names, d), "bridge/deck_acceleration", 2)
    assert back.ns == d.ns and np.array_equal(back.t, d.t) and np.array_equal(back.acceleration, d.acceleration)
    with pytest.raises(ProtocolError, match="bridge/deck_acceleration.*one field per deck node \\(3\\)"):
        deck_acceleration_of(deck_acceleration_msg(names, d), "bridge/deck_acceleration", 3)
    late = DeckAcceleration(12_000_000, d.t, d.acceleration)
    with pytest.raises(ProtocolError, match="not the stamp"):
        deck_acceleration_of(deck_acceleration_msg(names, late), "bridge/deck_acceleration", 2)


def first_step(monitor, value: float) -> bytes:
    """The bytes of the first coupling step's bridge/deck_acceleration, every sample `value`."""
    k, n = monitor.scenario["coupling.substeps"], monitor.n_deck
    t = DT * np.arange(1, k + 1)
    names = [f"deck_{i:02d}" for i in range(n)]
    return serialize_message(deck_acceleration_msg(names, DeckAcceleration(round(t[-1] * 1e9), t,
                                                                           np.full((k, n), value))))


def en1990(monitor):
    return next(s for s in monitor.updater.array(Header()).status if "EN 1990" in s.name)


def test_monitor_reports_a_nan_deck_acceleration_as_error(monitor):
    before = en1990(monitor)
    assert before.level == b"\x02" and "no deck acceleration received" in before.message
    monitor.on_raw(topics.DECK_ACCELERATION, first_step(monitor, np.nan))
    status = en1990(monitor)
    values = {kv.key: kv.value for kv in status.values}
    assert monitor.failure is None and status.level == b"\x02" and "nan" in status.message
    assert values["track_form"] == "not set" and values["limit_ms2"] == "none" and values["samples"] == "0"


def test_monitor_takes_the_deck_acceleration_into_its_status(monitor):
    monitor.on_raw(topics.DECK_ACCELERATION, first_step(monitor, 0.0))
    status = en1990(monitor)
    values = {kv.key: kv.value for kv in status.values}
    assert values["samples"] == str(monitor.scenario["coupling.substeps"]) and float(values["peak_ms2"]) == 0.0
    assert status.level == b"\x02" and "no limit" in status.message  # single_span sets no track form


def test_monitor_stops_on_a_malformed_deck_acceleration_naming_the_topic(monitor):
    k = monitor.scenario["coupling.substeps"]
    t = DT * np.arange(1, k + 1)
    bad = deck_acceleration_msg(["deck_00", "deck_01"], DeckAcceleration(round(t[-1] * 1e9), t, np.zeros((k, 2))))
    with pytest.raises(ProtocolError, match="bridge/deck_acceleration.*one field per deck node"):
        monitor.on_raw(topics.DECK_ACCELERATION, serialize_message(bad))
    assert monitor.bag.count == 0 and monitor.deck_acceleration.samples == 0
