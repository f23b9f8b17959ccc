#!/usr/bin/env python3
"""Derivation of the planar three-link biped model of
Lebastard, Aoustin & Plestan, "Observer-based control of a walking biped robot
without orientation measurement", Robotica 24 (2006), and entry-by-entry
comparison with the paper's appendix A (D, H, G, B) and appendix B (D_e, D_R,
Delta).

Run:  python3 docs/derivation/derive_model.py      (needs only sympy)

Conventions (chosen so that the paper's D and G are reproduced with their signs)
-------------------------------------------------------------------------------
* q = [delta1, delta2, psi]; delta_i = relative angle torso/leg i, psi = absolute
  torso angle from the upward vertical; phi_i = psi + delta_i = absolute angle of
  leg i from the upward vertical (paper: theta_i = phi_i + pi, from the downward
  vertical, mirror condition theta1 + theta2 = 0).
* leg 1 = stance leg (foot pinned at the origin), leg 2 = swing leg.
* u(a) = (-sin a, cos a) in (x forward, z up); hip->foot of leg i is u(phi_i),
  hip->head of the torso is u(psi).
* hip = -L1 u(phi1); leg-i CoM = hip + s_i u(phi_i) (s_i from the hip);
  swing foot = hip + L2 u(phi2); torso CoM = hip + s3 u(psi).
* T = sum translational + I_i phi_i_dot^2/2 (legs) + I3 psi_dot^2/2
      + (1/2) N^2 I_rotor (delta1_dot^2 + delta2_dot^2)   (paper's rotor model)
* V = sum m_i g z_i.
* Impact: q_e = [q, x_t, z_t] (torso CoM), impulse at the swing foot only,
  post-impact swing-foot velocity zero, then relabel delta1 <-> delta2.

The Coriolis *matrix* is not unique; the Christoffel one is derived, and both the
matrix entries and the (unique) vector C(q,qdot) qdot are compared.
"""

import sympy as sp

# ----------------------------------------------------------------------------
# Symbols
# ----------------------------------------------------------------------------
d1, d2, psi, xt, zt = sp.symbols("delta1 delta2 psi x_t z_t", real=True)
dd1, dd2, dpsi, dxt, dzt = sp.symbols("dd1 dd2 dpsi dx_t dz_t", real=True)
m1, m2, m3, L1, L2, s1, s2, s3, I1, I2, I3, Ir, N, g = sp.symbols(
    "m1 m2 m3 L1 L2 s1 s2 s3 I1 I2 I3 I N g", positive=True)
I = Ir  # the paper calls the rotor inertia "I"

q = sp.Matrix([d1, d2, psi])
dq = sp.Matrix([dd1, dd2, dpsi])
phi1, phi2 = psi + d1, psi + d2
dphi1, dphi2 = dpsi + dd1, dpsi + dd2

PARAMS = {m1: 10, m2: 10, m3: sp.Rational(163, 10), L1: sp.Rational(8, 10),
          L2: sp.Rational(8, 10), s1: sp.Rational(279, 1000),
          s2: sp.Rational(279, 1000), s3: sp.Rational(15, 100),
          I1: sp.Rational(4006, 10000), I2: sp.Rational(4006, 10000),
          I3: sp.Rational(2067, 1000), Ir: sp.Rational(332, 1000000), N: 50,
          g: sp.Rational(981, 100)}
# paper's (pre-impact) state x = [dd1, dd2, dpsi, d1, d2, psi]
X_MINUS = [sp.Rational(-150, 100), sp.Rational(150, 100), 0,
           sp.Rational(-28798, 10000), sp.Rational(-23562, 10000),
           sp.Rational(-5236, 10000)]
STATE = {dd1: X_MINUS[0], dd2: X_MINUS[1], dpsi: X_MINUS[2],
         d1: X_MINUS[3], d2: X_MINUS[4], psi: X_MINUS[5]}


def u(a):
    return sp.Matrix([-sp.sin(a), sp.cos(a)])


def is_zero(expr):
    """Symbolic zero test, with a numeric fallback (reported separately)."""
    e = sp.simplify(sp.expand_trig(sp.expand(expr)))
    if e == 0:
        return True
    e = sp.simplify(sp.trigsimp(sp.expand(sp.expand_trig(e))))
    return e == 0


def fmt(x, n=10):
    return f"{float(x):.{n}g}"


