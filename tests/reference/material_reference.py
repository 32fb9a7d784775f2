#!/usr/bin/env python3
"""Reference values of the phase-separation theory for Mooney-Rivlin and Gent, 60 digits (mpmath).

Independent of the Rust solver (which finds the minimum of G = 2 l^(3/2) W'' and solves the
equal-area rule in the plateau tension with closed-form derivatives of the uniaxial energy):

* W is written from its definition in the invariants, W_uni(l) = W(l^2 + 2/l, 2l + 1/l^2);
  the tension T = e' by the chain rule in the invariants, and every higher derivative by
  mpmath's numerical differentiation (mp.diff) at 60 digits;
* the critical point solves the two-equation system e''(l; G) = 0, e'''(l; G) = 0 for (l, G);
* the binodals solve the textbook common-tangent system
      T(l1) = T(l2),   e(l2) - e(l1) = T(l1) (l2 - l1)
  by multidimensional Newton, started from the near-critical law and continued in Gamma;
* spinodals and the zero-tension stretch are bracketed root searches.

Laws (units mu = a = 1): Mooney-Rivlin W = (1-f)/2 (I1-3) + f/2 (I2-3); Gent
W = -(Jm/2) ln(1 - (I1-3)/Jm). Energies per unit reference length: e = 2 G sqrt(l) + W_uni.

Each input is an exact binary64 number (written as its repr): Gamma itself ("gamma" rows), or the
distance eps above the law's exact critical Gamma_c ("eps" rows, Gamma = Gamma_c + eps), so the
reference is the answer for exactly the number the Rust side sees. Regenerate (seconds to a minute) with

    python3 tests/reference/material_reference.py

which writes tests/data/material_reference.csv (the rows) and tests/data/material_critical.csv
(the critical points); it needs mpmath (`pip install mpmath`, or the venv of
`tools/reference-python-env.sh`). The CSVs are committed; the tests do not run Python.
"""
import os
import sys
from mpmath import mp, mpf, sqrt, log, findroot, diff, polyroots

mp.dps = 60
HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")


class MooneyRivlin:
    name = "mooney-rivlin"

    def __init__(self, f):
        self.f = mpf(f)
        self.param = f
        self.lower, self.upper = mpf(0), mp.inf

    def W(self, i1, i2):
        return (1 - self.f) / 2 * (i1 - 3) + self.f / 2 * (i2 - 3)

    def W1(self, i1, i2):
        return (1 - self.f) / 2

    def W2(self, i1, i2):
        return self.f / 2


class Gent:
    name = "gent"

    def __init__(self, jm):
        self.jm = mpf(jm)
        self.param = jm
        # Uniaxial locking: l^3 - (3 + Jm) l + 2 = 0, the two positive roots.
        roots = sorted(r.real for r in polyroots([1, 0, -(3 + self.jm), 2], maxsteps=200, extraprec=200)
                       if abs(r.imag) < mpf(10) ** -50 and r.real > 0)
        self.lower, self.upper = roots[0], roots[1]

    def W(self, i1, i2):
        return -self.jm / 2 * log(1 - (i1 - 3) / self.jm)

    def W1(self, i1, i2):
        return self.jm / (2 * (self.jm - (i1 - 3)))

    def W2(self, i1, i2):
        return mpf(0)


def invariants(l):
    return l * l + 2 / l, 2 * l + 1 / (l * l)


def energy(law, G, l):
    i1, i2 = invariants(l)
    return 2 * G * sqrt(l) + law.W(i1, i2)


def tension(law, G, l):
    i1, i2 = invariants(l)
    return G / sqrt(l) + law.W1(i1, i2) * (2 * l - 2 / (l * l)) + law.W2(i1, i2) * (2 - 2 / (l ** 3))


def stiffness(law, G, l):
    return diff(lambda x: tension(law, G, x), l)


def third(law, G, l):
    return diff(lambda x: tension(law, G, x), l, 2)


def fourth(law, G, l):
    return diff(lambda x: tension(law, G, x), l, 3)


def critical(law, guess):
    """(lambda_c, Gamma_c): e'' = e''' = 0."""
    lc, gc = findroot(lambda l, G: (stiffness(law, G, l), third(law, G, l)), guess,
                      tol=mpf(10) ** -45, maxsteps=100)
    return lc, gc


def bracketed(f, a, b):
    return findroot(f, (a, b), solver="anderson", tol=mpf(10) ** -50, maxsteps=400)


def critical_guess(law):
    """The minimum of G = 2 l^(3/2) W'' on a coarse logarithmic grid (start for critical())."""
    lo = law.lower if law.lower > 0 else mpf("0.05")
    hi = law.upper if law.upper < mp.inf else mpf(1000)
    n = 400
    best = None
    for k in range(1, n):
        l = lo * (hi / lo) ** (mpf(k) / n)
        g = 2 * l ** mpf(1.5) * stiffness(law, 0, l)
        if best is None or g < best[1]:
            best = (l, g)
    return best


