#!/usr/bin/env python3
"""Reference values of the load-controlled (imposed-tension) theory at 60 digits (mpmath).

Under an imposed tension T the homogeneous cylinder follows T(l) = e'(l) up to the tension's local
maximum at the spinodal l_-, then snaps to the other root of T(l) = T(l_-) beyond l_+ (loading);
on unloading it follows the string branch down to the local minimum T(l_+) and snaps to the root
of T(l) = T(l_+) below l_- (see docs/theory.md, "Load control").

Independent of the Rust engine (which uses the closed-form spinodals, the spinodal tension
3 (l + 1/l^2) and a deflated quartic for the snap targets of neo-Hookean):

* the spinodals are bracketed roots of e''(l) = 0 (neo-Hookean: e'' written out; the other laws:
  mpmath's numerical derivative of the chain-rule tension of material_reference.py);
* the extreme tensions are T at those roots, from its definition;
* the snap targets are bracketed roots of T(l) - T(l_-+) = 0 on (l_+, oo) and (0, l_-);
* the Maxwell alternative (T*, l1, l2) is the common tangent of material_reference.py (other laws)
  or of the textbook system (neo-Hookean), by Newton.

Each input is an exact binary64 number (its repr): Gamma ("gamma" rows) or eps above the law's
exact critical point ("eps" rows, Gamma = Gamma_c + eps). Regenerate (about a minute) with

    python3 tests/reference/load_control_reference.py

which writes tests/data/load_control_reference.csv; it needs mpmath (`pip install mpmath`, or the
venv of tools/reference-python-env.sh). The CSV is committed; the tests do not run Python.
"""
import os
import sys

from mpmath import mp, mpf, sqrt, findroot, cbrt

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import material_reference as mr  # noqa: E402  (the laws, their tension and common tangent)

mp.dps = 60
DATA = os.path.join(HERE, "..", "data")
SQRT32 = sqrt(32)


class NeoHookean:
    name = "neo-hookean"
    param = 0.0
    lower, upper = mpf(0), mp.inf

    def W(self, i1, i2):
        return (i1 - 3) / 2

    def W1(self, i1, i2):
        return mpf(1) / 2

    def W2(self, i1, i2):
        return mpf(0)


def neo_stiffness(G, l):
    return 1 + 2 / l ** 3 - G / (2 * l ** mpf(1.5))


def root(f, a, b):
    """A root of f on (a, b) where f changes sign: bisection to a tight bracket, then the
    Anderson-Bjorck solver of mpmath (bracketing, so it cannot leave the interval)."""
    fa, fb = f(a), f(b)
    assert fa * fb < 0, (a, b, fa, fb)
    for _ in range(60):
        m = (a + b) / 2
        fm = f(m)
        if fm * fa > 0:
            a, fa = m, fm
        else:
            b, fb = m, fm
    x = findroot(f, (a, b), solver="anderson", tol=mpf(10) ** -55, maxsteps=400)
    assert a <= x <= b, (a, x, b)
    return x


def load_control(law, G, lc):
    T = lambda l: mr.tension(law, G, l)
    if isinstance(law, NeoHookean):
        k = lambda l: neo_stiffness(G, l)
    else:
        k = lambda l: mr.stiffness(law, G, l)
    lo = law.lower * (1 + mpf(10) ** -20) if law.lower > 0 else mpf(10) ** -30
    hi = lc
    while k(hi) <= 0 or hi == lc:
        hi = hi * 2 if law.upper == mp.inf else hi + (law.upper - hi) / 2
    # lc, the minimum of 2 l^(3/2) W_uni'', is inside the concave region: G(lc) = Gamma_c < Gamma.
    inside = lc
    assert k(inside) < 0
    lm = root(k, lo, inside)
    lp = root(k, inside, hi)
    tmax, tmin = T(lm), T(lp)
    # Loading: beyond l_+, where T rises past T(l_-).
    up = lp * 2 if law.upper == mp.inf else lp + (law.upper - lp) / 2
    while T(up) <= tmax:
        up = up * 2 if law.upper == mp.inf else up + (law.upper - up) / 2
    load_to = root(lambda l: T(l) - tmax, lp, up)
    unload_to = root(lambda l: T(l) - tmin, lo, lm)
    return lm, lp, tmax, tmin, load_to, unload_to