def banner(t):
    print("\n" + "=" * 78 + "\n" + t + "\n" + "=" * 78)


def vel(p, coords, dcoords):
    return p.jacobian(coords) * dcoords


# ----------------------------------------------------------------------------
# 1. Single-support model by Lagrange (stance foot pinned at the origin)
# ----------------------------------------------------------------------------
hip = -L1 * u(phi1)
c1 = hip + s1 * u(phi1)
c2 = hip + s2 * u(phi2)
c3 = hip + s3 * u(psi)
foot2 = hip + L2 * u(phi2)


def kinetic(cs, coords, dcoords, rotor="paper"):
    v = [vel(c, coords, dcoords) for c in cs]
    T = sp.Rational(1, 2) * (m1 * (v[0].T * v[0])[0] + m2 * (v[1].T * v[1])[0]
                             + m3 * (v[2].T * v[2])[0])
    T += sp.Rational(1, 2) * (I1 * dphi1**2 + I2 * dphi2**2 + I3 * dpsi**2)
    if rotor == "paper":
        T += sp.Rational(1, 2) * N**2 * I * (dd1**2 + dd2**2)
    elif rotor == "exact":  # rotor stator on the torso, rotor speed psi_dot + N delta_i_dot
        T += sp.Rational(1, 2) * I * ((dpsi + N * dd1)**2 + (dpsi + N * dd2)**2)
    return sp.expand(T)


T = kinetic([c1, c2, c3], q, dq)
V = g * (m1 * c1[1] + m2 * c2[1] + m3 * c3[1])

D = sp.simplify(sp.hessian(T, dq))
G = sp.simplify(sp.Matrix([sp.diff(V, qi) for qi in q]))


def christoffel(Dm, qs, dqs):
    n = len(qs)
    C = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            C[k, j] = sp.simplify(sum(
                sp.Rational(1, 2) * (sp.diff(Dm[k, j], qs[i]) + sp.diff(Dm[k, i], qs[j])
                                     - sp.diff(Dm[i, j], qs[k])) * dqs[i]
                for i in range(n)))
    return C


C = christoffel(D, q, dq)
Cdq = sp.simplify(C * dq)
# check Lagrange directly: d/dt dT/dqdot - dT/dq + dV/dq = D qdd + C qdot + G
ddq = sp.Matrix(sp.symbols("ddd1 ddd2 ddpsi"))
lag = sp.Matrix([sum(sp.diff(sp.diff(T, dq[i]), v) * a for v, a in
                     list(zip(q, dq)) + list(zip(dq, ddq)))
                 - sp.diff(T, q[i]) + sp.diff(V, q[i]) for i in range(3)])
assert sp.simplify(lag - (D * ddq + Cdq + G)) == sp.zeros(3, 1)
Ddot = D.applyfunc(lambda e: sum(sp.diff(e, qi) * dqi for qi, dqi in zip(q, dq)))
assert sp.simplify(Ddot - C - C.T) == sp.zeros(3, 3)  # Ddot - 2C skew

# generalised input matrix: virtual work of Gamma_i on the relative angle delta_i
# (torque between torso and leg i)
B = sp.Matrix([[1, 0], [0, 1], [0, 0]])

# ----------------------------------------------------------------------------
# 2. The paper's appendix A, transcribed literally (eq. 48)
# ----------------------------------------------------------------------------
S12, C12 = sp.sin(d1 - d2), sp.cos(d1 - d2)
P_D = sp.zeros(3, 3)
P_D[0, 0] = N**2 * I - 2 * m1 * L1 * s1 + I1 + m1 * L1**2 + m1 * s1**2 + m2 * L1**2 + m3 * L1**2
P_D[0, 1] = P_D[1, 0] = -m2 * s2 * L1 * C12
P_D[0, 2] = P_D[2, 0] = (m1 * L1**2 - m3 * L1 * s3 * sp.cos(d1) + m3 * L1**2 + m2 * L1**2
                         - 2 * m1 * L1 * s1 + I1 - m2 * s2 * L1 * C12 + m1 * s1**2)
