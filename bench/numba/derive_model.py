#!/usr/bin/env python3
"""Derives the three-link biped's equations with sympy and writes them as numba code.

The way an expert would build a fast Python model: the Lagrangian is written once from the
kinematics (stance foot pinned at the origin, x forward, z up, link angles from the upward
vertical, `u(a) = (-sin a, cos a)`), sympy derives

* `D(q)` (the Hessian of the kinetic energy in `q̇`), `C(q, q̇) q̇ = Ḋ q̇ - ½ ∂(q̇ᵀ D q̇)/∂q` and
  `G(q) = ∂V/∂q` of the swing phase (`crates/biped-core/src/robots/three_link/dynamics.rs`);
* the extended inertia matrix `D_e(q)` (5×5, `q_e = [δ1, δ2, ψ, x_h, z_h]`) and the swing
  foot's Jacobian `E2(q)` (2×5) of the impact map (`robots/three_link/impact.rs`);

then common subexpressions are eliminated (`sympy.cse`) and the result is printed as
`@njit(inline="always")` functions into `model_gen.py`. Parameters are module constants, which
numba folds at compile time. Nothing here is copied from the Rust code: only the physics
(the same Lagrangian) is shared, so agreement of the two loops is a real cross-check.

Usage: derive_model.py [--out PATH]   (default: model_gen.py next to this file)
"""

import argparse
import pathlib

import sympy as sp

PARAMS = dict(
    m1=10.0, m2=10.0, m3=16.3, l1=0.8, l2=0.8, l3=0.625, s1=0.279, s2=0.279, s3=0.15,
    i1=0.4006, i2=0.4006, i3=2.0670, rotor_inertia=3.32e-4, gear_ratio=50.0, g=9.81,
)


def derive():
    d1, d2, psi = sp.symbols("d1 d2 psi", real=True)
    dd1, dd2, dpsi = sp.symbols("dd1 dd2 dpsi", real=True)
    xh, zh, dxh, dzh = sp.symbols("xh zh dxh dzh", real=True)
    m1, m2, m3, l1, l2, s1, s2, s3, i1, i2, i3, ir, nr, g = sp.symbols(
        "M1 M2 M3 L1 L2 S1 S2 S3 I1 I2 I3 IR NR GRAV", positive=True
    )
    q = sp.Matrix([d1, d2, psi])
    qd = sp.Matrix([dd1, dd2, dpsi])

    def u(a):
        return sp.Matrix([-sp.sin(a), sp.cos(a)])

    phi1, phi2 = psi + d1, psi + d2

    def lagrangian_terms(hip, coords, vels):
        com = [hip + u(phi1) * s1, hip + u(phi2) * s2, hip + u(psi) * s3]
        masses = [m1, m2, m3]

        def ddt(e):
            return sum(sp.diff(e, c) * v for c, v in zip(coords, vels))

        kin = sum(m * (ddt(c[0]) ** 2 + ddt(c[1]) ** 2) for m, c in zip(masses, com)) / 2
        kin += (i1 * (dd1 + dpsi) ** 2 + i2 * (dd2 + dpsi) ** 2 + i3 * dpsi**2) / 2
        kin += nr**2 * ir * (dd1**2 + dd2**2) / 2
        pot = g * sum(m * c[1] for m, c in zip(masses, com))
        return kin, pot

    # Swing phase: the stance foot at the origin, the hip at -l1 u(φ1).
    kin, pot = lagrangian_terms(-u(phi1) * l1, list(q), list(qd))
    dmat = sp.hessian(kin, list(qd)).applyfunc(lambda e: sp.trigsimp(sp.expand(e)))
    ddot = sum((sp.diff(dmat, c) * v for c, v in zip(q, qd)), sp.zeros(3, 3))
    quad = (qd.T * dmat * qd)[0]
    cq = ddot * qd - sp.Matrix([sp.diff(quad, c) for c in q]) / 2
    cq = cq.applyfunc(lambda e: sp.trigsimp(sp.expand(sp.expand_trig(e))))
    grav = sp.Matrix([sp.diff(pot, c) for c in q]).applyfunc(sp.simplify)

    # Impact: the hip's position free, qe = [δ1, δ2, ψ, x_h, z_h].
    qe = [d1, d2, psi, xh, zh]
    qed = [dd1, dd2, dpsi, dxh, dzh]
    kin_e, _ = lagrangian_terms(sp.Matrix([xh, zh]), qe, qed)
    de = sp.hessian(kin_e, qed).applyfunc(lambda e: sp.trigsimp(sp.expand(e)))
    foot2 = sp.Matrix([xh, zh]) + u(phi2) * l2
    e2 = foot2.jacobian(qe)
    return (d1, d2, psi, dd1, dd2, dpsi), dmat, cq, grav, de, e2


