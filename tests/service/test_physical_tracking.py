"""Tracking on the physical REMUS 100 at the API: the refined 30 m turn-around, flown
forward with the fins from the 1250 rpm straight-run trim, comes with its feedback law in
the commands' own units (rpm for the propeller, degrees for the fins).

The checks, each against a truth the service does not compute:

* the law's numbers in rpm and degrees are the SI design along the same reference
  scaled by first principles (1 rad = 180/pi deg, 1 rad/s = 60/(2 pi) rpm);
* a client that flies the API-unit law (its own error state, interpolation, clip and
  straight-run continuation after the end, DOP853, each command converted to SI by those
  factors before it meets the dynamics) gets the service's closed-loop flight;
* the nominal closed loop ends within the tracking tolerance, and with the default
  ``refine.control_margin`` (0.1) it never saturates: the refined turn holds the rudder
  at the plan's 18 deg (90 % of the 20 deg limit), and the feedback uses the rest;
* ``gains.csv`` carries the same numbers with rpm and deg in its unit column.

Why 1250 rpm and not the 1500 of ``tests/ocp/test_physical_refinement.py``: the preset's
propeller limit is 1500 rpm, so on a 1500 rpm trim no feedback can add thrust, and the
closed loop misses by 2.6 cm (docs/remus100.md).
"""

from __future__ import annotations

import csv
import io
import math
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from models.dynamics import DynamicsModel
from models.plant import Plant
from models.remus100 import remus100_actuators, remus100_vehicle
from models.trajectory import Trajectory
from models.trim import straight_run_trim
from tests.service.test_api_refinements import wait_for
from tracking.lqr import design_tracking

TRIM_RPM = 1250.0
SETTLE_S = 2.0
# API units per SI unit, from first principles (not from the code under test)
RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
DEG_PER_RAD = 180.0 / math.pi
API_PER_SI = np.array([RPM_PER_RAD_S, DEG_PER_RAD, DEG_PER_RAD])


def turnaround_body() -> dict[str, Any]:
    return {
        "vehicle": "remus100",
        "actuators": {"preset": "remus100-fins"},
        "fluid": "viscous",
        "start": {"position": [0.0, 0.0, 10.0], "euler_deg": [0, 0, 0]},
        "goal": {"position": [0.0, 30.0, 10.0], "euler_deg": [0, 0, 180]},
        "limits": {"max_speed_mps": 2.5, "max_angular_rate_radps": 1.0},
        "sample_dt_s": 0.2,
        "refine": {
            "intervals": 60,
            "horizon_s": 40.0,
            "trim_rpm": TRIM_RPM,
            "warm_start": "none",
        },
    }