def law_binodals(law, G, lc, gc, A):
    """The common tangent from the near-critical start, continued in geometric steps of eps."""
    eps = G - gc
    e0 = min(eps, mpf("0.01"))
    d = sqrt(3 * e0 / (A * lc ** mpf(1.5)))
    sol = mr.binodals(law, gc + e0, (lc - d, lc + d))
    if eps > e0:
        steps = 100
        for kk in range(1, steps + 1):
            sol = mr.binodals(law, gc + e0 * (eps / e0) ** (mpf(kk) / steps), sol)
    l1, l2 = sol
    return mr.tension(law, G, l1), l1, l2


def fmt(x):
    return mp.nstr(x, 30, min_fixed=-1, max_fixed=-1)


def main():
    rows = []
    neo = NeoHookean()
    lc = cbrt(2)
    targets = [("eps", e, SQRT32 + mpf(e)) for e in [1e-8, 1e-6, 1e-4, 1e-2, 0.1, 0.5, 1.0, 2.0]]
    targets += [("gamma", g, mpf(g)) for g in [6.0, 7.0, 8.0, 10.0, 20.0, 50.0, 100.0, 1000.0, 1e4]]
    for kind, value, G in targets:
        lm, lp, tmax, tmin, load_to, unload_to = load_control(neo, G, lc)
        ts, l1, l2 = law_binodals(neo, G, lc, SQRT32, 9 / (2 * lc * lc))
        assert unload_to < l1 < lm < lp < l2 < load_to
        assert tmin < ts < tmax
        rows.append([neo.name, repr(neo.param), kind, repr(value), repr(float(G)),
                     *map(fmt, [lm, lp, tmax, tmin, load_to, unload_to, ts, l1, l2])])
        print(f"neo-hookean {kind} {value}: T_max {mp.nstr(tmax, 15)} T_min {mp.nstr(tmin, 15)}", file=sys.stderr)
    laws = [mr.MooneyRivlin(f) for f in [0.25, 0.5]] + [mr.Gent(jm) for jm in [3.0, 10.0, 100.0]]
    for law in laws:
        lcl, gc = mr.critical(law, mr.critical_guess(law))
        A = mr.fourth(law, gc, lcl)
        targets = [("eps", e, gc + mpf(e)) for e in [0.01, 0.1, 1.0]]
        targets += [("gamma", g, mpf(g)) for g in [7.0, 8.0, 10.0, 20.0, 50.0, 100.0]]
        for kind, value, G in targets:
            lm, lp, tmax, tmin, load_to, unload_to = load_control(law, G, lcl)
            ts, l1, l2 = law_binodals(law, G, lcl, gc, A)
            assert unload_to < l1 < lm < lp < l2 < load_to, (law.name, law.param, value)
            assert tmin < ts < tmax
            rows.append([law.name, repr(law.param), kind, repr(value), repr(float(G)),
                         *map(fmt, [lm, lp, tmax, tmin, load_to, unload_to, ts, l1, l2])])
        print(f"{law.name} {law.param}: done", file=sys.stderr)
    with open(os.path.join(DATA, "load_control_reference.csv"), "w") as out:
        out.write("# mpmath 60-digit reference; see tests/reference/load_control_reference.py\n")
        out.write("law,parameter,input_kind,input,gamma,lambda_minus,lambda_plus,tension_max,tension_min,"
                  "load_to,unload_to,tension_plateau,lambda1,lambda2\n")
        for r in rows:
            out.write(",".join(r) + "\n")


if __name__ == "__main__":
    main()