P_D[1, 1] = m2 * s2**2 + I2 + N**2 * I
P_D[1, 2] = P_D[2, 1] = -m2 * s2 * L1 * C12 + m2 * s2**2 + I2
P_D[2, 2] = (m1 * L1**2 - 2 * m3 * L1 * s3 * sp.cos(d1) + m3 * L1**2 + m2 * L1**2
             - 2 * m1 * L1 * s1 + I1 + I2 + I3 + m2 * s2**2
             - 2 * m2 * s2 * L1 * C12 + m1 * s1**2 + m3 * s3**2)

P_H = sp.zeros(3, 3)          # H11 and H22 are not printed -> 0
P_H[0, 1] = -m2 * s2 * L1 * S12 * (dpsi + dd2)
# printed: H13 = -L1(m2 s2 sin(d1-d2) dd2 + dpsi m3 s3 sin(d1) + m2 s2 sin(d1-d2)(dpsi+dd1)
# (one parenthesis is unmatched; closed at the end)
P_H[0, 2] = -L1 * (m2 * s2 * S12 * dd2 + dpsi * m3 * s3 * sp.sin(d1)
                   + m2 * s2 * S12 * (dpsi + dd1))
P_H[1, 0] = m2 * s2 * L1 * S12 * (dpsi + dd1)
P_H[1, 2] = m2 * s2 * L1 * S12 * (dpsi + dd1)
P_H[2, 0] = L1 * (m3 * s3 * sp.sin(d1) + m2 * s2 * S12) * (dpsi + dd1)
P_H[2, 1] = -m2 * s2 * L1 * S12 * (dpsi + dd2)
P_H[2, 2] = L1 * (dd1 * m3 * s3 * sp.sin(d1) + m2 * s2 * S12 * dd1 - m2 * s2 * S12 * dd2)

P_G = sp.Matrix([
    g * sp.sin(psi + d1) * (m1 * L1 - m1 * s1 + m2 * L1 + L1 * m3),
    -g * m2 * s2 * sp.sin(psi + d2),
    g * (m1 * sp.sin(psi + d1) * L1 - m1 * sp.sin(psi + d1) * s1 + m2 * L1 * sp.sin(psi + d1)
         - m2 * s2 * sp.sin(psi + d2) + m3 * L1 * sp.sin(psi + d1) - m3 * s3 * sp.sin(psi))])
P_B = sp.Matrix([[1, 0], [0, 1], [0, 0]])


def compare_matrix(name, paper, derived, printed=None):
    bad = []
    for i in range(paper.rows):
        for j in range(paper.cols):
            tag = f"{name}{i + 1}{j + 1}" if paper.cols > 1 else f"{name}{i + 1}"
            diff = sp.simplify(paper[i, j] - derived[i, j])
            ok = is_zero(diff)
            note = ""
            if printed is not None and not printed[i][j]:
                note = " (not printed in paper -> taken as 0)"
            if ok:
                print(f"  {tag:6s}: EQUAL{note}")
            else:
                print(f"  {tag:6s}: DIFFERENT{note}\n          paper - derived = {sp.factor(diff)}"
                      f"\n          derived         = {sp.factor(derived[i, j])}")
                bad.append(tag)
    return bad


banner("APPENDIX A: single-support model  D qdd + H qd + G = B Gamma")
print("Derived D (Lagrange):")
for i in range(3):
    for j in range(i, 3):
        print(f"  D{i + 1}{j + 1} = {sp.collect(sp.expand(D[i, j]), [sp.cos(d1), C12])}")
print("Derived Christoffel C:")
for i in range(3):
    for j in range(3):
        print(f"  C{i + 1}{j + 1} = {sp.factor(C[i, j])}")
print("Derived C qdot:")
for i in range(3):
    print(f"  (C qd)_{i + 1} = {sp.factor(Cdq[i])}")
print("Derived G:")
for i in range(3):
    print(f"  G{i + 1} = {G[i]}")

print("\n[D] paper vs derived")
badD = compare_matrix("D", P_D, D)
print("\n[G] paper vs derived")
badG = compare_matrix("G", P_G, G)
print("\n[B] paper vs derived")
badB = compare_matrix("B", P_B, B)
printedH = [[False, True, True], [True, False, True], [True, True, True]]
print("\n[H matrix] paper vs Christoffel C (matrix is not unique: informative)")
badH = compare_matrix("H", P_H, C, printedH)
print("\n[H qdot vector] paper vs derived C qdot (unique: decisive)")
P_Hdq = sp.simplify(P_H * dq)
badHdq = compare_matrix("(Hqd)_", P_Hdq, Cdq)

