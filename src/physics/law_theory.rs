//! The phase-separation theory for any [`Material`]: critical point, spinodals, binodals (the
//! Maxwell common tangent by equal area), zero-tension stretch and the bead/string divide, solved
//! numerically. [`super::theory::Theory`] uses it for every law but neo-Hookean (which keeps its
//! closed-form, rescaled solve).
//!
//! # The homogeneous energy
//!
//! `e(lambda) = 2 Gamma sqrt(lambda) + W_uni(lambda) + 3/2` in `pi mu a^2` (the `3/2` keeps the
//! neo-Hookean convention `e = 2 Gamma sqrt(lambda) + (lambda^2 + 2/lambda)/2` for every law), so
//!
//! ```text
//! e''(lambda) = W_uni''(lambda) - Gamma / (2 lambda^(3/2)) = (G(lambda) - Gamma) / (2 lambda^(3/2)),
//! G(lambda) = 2 lambda^(3/2) W_uni''(lambda).
//! ```
//!
//! `G` is the elastocapillary number at which `lambda` is a spinodal. Convexity is first lost at the
//! minimum of `G`: `e'' = e''' = 0` there (`e''' = G' / (2 lambda^(3/2))` where `G = Gamma`), so
//! `Gamma_c = min G` and `lambda_c = argmin G`, and for `Gamma > Gamma_c` the spinodals are the two
//! roots of `G = Gamma` on either side of `lambda_c`. Every law with shear modulus 1 has
//! `W_uni''(1) = 3` (Young's modulus), so `G(1) = 6` and `Gamma_c <= 6`: the unstretched cylinder's
//! linear Rayleigh-Plateau threshold bounds the critical point of every law. `G` is assumed to
//! have one minimum on the admissible range (true for the laws here: checked by a test that
//! samples it); the solve finds a sign change of `G'` and polishes it with safeguarded Newton.
//!
//! # Binodals
//!
//! For a trial plateau tension `T*` between the tension's local minimum `T(lambda_+)` and maximum
//! `T(lambda_-)`, the bead root of `T = T*` is bracketed by the admissible range's lower end and
//! `lambda_-` and the string root by `lambda_+` and a point stepped out towards the upper end
//! (doubling, or halving the distance to Gent's locking stretch); both lie inside the range,
//! since `T -> -oo` at its lower end and `T -> +oo` at its upper one. The equal-area residual
//! `F(T*) = int_{lambda1}^{lambda2} (T - T*) dlambda` falls monotonically with derivative
//! `-(lambda2 - lambda1)`, so safeguarded Newton in `T*` converges from anywhere in the bracket.
//!
//! Far from the critical point `F = e(lambda2) - e(lambda1) - T* (lambda2 - lambda1)` and the
//! roots solve `T(lambda) - T* = 0` directly.
//!
//! ## Close to it: cancellation-free differences
//!
//! Near the critical point `T - T*` is `O(eps^(3/2))` and `e''(lambda1) = O(eps)`: a root of
//! `T(lambda) = T*` computed from an f64 `T` (rounding `~1e-15`) would be off by `1e-15 / eps`.
//! So there ([`NearCritical`], used while the binodal interval is well inside the range) every
//! quantity is formed as a difference that is never computed by subtraction: with
//! `x = lambda - lambda_c` and `g(lambda) = G(lambda) - Gamma_c`,
//!
//! ```text
//! g(lambda)             = G'(lambda_c) x + x^2 int_0^1 (1 - t) G''(lambda_c + t x) dt      (Taylor, exact)
//! e''(lambda)           = (g(lambda) - eps) / (2 lambda^(3/2))
//! T(lambda) - T(lambda_c) = x int_0^1 e''(lambda_c + u x) du
//! F(tau)                = -int_{lambda1}^{lambda2} (lambda - lambda1) e''(lambda) dlambda   (by parts, at the roots)
//! ```
//!
//! (12- and 24-point Gauss-Legendre rules; `G''` needs `W_uni''''`), with the plateau tension as
//! `T* = T(lambda_c) + tau`. Each is then known to relative precision, so the binodals are too. Below
//! `eps = 1e-10` the leading-order near-critical laws (error `O(eps)`) are used instead.
//!
//! # Near the critical point (leading order, any law)
//!
//! With `A = e''''(lambda_c)` at `Gamma_c` and `eps = Gamma - Gamma_c`:
//! `e'' = (A/2) x^2 - eps / (2 lambda_c^(3/2))` with `x = lambda - lambda_c`, so
//! `e - tangent = (A/24) (x^2 - Delta^2)^2` with the binodal half-gap
//! `Delta = sqrt(3 eps / (A lambda_c^(3/2)))` (the spinodals at `Delta / sqrt 3`), the amplitude
//! `Delta lambda_c^(-3/2)`, `T* = T_c + eps / sqrt(lambda_c)` (Clausius-Clapeyron: the chord slope of
//! `d e / d Gamma = 2 sqrt(lambda)`), and with the gradient stiffness `K` of the 1-D model at
//! `lambda_c` a tanh wall of half-width `sqrt(24 K / A) / Delta` and energy
//! `(8/3) Delta^3 sqrt(K A / 24)`. For neo-Hookean these are the paper's eqs. 9-10 and 14.