@pytest.fixture(scope="module")
def refined(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """The refinement job, run by a worker process of the service."""
    from service.app import create_app
    from service.settings import Settings

    settings = Settings(
        db_path=tmp_path_factory.mktemp("physical") / "jobs.sqlite3", workers=1, plan_workers=0
    )
    with TestClient(create_app(settings)) as client:
        r = client.post("/v1/refinements", json=turnaround_body(), params={"wait": 50})
        assert r.status_code == 202, r.text
        job = wait_for(client, r.headers["location"], timeout_s=240.0)
        assert job["state"] == "succeeded", job
        yield client, job


def _plant() -> Plant:
    vehicle = remus100_vehicle()
    return Plant(vehicle, remus100_actuators("remus100-fins", vehicle))


def _reference(samples: dict[str, Any], per_api: np.ndarray) -> Trajectory:
    return Trajectory(
        t_s=np.asarray(samples["t_s"], dtype=float),
        position=np.asarray(samples["position"], dtype=float),
        quaternion=np.asarray(samples["quaternion"], dtype=float),
        velocity=np.asarray(samples["velocity"], dtype=float),
        controls=np.asarray(samples["controls"], dtype=float) * per_api,
    )


def test_the_turnaround_is_flown_in_closed_loop_with_its_law_in_rpm_and_degrees(
    refined: Any,
) -> None:
    _, job = refined
    result = job["result"]
    assert result["status"] == "solved", result["notes"]
    tracking = result["tracking"]
    assert result["input_units"] == ["rpm", "deg", "deg"]
    assert tracking["units"] == ["rpm", "deg", "deg"]
    assert "tracking.units" in tracking["law"] and "straight line" in tracking["law"]
    # the bounds are the preset's limits as published, in API units (1500 rpm, 20 deg)
    np.testing.assert_allclose(tracking["max_controls"], [1500.0, 20.0, 20.0], rtol=1e-12)
    # the feedforward in the same units: the refined rudder works at the plan's share of
    # its limit, (1 - control_margin) 20 deg = 18 deg (the default margin 0.1), to IPOPT's
    # tolerance (measured 17.99999 deg on remus100 with Y_vv = -1310: 1.01e-5 inside it)
    u_r = np.asarray(result["samples"]["controls"])
    assert np.max(np.abs(u_r[:, 1])) == pytest.approx(18.0, abs=5e-5)
    assert np.all(u_r[:, 0] > 500.0) and np.all(u_r[:, 0] <= 1350.0 * (1 + 1e-6))  # IPOPT: 1e-8
    np.testing.assert_allclose(
        result["grid"]["controls"], result["commands"]["commanded"], rtol=1e-12, atol=1e-12
    )
    # after the end the reference runs on along the 1250 rpm trim: hold_controls are the
    # trim's commands (the trim solved independently here, converted by first principles)
    trim = straight_run_trim(_plant().dynamics, TRIM_RPM / RPM_PER_RAD_S)
    assert trim.residual < 1e-10
    np.testing.assert_allclose(
        tracking["hold_controls"], trim.controls * API_PER_SI, rtol=1e-12, atol=1e-12
    )  # measured 4e-16 deg (the Newton steps against the trim's own solve)
    closed = result["verification"]["closed_loop"]
    nominal = closed["cases"][0]
    assert nominal["name"] == "nominal" and closed["flown"], closed["reason"]
    # within the service's tolerance (0.01 m, 0.1 deg): measured 0.0023 m, 0.028 deg on
    # remus100 with Y_vv = -1310 (0.0019 m, 0.023 deg with -131; 0.0027 m, 0.027 deg with
    # control_margin 0)
    assert nominal["final_position_error_m"] <= closed["goal_tolerance_m"]
    assert nominal["final_attitude_error_rad"] <= closed["goal_tolerance_rad"]
    # the feedback has the margin to work in: the nominal closed loop never saturates
    # (with control_margin 0 it did, 5.2 % of the time) and its peak command lies
    # between the plan's share and the bound (measured 0.97 of it; 0.94 with Y_vv = -131)
    assert nominal["saturated_fraction"] == 0.0
    assert 0.9 < nominal["peak_control_fraction"] < 1.0
    assert nominal["peak_rate_fraction"] is None  # the preset's fins have no rate limit


def test_the_api_gains_are_the_si_design_scaled_by_first_principles(refined: Any) -> None:
    _, job = refined
    result = job["result"]
    tracking = result["tracking"]
    # the library's design in SI along the same reference (controls to SI by 2 pi / 60
    # and pi / 180), then the factors between the two
    si = design_tracking(_plant(), _reference(result["samples"], 1.0 / API_PER_SI))
    np.testing.assert_array_equal(si.t_s, tracking["t_s"])
    gains = np.asarray(tracking["gains"])
    assert gains.shape == (len(tracking["t_s"]), 3, 12)
    scale = np.abs(gains).max() * 1e-12  # measured 8e-14 of the largest gain
    np.testing.assert_allclose(gains, si.gains * API_PER_SI[None, :, None], rtol=0, atol=scale)
    for key in ("max_controls", "hold_controls", "control_scale"):
        np.testing.assert_allclose(
            tracking[key], getattr(si, key) * API_PER_SI, rtol=1e-12, err_msg=key
        )
    # signs as a pilot reads them (u = u_r - K e): a yaw error to starboard gets negative
    # rudder, which turns to port (DESIGN.md's sign), measured 510 deg per rad; too fast
    # gets fewer rpm, measured 9800 rpm per m/s
    mid = gains[len(gains) // 2]
    assert mid[1, 5] > 0 and mid[0, 6] > 0


def _fly_api_law(result: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A client flying the API-unit law on the physical model: its own error state
    (scipy rotations), linear interpolation of the samples, the straight-run
    continuation after the end, the clip in rpm and degrees, and the commands converted
    to SI by first principles; DOP853 restarted at every sample and gain time.
    Returns the states at the sample times, the final state and the commands flown at
    the sample times (API units)."""
    samples, tracking = result["samples"], result["tracking"]
    t = np.asarray(samples["t_s"])
    p = np.asarray(samples["position"])
    q = np.asarray(samples["quaternion"])
    xi = np.asarray(samples["velocity"])
    u_ref = np.asarray(samples["controls"])
    t_gain, gains = np.asarray(tracking["t_s"]), np.asarray(tracking["gains"])
    u_max = np.asarray(tracking["max_controls"], dtype=float)
    hold = np.asarray(tracking["hold_controls"])
    t_end = t[-1]
    plant = _plant()
    evaluate = DynamicsModel(plant.vehicle, plant.actuators).evaluator()
    zero = np.zeros(3)

    def reference(tau: float) -> tuple[np.ndarray, Rotation, np.ndarray, np.ndarray]:
        if tau > t_end:  # on along the straight line at the last body velocity
            R_end = Rotation.from_quat(q[-1], scalar_first=True)
            return p[-1] + R_end.apply(xi[-1, :3]) * (tau - t_end), R_end, xi[-1], hold
        k = min(int(np.searchsorted(t, tau, side="right")) - 1, len(t) - 2)
        a = (tau - t[k]) / (t[k + 1] - t[k])
        qa = (1 - a) * q[k] + a * q[k + 1]
        return (
            (1 - a) * p[k] + a * p[k + 1],
            Rotation.from_quat(qa / np.linalg.norm(qa), scalar_first=True),
            (1 - a) * xi[k] + a * xi[k + 1],
            (1 - a) * u_ref[k] + a * u_ref[k + 1],
        )

    def command(tau: float, x: np.ndarray, K: np.ndarray) -> np.ndarray:
        p_r, R_r, xi_r, u_r = reference(tau)
        R = Rotation.from_quat(x[3:7] / np.linalg.norm(x[3:7]), scalar_first=True)
        e = np.concatenate(
            [R_r.inv().apply(x[:3] - p_r), (R_r.inv() * R).as_rotvec(), x[7:13] - xi_r]
        )
        return np.clip(u_r - K @ e, -u_max, u_max)

    def rhs(tau: float, x: np.ndarray, K: np.ndarray) -> np.ndarray:
        return evaluate(x, command(tau, x, K) / API_PER_SI, zero)

    cuts = np.union1d(np.union1d(t, t_gain), [t_end + SETTLE_S])
    x = np.concatenate([p[0], q[0], xi[0]])
    at_samples = {0.0: x}
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        K = gains[int(np.clip(np.searchsorted(t_gain, a, side="right") - 1, 0, len(t_gain) - 1))]
        x = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=1e-10, atol=1e-10, args=(K,)).y[:, -1]
        at_samples[float(b)] = x
    states = np.array([at_samples[float(tk)] for tk in t])
    flown = np.array(
        [
            command(tk, xk, gains[int(np.searchsorted(t_gain, tk, side="right") - 1)])
            for tk, xk in zip(t, states, strict=True)
        ]
    )
    return states, x, flown


def test_a_client_flying_the_api_units_law_gets_the_services_flight(refined: Any) -> None:
    _, job = refined
    result = job["result"]
    states, final, flown = _fly_api_law(result)
    closed = result["verification"]["closed_loop"]
    nominal = closed["cases"][0]
    service_positions = np.asarray(closed["nominal_position"])
    assert service_positions.shape == (len(states), 3)
    # the same flight (CVODES rtol 1e-8 against DOP853 1e-10): measured 2.9e-7 m
    np.testing.assert_allclose(states[:, :3], service_positions, rtol=0, atol=3e-6)
    # and the same arrival, 2 s after the reference, at the goal run on along the trim
    goal = np.asarray(result["samples"]["position"][-1]) + SETTLE_S * Rotation.from_quat(
        result["samples"]["quaternion"][-1], scalar_first=True
    ).apply(result["samples"]["velocity"][-1][:3])
    miss = float(np.linalg.norm(final[:3] - goal))
    assert miss == pytest.approx(nominal["final_position_error_m"], abs=1e-6)  # 7e-8
    assert miss <= closed["goal_tolerance_m"]
    # the client's commands in rpm and degrees stay within the published limits, and the
    # feedback uses the margin the plan left it: beyond the plan's 18 deg, short of 20
    assert np.all(np.abs(flown[:, 1:]) <= 20.0) and np.all(flown[:, 0] <= 1500.0)
    assert 18.0 < np.max(np.abs(flown[:, 1:])) < 20.0


def test_gains_csv_carries_the_api_units(refined: Any) -> None:
    client, job = refined
    tracking = job["result"]["tracking"]
    r = client.get(f"{job['links']['self']}/gains.csv")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    rows = list(csv.reader(io.StringIO(r.text)))
    header, body = rows[0], rows[1:]
    assert header[:3] == ["t_s", "input", "unit"]
    assert header[3] == "K_x_per_m" and header[-1] == "K_r_per_radps"
    assert [row[2] for row in body[:3]] == ["rpm", "deg", "deg"]
    assert [row[1] for row in body[:3]] == ["propeller", "rudder", "stern_planes"]
    gains = np.array([[float(v) for v in row[3:]] for row in body]).reshape(-1, 3, 12)
    np.testing.assert_allclose(gains, tracking["gains"], rtol=0, atol=0)  # repr: exact
    controls = list(
        csv.reader(io.StringIO(client.get(f"{job['links']['self']}/controls.csv").text))
    )
    assert controls[0] == ["t_s", "propeller_rpm", "rudder_deg", "stern_planes_deg"]
