#!/usr/bin/env python3
"""A numba implementation of `biped simulate --scenario paper-step-by-step --feedback true-state`.

The strong Python peer of issue 14: the 10 kHz sampled-data true-state loop written the way an
expert would write it for speed.

* The model's expressions are generated from a sympy derivation of the Lagrangian into
  `@njit` code (`derive_model.py` writes `model_gen.py`), common subexpressions eliminated.
* `D⁻¹` by the closed-form adjugate of the symmetric 3×3 `D`; the controller's 2×2 solve in
  closed form with partial pivoting.
* Dormand-Prince 5(4) (the DOPRI5 coefficients) with the Rust integrator's tolerances
  (`rtol = 1e-10`, `atol = 1e-12`), step-size memory across samples and steps, the same
  step-size rule, landing exactly on the sample instant, and the guard's zero crossing located
  by Illinois regula falsi on the fourth-order dense output (time tolerance 1e-13 s).
* The whole walk is one compiled function; every work array is allocated once before the loop
  (nothing is allocated per sample); small kernels are inlined.

What is simulated (crates/biped-core/src/simulate/mod.rs, `ClosedLoop::run_at`): the initial
state is a pre-impact state, so the impact map comes first; at each sample (10 kHz, sample k
of a step at `t_start + k h`, the clock restarting at every impact) the decoupling controller
with the finite-time feedback (`α = 0.9`, `ε = 20`, `w = ε² Υ(v, v̇/ε)`, torques saturated at
±150 N·m) reads the true state, and the plant is integrated to the next sample with that
torque held, stopping at the upward zero crossing of the guard `wrap(δ2 + ψ - (δ2f + ψ_d))`
with the swing foot ahead.

Usage: biped_numba.py [--steps N] [--json] [--repeat R]
  --repeat R: after the first (compiling) call, time R more calls in the same process and
  report their minimum and median (`warm_s`); `cold_call_s` is the first call, compilation
  included. The process's own wall time from start to exit is measured by bench/compare.sh.
"""

import argparse
import json
import math
import statistics
import sys
import time

import numpy as np
from numba import njit

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from model_gen import impact_terms, terms  # noqa: E402

# Scenario paper-step-by-step (scenarios/paper-step-by-step.toml).
L1, L2 = 0.8, 0.8
DELTA2F, PSI_D = -2.3562, -0.5236
GUARD_OFFSET = DELTA2F + PSI_D
ALPHA, EPSILON = 0.9, 20.0
TORQUE_LIMIT = 150.0
SAMPLE_RATE = 10_000.0
MAX_STEP_DURATION = 3.0
RTOL, ATOL, H_MIN = 1e-10, 1e-12, 1e-14
X0_MINUS = np.array([-1.725, 1.725, 0.0, -2.8798, -2.3562, -0.6021])

PI = math.pi
TAU = 2.0 * math.pi

# DOPRI5 (Hairer, Nørsett & Wanner, Solving ODEs I, II.6) and its dense output.
C2, C3, C4, C5 = 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0
A21 = 1.0 / 5.0
A31, A32 = 3.0 / 40.0, 9.0 / 40.0
A41, A42, A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
A51, A52, A53, A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
A61, A62, A63, A64, A65 = (
    9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0,
)
A71, A73, A74, A75, A76 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
E1, E3, E4, E5, E6, E7 = (
    71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0,
)
D1, D3, D4 = -12715105075.0 / 11282082432.0, 87487479700.0 / 32700410799.0, -10690763975.0 / 1880347072.0
D5, D6, D7 = (
    701980252875.0 / 199316789632.0, -1453857185.0 / 822651844.0, 69997945.0 / 29380423.0,
)
# 0.9 err^(-1/5) reaches the cap 5 below (0.9/5)^5; err = 0 must give 5, not a division error.
CAPPED_BELOW = 0.18**5 * (1.0 - 1e-9)


@njit(inline="always", cache=True)
def wrap(a):
    if -PI <= a < PI or not math.isfinite(a):
        return a
    r = (a + PI) % TAU - PI
    return r - TAU if r >= PI else r


@njit(inline="always", cache=True)
def inverse_spd3(d11, d12, d13, d22, d23, d33):
    """Adjugate inverse of the symmetric 3x3 D; returns its upper triangle."""
    c11 = d22 * d33 - d23 * d23
    c12 = d13 * d23 - d12 * d33
    c13 = d12 * d23 - d13 * d22
    r = 1.0 / (d11 * c11 + d12 * c12 + d13 * c13)
    return (
        c11 * r, c12 * r, c13 * r,
        (d11 * d33 - d13 * d13) * r, (d12 * d13 - d11 * d23) * r, (d11 * d22 - d12 * d12) * r,
    )


