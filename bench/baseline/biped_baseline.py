#!/usr/bin/env python3
"""Reference Python baseline for `biped simulate --scenario paper-smo --feedback true-state`.

A straightforward numpy + scipy implementation of the same hybrid, sampled-data closed loop as
the Rust crate `biped-core` (true-state feedback), written the way a researcher would write it:
readable, vectorised where natural, no numba/cython. It exists to be timed against the Rust code
(`bench/compare.sh`) and to cross-check it: both must give the same pre-impact stance-leg
velocity `thetadot1_minus` at every impact to 1e-6 rad/s.

What is mirrored, file by file (crates/biped-core/src/):

* model/mod.rs, model/dynamics.rs: q = [d1, d2, psi] (relative leg angles and absolute torso
  angle), state x = [dd1, dd2, dpsi, d1, d2, psi]; D(q), C(q, qd) qd = Ddot qd - 1/2 d(qd' D qd)/dq,
  G(q) = dV/dq, B = [[1, 0], [0, 1], [0, 0]], kinematics with the stance foot at the origin.
* impact/mod.rs: the extended model with the hip position (x_h, z_h), the 7x7 solve
  [[De, -E2'], [E2, 0]] [qe+; F] = [De qe-; 0], then the legs are relabelled (d1 <-> d2).
  Guard: d2 + psi - (d2f + psi_d) crossing zero upwards with the swing foot ahead (x > 0).
* control/mod.rs: outputs h = [psi - psi_d, d1 + d2 + 2 psi + 2 pi]. Because h is linear in q,
  L_f h = H0 qd, L_f^2 h = H0 qdd_drift and L_g L_f h = H0 D^-1 B with H0 = [[0,0,1],[1,1,2]]
  (Rust gets the same numbers from nested dual numbers). Finite-time feedback of Bhat and
  Bernstein with the default `EpsilonScaling::Rate`: w = eps^2 Upsilon(v, vdot/eps), alpha = 0.9,
  eps = 20; torque = (L_g L_f h)^-1 (w - L_f^2 h) saturated at +-150 N.m.
* simulate/mod.rs (`ClosedLoop::run`): the initial state is a PRE-impact state, so the impact
  map is applied at t = 0. Then at each sample (10 kHz, zero-order hold, sample k of a step at
  t_start + k h) the torque is computed from the true state and the plant is integrated to the
  next sample with that torque held, stopping at the guard event. At an impact the impact map is
  applied and the sampling clock restarts at the impact time (a sample is taken at once).

Usage: biped_baseline.py [--steps N] [--json] [--method RK45|DOP853]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

# --- Parameters (model/params.rs, impact/mod.rs `Gait`, control/mod.rs, simulate/mod.rs) -----

M1, M2, M3 = 10.0, 10.0, 16.3  # kg
L1, L2, L3 = 0.8, 0.8, 0.625  # m
S1, S2, S3 = 0.279, 0.279, 0.15  # m
I1, I2, I3 = 0.4006, 0.4006, 2.0670  # kg m^2
ROTOR_INERTIA, GEAR_RATIO = 3.32e-4, 50.0
TORQUE_LIMIT = 150.0  # N m
G = 9.81  # m/s^2

DELTA2F, PSI_D = -2.3562, -0.5236  # rad
ALPHA, EPSILON = 0.9, 20.0

SAMPLE_RATE = 10_000.0  # Hz
MAX_STEP_DURATION = 3.0  # s
RTOL, ATOL = 1e-10, 1e-12

# The paper-smo scenario's true initial state, just BEFORE an impact (scenario.rs).
X0_MINUS = np.array([-1.53, 1.53, -0.05, -2.9374, -2.4033, -0.6283])

# Constant combinations of model/dynamics.rs `BipedModel::new`.
MM11 = M1 * (L1 - S1) ** 2 + I1 + (M2 + M3) * L1 * L1
MM22 = M2 * S2 * S2 + I2
MM33 = M3 * S3 * S3 + I3
A_ = M2 * L1 * S2
B_ = M3 * L1 * S3
ROTOR = GEAR_RATIO**2 * ROTOR_INERTIA
GA = G * (M1 * (L1 - S1) + (M2 + M3) * L1)
GB = G * M2 * S2
GC = G * M3 * S3

B_INPUT = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
H0 = np.array([[0.0, 0.0, 1.0], [1.0, 1.0, 2.0]])  # h(x) = H0 q + const


# --- Swing-phase model (model/dynamics.rs) ---------------------------------------------------


def unit(a):
    """Unit vector of a link at absolute angle `a` from the upward vertical."""
    return np.array([-math.sin(a), math.cos(a)])


def unit_prime(a):
    """d unit / da."""
    return np.array([-math.cos(a), -math.sin(a)])


def mass_matrix(q):
    c12 = math.cos(q[0] - q[1])
    c1 = math.cos(q[0])
    d12 = -A_ * c12
    d13 = MM11 - A_ * c12 - B_ * c1
    d23 = MM22 - A_ * c12
    d33 = MM11 + MM22 + MM33 - 2.0 * (A_ * c12 + B_ * c1)
    return np.array(
        [
            [MM11 + ROTOR, d12, d13],
            [d12, MM22 + ROTOR, d23],
            [d13, d23, d33],
        ]
    )


def mass_matrix_partials(q):
    """dD/dd1 and dD/dd2 (dD/dpsi = 0)."""
    e12 = A_ * math.sin(q[0] - q[1])
    e13 = e12 + B_ * math.sin(q[0])
    d1 = np.array([[0.0, e12, e13], [e12, 0.0, e12], [e13, e12, 2.0 * e13]])
    d2 = np.array([[0.0, -e12, -e12], [-e12, 0.0, -e12], [-e12, -e12, -2.0 * e12]])
    return d1, d2


def coriolis_vector(q, qd):
    """C(q, qd) qd = Ddot qd - 1/2 d(qd' D qd)/dq."""
    d1, d2 = mass_matrix_partials(q)
    v = (d1 * qd[0] + d2 * qd[1]) @ qd
    v[0] -= 0.5 * qd @ d1 @ qd
    v[1] -= 0.5 * qd @ d2 @ qd
    return v


def gravity(q):
    g1 = GA * math.sin(q[2] + q[0])
    g2 = -GB * math.sin(q[2] + q[1])
    return np.array([g1, g2, g1 + g2 - GC * math.sin(q[2])])


def swing_foot(q):
    """Position of the swing foot (leg 2's tip), stance foot at the origin."""
    hip = -unit(q[2] + q[0]) * L1
    return hip + unit(q[2] + q[1]) * L2


def flow(x, torque):
    """f(x) + g(x) torque: [D^-1 (B torque - C qd - G); qd]."""
    qd, q = x[:3], x[3:]
    rhs = B_INPUT @ torque - coriolis_vector(q, qd) - gravity(q)
    qdd = np.linalg.solve(mass_matrix(q), rhs)
    return np.concatenate([qdd, qd])


def guard(x):
    """gamma(q) = d2 + psi - (d2f + psi_d); negative during the step."""
    return x[4] + x[5] - (DELTA2F + PSI_D)


# --- Impact map with leg relabelling (impact/mod.rs) -----------------------------------------


def extended_mass_matrix(q):
    """De(q) (5x5) for qe = [d1, d2, psi, x_h, z_h]."""
    phi1, phi2 = q[2] + q[0], q[2] + q[1]

    def com_jacobian(du, cols):
        j = np.zeros((2, 5))
        j[:, 3:] = np.eye(2)
        for c in cols:
            j[:, c] += du
        return j

    j1 = com_jacobian(unit_prime(phi1) * S1, (0, 2))
    j2 = com_jacobian(unit_prime(phi2) * S2, (1, 2))
    j3 = com_jacobian(unit_prime(q[2]) * S3, (2,))
    de = M1 * j1.T @ j1 + M2 * j2.T @ j2 + M3 * j3.T @ j3
    w1 = np.array([1.0, 0.0, 1.0, 0.0, 0.0])
    w2 = np.array([0.0, 1.0, 1.0, 0.0, 0.0])
    de += I1 * np.outer(w1, w1) + I2 * np.outer(w2, w2)
    de[2, 2] += I3
    de[0, 0] += ROTOR
    de[1, 1] += ROTOR
    return de


def foot_jacobian(q, leg):
    idx, length = (0, L1) if leg == 1 else (1, L2)
    du = unit_prime(q[2] + q[idx]) * length
    j = np.zeros((2, 5))
    j[:, idx] = du
    j[:, 2] = du
    j[:, 3:] = np.eye(2)
    return j


def impact(x_minus):
    """Post-impact state, legs relabelled, and the impulse [F_t, F_n] on the new stance foot."""
    qd, q = x_minus[:3], x_minus[3:]
    vhip = -unit_prime(q[2] + q[0]) * (L1 * (qd[0] + qd[2]))
    qe_minus = np.concatenate([qd, vhip])
    de = extended_mass_matrix(q)
    e2 = foot_jacobian(q, 2)
    a = np.zeros((7, 7))
    a[:5, :5] = de
    a[:5, 5:] = -e2.T
    a[5:, :5] = e2
    rhs = np.concatenate([de @ qe_minus, np.zeros(2)])
    sol = np.linalg.solve(a, rhs)
    qdp = sol[:3]
    x_plus = np.array([qdp[1], qdp[0], qdp[2], q[1], q[0], q[2]])
    return x_plus, sol[5:]


# --- Controller (control/mod.rs) -------------------------------------------------------------


def sig(x, p):
    return math.copysign(abs(x) ** p, x)


def upsilon(v, s, alpha):
    """Bhat-Bernstein finite-time feedback for a double integrator (eq. 10)."""
    if s == 0.0 and v == 0.0:
        return 0.0
    vartheta = v + sig(s, 2.0 - alpha) / (2.0 - alpha)
    return -sig(vartheta, alpha / (2.0 - alpha)) - sig(s, alpha)


def output(x):
    """h(x) = [psi - psi_d, theta1 + theta2] with theta_i = d_i + psi + pi."""
    return np.array([x[5] - PSI_D, x[3] + x[4] + 2.0 * x[5] + 2.0 * math.pi])


def control(x):
    """Decoupling torque (eq. 8) with the finite-time feedback, saturated at +-U."""
    qd, q = x[:3], x[3:]
    d = mass_matrix(q)
    qdd_drift = np.linalg.solve(d, -coriolis_vector(q, qd) - gravity(q))
    v = output(x)
    vdot = H0 @ qd  # L_f h
    lf2h = H0 @ qdd_drift  # L_f^2 h
    lglfh = H0 @ np.linalg.solve(d, B_INPUT)  # L_g L_f h
    w = np.array([EPSILON**2 * upsilon(v[i], vdot[i] / EPSILON, ALPHA) for i in range(2)])
    demanded = np.linalg.solve(lglfh, w - lf2h)
    return np.clip(demanded, -TORQUE_LIMIT, TORQUE_LIMIT)


# --- The hybrid sampled-data loop (simulate/mod.rs `ClosedLoop::run`) ------------------------


class RunEnded(Exception):
    """The robot fell, left the domain or stopped: a result, not a bug."""


def impact_event(t, x, torque):
    return guard(x)


impact_event.terminal = True
impact_event.direction = 1.0


def integrate_sample(t0, x0, t1, torque, method):
    """Integrates the plant over one sample period with the torque held.

    Returns (t_end, x_end, impacted)."""
    events = [impact_event]
    t, x = t0, x0
    while True:
        sol = solve_ivp(
            flow_with_torque,
            (t, t1),
            x,
            method=method,
            rtol=RTOL,
            atol=ATOL,
            events=events,
            args=(torque,),
        )
        if not sol.success:
            raise RunEnded(f"integration failed at t={t}: {sol.message}")
        if sol.status == 1:  # the guard crossed zero upwards
            te, xe = sol.t_events[0][0], sol.y_events[0][0]
            if swing_foot(xe[3:])[0] > 0.0:
                return te, xe, True
            # Swing foot behind the stance foot (scuffing): not an impact. Like the Rust loop,
            # go on with the guard already non-negative (no new upward crossing in this period).
            print(f"warning: guard crossed with the swing foot behind at t={te}", file=sys.stderr)
            t, x, events = te, xe, None
            continue
        return sol.t[-1], sol.y[:, -1], False


def flow_with_torque(t, x, torque):
    return flow(x, torque)


def fall_check(x, t):
    q = x[3:]
    if np.any(np.abs(q) >= math.pi):
        raise RunEnded(f"left the domain at t={t}")
    hip_z = -unit(q[2] + q[0])[1] * L1
    if hip_z < 0.5 * L1:
        raise RunEnded(f"fell at t={t}: hip height {hip_z:.3f} m")
    if abs(x[5]) >= math.pi / 2:
        raise RunEnded(f"fell at t={t}: torso angle {x[5]:.3f} rad")


def run(steps, records, method="RK45"):
    """Walks `steps` steps, appending one record per impact to `records`."""
    h = 1.0 / SAMPLE_RATE
    t = 0.0
    x, _ = impact(X0_MINUS)  # the initial state is a pre-impact state
    for index in range(1, steps + 1):
        t_start = t
        k = 0
        while True:
            torque = control(x)  # sample k, zero-order hold until the next one
            t_next = t_start + (k + 1) * h
            t_end, x_end, impacted = integrate_sample(t, x, t_next, torque, method)
            if impacted:
                break
            fall_check(x_end, t_end)
            x, t = x_end, t_next
            k += 1
            if t - t_start > MAX_STEP_DURATION:
                raise RunEnded(f"no impact within {MAX_STEP_DURATION} s (t={t})")
        x_minus = x_end
        records.append(
            {
                "index": index,
                "t_impact": float(t_end),
                "duration": float(t_end - t_start),
                "thetadot1_minus": float(x_minus[0] + x_minus[2]),
                "x_minus": [float(v) for v in x_minus],
            }
        )
        x, _ = impact(x_minus)
        t = t_end  # the sampling clock restarts at the impact


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=10, help="number of steps to walk (default 10)")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    ap.add_argument(
        "--method",
        default="RK45",
        choices=["DOP853", "RK45"],
        help="solve_ivp method (default RK45, the same Dormand-Prince 5(4) pair as the Rust integrator)",
    )
    args = ap.parse_args(argv)
    if args.steps < 1:
        ap.error("--steps must be >= 1")
    t0 = time.perf_counter()
    outcome = "walking"
    records = []
    try:
        run(args.steps, records, args.method)
    except RunEnded as e:
        print(f"run ended early: {e}", file=sys.stderr)
        outcome = "ended"
    wall = time.perf_counter() - t0
    steps = [
        {k: r[k] for k in ("index", "t_impact", "thetadot1_minus")} for r in records
    ]
    if args.json:
        print(json.dumps({"steps": steps, "wall_time_s": wall}))
    else:
        for r in records:
            print(
                f"{r['index']:3} T={r['duration']:.4f} t={r['t_impact']:.6f} "
                f"td1-={r['thetadot1_minus']:+.8f}"
            )
        print(f"{outcome} in {wall:.2f} s ({args.method})")
    return 0 if outcome == "walking" else 1


if __name__ == "__main__":
    sys.exit(main())
