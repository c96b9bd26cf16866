"""The sweep executable end to end: files, columns, summary, errors."""

import csv
import json
import subprocess
import sys

import numpy as np

from trainbridge_ros.tools.sweep import CSV_COLUMNS, main, parse_speeds


def test_parse_speeds():
    assert parse_speeds("20:400:10")[:3] == [20.0, 30.0, 40.0]
    assert len(parse_speeds("20:400:10")) == 39
    assert parse_speeds("80,200,310") == [80.0, 200.0, 310.0]


def test_multi_speed_sweep_writes_csv_summary_and_plots(tmp_path):
    assert main(["--speeds", "280:320:20", "--out", str(tmp_path), "--workers", "2"]) == 0
    rows = list(csv.DictReader(open(tmp_path / "sweep.csv")))
    assert [float(r["speed_kmh"]) for r in rows] == [280.0, 300.0, 320.0]
    assert list(rows[0]) == CSV_COLUMNS
    s = json.loads((tmp_path / "summary.json").read_text())
    assert abs(s["f1_closed_form_hz"] - 10.545) < 1e-3
    assert abs(s["critical_speed_eq9_kmh"]["adjacent_bogies"] - 300.3) < 0.1
    assert s["rissb_verdict"] in ("OK", "WARN", "ERROR")
    best = max(rows, key=lambda r: float(r["impact_factor"]))
    assert s["peak_impact_factor_speed_kmh"] == float(best["speed_kmh"])
    for name in ("impact_factor.png", "dynamic_factor.png", "unloading_rate.png"):
        assert (tmp_path / name).stat().st_size > 5000


def test_single_speed_writes_time_histories(tmp_path):
    assert main(["--speeds", "310", "--out", str(tmp_path)]) == 0
    th = np.load(tmp_path / "time_history.npz")
    assert th["deck_deflection"].shape[1] == 11 and th["wheel_loads"].shape[1] == 8
    assert th["t"].size == th["wheel_loads"].shape[0] > 7000
    assert (tmp_path / "deflection_history.png").exists() and (tmp_path / "wheel_load_history.png").exists()


def test_bad_input_exits_2_with_message(tmp_path):
    cmd = [sys.executable, "-m", "trainbridge_ros.tools.sweep", "--out", str(tmp_path / "x")]
    r = subprocess.run(cmd + ["--speeds", "20:600:10"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "train.speed_kmh" in r.stderr and "<= 500" in r.stderr
    r = subprocess.run(cmd + ["--set", "car.bogie_mas_kg=1"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "did you mean car.bogie_mass_kg" in r.stderr
    assert not (tmp_path / "x").exists()  # nothing written on bad input


def test_two_workers_run_the_speeds_in_a_balanced_order_and_write_them_in_speed_order(tmp_path):
    """The speeds go to the workers in the order that ends them together (runner/order.py), not ascending;
    sweep.csv is the one-worker run's, byte for byte."""
    from trainbridge_ros.runner.order import balanced_order

    speeds = [320.0, 340.0, 360.0, 380.0, 400.0]
    assert balanced_order([1 / v for v in speeds], 2) != [0, 1, 2, 3, 4]
    for workers in ("1", "2"):
        assert main(["--speeds", "320:400:20", "--out", str(tmp_path / workers), "--workers", workers]) == 0
    assert (tmp_path / "1" / "sweep.csv").read_bytes() == (tmp_path / "2" / "sweep.csv").read_bytes()
    assert [float(r["speed_kmh"]) for r in csv.DictReader(open(tmp_path / "2" / "sweep.csv"))] == speeds