use serde::Serialize;

use super::material::{Hyperelastic, Material, StretchRange};
use super::quadrature::gauss_legendre;
use super::roots::newton_bracketed;
use super::theory::{Coexistence, GradientCoefficient, Spinodals};

/// Below this distance above the critical point the leading-order laws replace the numerical
/// solve (their error, `O(eps)`, is then below the solve's `~1e-16 / sqrt(eps)`).
pub const EPS_ASYMPTOTIC: f64 = 1e-10;
/// Points of the near-critical equal-area quadrature ...
const AREA_POINTS: usize = 24;
/// ... and of the inner (Taylor-remainder and tension-difference) quadratures.
const INNER_POINTS: usize = 12;
/// The near-critical solve is used when the distance from `lambda_c` to the nearest end of the
/// admissible range (a singularity of `W`) is at least this many asymptotic binodal half-gaps: every
/// quadrature interval then has a Bernstein ellipse parameter above ~10, so the 12-point rules err
/// by less than 1e-24 relative.
const NEAR_CLEARANCE: f64 = 7.5;
/// Outward steps before a bracket search gives up (doubling from 1 reaches 1e300 in ~1000).
const MAX_BRACKET_STEPS: usize = 1100;

/// The critical point of a law: where the homogeneous energy first loses convexity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CriticalPoint {
    /// `Gamma_c = min G`.
    pub gamma: f64,
    /// `lambda_c = argmin G`.
    pub stretch: f64,
    /// `T(lambda_c)` at `Gamma_c`, in `pi mu a^2`.
    pub tension: f64,
    /// `A = e''''(lambda_c)` at `Gamma_c` (> 0), in `pi mu a^2`.
    pub quartic: f64,
    /// The law's gradient modulus `M(lambda_c) = W_1 + W_2 / lambda_c` (see
    /// [`Hyperelastic::gradient_modulus`]), in `mu`.
    pub gradient_modulus: f64,
}

impl CriticalPoint {
    /// Half the binodal gap at leading order, `sqrt(3 eps / (A lambda_c^(3/2)))`.
    pub fn binodal_half_gap(&self, eps: f64) -> f64 {
        (3.0 * eps / (self.quartic * self.stretch.powf(1.5))).sqrt()
    }

    /// `lambda_c -+ Delta`; error `O(eps)`.
    pub fn binodals(&self, eps: f64) -> (f64, f64) {
        let gap = self.binodal_half_gap(eps);
        (self.stretch - gap, self.stretch + gap)
    }

    /// `lambda_c -+ Delta / sqrt(3)`; error `O(eps)`.
    pub fn spinodals(&self, eps: f64) -> (f64, f64) {
        let gap = self.binodal_half_gap(eps) / 3f64.sqrt();
        (self.stretch - gap, self.stretch + gap)
    }

    /// `A = Delta lambda_c^(-3/2)` in `a`; relative error `O(eps)`.
    pub fn amplitude(&self, eps: f64) -> f64 {
        self.binodal_half_gap(eps) / self.stretch.powf(1.5)
    }

    /// `T* = T_c + eps / sqrt(lambda_c)`; error `O(eps^2)`.
    pub fn plateau_tension(&self, eps: f64) -> f64 {
        self.tension + eps / self.stretch.sqrt()
    }

    /// The 1-D model's gradient stiffness at `lambda_c`: the coefficient of `a^2 lambda'^2`,
    /// `M(lambda_c) / (c lambda_c^3) + Gamma_c / (4 lambda_c^(9/2))` (bulk plus surface).
    pub fn gradient_stiffness(&self, gradient: GradientCoefficient) -> f64 {
        let l = self.stretch;
        self.gradient_modulus / (gradient.denominator() * l * l * l)
            + self.gamma / (4.0 * l.powi(4) * l.sqrt())
    }

