"""Validation figures of the physical REMUS 100 for docs/remus100.md (issues 12 and 25).

- the sea trials (Prestero 2001, ch. 8, figures read off the thesis's plots, issue 25)
  beside the model in the trials' conditions (1500 rpm, +2.26 N), and beside the model
  with the old ``Y_vv = -131``;

- the straight-run trim against rpm (speed, pitch, roll, stern-plane angle);
- the steady level turn against the rudder angle at 1500 rpm (radius, yaw rate),
  solved as a trim (constant speed, turn rate, roll and pitch, depth held by the stern
  planes): the open-loop straight run is unstable in pitch, so a simulated turn with
  the stern planes fixed does not settle;
- the response to a 5 deg stern-plane step from the trim at 1500 rpm (first seconds);
- the eigenvalues of the linearised straight run at 1500 rpm, beside those of the
  reduced model (``remus100-paper``, T1 thrust giving the same speed) and of the reduced
  model with the rigid-body inertias (``remus100-paper-inertia``).

Run: ``.venv/bin/python bench/validate_remus100.py``.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from models.actuators import torpedo_inputs
from models.dynamics import STATE_SIZE, DynamicsModel, simulate
from models.physical_actuators import RPM_PER_RAD_S
from models.remus100 import TRIAL_NET_BUOYANCY_N, remus100_actuators, remus100_vehicle
from models.se3 import quaternion_to_rotation
from models.trim import Trim, straight_run_trim
from models.trims import solve_trim
from models.vehicle import remus100_paper, remus100_paper_inertia


def euler(q: np.ndarray) -> tuple[float, float, float]:
    R = quaternion_to_rotation(q)
    return (
        float(np.degrees(np.arctan2(R[2, 1], R[2, 2]))),
        float(np.degrees(-np.arcsin(R[2, 0]))),
        float(np.degrees(np.arctan2(R[1, 0], R[0, 0]))),
    )


LIMIT = np.radians(20.0)


def autopilot(trim: Trim, x: np.ndarray, rudder: float | None) -> tuple[float, float]:
    """A PD depth and heading hold on the fins (saturated at +-20 deg); ``rudder`` fixed
    when given.  Only to settle the open-loop unstable straight run for the table."""
    _, pitch, heading = (np.radians(a) for a in euler(x[3:7]))
    _, pitch0, _ = (np.radians(a) for a in euler(trim.state[3:7]))
    stern = trim.controls[2] + 2.0 * (pitch - pitch0) + 1.0 * x[11] - 0.3 * (x[2] - trim.state[2])
    if rudder is None:
        rudder = trim.controls[1] + 2.0 * heading + 1.0 * x[12]
    return float(np.clip(rudder, -LIMIT, LIMIT)), float(np.clip(stern, -LIMIT, LIMIT))


def hold(model: DynamicsModel, trim: Trim, omega: float, rudder: float, duration_s: float):  # type: ignore[no-untyped-def]
    """Simulate from the trim under the autopilot; the final state."""
    fixed = None if rudder == 0.0 else rudder
    f = model.evaluator()
    x = trim.state.copy()
    dt = 0.05
    for _ in range(int(duration_s / dt)):  # RK4 with the controls held over each step
        r, s = autopilot(trim, x, fixed)
        sigma = np.array([omega, r, s])
        c = np.zeros(3)
        k1 = f(x, sigma, c)
        k2 = f(x + 0.5 * dt * k1, sigma, c)
        k3 = f(x + 0.5 * dt * k2, sigma, c)
        k4 = f(x + dt * k3, sigma, c)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        x[3:7] /= np.linalg.norm(x[3:7])
    return x


def eigenvalues(model: DynamicsModel, x0: np.ndarray, sigma0: np.ndarray) -> np.ndarray:
    x = ca.SX.sym("x", STATE_SIZE)
    J = ca.Function("J", [x], [ca.jacobian(model.function(x, sigma0, np.zeros(3)), x)])
    A = np.asarray(J(x0))
    keep = [4, 5, 6, 7, 8, 9, 10, 11, 12]  # attitude (vector part) and velocity
    values = np.linalg.eigvals(A[np.ix_(keep, keep)])
    return values[np.argsort(-values.real)]


# Prestero (2001), ch. 8, read off the field-trial plots (issue 25)
TRIALS = {
    "level speed m/s": "1.54 (Table 8.1)",
    "level roll deg": "-5.3",
    "yaw rate deg/s": "9.0 and 9.3 (either way)",
    "surge m/s": "1.38 to 1.40",
    "sway m/s": "0.04 to 0.07",
}
TRIAL_PITCH = {-4.0: (1.0, 6.0, 15.5, 24.5), 8.0: (-2.3, -12.0, -26.0, -36.5)}


def sea_trials() -> None:
    """The model in the trials' conditions beside the trials' figures."""
    print(f"sea trials at 1500 rpm, +{TRIAL_NET_BUOYANCY_N} N (trial | model | Y_vv=-131)")
    models = []
    for y_vv in (None, -131.0):
        v = remus100_vehicle(TRIAL_NET_BUOYANCY_N)
        if y_vv is not None:
            drag = v.drag.copy()
            drag[1] = -y_vv
            v = dataclasses.replace(v, drag=drag)
        models.append(DynamicsModel(v, remus100_actuators("remus100-fins", v)))
    level = [solve_trim(m, 1500.0) for m in models]
    print(f"  level speed m/s: {TRIALS['level speed m/s']} | "
          + " | ".join(f"{np.linalg.norm(t.state[7:10]):.4f}" for t in level))  # fmt: skip
    print(f"  level roll deg: {TRIALS['level roll deg']} | "
          + " | ".join(f"{math.degrees(t.roll_rad):.2f}" for t in level))  # fmt: skip
    for rudder in (-4.0, 4.0):
        turns = [solve_trim(m, 1500.0, rudder_rad=math.radians(rudder)) for m in models]
        for t in turns:
            assert t.status == "trimmed", t.reason
        print(f"  rudder {rudder:+.0f} deg: yaw rate deg/s {TRIALS['yaw rate deg/s']} | "
              + " | ".join(f"{math.degrees(t.turn_rate_rad_s):+.2f}" for t in turns)
              + f"; surge {TRIALS['surge m/s']} | "
              + " | ".join(f"{t.state[7]:.3f}" for t in turns)
              + f"; sway {TRIALS['sway m/s']} | "
              + " | ".join(f"{t.state[8]:+.3f}" for t in turns)
              + "; radius m " + " | ".join(f"{t.radius_m:.2f}" for t in turns)
              + "; pitch deg " + " | ".join(f"{math.degrees(t.pitch_rad):+.2f}" for t in turns)
              + "; stern deg " + " | ".join(f"{t.api_commands[2]:+.2f}" for t in turns)
              )  # fmt: skip
    model = models[0]
    trim = level[0]
    times = np.array([0.0, 1.0, 2.0, 3.0, 3.8])
    for step_deg, trial in TRIAL_PITCH.items():
        for mode in ("step from the trim", "absolute"):
            commands = trim.controls.copy()
            commands[2] = math.radians(step_deg) + (commands[2] if mode != "absolute" else 0.0)
            sim = simulate(model, trim.state, lambda _t, c=commands: c, times)
            pitch = [euler(x[3:7])[1] for x in sim.states[1:]]
            print(f"  stern planes {step_deg:+.0f} deg ({mode}): pitch deg at 1, 2, 3, 3.8 s "
                  f"trial {trial} | model {tuple(round(p, 1) for p in pitch)}")  # fmt: skip


def trims_table() -> None:
    """Trims of the default model (7 N) for the docs."""
    v = remus100_vehicle()
    model = DynamicsModel(v, remus100_actuators("remus100-fins", v))
    print(
        "trims at 7 N (rpm, request -> status, u v w, roll pitch, rpm rudder stern, rate, radius)"
    )
    cases = [
        (1250, {}),
        (1500, {}),
        (1250, {"turn_rate_rad_s": math.radians(6.0)}),
        (1250, {"rudder_rad": math.radians(-10.0)}),
        (1250, {"depth_rate_mps": -0.5}),
        (1250, {"depth_rate_mps": 0.1}),
        (1300, {"turn_rate_rad_s": math.radians(-6.0), "depth_rate_mps": -0.2}),
        (1500, {"turn_rate_rad_s": math.radians(16.0)}),
    ]
    for rpm, request in cases:
        t = solve_trim(model, float(rpm), **request)
        print(f"  {rpm} {request}: {t.status} {t.reason} u,v,w {np.round(t.state[7:10], 3)} "
              f"roll,pitch {np.round(np.degrees(t.euler_rad[:2]), 2)} commands "
              f"{np.round(t.api_commands, 2)} rate {math.degrees(t.turn_rate_rad_s):+.2f} "
              f"radius {t.radius_m:.2f} residual {t.residual:.1e} "
              f"max Re(eig) {t.eigenvalues[0].real:+.3f}")  # fmt: skip


def main() -> None:
    sea_trials()
    trims_table()
    vehicle = remus100_vehicle()
    fins = remus100_actuators("remus100-fins", vehicle)
    model = DynamicsModel(vehicle, fins)
    print("straight run against rpm, 200 s from the 1500 rpm trim, depth and heading held")
    print("  rpm   u m/s   roll deg  pitch deg  rudder deg  stern deg  level trim residual")
    omega = 1500 / RPM_PER_RAD_S
    nominal = straight_run_trim(model, omega)
    for rpm in (500, 750, 1000, 1250, 1500):
        x = hold(model, nominal, rpm / RPM_PER_RAD_S, 0.0, 200.0)
        roll, pitch, _ = euler(x[3:7])
        rudder, stern = autopilot(nominal, x, 0.0)
        residual = straight_run_trim(model, rpm / RPM_PER_RAD_S).residual
        print(f"  {rpm:4d}  {x[7]:6.3f}  {roll:8.2f}  {pitch:9.2f}  {np.degrees(rudder):10.2f}  "
              f"{np.degrees(stern):9.2f}  {residual:.1e}")  # fmt: skip
    print("turning circle at 1500 rpm, rudder fixed, depth held by the stern planes, 150 s")
    print("  rudder deg  speed m/s  yaw rate deg/s  radius m  roll deg  stern deg")
    for rudder in (-20, -10, -5, 5, 10, 20):
        x = hold(model, nominal, omega, np.radians(rudder), 150.0)
        speed = float(np.hypot(x[7], x[8]))
        R = quaternion_to_rotation(x[3:7])
        rate = float((R @ x[10:13])[2])
        _, stern = autopilot(nominal, x, np.radians(rudder))
        print(f"  {rudder:10d}  {speed:9.3f}  {np.degrees(rate):14.2f}  {speed / abs(rate):8.2f}  "
              f"{euler(x[3:7])[0]:8.2f}  {np.degrees(stern):9.2f}")  # fmt: skip
    trim = straight_run_trim(model, omega)
    step = trim.controls.copy()
    step[2] += np.radians(5.0)
    t = np.array([0, 1, 2, 3, 4, 5], dtype=float)
    sim = simulate(model, trim.state, lambda _t: step, t)
    print("stern planes +5 deg from the trim at 1500 rpm")
    print("  t s   depth change m  pitch change deg  pitch rate deg/s")
    pitch0 = euler(trim.state[3:7])[1]
    for k, tk in enumerate(t):
        pitch = euler(sim.states[k, 3:7])[1]
        print(f"  {tk:3.0f}  {sim.states[k, 2] - trim.state[2]:14.3f}  {pitch - pitch0:16.2f}  "
              f"{np.degrees(sim.states[k, 11]):16.2f}")  # fmt: skip
    print("eigenvalues of the linearised straight run at 1500 rpm (1/s)")
    print("  remus100:", np.array2string(eigenvalues(model, trim.state, trim.controls),
                                         precision=3, max_line_width=200))  # fmt: skip
    speed = float(trim.state[7])
    for reduced in (remus100_paper(), remus100_paper_inertia()):
        surge = torpedo_inputs(reduced, "torpedo-surge-rudder")
        thrust = reduced.drag[0] * speed**2
        x0 = np.zeros(STATE_SIZE)
        x0[3], x0[7] = 1.0, speed
        values = eigenvalues(DynamicsModel(reduced, surge), x0, np.array([thrust, 0.0]))
        print(f"  {reduced.name}:", np.array2string(values, precision=3, max_line_width=200))


if __name__ == "__main__":
    main()