def spinodals(law, G, lc):
    lo = law.lower * (1 + mpf(10) ** -30) if law.lower > 0 else mpf(10) ** -20
    hi = law.upper * (1 - mpf(10) ** -30) if law.upper < mp.inf else lc
    if law.upper == mp.inf:
        while stiffness(law, G, hi) <= 0:
            hi *= 2
    lm = bracketed(lambda x: stiffness(law, G, x), lo, lc)
    lp = bracketed(lambda x: stiffness(law, G, x), lc, hi)
    return lm, lp


def zero_tension(law, G):
    lo = law.lower * (1 + mpf(10) ** -30) if law.lower > 0 else mpf(10) ** -20
    return bracketed(lambda x: tension(law, G, x), lo, mpf(1))


def binodals(law, G, guess):
    def f(a, b):
        return (tension(law, G, a) - tension(law, G, b),
                (energy(law, G, b) - energy(law, G, a)) / (b - a) - tension(law, G, a))
    l1, l2 = findroot(f, guess, tol=mpf(10) ** -48, maxsteps=200)
    r = f(l1, l2)
    assert abs(r[0]) < mpf(10) ** -40 and abs(r[1]) < mpf(10) ** -40, r
    assert law.lower < l1 < l2 < law.upper
    return l1, l2


def fmt(x):
    return mp.nstr(x, 30, min_fixed=-1, max_fixed=-1)


def solve_law(law, crit_guess, gammas_far):
    lc, gc = critical(law, crit_guess)
    A = fourth(law, gc, lc)
    M = law.W1(*invariants(lc)) + law.W2(*invariants(lc)) / lc
    rows = []
    # Gamma exactly representable: the f64 nearest Gamma_c + eps, then the far-field Gammas.
    # "eps" rows: Gamma = Gamma_c + eps exactly (the Rust side is given eps, as
    # Theory::with_material_from_eps); "gamma" rows: Gamma exactly the binary64 number.
    targets = [("eps", e, gc + mpf(e)) for e in [1e-8, 1e-6, 1e-4, 1e-3, 1e-2, 0.1, 0.5, 1.0, 2.0]]
    targets += [("gamma", g, mpf(g)) for g in gammas_far if g > gc + 2]
    prev = None
    for kind, value, G in targets:
        eps = G - gc
        if prev is None or eps <= mpf("0.01"):
            d = sqrt(3 * eps / (A * lc ** mpf(1.5)))
            guess = (lc - d, lc + d)
            sol = binodals(law, G, guess)
        else:
            # Continue from the previous Gamma in small steps.
            g0, sol = prev
            steps = 24
            for k in range(1, steps + 1):
                sol = binodals(law, g0 + (G - g0) * mpf(k) / steps, sol)
        prev = (G, sol)
        l1, l2 = sol
        lm, lp = spinodals(law, G, lc)
        assert l1 < lm < lp < l2, (law.name, law.param, value)
        lmin = zero_tension(law, G)
        t = tension(law, G, l1)
        amp = 1 / sqrt(l1) - 1 / sqrt(l2)
        rows.append([law.name, repr(law.param), kind, repr(value), repr(float(G)), fmt(gc), fmt(lmin),
                     fmt(lm), fmt(lp), fmt(l1), fmt(l2), fmt(t), fmt(amp)])
    return (lc, gc, A, M), rows


def main():
    laws = [(MooneyRivlin(f), f) for f in [0.1, 0.25, 0.5, 0.75, 0.9]]
    laws += [(Gent(jm), jm) for jm in [0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 1000.0]]
    gammas_far = [7.0, 10.0, 20.0, 50.0, 100.0]
    crit_rows, all_rows = [], []
    for law, param in laws:
        (lc, gc, A, M), rows = solve_law(law, critical_guess(law), gammas_far)
        crit_rows.append([law.name, repr(param), fmt(gc), fmt(lc), fmt(A), fmt(M)])
        all_rows += rows
        print(f"{law.name} {param}: Gamma_c = {mp.nstr(gc, 15)} at lambda_c = {mp.nstr(lc, 15)}", file=sys.stderr)
    # The Gent critical curve towards Jm -> 0 (no rows: the critical point only).
    for jm in [1e-4, 1e-3, 1e-2, 0.03, 0.1]:
        law = Gent(jm)
        lc, gc = critical(law, critical_guess(law))
        A = fourth(law, gc, lc)
        crit_rows.append([law.name, repr(jm), fmt(gc), fmt(lc), fmt(A), fmt(law.W1(*invariants(lc)))])
        print(f"gent {jm}: Gamma_c = {mp.nstr(gc, 15)} at lambda_c = {mp.nstr(lc, 15)}", file=sys.stderr)
    with open(os.path.join(DATA, "material_reference.csv"), "w") as out:
        out.write("# mpmath 60-digit reference; see tests/reference/material_reference.py\n")
        out.write("law,parameter,input_kind,input,gamma,gamma_critical,lambda_min,lambda_minus,lambda_plus,"
                  "lambda1,lambda2,tension_plateau,amplitude\n")
        for r in all_rows:
            out.write(",".join(r) + "\n")
    with open(os.path.join(DATA, "material_critical.csv"), "w") as out:
        out.write("# mpmath 60-digit reference; see tests/reference/material_reference.py\n")
        out.write("law,parameter,gamma_critical,lambda_critical,quartic,gradient_modulus\n")
        for r in crit_rows:
            out.write(",".join(r) + "\n")


if __name__ == "__main__":
    main()
