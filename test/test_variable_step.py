"""Coarse steps while the wheel loads stay near static (solver.coarse_step_factor): the closed form, the
energy balance, the undo of a rejected step, convergence to the single-rate run, and bad input."""

import subprocess
import sys

import numpy as np
import pytest
from conftest import bare_beam
from graph_helpers import run_sim, wait_no_processes
from test_energy_convergence import UNDAMPED, total_energy
from test_moving_force import EI, F1, L, P, fryba_midspan

from trainbridge_ros import api
from trainbridge_ros.model.errors import ConfigError
from trainbridge_ros.model.partition import BridgePartition
from trainbridge_ros.model.solver import CoupledStepper, allocate
from trainbridge_ros.model.system import build_system

FACTORS = ("impact_factor", "dynamic_factor", "unloading_rate", "max_deflection_m")
COARSE = {"solver.coarse_step_factor": 4, "solver.coarse_step_load_band": 0.3, "solver.record_every": 4}


def change(m: dict, ref: dict) -> dict:
    return {k: abs(m[k] - ref[k]) / abs(ref[k]) for k in FACTORS}


def test_moving_force_takes_every_step_coarse_and_matches_fryba():
    """A prescribed force never leaves the band: every step is 4 dt, equal to a single-rate run at 4 dt, and
    the midspan history stays within 1 % of the static peak of Frýba's series (alpha = 0.62)."""
    force = {"train.vehicle": "moving_force", "moving_force.force_n": P, "train.speed_kmh": 0.62 * 2 * F1 * L * 3.6}
    sc = bare_beam(**force, **COARSE)
    res = api.run(sc)
    dt = sc["solver.time_step_s"]
    single = api.run(bare_beam(**force, **{"solver.time_step_s": 4 * dt}))
    # the single-rate run may take one step more (its step count is rounded up in 4 dt, ours in dt)
    rows = len(res.t)
    assert rows >= 100 and len(single.t) - rows in (0, 1)
    np.testing.assert_allclose(res.t, single.t[:rows], rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.deck_deflection, single.deck_deflection[:rows], rtol=0, atol=1e-12)
    mid = int(np.argmin(abs(res.deck_x - L / 2)))
    err = np.max(np.abs(res.deck_deflection[:, mid] - fryba_midspan(res.t, 0.62 * 2 * F1 * L)))
    assert err < 0.01 * P * L**3 / (48 * EI)


