"""compare from raw DAQ exports: the whole loop on the bundled examples, gauge matching, outputs, errors."""

import json
import os
from pathlib import Path

import numpy as np
import pytest
from measured_helpers import passage_strain

from trainbridge_ros import api
from trainbridge_ros.measured.bags import read_strain, write_recording
from trainbridge_ros.measured.comparison import match_channels
from trainbridge_ros.measured.recording import MeasuredDataError, Recording
from trainbridge_ros.measured.simulate import simulate_strain
from trainbridge_ros.tools import compare as compare_tool
from trainbridge_ros.tools import import_strain

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCENARIO = ["--scenario", "two_span", "--set", "train.speed_kmh=150", "--set", "train.n_cars=3",
            "--set", "track.approach_length_m=90.0", "--set", "track.exit_length_m=90.0"]
OVERRIDES = {"train.speed_kmh": 150.0, "train.n_cars": 3, "track.approach_length_m": 90.0,
             "track.exit_length_m": 90.0}


@pytest.fixture(scope="module")
def sim_bag(tmp_path_factory):
    """The examples' scenario simulated once, as a bag (compare --simulated BAG --scenario gives geometry)."""
    out = tmp_path_factory.mktemp("sim") / "sim"
    return write_recording(simulate_strain(api.load("two_span", OVERRIDES)), out, "/bridge/strain")


def imported(tmp_path, name: str) -> Path:
    out = tmp_path / name
    assert import_strain.main([str(EXAMPLES / f"SYNTHETIC_{name}_two_span.{'csv' if name == 'catman' else 'txt'}"),
                               "--meta", str(EXAMPLES / f"SYNTHETIC_{name}_two_span.yaml"), "--out", str(out)]) == 0
    return out


def check_example(report: dict) -> None:
    """Known truth of the bundled raw exports: offsets 1534 / 1948 ue, 6 bogies at 150 km/h, peaks ~97 / ~103 ue."""
    for channel, gauge, offset, peak in (("SG_pier_1", "near_pier_span1", 1534.0, 97.4),
                                         ("SG_pier_2", "near_pier_span2", 1948.0, 103.1)):
        r = report["channels"][channel]
        assert r["status"] == "compared" and r["simulated_channel"] == gauge and r["matched_by"].startswith("position")
        assert r["zeroing"]["offset_microstrain"] == pytest.approx(offset, abs=0.5)
        assert 1e6 * r["peak_measured"] == pytest.approx(peak, rel=0.03)
        assert r["peak_ratio_sim_over_measured"] == pytest.approx(1.0, abs=0.03) and r["correlation"] > 0.99
        assert r["peaks_measured"] == r["peaks_simulated"] == 6 == len(r["passage"]["axle_group_peak_times_s"])
        assert r["speed_estimate"]["speed_kmh"] == pytest.approx(150.0, rel=0.02)
        assert r["speed_estimate"]["axle_group_spacing_m"] == pytest.approx([16.8, 7.91] * 2 + [16.8], rel=0.03)