# energy argument: with the correct vector, qd^T (Ddot/2 qd - C qd) = 0 identically
pw = sp.simplify((dq.T * (Ddot * dq / 2 - P_Hdq))[0])
print("\n  Power balance test  qd^T (Ddot qd/2 - H_paper qd)  (must be 0 for a")
print("  conservative mechanical system, dE/dt = qd^T B Gamma):")
print(f"    = {sp.factor(pw)}")
pw_ok = sp.simplify((dq.T * (Ddot * dq / 2 - Cdq))[0])
print(f"    with derived C qd: {pw_ok}")

# corrected H13: paper's H13 with its last factor (dpsi + dd1) replaced by dpsi
H13_fix = -L1 * (m2 * s2 * S12 * dd2 + dpsi * m3 * s3 * sp.sin(d1) + m2 * s2 * S12 * dpsi)
P_Hfix = P_H.copy()
P_Hfix[0, 2] = H13_fix
print("\n  Paper's H with H13 := -L1 (m2 s2 sin(d1-d2) dd2 + dpsi m3 s3 sin(d1)"
      " + m2 s2 sin(d1-d2) dpsi):")
print("    H qdot == C qdot ?", sp.simplify(P_Hfix * dq - Cdq) == sp.zeros(3, 1))
print("    (Ddot - 2H) skew-symmetric ?",
      sp.simplify(Ddot - P_Hfix - P_Hfix.T) == sp.zeros(3, 3))
print("    H matrix == Christoffel C ?", sp.simplify(P_Hfix - C) == sp.zeros(3, 3))

# exact rotor kinetic energy
T_exact = kinetic([c1, c2, c3], q, dq, rotor="exact")
D_exact = sp.simplify(sp.hessian(T_exact, dq))
print("\n  Exact rotor KE (1/2) I (dpsi + N dd_i)^2 instead of (1/2) N^2 I dd_i^2:")
dD = sp.simplify(D_exact - D)
print("    D_exact - D_paper_model =", dD.tolist())
print("    numeric (N=50, I=3.32e-4):", [[fmt(e.subs(PARAMS), 4) for e in r]
                                        for r in dD.tolist()])

# impact surface: under the mirror law theta1 + theta2 = 0, i.e. phi1 + phi2 = -2 pi,
# the swing-foot height of equal legs is identically zero
z2_mirror = sp.simplify(foot2[1].subs(L2, L1).subs(d1, -2 * sp.pi - 2 * psi - d2))
print("\n  swing-foot height z2 = " + str(sp.simplify(foot2[1])))
print("  z2 with L1 = L2 and theta1 + theta2 = 0 (delta1 = -2pi - 2psi - delta2):", z2_mirror)
psi_d, d2f = sp.Rational(-5236, 10000), sp.Rational(-23562, 10000)
print("  implied delta1f = -2pi - delta2f - 2 psi_d =", fmt(sp.N(-2 * sp.pi - d2f - 2 * psi_d), 6))

# numbers at the paper's state
banner("NUMERIC REFERENCE VALUES (correct model) at the paper's state")
print("  q  =", X_MINUS[3:], "  qdot =", X_MINUS[:3])
Dn = D.subs(PARAMS).subs(STATE)
Cn = Cdq.subs(PARAMS).subs(STATE)
Gn = G.subs(PARAMS).subs(STATE)
print("  D =")
for i in range(3):
    print("    [" + ", ".join(fmt(sp.N(Dn[i, j], 30), 12) for j in range(3)) + "]")
print("  C qdot = [" + ", ".join(fmt(sp.N(Cn[i], 30), 12) for i in range(3)) + "]")
print("  G      = [" + ", ".join(fmt(sp.N(Gn[i], 30), 12) for i in range(3)) + "]")
Pn = P_Hdq.subs(PARAMS).subs(STATE)
print("  paper H qdot = [" + ", ".join(fmt(sp.N(Pn[i], 30), 12) for i in range(3)) + "]")
print("  swing foot (x2, z2) =", [fmt(sp.N(e.subs(PARAMS).subs(STATE), 30), 12) for e in foot2])