@njit(inline="always", cache=True)
def flow(x, u1, u2, out):
    """out = [D⁻¹ (B u - C q̇ - G); q̇]."""
    d11, d12, d13, d22, d23, d33, c1, c2, c3, g1, g2, g3 = terms(
        x[3], x[4], x[5], x[0], x[1], x[2]
    )
    i11, i12, i13, i22, i23, i33 = inverse_spd3(d11, d12, d13, d22, d23, d33)
    r1 = u1 - c1 - g1
    r2 = u2 - c2 - g2
    r3 = -c3 - g3
    out[0] = i11 * r1 + i12 * r2 + i13 * r3
    out[1] = i12 * r1 + i22 * r2 + i23 * r3
    out[2] = i13 * r1 + i23 * r2 + i33 * r3
    out[3] = x[0]
    out[4] = x[1]
    out[5] = x[2]


@njit(inline="always", cache=True)
def sig(x, p):
    if x == 0.0:
        return 0.0
    return math.copysign(abs(x) ** p, x)


@njit(inline="always", cache=True)
def upsilon(v, s):
    """Bhat-Bernstein finite-time feedback (eq. 10), |s|^(2-α) and |s|^α from one power."""
    if s == 0.0 and v == 0.0:
        return 0.0
    if s == 0.0:
        sig_2ma = 0.0
        sig_a = 0.0
    else:
        a = abs(s)
        t = a ** (1.0 - ALPHA)
        sig_2ma = math.copysign(a * t, s)
        sig_a = math.copysign(a / t, s)
    vartheta = v + sig_2ma / (2.0 - ALPHA)
    return -sig(vartheta, ALPHA / (2.0 - ALPHA)) - sig_a


@njit(inline="always", cache=True)
def control(x):
    """Decoupling torque (eq. 8) with the finite-time feedback, saturated; also returns the
    number of saturated channels (unused) so that the Rust loop's work is matched."""
    d11, d12, d13, d22, d23, d33, c1, c2, c3, g1, g2, g3 = terms(
        x[3], x[4], x[5], x[0], x[1], x[2]
    )
    i11, i12, i13, i22, i23, i33 = inverse_spd3(d11, d12, d13, d22, d23, d33)
    r1, r2, r3 = -c1 - g1, -c2 - g2, -c3 - g3
    qdd1 = i11 * r1 + i12 * r2 + i13 * r3
    qdd2 = i12 * r1 + i22 * r2 + i23 * r3
    qdd3 = i13 * r1 + i23 * r2 + i33 * r3
    # h = [psi - psi_d, d1 + d2 + 2 psi + 2 pi] (wrapped); H0 = [[0,0,1],[1,1,2]].
    v1 = wrap(x[5] - PSI_D)
    v2 = wrap(x[3] + x[4] + x[5] * 2.0 + 2.0 * PI)
    vd1 = x[2]
    vd2 = x[0] + x[1] + 2.0 * x[2]
    lf1 = qdd3
    lf2 = qdd1 + qdd2 + 2.0 * qdd3
    # L_g L_f h = H0 D⁻¹ B.
    a11, a12 = i13, i23
    a21, a22 = i11 + i12 + 2.0 * i13, i12 + i22 + 2.0 * i23
    w1 = EPSILON * EPSILON * upsilon(v1, vd1 / EPSILON)
    w2 = EPSILON * EPSILON * upsilon(v2, vd2 / EPSILON)
    b1, b2 = w1 - lf1, w2 - lf2
    # 2x2 Gaussian elimination with partial pivoting (multiplying by reciprocals).
    if abs(a21) > abs(a11):
        a11, a12, a21, a22 = a21, a22, a11, a12
        b1, b2 = b2, b1
    f = a21 * (1.0 / a11)
    if f != 0.0:
        a22 = a22 - f * a12
        b2 = b2 - f * b1
    t2 = b2 * (1.0 / a22)
    t1 = (b1 - a12 * t2) * (1.0 / a11)
    t1 = min(max(t1, -TORQUE_LIMIT), TORQUE_LIMIT)
    t2 = min(max(t2, -TORQUE_LIMIT), TORQUE_LIMIT)
    return t1, t2


@njit(inline="always", cache=True)
def guard(x4, x5):
    return wrap(x4 + x5 - GUARD_OFFSET)