    /// The tanh wall's half-width `sqrt(24 K / A) / Delta`, in `a`.
    pub fn wall_half_width(&self, eps: f64, gradient: GradientCoefficient) -> f64 {
        (24.0 * self.gradient_stiffness(gradient) / self.quartic).sqrt() / self.binodal_half_gap(eps)
    }

    /// `l_wall = 2 w`, in `a`.
    pub fn wall_length(&self, eps: f64, gradient: GradientCoefficient) -> f64 {
        2.0 * self.wall_half_width(eps, gradient)
    }

    /// One wall's energy above the tangent, `(8/3) Delta^3 sqrt(K A / 24)`, in `pi mu a^3`.
    pub fn wall_energy(&self, eps: f64, gradient: GradientCoefficient) -> f64 {
        let d = self.binodal_half_gap(eps);
        8.0 / 3.0 * d * d * d * (self.gradient_stiffness(gradient) * self.quartic / 24.0).sqrt()
    }
}

/// Why a law has no critical point (`G` without an interior minimum).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoCriticalPoint;

/// `[e, T, e'', e''', e'''']` of the homogeneous cylinder of `material` at `Gamma`, in `pi mu a^2`.
pub fn homogeneous(material: &Material, gamma: f64, l: f64) -> [f64; 5] {
    let w = material.uniaxial(l);
    let s = l.sqrt();
    let g = gamma / s; // Gamma lambda^(-1/2)
    [
        2.0 * gamma * s + w[0] + 1.5,
        g + w[1],
        w[2] - 0.5 * g / l,
        w[3] + 0.75 * g / (l * l),
        w[4] - 1.875 * g / (l * l * l),
    ]
}

/// One step from `x` towards the upper end of `range` (doubling, or halving the distance to it).
fn step_up(range: &StretchRange, x: f64) -> f64 {
    if range.upper.is_finite() { x + 0.5 * (range.upper - x) } else { 2.0 * x }
}

/// One step from `x` towards the lower end of `range`.
fn step_down(range: &StretchRange, x: f64) -> f64 {
    if range.lower > 0.0 { x - 0.5 * (x - range.lower) } else { 0.5 * x }
}

/// `(G, G')` and `(G', G'')` with `G = 2 lambda^(3/2) W''`.
fn spinodal_gamma(material: &Material, l: f64) -> [f64; 3] {
    let w = material.uniaxial(l);
    let s = l.sqrt();
    [
        2.0 * l * s * w[2],
        3.0 * s * w[2] + 2.0 * l * s * w[3],
        1.5 * w[2] / s + 6.0 * s * w[3] + 2.0 * l * s * w[4],
    ]
}

/// The critical point of `material` (see the module documentation).
pub fn critical_point(material: &Material) -> Result<CriticalPoint, NoCriticalPoint> {
    let range = material.uniaxial_range();
    let slope = |l: f64| {
        let g = spinodal_gamma(material, l);
        (g[1], g[2])
    };
    // A sign change of G' from 1 outwards.
    let (mut lo, mut hi) = (1.0, 1.0);
    if slope(1.0).0 < 0.0 {
        let mut k = 0;
        while slope(hi).0 < 0.0 {
            lo = hi;
            hi = step_up(&range, hi);
            k += 1;
            if k > MAX_BRACKET_STEPS || !hi.is_finite() {
                return Err(NoCriticalPoint);
            }
        }
    } else {
        let mut k = 0;
        while slope(lo).0 >= 0.0 {
            hi = lo;
            lo = step_down(&range, lo);
            k += 1;
            if k > MAX_BRACKET_STEPS || lo <= 0.0 {
                return Err(NoCriticalPoint);
            }
        }
    }
    let stretch = newton_bracketed(slope, lo, hi, 0.5 * (lo + hi), 1e-16, 0.0).x;
    let gamma = spinodal_gamma(material, stretch)[0];
    let h = homogeneous(material, gamma, stretch);
    if !(h[4] > 0.0 && gamma > 0.0) {
        return Err(NoCriticalPoint);
    }
    Ok(CriticalPoint {
        gamma,
        stretch,
        tension: h[1],
        quartic: h[4],
        gradient_modulus: material.gradient_modulus(stretch)[0],
    })
}