# ----------------------------------------------------------------------------
# 3. Extended model with the torso CoM (x_t, z_t) as base coordinates
# ----------------------------------------------------------------------------
qe = sp.Matrix([d1, d2, psi, xt, zt])
dqe = sp.Matrix([dd1, dd2, dpsi, dxt, dzt])
pt = sp.Matrix([xt, zt])
hip_e = pt - s3 * u(psi)
c1e = hip_e + s1 * u(phi1)
c2e = hip_e + s2 * u(phi2)
foot1e = hip_e + L1 * u(phi1)
foot2e = hip_e + L2 * u(phi2)
Te = kinetic([c1e, c2e, pt], qe, dqe)
De = sp.simplify(sp.hessian(Te, dqe))
J2 = sp.simplify(foot2e.jacobian(qe))   # 2x5, rows: x (tangential), z (normal)
DR = J2.T                               # 5x2 as in eq. (1), (4)

P_De = sp.zeros(5, 5)
printedDe = [[False] * 5 for _ in range(5)]


def setDe(i, j, expr):
    P_De[i - 1, j - 1] = P_De[j - 1, i - 1] = expr
    printedDe[i - 1][j - 1] = printedDe[j - 1][i - 1] = True


setDe(1, 1, m1 * s1**2 + I1 + N**2 * I)
setDe(1, 3, -m1 * s1 * s3 * sp.cos(d1) + m1 * s1**2 + I1)
setDe(1, 4, -m1 * s1 * sp.cos(psi + d1))
setDe(1, 5, -m1 * s1 * sp.sin(psi + d1))
setDe(2, 2, m2 * s2**2 + I2 + N**2 * I)
setDe(2, 3, -m2 * s2 * s3 * sp.cos(d2) + m2 * s2**2 + I2)
setDe(2, 4, -m2 * s2 * sp.cos(psi + d2))
setDe(3, 3, I1 + m1 * s1**2 + m1 * s3**2 + m2 * s3**2 - 2 * m1 * s1 * s3 * sp.cos(d1)
      - 2 * m2 * s2 * s3 * sp.cos(d2) + m2 * s2**2 + I2 + I3)
setDe(3, 4, m1 * s3 * sp.cos(psi) - m1 * s1 * sp.cos(psi + d1)
      + m2 * s3 * sp.cos(psi) - m2 * s2 * sp.cos(psi + d2))
setDe(3, 5, m1 * s3 * sp.sin(psi) - m1 * s1 * sp.sin(psi + d1)
      + m2 * s3 * sp.sin(psi) - m2 * s2 * sp.sin(psi + d2))
setDe(4, 4, m1 + m2 + m3)
P_DRT = sp.Matrix([
    [0, -L2 * sp.cos(psi + d2), s3 * sp.cos(psi) - L2 * sp.cos(psi + d2), 1, 0],
    [0, -L2 * sp.sin(psi + d2), s3 * sp.sin(psi) - L2 * sp.sin(psi + d2), 0, 1]])

banner("APPENDIX B: extended model, q_e = [delta1, delta2, psi, x_t, z_t]")
print("[D_e] paper vs derived (upper triangle; paper prints only some entries)")
badDe = []
for i in range(5):
    for j in range(i, 5):
        tag = f"De{i + 1}{j + 1}"
        diff = sp.simplify(P_De[i, j] - De[i, j])
        ok = is_zero(diff)
        pr = printedDe[i][j]
        if ok and pr:
            print(f"  {tag}: EQUAL")
        elif ok and not pr:
            print(f"  {tag}: not printed; derived = 0 (omission harmless)")
        elif not pr:
            print(f"  {tag}: NOT PRINTED, derived = {De[i, j]}   <-- missing entry")
            badDe.append(tag)
        else:
            print(f"  {tag}: DIFFERENT  paper - derived = {diff}")
            badDe.append(tag)
print("\n[D_R^T] (eq. 50) paper vs derived Jacobian of the swing foot (rows x, z)")
badDR = compare_matrix("DRT", P_DRT, J2)
print("  => D_R^T of (50) is the 2x5 Jacobian J2; its first row is the x (tangential)"
      "\n     direction, the second the z (normal) one, so the impulse multiplying D_R"
      "\n     is ordered [I_T, I_N] (paper names R_2 = [R_2N, R_2T]).")