def emit(name, args, outputs, doc):
    """One @njit function returning a tuple of the expressions, after CSE."""
    subs, reduced = sp.cse(outputs, symbols=sp.numbered_symbols("t"), optimizations="basic")
    from sympy.printing.pycode import PythonCodePrinter

    printer = PythonCodePrinter({"fully_qualified_modules": True})
    lines = ['@njit(inline="always", cache=True)', f"def {name}({', '.join(map(str, args))}):"]
    lines.append(f'    """{doc}"""')
    for s, e in subs:
        lines.append(f"    {s} = {printer.doprint(e)}")
    lines.append("    return (")
    for e in reduced:
        # Constant entries as floats: a homogeneous tuple can be indexed at run time.
        text = repr(float(e)) if e.is_number else printer.doprint(e)
        lines.append(f"        {text},")
    lines.append("    )")
    ops = sp.count_ops([e for _, e in subs] + list(reduced), visual=False)
    return "\n".join(lines), ops


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(pathlib.Path(__file__).with_name("model_gen.py")))
    args = ap.parse_args()
    (d1, d2, psi, dd1, dd2, dpsi), dmat, cq, grav, de, e2 = derive()
    upper = [dmat[i, j] for i in range(3) for j in range(i, 3)]
    f_terms, ops_terms = emit(
        "terms",
        [d1, d2, psi, dd1, dd2, dpsi],
        upper + list(cq) + list(grav),
        "D (upper triangle d11 d12 d13 d22 d23 d33), C(q, qd) qd, G(q).",
    )
    de_upper = [de[i, j] for i in range(5) for j in range(i, 5)]
    f_impact, ops_impact = emit(
        "impact_terms",
        [d1, d2, psi],
        de_upper + [e2[i, j] for i in range(2) for j in range(5)],
        "D_e upper triangle (15, row-major) and E2 (2x5, row-major).",
    )
    p = PARAMS
    consts = {
        "M1": p["m1"], "M2": p["m2"], "M3": p["m3"], "L1": p["l1"], "L2": p["l2"],
        "S1": p["s1"], "S2": p["s2"], "S3": p["s3"], "I1": p["i1"], "I2": p["i2"],
        "I3": p["i3"], "IR": p["rotor_inertia"], "NR": p["gear_ratio"], "GRAV": p["g"],
    }
    head = [
        '"""Generated by derive_model.py from a sympy derivation of the Lagrangian: do not edit.',
        "",
        f"Operations after CSE (sympy.count_ops): terms {ops_terms}, impact_terms {ops_impact}.",
        '"""',
        "",
        "import math",
        "",
        "from numba import njit",
        "",
    ]
    head += [f"{k} = {v!r}" for k, v in consts.items()]
    text = "\n".join(head) + "\n\n\n" + f_terms + "\n\n\n" + f_impact + "\n"
    pathlib.Path(args.out).write_text(text)
    print(f"wrote {args.out}: terms {ops_terms} ops, impact_terms {ops_impact} ops")


if __name__ == "__main__":
    main()