/// The zero-tension stretch at `Gamma`: `T < 0` only below it, and it lies below 1 (`T(1) =
/// Gamma`), where `T` rises wherever it is negative.
pub fn zero_tension_stretch(material: &Material, gamma: f64) -> f64 {
    let range = material.uniaxial_range();
    // The neo-Hookean root as the start (the solver bisects instead if it is outside the range).
    let guess = super::theory::zero_tension_stretch(gamma);
    newton_bracketed(
        |l| {
            let h = homogeneous(material, gamma, l);
            (h[1], h[2])
        },
        range.lower,
        1.0,
        guess,
        1e-16,
        0.0,
    )
    .x
}

/// The stretch where `e''' = 0` (the inflection of the tension, the minimum of `e''` between the
/// spinodals), from `lambda^(5/2) e''' = (3/4) Gamma + lambda^(5/2) W'''`, negative below it.
pub fn bead_string_divide(material: &Material, gamma: f64) -> f64 {
    let range = material.uniaxial_range();
    let phi = |l: f64| {
        let w = material.uniaxial(l);
        let s = l * l * l.sqrt();
        (0.75 * gamma + s * w[3], 2.5 * s / l * w[3] + s * w[4])
    };
    let (mut lo, mut hi) = (1.0, 1.0);
    if phi(1.0).0 < 0.0 {
        for _ in 0..MAX_BRACKET_STEPS {
            if phi(hi).0 >= 0.0 || !hi.is_finite() {
                break;
            }
            lo = hi;
            hi = step_up(&range, hi);
        }
    } else {
        for _ in 0..MAX_BRACKET_STEPS {
            if phi(lo).0 < 0.0 || lo <= 0.0 {
                break;
            }
            hi = lo;
            lo = step_down(&range, lo);
        }
    }
    newton_bracketed(phi, lo, hi, 0.5 * (lo + hi), 1e-16, 0.0).x
}

/// The spinodals at `Gamma = Gamma_c + eps` (`eps > 0`): the roots of `G = Gamma` on either side
/// of `lambda_c`, `G` monotone on each.
pub fn spinodals(material: &Material, critical: &CriticalPoint, gamma: f64, eps: f64) -> Spinodals {
    if eps < EPS_ASYMPTOTIC {
        let (lambda_minus, lambda_plus) = critical.spinodals(eps);
        return Spinodals { lambda_minus, lambda_plus };
    }
    let g = |l: f64| {
        let v = spinodal_gamma(material, l);
        (v[0], v[1])
    };
    roots_around(g, gamma, critical.stretch, &material.uniaxial_range(), critical.spinodals(eps))
}

/// The two roots of `g(lambda) = level` on either side of `lc`, where `g` (value and derivative)
/// has its minimum and is monotone on each side: each bracketed by stepping out from `lc` within
/// `range`, then solved by bracketed Newton from its guess.
fn roots_around(
    g: impl Fn(f64) -> (f64, f64),
    level: f64,
    lc: f64,
    range: &StretchRange,
    (guess_minus, guess_plus): (f64, f64),
) -> Spinodals {
    let mut outer = lc;
    while g(outer).0 <= level && outer > range.lower {
        outer = step_down(range, outer);
    }
    let lambda_minus = newton_bracketed(
        |l| {
            let (v, d) = g(l);
            (level - v, -d)
        },
        outer,
        lc,
        guess_minus,
        1e-16,
        0.0,
    )
    .x;
    let mut outer = lc;
    while g(outer).0 <= level && outer < range.upper {
        outer = step_up(range, outer);
    }
    let lambda_plus = newton_bracketed(
        |l| {
            let (v, d) = g(l);
            (v - level, d)
        },
        lc,
        outer,
        guess_plus,
        1e-16,
        0.0,
    )
    .x;
    Spinodals { lambda_minus, lambda_plus }
}

/// The equal-area binodal solve of `material` at `Gamma` (see the module documentation).
pub struct Binodals<'a> {
    material: &'a Material,
    gamma: f64,
    range: StretchRange,
    spinodals: Spinodals,
}

impl<'a> Binodals<'a> {
    pub fn new(material: &'a Material, gamma: f64, spinodals: Spinodals) -> Self {
        Self { material, gamma, range: material.uniaxial_range(), spinodals }
    }

    fn tension(&self, l: f64) -> (f64, f64) {
        let h = homogeneous(self.material, self.gamma, l);
        (h[1], h[2])
    }