# ----------------------------------------------------------------------------
# 4. Impact map, numerically
# ----------------------------------------------------------------------------
banner("IMPACT: post-impact state at the paper's state")
subsN = dict(PARAMS)
subsN.update({k: v for k, v in STATE.items() if k in (d1, d2, psi)})
qdm = sp.Matrix(X_MINUS[:3])
# pre-impact extended velocity: torso CoM velocity with stance foot pinned
dct = c3.jacobian(q) * dq
ct_n = c3.subs(subsN)
dct_n = dct.subs(subsN).subs({dd1: qdm[0], dd2: qdm[1], dpsi: qdm[2]})
qe_subs = dict(subsN)
qe_subs.update({xt: ct_n[0], zt: ct_n[1]})
dqe_m = sp.Matrix(list(qdm) + list(dct_n))
print("  pre-impact torso CoM (x_t, z_t) =", [fmt(sp.N(e, 30), 12) for e in ct_n],
      " velocity =", [fmt(sp.N(e, 30), 12) for e in dct_n])
# check stance foot is at the origin & stance foot velocity 0 (eq. 5)
J1 = foot1e.jacobian(qe)
print("  stance foot from extended kinematics =",
      [fmt(sp.N(e.subs(qe_subs), 30), 6) for e in foot1e],
      "  velocity =", [fmt(sp.N(e, 30), 6) for e in (J1.subs(qe_subs) * dqe_m)])


def impact(De_mat, J_mat, dqe_minus):
    """Solve [[De, -J^T], [J, 0]] [dqe+; Imp] = [De dqe-; 0]  (eq. 49, dims fixed)."""
    A = sp.zeros(7, 7)
    A[:5, :5] = De_mat
    A[:5, 5:] = -J_mat.T
    A[5:, :5] = J_mat
    rhs = sp.zeros(7, 1)
    rhs[:5, 0] = De_mat * dqe_minus
    Af = sp.Matrix(A).evalf(40)
    sol = Af.LUsolve(rhs.evalf(40))
    return sol[:5, 0], sol[5:, 0], Af


De_n = De.subs(qe_subs)
J2_n = J2.subs(qe_subs)
dqe_p, Imp, _ = impact(De_n, J2_n, dqe_m)


def relabel(dqp):
    # x+ = [dd1+, dd2+, dpsi+, d1+, d2+, psi+] after swapping legs
    return [dqp[1], dqp[0], dqp[2], X_MINUS[4], X_MINUS[3], X_MINUS[5]]


xplus = relabel(dqe_p)
print("\n  CORRECT model (derived D_e, J2):")
print("    qdot_e+ (before relabelling) = [" + ", ".join(fmt(e, 12) for e in dqe_p) + "]")
print("    impulse at swing foot [I_T (x), I_N (z)] = [" + ", ".join(fmt(e, 12) for e in Imp)
      + "]  N s")
print("    x+ (after relabelling) [dd1, dd2, dpsi, d1, d2, psi] =\n      ["
      + ", ".join(fmt(e, 12) for e in xplus) + "]")
print("    x+ to 10 significant digits: [" + ", ".join(fmt(e, 10) for e in xplus) + "]")
v2p = J2_n * dqe_p
v1p = (J1.subs(qe_subs) * dqe_p).evalf(30)
print("    post-impact swing-foot velocity =", [fmt(e, 3) for e in v2p])
print("    post-impact old stance-foot velocity (x, z) =", [fmt(e, 12) for e in v1p],
      "-> z > 0: takes off (H3)" if v1p[1] > 0 else "-> z <= 0: does NOT take off")
print("    |I_T / I_N| =", fmt(abs(Imp[0] / Imp[1]), 6), " (required friction coefficient)")
print("    momentum conjugate to delta1 conserved:",
      fmt((De_n * (dqe_p - dqe_m))[0], 3))

# independent cross-check 1: same impact with the stance-foot position (x1, z1) as
# base coordinates (hip = foot1 - L1 u(phi1)); the result must not depend on the base
x1, z1, dx1, dz1 = sp.symbols("x1 z1 dx1 dz1", real=True)
qb = sp.Matrix([d1, d2, psi, x1, z1])
dqb = sp.Matrix([dd1, dd2, dpsi, dx1, dz1])
hip_b = sp.Matrix([x1, z1]) - L1 * u(phi1)
cb = [hip_b + s1 * u(phi1), hip_b + s2 * u(phi2), hip_b + s3 * u(psi)]
Db = sp.simplify(sp.hessian(kinetic(cb, qb, dqb), dqb))
Jb = (hip_b + L2 * u(phi2)).jacobian(qb)
sb = dict(subsN)
sb.update({x1: 0, z1: 0})
dqb_m = sp.Matrix(list(qdm) + [0, 0])
dqb_p, Impb, _ = impact(Db.subs(sb), Jb.subs(sb), dqb_m)
print("\n  cross-check, stance-foot base coordinates: qdot+ = ["
      + ", ".join(fmt(e, 12) for e in dqb_p[:3]) + "], impulse = ["
      + ", ".join(fmt(e, 12) for e in Impb) + "]")