def test_a_band_nothing_stays_in_gives_the_single_rate_run_exactly():
    """Every coarse step undone (band 1e-12): state, extremes and kept rows are those of steps of dt, bit for bit."""
    over = {"train.speed_kmh": 310.0, "solver.record_every": 4}
    ref = api.run(api.load("single_span", over))
    stepper = CoupledStepper(build_system(api.load("single_span", {**over, **COARSE,
                                                                   "solver.coarse_step_load_band": 1e-12})))
    n = stepper.system.n_steps
    out = allocate(stepper.system, n // 4)
    stepper.advance(n, out, 0, 4)
    assert stepper.coarse.counts[1] == 0 and stepper.coarse.counts[2] > 0
    np.testing.assert_array_equal(out["p"], ref.wheel_loads)
    np.testing.assert_array_equal(out["deck"], ref.deck_deflection)
    res = api.run(api.load("single_span", {**over, **COARSE, "solver.coarse_step_load_band": 1e-12}))
    assert res.metrics == ref.metrics


def test_energy_conserved_across_coarse_and_fine_steps():
    """Undamped standing train, car bodies kicked: the wheel loads rise 6 % and leave a 3 % band, so the run
    takes coarse steps, fine steps and an undone step; the total energy stays constant (measured drift 1e-8
    of the kick's energy; test_energy_convergence allows 2e-3 with steps of dt)."""
    sc = api.load("single_span", {**UNDAMPED, "train.speed_kmh": 1e-6, **COARSE,
                                  "solver.coarse_step_load_band": 0.03})
    stepper = CoupledStepper(build_system(sc))
    veh = stepper.system.vehicle
    stepper.state["zd"][veh.body_dofs] = 0.05  # m/s downward kick of every car body
    e0 = total_energy(stepper)
    kick = 0.5 * 0.05**2 * veh.M[veh.body_dofs[0], veh.body_dofs[0]] * len(veh.body_dofs)
    out = allocate(stepper.system, 10)
    energies = []
    for _ in range(100):
        stepper.advance(20, out, 0, 4 * 10**8)
        energies.append(total_energy(stepper))
    assert np.max(np.abs(np.array(energies) - e0)) < 1e-5 * kick
    fine, coarse, undone = stepper.coarse.counts
    assert fine > 0 and coarse > 0 and undone > 0  # both kinds of step and the undo were exercised


@pytest.mark.parametrize("speed", [80.0, 150.0, 310.0])
def test_every_factor_within_the_bound_of_the_single_rate_run(speed):
    """Paper case, k = 4, band 0.3: every reported factor within 0.3 % of steps of dt (measured 0.08 % at most)."""
    ref = api.run(api.load("single_span", {"train.speed_kmh": speed})).metrics
    m = api.run(api.load("single_span", {"train.speed_kmh": speed, **COARSE})).metrics
    worst = change(m, ref)
    assert max(worst.values()) < 3e-3, worst


def test_error_shrinks_with_the_coarse_step_and_the_band():
    """150 km/h (wheel loads 0.36..1.7 x static): the dynamic factor's change from the single-rate run falls
    as the coarse step and the band shrink."""
    ref = api.run(api.load("single_span", {"train.speed_kmh": 150.0})).metrics

    def err(k: int, band: float) -> float:
        over = {"train.speed_kmh": 150.0, "solver.coarse_step_factor": k, "solver.coarse_step_load_band": band,
                "solver.record_every": 8}
        return change(api.run(api.load("single_span", over)).metrics, ref)["dynamic_factor"]

    by_k = [err(k, 0.3) for k in (8, 4, 2)]
    assert by_k[0] > by_k[1] > by_k[2] > 0, by_k
    assert err(4, 0.5) > err(4, 0.2), "a narrower band is closer to the single-rate run"


@pytest.mark.parametrize("over, key", [
    ({"solver.coarse_step_factor": 4}, "solver.record_every"),  # rows every step, coarse steps of 4
    ({"solver.coarse_step_factor": 0}, "solver.coarse_step_factor"),
    ({"solver.coarse_step_factor": 17, "solver.record_every": 17}, "solver.coarse_step_factor"),
    ({"solver.coarse_step_factor": 2.5}, "solver.coarse_step_factor"),
    ({"solver.coarse_step_load_band": 0.0}, "solver.coarse_step_load_band"),
    ({"solver.coarse_step_load_band": 1.5}, "solver.coarse_step_load_band"),
])
def test_bad_input_is_refused_naming_the_key(over, key):
    with pytest.raises(ConfigError) as exc:
        api.load("single_span", over)
    assert exc.value.key == key


def test_the_ros_graph_refuses_coarse_steps():
    """The graph's bridge partition steps dt only: it names the key instead of silently ignoring it."""
    system = build_system(api.load("single_span", COARSE))
    with pytest.raises(ConfigError) as exc:
        BridgePartition(system, 40)
    assert exc.value.key == "solver.coarse_step_factor"


def test_sweep_cli_exits_2_on_rows_off_the_coarse_grid(tmp_path):
    run = subprocess.run([sys.executable, "-m", "trainbridge_ros.tools.sweep", "--config", "single_span", "--speeds",
                          "310", "--set", "solver.coarse_step_factor=4", "--out", str(tmp_path / "out")],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2, run.stderr
    assert "solver.record_every" in run.stderr
    assert not (tmp_path / "out" / "sweep.csv").exists()


@pytest.mark.graph
def test_sim_node_exits_2_naming_the_key(tmp_path):
    """sim_node -p solver.coarse_step_factor:=4: exit 2 with one line naming it, no traceback, nothing left running."""
    code, _, err = run_sim(tmp_path / "bags", "solver.coarse_step_factor:=4", "solver.record_every:=4")
    assert code == 2 and "solver.coarse_step_factor" in err and "monolithic solver only" in err, err[-2000:]
    assert "Traceback" not in err and not list((tmp_path / "bags").glob("*"))  # no bag begun
    assert wait_no_processes() == []


def test_streamed_history_equals_memory_with_chunks_off_the_coarse_grid(tmp_path):
    """k = 3 against chunks of 2000 steps: the run steps dt up to each chunk's end, the rows stay every 3 dt,
    and the streamed files hold the in-memory rows and metrics."""
    over = {"train.speed_kmh": 150.0, "solver.coarse_step_factor": 3, "solver.record_every": 3}
    mem = api.run(api.load("single_span", over))
    streamed = api.run(api.load("single_span", {**over, "solver.history": "stream",
                                                 "solver.history_path": str(tmp_path / "history")}))
    assert streamed.metrics == mem.metrics
    np.testing.assert_array_equal(np.asarray(streamed.wheel_loads), mem.wheel_loads)
    np.testing.assert_allclose(np.diff(mem.t), 3 * 1e-4, rtol=1e-9)