@njit(inline="always", cache=True)
def dense_guard(t, t0, h, r1, r2, r3, r4, r5):
    s = (t - t0) / h
    s1 = 1.0 - s
    y4 = r1[4] + (r2[4] + (r3[4] + (r4[4] + r5[4] * s1) * s) * s1) * s
    y5 = r1[5] + (r2[5] + (r3[5] + (r4[5] + r5[5] * s1) * s) * s1) * s
    return guard(y4, y5)


@njit(cache=True)
def impact(xm, out):
    """Impact map with relabelling: solves [[De, -E2'], [E2, 0]] [qe+; F] = [De qe-; 0]."""
    e = impact_terms(xm[3], xm[4], xm[5])
    a = np.zeros((7, 7))
    k = 0
    for i in range(5):
        for j in range(i, 5):
            a[i, j] = e[k]
            a[j, i] = e[k]
            k += 1
    for i in range(2):
        for j in range(5):
            a[5 + i, j] = e[15 + 5 * i + j]
            a[j, 5 + i] = -e[15 + 5 * i + j]
    phi1 = xm[5] + xm[3]
    w = L1 * (xm[0] + xm[2])
    qe = np.array([xm[0], xm[1], xm[2], math.cos(phi1) * w, math.sin(phi1) * w])
    rhs = np.zeros(7)
    for i in range(5):
        for j in range(5):
            rhs[i] += a[i, j] * qe[j]
    sol = np.linalg.solve(a, rhs)
    out[0], out[1], out[2] = sol[1], sol[0], sol[2]
    out[3], out[4], out[5] = xm[4], xm[3], xm[5]