    /// The bead and string roots of `T = t`.
    fn roots(&self, t: f64, guess: (f64, f64)) -> (f64, f64) {
        let f = |l: f64| {
            let (v, d) = self.tension(l);
            (v - t, d)
        };
        let sp = self.spinodals;
        let bead = newton_bracketed(f, self.range.lower, sp.lambda_minus, guess.0, 1e-16, 0.0).x;
        let mut hi = step_up(&self.range, sp.lambda_plus);
        while f(hi).0 <= 0.0 && hi.is_finite() {
            hi = step_up(&self.range, hi);
        }
        let string = newton_bracketed(f, sp.lambda_plus, hi, guess.1, 1e-16, 0.0).x;
        (bead, string)
    }

    /// `int_a^c (T - t) dlambda`.
    fn area(&self, t: f64, a: f64, c: f64) -> f64 {
        let e = |l: f64| homogeneous(self.material, self.gamma, l)[0];
        e(c) - e(a) - t * (c - a)
    }

    /// The coexistence, starting the outer Newton from `tension_guess` and the roots from
    /// `roots_guess`.
    pub fn solve(&self, tension_guess: f64, roots_guess: (f64, f64)) -> Coexistence {
        let sp = self.spinodals;
        let lo = self.tension(sp.lambda_plus).0;
        let hi = self.tension(sp.lambda_minus).0;
        let mut roots = roots_guess;
        let outer = newton_bracketed(
            |t| {
                roots = self.roots(t, roots);
                let (a, c) = roots;
                (-self.area(t, a, c), c - a)
            },
            lo,
            hi,
            tension_guess,
            1e-16,
            0.0,
        );
        let t = outer.x;
        let (a, c) = self.roots(t, roots);
        let (sa, sc) = (a.sqrt(), c.sqrt());
        Coexistence { lambda1: a, lambda2: c, tension: t, amplitude: (c - a) / (sa * sc * (sa + sc)) }
    }
}

/// A Gauss-Legendre rule on `[0, 1]`.
struct UnitRule {
    nodes: Vec<f64>,
    weights: Vec<f64>,
}

impl UnitRule {
    fn new(n: usize) -> Self {
        let (x, w) = gauss_legendre(n);
        Self {
            nodes: x.iter().map(|x| 0.5 * (x + 1.0)).collect(),
            weights: w.iter().map(|w| 0.5 * w).collect(),
        }
    }

    fn integrate(&self, f: impl Fn(f64) -> f64) -> f64 {
        self.nodes.iter().zip(&self.weights).map(|(&t, &w)| w * f(t)).sum()
    }
}

/// The near-critical solve of the module documentation: differences from the critical point
/// formed by quadrature, never by subtraction.
struct NearCritical<'a> {
    material: &'a Material,
    critical: CriticalPoint,
    gamma: f64,
    eps: f64,
    /// `G'(lambda_c)` (zero up to rounding; kept so the Taylor form is exact).
    slope_at_critical: f64,
    inner: UnitRule,
    outer: UnitRule,
}

impl<'a> NearCritical<'a> {
    fn new(material: &'a Material, critical: CriticalPoint, gamma: f64, eps: f64) -> Self {
        Self {
            material,
            critical,
            gamma,
            eps,
            slope_at_critical: spinodal_gamma(material, critical.stretch)[1],
            inner: UnitRule::new(INNER_POINTS),
            outer: UnitRule::new(AREA_POINTS),
        }
    }

    /// `g = G(lambda) - Gamma_c` and `G'(lambda)`.
    fn g(&self, l: f64) -> (f64, f64) {
        let lc = self.critical.stretch;
        let x = l - lc;
        let remainder = self.inner.integrate(|t| (1.0 - t) * spinodal_gamma(self.material, lc + t * x)[2]);
        (self.slope_at_critical * x + x * x * remainder, spinodal_gamma(self.material, l)[1])
    }

    /// `e''(lambda)` to relative precision.
    fn stiffness(&self, l: f64) -> f64 {
        (self.g(l).0 - self.eps) / (2.0 * l * l.sqrt())
    }

    /// `T(lambda) - T(lambda_c)` and its derivative `e''(lambda)`.
    fn tension_difference(&self, l: f64) -> (f64, f64) {
        let lc = self.critical.stretch;
        let x = l - lc;
        (x * self.inner.integrate(|u| self.stiffness(lc + u * x)), self.stiffness(l))
    }