print("    max |difference| in qdot+ :",
      fmt(max(abs(a - b) for a, b in zip(dqb_p[:3], dqe_p[:3])), 3))

# independent cross-check 2 (physics): without rotors (I = 0) the angular momentum
# of the whole robot about the impact point is conserved through the impact.
def ang_mom(qd_e, subs_e, about):
    vals = {dd1: qd_e[0], dd2: qd_e[1], dpsi: qd_e[2], dxt: qd_e[3], dzt: qd_e[4]}
    Hm = 0
    for m, c, w, Ib in ((m1, c1e, dphi1, I1), (m2, c2e, dphi2, I2), (m3, pt, dpsi, I3)):
        r = (c - about)
        v = c.jacobian(qe) * dqe
        Hm += m * (r[0] * v[1] - r[1] * v[0]) + Ib * w
    return sp.N(Hm.subs(subs_e).subs(vals), 30)


s0 = dict(qe_subs)
s0[Ir] = 0
dqe_p0, Imp0, _ = impact(De.subs(s0), J2.subs(s0), dqe_m)
foot2_n = foot2e.subs(s0)
Hb, Ha = ang_mom(dqe_m, s0, foot2e), ang_mom(dqe_p0, s0, foot2e)
print("  cross-check, rotors removed (I=0): angular momentum about impact point"
      f"\n    before = {fmt(Hb, 12)}, after = {fmt(Ha, 12)}, diff = {fmt(Ha - Hb, 3)}")

# the paper's appendix-B formulas, literally (missing entries = 0)
print("\n  PAPER appendix B taken literally (unprinted D_e entries = 0, D_R^T of (50),")
print("  (49) read with its dimensionally consistent meaning [[De,-J^T],[J,0]]):")
P_De_n = P_De.subs(qe_subs)
P_J_n = P_DRT.subs(qe_subs)
print("    rank of literal D_e =", sp.Matrix(P_De_n.evalf(30)).rank(),
      ", det =", fmt(sp.Matrix(P_De_n.evalf(30)).det(), 6))
dqe_pp, Impp, _ = impact(P_De_n, P_J_n, dqe_m)
xplus_p = relabel(dqe_pp)
print("    qdot_e+ = [" + ", ".join(fmt(e, 10) for e in dqe_pp) + "]")
print("    impulse [I_T, I_N] = [" + ", ".join(fmt(e, 10) for e in Impp) + "]")
print("    x+ (paper, literal) = [" + ", ".join(fmt(e, 10) for e in xplus_p) + "]")
print("    x+ (correct)        = [" + ", ".join(fmt(e, 10) for e in xplus) + "]")
print("    difference          = [" + ", ".join(fmt(a - b, 4) for a, b in
                                               zip(xplus_p, xplus)) + "]")
for name, fix in (("De25 only", [(1, 4)]), ("De55 only", [(4, 4)]),
                  ("De25 and De55", [(1, 4), (4, 4)])):
    M = P_De.copy()
    for (i, j) in fix:
        M[i, j] = M[j, i] = De[i, j]
    dq_f, Imp_f, _ = impact(M.subs(qe_subs), P_J_n, dqe_m)
    xf = relabel(dq_f)
    print(f"    paper + {name:14s}: x+ velocities = [" + ", ".join(fmt(e, 10) for e in xf[:3])
          + "], max|diff vs correct| = "
          + fmt(max(abs(a - b) for a, b in zip(xf[:3], xplus[:3])), 3))

# effect of the exact rotor energy on the impact (informative)
Te_x = kinetic([c1e, c2e, pt], qe, dqe, rotor="exact")
De_x = sp.simplify(sp.hessian(Te_x, dqe))
dq_x, Imp_x, _ = impact(De_x.subs(qe_subs), J2_n, dqe_m)
print("\n  with exact rotor KE: x+ velocities = [" + ", ".join(fmt(e, 10) for e in relabel(dq_x)[:3])
      + "], impulse = [" + ", ".join(fmt(e, 10) for e in Imp_x) + "]")