@njit(cache=True)
def walk(x0_minus, steps, td_out, t_out):
    """Walks `steps` steps; writes θ̇1⁻ and the impact time of each. Returns the steps done."""
    n = 6
    h_sample = 1.0 / SAMPLE_RATE
    x = np.empty(n)
    impact(x0_minus, x)
    k1, k2, k3, k4 = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    k5, k6, k7 = np.empty(n), np.empty(n), np.empty(n)
    y, ys, y1 = np.empty(n), np.empty(n), np.empty(n)
    r2, r3, r4, r5 = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    xm = np.empty(n)
    h_next = h_sample  # the integrator's step memory, kept across samples and steps
    t = 0.0
    for index in range(steps):
        t_start = t
        ks = 0
        impacted = False
        while not impacted:
            u1, u2 = control(x)
            t_end = t_start + (ks + 1) * h_sample
            # --- integrate from (t, x) to t_end with (u1, u2) held, stopping at the guard.
            tt = t
            for i in range(n):
                y[i] = x[i]
            flow(y, u1, u2, k1)
            g0 = guard(y[4], y[5])
            while tt < t_end:
                # One accepted DOPRI5 step, not past t_end.
                while True:
                    h = min(h_next, t_end - tt)
                    if tt + h * 1.0001 >= t_end:
                        h = t_end - tt
                    if h < H_MIN and t_end - tt > H_MIN:
                        raise RuntimeError("step size collapse")
                    for i in range(n):
                        ys[i] = y[i] + k1[i] * (A21 * h)
                    flow(ys, u1, u2, k2)
                    for i in range(n):
                        ys[i] = y[i] + (k1[i] * A31 + k2[i] * A32) * h
                    flow(ys, u1, u2, k3)
                    for i in range(n):
                        ys[i] = y[i] + (k1[i] * A41 + k2[i] * A42 + k3[i] * A43) * h
                    flow(ys, u1, u2, k4)
                    for i in range(n):
                        ys[i] = y[i] + (k1[i] * A51 + k2[i] * A52 + k3[i] * A53 + k4[i] * A54) * h
                    flow(ys, u1, u2, k5)
                    for i in range(n):
                        ys[i] = y[i] + (
                            k1[i] * A61 + k2[i] * A62 + k3[i] * A63 + k4[i] * A64 + k5[i] * A65
                        ) * h
                    flow(ys, u1, u2, k6)
                    for i in range(n):
                        y1[i] = y[i] + (
                            k1[i] * A71 + k3[i] * A73 + k4[i] * A74 + k5[i] * A75 + k6[i] * A76
                        ) * h
                    flow(y1, u1, u2, k7)
                    err = 0.0
                    for i in range(n):
                        ei = (
                            k1[i] * E1 + k3[i] * E3 + k4[i] * E4 + k5[i] * E5 + k6[i] * E6
                            + k7[i] * E7
                        ) * h
                        sc = ATOL + RTOL * max(abs(y[i]), abs(y1[i]))
                        err += (ei / sc) ** 2
                    err = math.sqrt(err / n)
                    if not math.isfinite(err):
                        raise RuntimeError("non-finite step")
                    if err < CAPPED_BELOW:
                        factor = 5.0
                    else:
                        factor = min(max(0.9 * err**-0.2, 0.2), 5.0)
                    if err <= 1.0:
                        if h >= h_next * 0.999 or factor < 1.0:
                            h_next = h * factor
                        break
                    h_next = h * min(factor, 1.0)
                t0 = tt
                t1 = tt + h
                g1 = guard(y1[4], y1[5])
                if g0 < 0.0 and g1 >= 0.0 and abs(g1 - g0) < PI:
                    # Dense output coefficients, then Illinois regula falsi on the guard.
                    for i in range(n):
                        r2[i] = y1[i] - y[i]
                        r3[i] = k1[i] * h - r2[i]
                        r4[i] = r2[i] - k7[i] * h - r3[i]
                        r5[i] = (
                            k1[i] * D1 + k3[i] * D3 + k4[i] * D4 + k5[i] * D5 + k6[i] * D6
                            + k7[i] * D7
                        ) * h
                    a, b = t0, t1
                    ga = dense_guard(a, t0, h, y, r2, r3, r4, r5)
                    gb = dense_guard(b, t0, h, y, r2, r3, r4, r5)
                    if ga == 0.0:
                        ti = a
                    elif gb == 0.0:
                        ti = b
                    else:
                        side = 0
                        ti = 0.5 * (a + b)
                        for _ in range(200):
                            c = (a * gb - b * ga) / (gb - ga)
                            if not (math.isfinite(c) and a < c < b):
                                c = 0.5 * (a + b)
                            gc = dense_guard(c, t0, h, y, r2, r3, r4, r5)
                            if gc == 0.0 or abs(b - a) < 1e-13:
                                ti = c
                                break
                            if (gc > 0.0) == (gb > 0.0):
                                b, gb = c, gc
                                if side == 1:
                                    ga *= 0.5
                                side = 1
                            else:
                                a, ga = c, gc
                                if side == -1:
                                    gb *= 0.5
                                side = -1
                            if abs(b - a) < 1e-13:
                                ti = a if abs(ga) < abs(gb) else b
                                break
                    s = (ti - t0) / h
                    s1 = 1.0 - s
                    for i in range(n):
                        xm[i] = y[i] + (r2[i] + (r3[i] + (r4[i] + r5[i] * s1) * s) * s1) * s
                    # A foot strike only with the swing foot ahead of the stance foot.
                    foot_x = L1 * math.sin(xm[5] + xm[3]) - L2 * math.sin(xm[5] + xm[4])
                    if foot_x > 0.0:
                        impacted = True
                        break
                tt = t1
                for i in range(n):
                    y[i] = y1[i]
                    k1[i] = k7[i]
                g0 = g1
            if impacted:
                break
            for i in range(n):
                x[i] = y[i]
            t = t_end
            ks += 1
            if t - t_start > MAX_STEP_DURATION:
                return index
        td_out[index] = xm[0] + xm[2]
        t_out[index] = ti
        impact(xm, x)
        t = ti
    return steps


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--repeat", type=int, default=0, help="timed warm calls after the first")
    args = ap.parse_args(argv)
    if args.steps < 1:
        ap.error("--steps must be >= 1")
    td = np.zeros(args.steps)
    ti = np.zeros(args.steps)
    t0 = time.perf_counter()
    done = walk(X0_MINUS, args.steps, td, ti)
    cold = time.perf_counter() - t0
    warm = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        walk(X0_MINUS, args.steps, td, ti)
        warm.append(time.perf_counter() - t0)
    result = {
        "outcome": "walking" if done == args.steps else "ended",
        "steps": [
            {"index": i + 1, "t_impact": float(ti[i]), "thetadot1_minus": float(td[i])}
            for i in range(done)
        ],
        "cold_call_s": cold,
        "warm_s": {"runs": warm, "min": min(warm), "median": statistics.median(warm)}
        if warm
        else None,
    }
    if args.json:
        print(json.dumps(result))
    else:
        for s in result["steps"]:
            print(f"{s['index']:3} t={s['t_impact']:.6f} td1-={s['thetadot1_minus']:+.14f}")
        print(f"first call {cold:.3f} s" + (
            f", warm min {min(warm) * 1e3:.2f} ms median {statistics.median(warm) * 1e3:.2f} ms"
            if warm else ""))
    return 0 if done == args.steps else 1


if __name__ == "__main__":
    sys.exit(main())