    fn spinodals(&self, range: &StretchRange) -> Spinodals {
        roots_around(|l| self.g(l), self.eps, self.critical.stretch, range, self.critical.spinodals(self.eps))
    }

    /// The bead and string roots of `T - T(lambda_c) = tau`.
    fn roots(&self, range: &StretchRange, sp: &Spinodals, tau: f64, guess: (f64, f64)) -> (f64, f64) {
        let f = |l: f64| {
            let (d, k) = self.tension_difference(l);
            (d - tau, k)
        };
        // T - T(lambda_c) falls below tau somewhere left of lambda_-: step out until it does.
        let mut lo = step_down(range, sp.lambda_minus);
        while f(lo).0 >= 0.0 && lo > range.lower {
            lo = step_down(range, lo);
        }
        let bead = newton_bracketed(f, lo, sp.lambda_minus, guess.0, 1e-16, 0.0).x;
        let mut hi = step_up(range, sp.lambda_plus);
        while f(hi).0 <= 0.0 && hi < range.upper {
            hi = step_up(range, hi);
        }
        let string = newton_bracketed(f, sp.lambda_plus, hi, guess.1, 1e-16, 0.0).x;
        (bead, string)
    }

    /// `F = -int_a^c (lambda - a) e'' dlambda`.
    fn area(&self, a: f64, c: f64) -> f64 {
        let h = c - a;
        -h * h * self.outer.integrate(|t| t * self.stiffness(a + t * h))
    }

    fn solve(&self, range: &StretchRange) -> (Spinodals, Coexistence) {
        let sp = self.spinodals(range);
        let lo = self.tension_difference(sp.lambda_plus).0;
        let hi = self.tension_difference(sp.lambda_minus).0;
        let mut roots = self.critical.binodals(self.eps);
        // T* - T(lambda_c; Gamma) -> 0 faster than the bracket: start in its middle.
        let outer = newton_bracketed(
            |tau| {
                roots = self.roots(range, &sp, tau, roots);
                let (a, c) = roots;
                (-self.area(a, c), c - a)
            },
            lo,
            hi,
            0.5 * (lo + hi),
            1e-16,
            0.0,
        );
        let tau = outer.x;
        let (a, c) = self.roots(range, &sp, tau, roots);
        let tension_critical = homogeneous(self.material, self.gamma, self.critical.stretch)[1];
        let (sa, sc) = (a.sqrt(), c.sqrt());
        let co = Coexistence {
            lambda1: a,
            lambda2: c,
            tension: tension_critical + tau,
            amplitude: (c - a) / (sa * sc * (sa + sc)),
        };
        (sp, co)
    }
}

/// Spinodals and coexistence of `material` at `Gamma = Gamma_c + eps`, `eps > 0`.
pub fn phase_separation(
    material: &Material,
    critical: &CriticalPoint,
    gamma: f64,
    eps: f64,
) -> (Spinodals, Coexistence) {
    let range = material.uniaxial_range();
    let clearance = (critical.stretch - range.lower).min(range.upper - critical.stretch);
    if eps >= EPS_ASYMPTOTIC && clearance >= NEAR_CLEARANCE * critical.binodal_half_gap(eps) {
        return NearCritical::new(material, *critical, gamma, eps).solve(&range);
    }
    let spinodals = spinodals(material, critical, gamma, eps);
    if eps < EPS_ASYMPTOTIC {
        let (lambda1, lambda2) = critical.binodals(eps);
        let co = Coexistence {
            lambda1,
            lambda2,
            tension: critical.plateau_tension(eps),
            amplitude: critical.amplitude(eps),
        };
        return (spinodals, co);
    }
    let solver = Binodals::new(material, gamma, spinodals);
    let (lo, hi) = (solver.tension(spinodals.lambda_plus).0, solver.tension(spinodals.lambda_minus).0);
    let near = critical.plateau_tension(eps);
    let tension_guess = if near > lo && near < hi { near } else { 0.5 * (lo + hi) };
    let (b1, b2) = critical.binodals(eps);
    let roots_guess = (
        if b1 > material.uniaxial_range().lower && b1 < spinodals.lambda_minus {
            b1
        } else {
            0.5 * spinodals.lambda_minus
        },
        if b2 > spinodals.lambda_plus { b2 } else { 2.0 * spinodals.lambda_plus },
    );
    (spinodals, solver.solve(tension_guess, roots_guess))
}
