#!/usr/bin/env python3
"""Reference values of the phase-separation theory at 60 significant digits (mpmath).

Independent of the Rust solver: the common-tangent system
    T(l1) = T(l2),   e(l2) - e(l1) = T(l1) (l2 - l1)
is solved by multidimensional Newton in multiple precision, with
    e(l) = 2 G sqrt(l) + (l^2 + 2/l)/2,   T = e'.
Each input is an exact binary64 number (written as its repr), so the reference is the true
answer for exactly the number the Rust side sees. Regenerate with
    python3 tests/reference/theory_reference.py > tests/data/theory_reference.csv
(needs `pip install mpmath`; the CSV is committed, the tests do not run Python).
"""
import sys
from mpmath import mp, mpf, sqrt, findroot, cbrt

mp.dps = 60
SQRT32 = sqrt(32)


def e(G, l):
    return 2 * G * sqrt(l) + (l * l + 2 / l) / 2


def T(G, l):
    return G / sqrt(l) + l - 1 / (l * l)


def solve(G):
    eps = G - SQRT32
    lc = cbrt(2)
    # Start from the near-critical law close in, and from a coarse continuation far out.
    if eps <= mpf("0.5"):
        gap = mpf(2) ** (mpf(7) / 12) / sqrt(3) * sqrt(eps)
        guess = (lc - gap, lc + gap)
    else:
        guess = None
    return eps, guess


def binodals(G, guess):
    f = lambda a, b: (T(G, a) - T(G, b), (e(G, b) - e(G, a)) / (b - a) - T(G, a))
    l1, l2 = findroot(f, guess, tol=mpf(10) ** (-50), maxsteps=200)
    r = f(l1, l2)
    assert abs(r[0]) < mpf(10) ** -40 and abs(r[1]) < mpf(10) ** -40, r
    assert 0 < l1 < l2
    return l1, l2


def continuation(prev, G):
    """March from a previous solution to G in small steps of log(Gamma)."""
    g0, (l1, l2) = prev
    steps = 40
    for k in range(1, steps + 1):
        l1, l2 = binodals(g0 * (G / g0) ** (mpf(k) / steps), (l1, l2))
    return (l1, l2)


def row(kind, value, G, guess):
    s = 2 / (G + sqrt(G * G + 4))
    lmin = s ** (mpf(2) / 3)
    sp = (G + sqrt(G * G - 32)) / 4
    lm, lp = (2 / sp) ** (mpf(2) / 3), sp ** (mpf(2) / 3)
    l1, l2 = binodals(G, guess)
    assert l1 < lm < lp < l2
    t = T(G, l1)
    amp = 1 / sqrt(l1) - 1 / sqrt(l2)
    fmt = lambda x: mp.nstr(x, 30, min_fixed=-1, max_fixed=-1)
    return [kind, repr(value), fmt(lmin), fmt(lm), fmt(lp), fmt(l1), fmt(l2), fmt(t), fmt(amp)], (l1, l2)


def main():
    out = sys.stdout
    out.write("# mpmath 60-digit reference; see tests/reference/theory_reference.py\n")
    out.write("input_kind,input,lambda_min,lambda_minus,lambda_plus,lambda1,lambda2,tension_plateau,amplitude\n")
    prev = None
    for eps in [1e-10, 1e-8, 1e-6, 1e-4, 1e-3, 1e-2, 0.1, 0.5, 1.0, 2.0]:
        G = SQRT32 + mpf(eps)
        _, guess = solve(G)
        if guess is None:
            guess = continuation(prev, G)
        r, sol = row("eps", eps, G, guess)
        prev = (G, sol)
        out.write(",".join(r) + "\n")
    # Gamma given as a binary64 number; continuation in Gamma supplies the far-field guesses.
    gammas = [5.6568542494923806, 5.6569, 5.66, 5.7, 5.8, 6.0, 7.0, 8.0, 10.0, 15.0, 20.0, 50.0,
              100.0, 300.0, 1000.0, 3000.0, 10000.0]
    prev = None
    for g in gammas:
        G = mpf(g)
        eps, guess = solve(G)
        if guess is None:
            guess = continuation(prev, G)
        r, sol = row("gamma", g, G, guess)
        prev = (G, sol)
        out.write(",".join(r) + "\n")


if __name__ == "__main__":
    main()