def test_catman_export_whole_loop_simulating_the_scenario(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert compare_tool.main(["--measured", str(imported(tmp_path, "catman")), *SCENARIO, "--out", str(out)]) == 0
    report = json.loads((out / "compare.json").read_text())
    check_example(report)
    assert report["scenario"]["overrides"] == OVERRIDES and report["versions"]["numpy"] == np.__version__
    assert report["measured_import"]["units"]["SG_pier_1"] == {"unit": "microstrain"}
    assert (out / "compare.png").stat().st_size > 20000
    assert "offset removed 1534" in capsys.readouterr().out


def test_ni_export_against_a_simulated_bag(tmp_path, sim_bag):
    out = tmp_path / "cmp"
    assert compare_tool.main(["--measured", str(imported(tmp_path, "ni")), "--simulated", str(sim_bag),
                              *SCENARIO, "--out", str(out)]) == 0
    report = json.loads((out / "compare.json").read_text())
    check_example(report)
    assert report["measured_import"]["units"]["SG_pier_1"] == {"unit": "mV/V", "gauge_factor": 2.1,
                                                               "bridge": "quarter"}


def test_window_and_one_channel_and_no_geometry(tmp_path, sim_bag):
    bag = imported(tmp_path, "catman")
    out = tmp_path / "cmp"
    assert compare_tool.main(["--measured", str(bag), "--channel", "SG_pier_2", "--simulated", str(sim_bag),
                              "--window", "1.0:4.1", "--out", str(out)]) == 0
    r = json.loads((out / "compare.json").read_text())
    assert list(r["channels"]) == ["SG_pier_2"] and r["options"]["window_s"] == [1.0, 4.1]
    ch = r["channels"]["SG_pier_2"]
    assert ch["passage"]["start_s"] > 1.0 and ch["speed_estimate"]["speed_kmh"] is None
    assert "no train geometry" in ch["speed_estimate"]["reason"]


def test_dead_and_noise_channels_give_null_with_reasons_and_strict_json(tmp_path, sim_bag):
    t = np.arange(0, 6, 1 / 500)
    rng = np.random.default_rng(3)
    live = 1700 + 1e6 * passage_strain(t, 150.0, 2.5, n_cars=3) + rng.normal(0, 1.5, len(t))
    rec = Recording(t, 1e-6 * np.column_stack([live, np.full(len(t), 1900.0), 1600 + rng.normal(0, 1.5, len(t))]),
                    ["near_pier_span1", "near_pier_span2", "midspan1"])
    bag = write_recording(rec, tmp_path / "m", "/bridge/strain_measured")
    out = tmp_path / "cmp"
    assert compare_tool.main(["--measured", str(bag), "--simulated", str(sim_bag), "--out", str(out)]) == 0
    text = (out / "compare.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    ch = json.loads(text)["channels"]
    assert ch["near_pier_span1"]["status"] == "compared"
    for dead in ("near_pier_span2", "midspan1"):
        assert ch[dead]["status"] == "no train passage found" and ch[dead]["correlation"] is None
        assert ch[dead]["speed_estimate"]["speed_kmh"] is None
    only_noise = ["--measured", str(bag), "--channel", "midspan1", "--simulated", str(sim_bag), "--out", str(out)]
    assert compare_tool.main(only_noise) == 1  # nothing to compare: failed, with the reasons in the JSON


def test_gauge_matching_by_position_and_ambiguity():
    sim = Recording(np.zeros(0), np.zeros((0, 3)), ["a", "b", "c"], positions_m=[1.0, 2.0, 2.02], source="sc")
    rec = lambda names, pos: Recording(np.zeros(0), np.zeros((0, len(names))), names, positions_m=pos,  # noqa: E731
                                       source="bag")
    assert match_channels(rec(["X"], [1.01]), sim, {}) == [("X", "a", "position 1.01 m")]
    assert match_channels(rec(["X"], [2.0]), sim, {"X": "c"}) == [("X", "c", "given")]
    with pytest.raises(MeasuredDataError, match="matches gauges b, c: ambiguous"):
        match_channels(rec(["X"], [2.01]), sim, {})
    with pytest.raises(MeasuredDataError, match="channel a is at 2 m, where the scenario has b.*ambiguous"):
        match_channels(rec(["a"], [2.0]), sim, {})
    with pytest.raises(MeasuredDataError, match="no simulated gauge named X or at 5 m"):
        match_channels(rec(["X"], [5.0]), sim, {})
    with pytest.raises(MeasuredDataError, match=r"no simulated gauge named X \(and no stored position\)"):
        match_channels(rec(["X"], []), sim, {})
    unplaced = Recording(np.zeros(0), np.zeros((0, 2)), ["midspan", "quarter_span"], source="sim_node bag")
    with pytest.raises(MeasuredDataError, match="gauges are midspan, quarter_span; give --match"):  # was empty
        match_channels(rec(["X"], [5.0]), unplaced, {})


def test_bad_out_field_and_inputs_exit_2_before_any_work(tmp_path, capsys, sim_bag):
    bag = write_recording(Recording(np.arange(50) * 0.01, np.zeros((50, 1)), ["near_pier_span1"]), tmp_path / "m",
                          "/bridge/strain_measured")
    a_file = tmp_path / "file.json"
    a_file.write_text("{}")
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o555)
    read_only = [(["--out", str(ro / "cmp"), *SCENARIO], "is not writable")] if os.geteuid() != 0 else []
    cases = [(["--out", str(a_file), *SCENARIO], "is not a folder"), *read_only,
             (["--field", "velocity", "--simulated", str(sim_bag)], "field 'velocity' is empty"),
             (["--simulated", str(sim_bag), "--channel", "nope"], "no channel nope"),
             (["--simulated", str(sim_bag), "--scenario", "two_span", "--set", "train.speed_kmh"], "KEY=VALUE")]
    for args, fragment in cases:
        assert compare_tool.main(["--measured", str(bag), *args]) == 2
        assert fragment in capsys.readouterr().err
    assert not (ro / "cmp").exists()
    assert a_file.read_text() == "{}"
    two_rows = write_recording(Recording(np.array([0.0, 0.01]), np.ones((2, 1)) * 1e-4, ["near_pier_span1"]),
                               tmp_path / "two", "/bridge/strain_measured")
    assert compare_tool.main(["--measured", str(two_rows), "--simulated", str(sim_bag)]) == 2
    assert "2 samples: a comparison needs at least 16" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        compare_tool.main(["--measured", str(bag), "--simulated", str(sim_bag), "--window", "5:1"])
    assert exc.value.code == 2


def test_windowed_read_keeps_only_the_window(tmp_path):
    t = np.arange(1000) * 0.01
    bag = write_recording(Recording(t, np.column_stack([t, 2 * t]), ["a", "b"]), tmp_path / "m", "/s")
    rec = read_strain(bag, channels=["b"], window_s=(2.0, 3.0))
    assert rec.names == ["b"] and rec.strain.shape == (101, 1)
    assert rec.t[0] == pytest.approx(2.0) and rec.strain[0, 0] == pytest.approx(4.0)


def test_clipped_channel_gives_null_figures_with_the_reason(tmp_path, sim_bag, capsys):
    """A gauge past the DAQ's range reads flat at the range limit on every bogie: its peak is the range, not
    the bridge's (a peak ratio of 1.8 with exit 0 before). The unclipped channel is still compared."""
    t = np.arange(0, 6, 1 / 500)
    rng = np.random.default_rng(4)
    live = 1700 + 1e6 * passage_strain(t, 150.0, 2.5, n_cars=3) + rng.normal(0, 1.0, len(t))
    clipped = np.minimum(live, 1760.0)  # the range ends 60 microstrain above the offset
    rec = Recording(t, 1e-6 * np.column_stack([live, clipped]), ["near_pier_span1", "near_pier_span2"])
    bag = write_recording(rec, tmp_path / "m", "/bridge/strain_measured")
    out = tmp_path / "cmp"
    assert compare_tool.main(["--measured", str(bag), "--simulated", str(sim_bag), "--out", str(out)]) == 0
    ch = json.loads((out / "compare.json").read_text())["channels"]
    assert ch["near_pier_span1"]["status"] == "compared"
    bad = ch["near_pier_span2"]
    assert bad["status"] == "clipped" and bad["peak_measured"] is None and bad["correlation"] is None
    assert "1760.0 microstrain" in bad["reason"] and "clipped" in capsys.readouterr().out
    only_clipped = ["--measured", str(bag), "--channel", "near_pier_span2", "--simulated", str(sim_bag),
                    "--out", str(out)]
    assert compare_tool.main(only_clipped) == 1


def test_two_passages_in_one_record_the_other_is_named(tmp_path, sim_bag, capsys):
    t = np.arange(0, 16, 1 / 500)
    rng = np.random.default_rng(5)
    x = 1700 + 1e6 * (passage_strain(t, 150.0, 2.5, n_cars=3) + 0.5 * passage_strain(t, 150.0, 11.0, n_cars=3))
    rec = Recording(t, 1e-6 * (x + rng.normal(0, 1.0, len(t)))[:, None], ["near_pier_span1"])
    bag = write_recording(rec, tmp_path / "m", "/bridge/strain_measured")
    out = tmp_path / "cmp"
    assert compare_tool.main(["--measured", str(bag), "--simulated", str(sim_bag), "--out", str(out)]) == 0
    ch = json.loads((out / "compare.json").read_text())["channels"]["near_pier_span1"]
    assert ch["passage"]["start_s"] == pytest.approx(2.5, abs=0.2)
    assert ch["passage"]["other_events_s"][0][0] == pytest.approx(11.0, abs=0.2)
    assert "1 other event(s) above the detection threshold not compared (at 1" in capsys.readouterr().out


@pytest.mark.parametrize("option,value", [("--lowpass", "nan"), ("--lowpass", "-5"), ("--lowpass", "inf"),
                                          ("--offset", "nan"), ("--offset", "inf"), ("--window", "-inf:5"),
                                          ("--zero", "1:inf")])
def test_non_finite_or_negative_options_exit_2_naming_the_option(tmp_path, capsys, option, value):
    """--offset nan and --lowpass inf ran the whole comparison, then died in a traceback writing the JSON;
    --lowpass nan / -5 gave scipy's words ('argmin of an empty sequence') instead of the option's."""
    with pytest.raises(SystemExit) as exc:
        compare_tool.main(["--measured", str(tmp_path / "m"), "--simulated", str(tmp_path / "s"),
                           f"{option}={value}", "--out", str(tmp_path / "o")])
    assert exc.value.code == 2 and f"argument {option}" in capsys.readouterr().err


@pytest.mark.parametrize("failing", ["compare.json", "compare.png"])
def test_a_full_disk_while_writing_exits_1_naming_the_file_and_what_was_written(tmp_path, sim_bag, capsys,
                                                                               monkeypatch, failing):
    """Tried on a 60 kB tmpfs: a traceback out of savefig, exit 1, compare.json beside no compare.png."""
    import errno

    from trainbridge_ros import atomic_files

    real = atomic_files.replace_atomically

    def full_at(path, write, durable=True):
        if Path(path).name == failing:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        real(path, write, durable)

    monkeypatch.setattr(atomic_files, "replace_atomically", full_at)
    out = tmp_path / "cmp"
    code = compare_tool.main(["--measured", str(imported(tmp_path, "catman")), "--simulated", str(sim_bag),
                              *SCENARIO, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1 and "Traceback" not in err
    assert f"No space left on device: {out / failing}" in err
    written = "compare.json was written, compare.png not" if failing == "compare.png" else "nothing written"
    assert written in err and not (out / "compare.png").exists()
    assert (out / "compare.json").exists() == (failing == "compare.png")