# ----------------------------------------------------------------------------
# 5. Effect of the H13 erratum on the dynamics, numerically
# ----------------------------------------------------------------------------
banner("EFFECT OF THE H13 ERRATUM (Gamma = 0)")
print("  At the paper's state dpsi = 0, so the spurious term (prop. to dd1*dpsi) vanishes:")
Dn_f = sp.Matrix(Dn).evalf(30)
qdd_ok = Dn_f.LUsolve((-Cn - Gn).evalf(30))
qdd_pa = Dn_f.LUsolve((-Pn - Gn).evalf(30))
print("  qdd (correct C qd) = [" + ", ".join(fmt(e, 10) for e in qdd_ok) + "]")
print("  qdd (paper  H qd)  = [" + ", ".join(fmt(e, 10) for e in qdd_pa) + "]")
print("  (paper H qd - C qd) at the state = ["
      + ", ".join(fmt(sp.N(e, 30), 10) for e in (Pn - Cn)) + "]")

# second reference point with all velocities non-zero: the post-impact state x+
STATE2 = {dd1: xplus[0], dd2: xplus[1], dpsi: xplus[2], d1: xplus[3], d2: xplus[4],
          psi: xplus[5]}
print("\n  Second reference point = post-impact state x+ (all velocities non-zero):")
D2 = D.subs(PARAMS).subs(STATE2).evalf(30)
C2 = Cdq.subs(PARAMS).subs(STATE2).evalf(30)
G2 = G.subs(PARAMS).subs(STATE2).evalf(30)
P2 = P_Hdq.subs(PARAMS).subs(STATE2).evalf(30)
print("  D =")
for i in range(3):
    print("    [" + ", ".join(fmt(D2[i, j], 12) for j in range(3)) + "]")
print("  C qdot       = [" + ", ".join(fmt(e, 12) for e in C2) + "]")
print("  G            = [" + ", ".join(fmt(e, 12) for e in G2) + "]")
print("  paper H qdot = [" + ", ".join(fmt(e, 12) for e in P2) + "]")
qa = D2.LUsolve(-C2 - G2)
qb_ = D2.LUsolve(-P2 - G2)
print("  qdd (correct) = [" + ", ".join(fmt(e, 10) for e in qa) + "]")
print("  qdd (paper H) = [" + ", ".join(fmt(e, 10) for e in qb_) + "]")
print("  difference    = [" + ", ".join(fmt(a - b, 4) for a, b in zip(qb_, qa)) + "]")

banner("REFERENCE VALUES FOR THE RUST IMPLEMENTATION (10 significant digits)")
print("  at q = [-2.8798, -2.3562, -0.5236], qdot = [-1.5, 1.5, 0] (paper rotor model):")
for i in range(3):
    print("    D[%d]   = [" % (i + 1) + ", ".join(fmt(sp.N(Dn[i, j], 30)) for j in range(3)) + "]")
print("    C qdot = [" + ", ".join(fmt(sp.N(Cn[i], 30)) for i in range(3)) + "]")
print("    G      = [" + ", ".join(fmt(sp.N(Gn[i], 30)) for i in range(3)) + "]")
print("  post-impact x+ (relabelled) = [" + ", ".join(fmt(e) for e in xplus) + "]")
print("  swing-foot impulse [I_T (x), I_N (z)] = [" + ", ".join(fmt(e) for e in Imp) + "] N s")
print("  at x+ : C qdot = [" + ", ".join(fmt(e) for e in C2) + "]")
print("          G      = [" + ", ".join(fmt(e) for e in G2) + "]")
print("          D13 = " + fmt(D2[0, 2]) + ", D33 = " + fmt(D2[2, 2]))

banner("SUMMARY")
print("  D  mismatches      :", badD or "none")
print("  G  mismatches      :", badG or "none")
print("  B  mismatches      :", badB or "none")
print("  H  matrix entries  :", badH or "none", " (matrix not unique)")
print("  H qdot vector      :", badHdq or "none")
print("  D_e mismatches/missing:", badDe or "none")
print("  D_R^T mismatches   :", badDR or "none")
