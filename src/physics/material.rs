//! Incompressible hyperelastic laws: the one material abstraction the theory, the 1-D wall model
//! and (next) the FEM element evaluate.
//!
//! Units: the strain-energy density `W` is per unit reference volume in `mu` (the small-strain
//! shear modulus, 1 for every law here), a function of the invariants `I1 = tr C` and
//! `I2 = tr C^-1` (`det F = 1`), zero in the reference state. The energy per unit reference
//! length of the cylinder is then `pi mu a^2 W` for a homogeneous stretch.
//!
//! # What a law gives
//!
//! [`Hyperelastic`] is what a law implements:
//!
//! * [`Hyperelastic::invariants`]: `W(I1, I2)` and its first and second partial derivatives, what a
//!   3-D (here axisymmetric, mixed u/p) element needs for its residual and exact tangent;
//! * [`Hyperelastic::uniaxial`]: the restriction to uniaxial stretch,
//!   `W_uni(lambda) = W(lambda^2 + 2/lambda, 2 lambda + 1/lambda^2)`, and its `lambda`-derivatives up
//!   to order 4, what the theory needs (tension, spinodals, the critical point `e'' = e''' = 0`
//!   and its curvature `e''''`);
//! * [`Hyperelastic::gradient_modulus`]: `M(lambda) = W_1 + W_2 / lambda` on the uniaxial state
//!   and two of its derivatives, the coefficient of the slowly-varying ansatz's gradient term
//!   (derived in `docs/theory.md`: the ansatz's shear `F_rz = -R lambda'/(2 lambda^(3/2))` adds
//!   `F_rz^2` to `I1` and `F_rz^2 / lambda` to `I2`);
//! * [`Hyperelastic::uniaxial_range`]: the open interval of admissible uniaxial stretches
//!   (`(0, oo)`, or Gent's two locking stretches).
//!
//! Every value is formed without cancellation near the reference state (`I1 - 3 =
//! (lambda - 1)^2 (lambda + 2) / lambda`, `I2 - 3 = (lambda - 1)^2 (2 lambda + 1) / lambda^2`).
//!
//! # For the axisymmetric FEM element (not wired yet)
//!
//! `fem::element` evaluates, per Gauss point, `v = (a, b, c, d, h)` (`F = [[a, b, 0], [c, d, 0],
//! [0, 0, h]]`) and the density `f = I1 - 3 - 2 p (J - 1)`, i.e. `2 W - 2 p (J - 1)` for
//! neo-Hookean. For any law it becomes `f = 2 W(I1, I2) - 2 p (J - 1)` with
//!
//! ```text
//! I1 = a^2 + b^2 + c^2 + d^2 + h^2,           dI1/dv = 2 v,   d2I1/dv2 = 2 Id
//! I2 = (a d - b c)^2 + h^2 (a^2 + b^2 + c^2 + d^2)        (det C2 + h^2 tr C2)
//! f_v  = 2 (W_1 I1_v + W_2 I2_v) - 2 p J_v
//! f_vv = 2 (W_11 I1_v I1_v^T + W_12 (I1_v I2_v^T + I2_v I1_v^T) + W_22 I2_v I2_v^T
//!           + W_1 I1_vv + W_2 I2_vv) - 2 p J_vv
//! ```
//!
//! from one [`Hyperelastic::invariants`] call per point (neo-Hookean: `W_1 = 1/2`, the rest 0,
//! which reproduces today's `f_v = 2 v - 2 p J_v` bit for bit). A non-finite `w` (Gent beyond
//! locking, `I1 - 3 >= Jm`) must be reported like an inverted element so the line search backs off.
//!
//! # Why an enum over trait types
//!
//! [`Material`] is a `Copy` enum with one variant per law type, each variant holding a type that
//! implements [`Hyperelastic`]; [`Material`] implements the trait by dispatch. The theory keeps
//! being a small `Copy` value that is compared, serialised and carried across threads without
//! boxes, and the laws stay separate, individually tested types. A fourth law (Ogden, Arruda-Boyce,
//! Yeoh) is one new type implementing [`Hyperelastic`] plus one variant in [`Material`] (and one
//! line in its dispatch macro).

use serde::Serialize;

use super::roots::newton_bracketed;
use crate::numfmt::Short;

/// `W` and its partial derivatives in `(I1, I2)` at one state, in `mu`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct InvariantDerivatives {
    pub w: f64,
    pub w1: f64,
    pub w2: f64,
    pub w11: f64,
    pub w12: f64,
    pub w22: f64,
}

/// `W_uni(lambda)` and its derivatives `d^k W_uni / d lambda^k`, `k = 0..=4`, in `mu`.
pub type UniaxialJet = [f64; 5];

/// A law's admissible uniaxial stretches: the open interval `(lower, upper)` (`0` and `oo` for
/// laws without locking).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StretchRange {
    pub lower: f64,
    pub upper: f64,
}

impl StretchRange {
    pub const UNBOUNDED: Self = Self { lower: 0.0, upper: f64::INFINITY };

    pub fn contains(&self, stretch: f64) -> bool {
        stretch > self.lower && stretch < self.upper
    }

    pub fn is_bounded(&self) -> bool {
        self.lower > 0.0 || self.upper.is_finite()
    }
}

/// An incompressible isotropic hyperelastic law with small-strain shear modulus 1 (see the module
/// documentation for what each method is for).
pub trait Hyperelastic {
    /// `W` and its first and second partials at `(I1, I2)`; NaN beyond a locking limit.
    fn invariants(&self, i1: f64, i2: f64) -> InvariantDerivatives;
    /// `W_uni` and its first four `lambda`-derivatives; NaN outside [`Self::uniaxial_range`].
    fn uniaxial(&self, stretch: f64) -> UniaxialJet;
    /// `[M, dM/dlambda, d2M/dlambda2]` with `M = W_1 + W_2 / lambda` on the uniaxial state.
    fn gradient_modulus(&self, stretch: f64) -> [f64; 3];
    /// Admissible uniaxial stretches.
    fn uniaxial_range(&self) -> StretchRange {
        StretchRange::UNBOUNDED
    }
}

/// Why a law's parameters are not admissible (every message names the limit).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MaterialError {
    #[error(
        "Mooney-Rivlin I2 fraction f must be in [0, 1) (f = 1 has no I1 term and no bounded \
         string phase), got {}",
        Short(*value)
    )]
    InvalidI2Fraction { value: f64 },
    #[error("Gent locking parameter Jm must be finite and > 0 (Jm -> oo is neo-Hookean), got {}", Short(*value))]
    InvalidJm { value: f64 },
}

/// `I1 - 3` and `I2 - 3` in uniaxial stretch, cancellation-free near `lambda = 1`.
fn uniaxial_invariants_minus_three(l: f64) -> (f64, f64) {
    let d = l - 1.0;
    (d * d * (l + 2.0) / l, d * d * (2.0 * l + 1.0) / (l * l))
}

/// `d^k (I1 - 3) / d lambda^k`, `k = 0..=4`, with `I1 = lambda^2 + 2/lambda`.
fn i1_jet(l: f64) -> [f64; 5] {
    let (q, _) = uniaxial_invariants_minus_three(l);
    let l2 = l * l;
    // 2 lambda - 2/lambda^2 = 2 (lambda - 1)(lambda^2 + lambda + 1)/lambda^2.
    [q, 2.0 * (l - 1.0) * (l2 + l + 1.0) / l2, 2.0 + 4.0 / (l2 * l), -12.0 / (l2 * l2), 48.0 / (l2 * l2 * l)]
}

/// `d^k (I2 - 3) / d lambda^k`, `k = 0..=4`, with `I2 = 2 lambda + 1/lambda^2`.
fn i2_jet(l: f64) -> [f64; 5] {
    let (_, q) = uniaxial_invariants_minus_three(l);
    let l2 = l * l;
    let l3 = l2 * l;
    // 2 - 2/lambda^3 = 2 (lambda - 1)(lambda^2 + lambda + 1)/lambda^3.
    [q, 2.0 * (l - 1.0) * (l2 + l + 1.0) / l3, 6.0 / (l3 * l), -24.0 / (l3 * l2), 120.0 / (l3 * l3)]
}

/// The neo-Hookean law `W = (I1 - 3)/2`: the paper's, and the default.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct NeoHookean;

impl Hyperelastic for NeoHookean {
    fn invariants(&self, i1: f64, _i2: f64) -> InvariantDerivatives {
        InvariantDerivatives { w: 0.5 * (i1 - 3.0), w1: 0.5, w2: 0.0, w11: 0.0, w12: 0.0, w22: 0.0 }
    }

    fn uniaxial(&self, stretch: f64) -> UniaxialJet {
        i1_jet(stretch).map(|d| 0.5 * d)
    }

    fn gradient_modulus(&self, _stretch: f64) -> [f64; 3] {
        [0.5, 0.0, 0.0]
    }
}

/// Mooney-Rivlin, `W = (1 - f)/2 (I1 - 3) + f/2 (I2 - 3)` with the I2 fraction `f` in `[0, 1)`
/// (`C1 = (1 - f) mu / 2`, `C2 = f mu / 2`: the small-strain shear modulus stays `mu`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MooneyRivlin {
    i2_fraction: f64,
}

impl MooneyRivlin {
    pub fn new(i2_fraction: f64) -> Result<Self, MaterialError> {
        if !(0.0..1.0).contains(&i2_fraction) {
            return Err(MaterialError::InvalidI2Fraction { value: i2_fraction });
        }
        Ok(Self { i2_fraction })
    }

    pub fn i2_fraction(&self) -> f64 {
        self.i2_fraction
    }
}

impl Hyperelastic for MooneyRivlin {
    fn invariants(&self, i1: f64, i2: f64) -> InvariantDerivatives {
        let f = self.i2_fraction;
        InvariantDerivatives {
            w: 0.5 * ((1.0 - f) * (i1 - 3.0) + f * (i2 - 3.0)),
            w1: 0.5 * (1.0 - f),
            w2: 0.5 * f,
            w11: 0.0,
            w12: 0.0,
            w22: 0.0,
        }
    }

    fn uniaxial(&self, stretch: f64) -> UniaxialJet {
        let f = self.i2_fraction;
        let (a, b) = (i1_jet(stretch), i2_jet(stretch));
        std::array::from_fn(|k| 0.5 * ((1.0 - f) * a[k] + f * b[k]))
    }

    fn gradient_modulus(&self, stretch: f64) -> [f64; 3] {
        let f = self.i2_fraction;
        let l = stretch;
        [0.5 * (1.0 - f) + 0.5 * f / l, -0.5 * f / (l * l), f / (l * l * l)]
    }
}

/// Gent, `W = -(Jm/2) ln(1 - (I1 - 3)/Jm)` with `Jm > 0`: finite extensibility, the chains lock
/// where `I1 - 3 = Jm`. In uniaxial stretch that is at the two roots of
/// `lambda^3 - (3 + Jm) lambda + 2 = 0` around 1: a compression and a tension locking stretch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Gent {
    jm: f64,
    /// Locking stretches in uniaxial compression and tension (the admissible range).
    locking: StretchRange,
}

impl Gent {
    pub fn new(jm: f64) -> Result<Self, MaterialError> {
        if !(jm.is_finite() && jm > 0.0) {
            return Err(MaterialError::InvalidJm { value: jm });
        }
        Ok(Self { jm, locking: gent_locking_stretches(jm) })
    }

    pub fn jm(&self) -> f64 {
        self.jm
    }

    /// The locking stretches in uniaxial compression (`lower`) and tension (`upper`).
    pub fn locking_stretches(&self) -> StretchRange {
        self.locking
    }

    /// `Jm - (I1 - 3)` in uniaxial stretch, without cancellation near either locking stretch:
    /// `(lambda_t - lambda)(lambda - lambda_c)(lambda + lambda_t + lambda_c) / lambda` (the three
    /// roots of the locking cubic sum to zero).
    fn distance_to_locking(&self, l: f64) -> f64 {
        let StretchRange { lower, upper } = self.locking;
        (upper - l) * (l - lower) * (l + upper + lower) / l
    }

    /// `g(q) = -(Jm/2) ln(1 - q/Jm)` from `q = I1 - 3` and `u = Jm - q`, accurate for both
    /// `q << Jm` (log1p) and `u << Jm`.
    fn log_energy(&self, q: f64, u: f64) -> f64 {
        let jm = self.jm;
        if q < 0.5 * jm { -0.5 * jm * (-q / jm).ln_1p() } else { -0.5 * jm * (u / jm).ln() }
    }
}

/// The roots of `(lambda - 1)^2 (lambda + 2) / lambda = Jm` below and above 1 (`I1 - 3` is
/// monotone on each side), by safeguarded Newton to full precision.
fn gent_locking_stretches(jm: f64) -> StretchRange {
    let q = |l: f64| {
        let d = l - 1.0;
        let j = i1_jet(l);
        (d * d * (l + 2.0) / l - jm, j[1])
    };
    // q >= lambda^2 - 3 - ... : at lambda = sqrt(Jm + 3) + 1, q > Jm.
    let upper = newton_bracketed(q, 1.0, (jm + 3.0).sqrt() + 1.0, 1.0 + (jm / 3.0).sqrt(), 1e-16, 0.0).x;
    // Below 1, q falls with lambda: root of -q. q > 2/lambda - 3 > Jm below 2/(Jm + 3).
    let lower = newton_bracketed(
        |l| {
            let (v, d) = q(l);
            (-v, -d)
        },
        0.5 * 2.0 / (jm + 3.0),
        1.0,
        (1.0 - (jm / 3.0).sqrt()).max(1.0 / (jm + 3.0)),
        1e-16,
        0.0,
    )
    .x;
    StretchRange { lower, upper }
}

impl Hyperelastic for Gent {
    fn invariants(&self, i1: f64, _i2: f64) -> InvariantDerivatives {
        let q = i1 - 3.0;
        let u = self.jm - q;
        if !(u > 0.0) {
            let nan = f64::NAN;
            return InvariantDerivatives { w: nan, w1: nan, w2: 0.0, w11: nan, w12: 0.0, w22: 0.0 };
        }
        let half = 0.5 * self.jm / u;
        InvariantDerivatives {
            w: self.log_energy(q, u),
            w1: half,
            w2: 0.0,
            w11: half / u,
            w12: 0.0,
            w22: 0.0,
        }
    }

    fn uniaxial(&self, stretch: f64) -> UniaxialJet {
        if !self.locking.contains(stretch) {
            return [f64::NAN; 5];
        }
        let q = i1_jet(stretch);
        let u = self.distance_to_locking(stretch);
        let jm = self.jm;
        // g^(k)(q) for g = -(Jm/2) ln(1 - q/Jm): Jm/(2u), Jm/(2u^2), Jm/u^3, 3 Jm/u^4.
        let g1 = 0.5 * jm / u;
        let g2 = g1 / u;
        let g3 = 2.0 * g2 / u;
        let g4 = 3.0 * g3 / u;
        // Faa di Bruno up to order 4.
        let [_, q1, q2, q3, q4] = q;
        [
            self.log_energy(q[0], u),
            g1 * q1,
            g2 * q1 * q1 + g1 * q2,
            g3 * q1 * q1 * q1 + 3.0 * g2 * q1 * q2 + g1 * q3,
            g4 * q1 * q1 * q1 * q1 + 6.0 * g3 * q1 * q1 * q2 + g2 * (3.0 * q2 * q2 + 4.0 * q1 * q3) + g1 * q4,
        ]
    }

    fn gradient_modulus(&self, stretch: f64) -> [f64; 3] {
        if !self.locking.contains(stretch) {
            return [f64::NAN; 3];
        }
        let q = i1_jet(stretch);
        let u = self.distance_to_locking(stretch);
        let g1 = 0.5 * self.jm / u;
        let g2 = g1 / u;
        let g3 = 2.0 * g2 / u;
        [g1, g2 * q[1], g3 * q[1] * q[1] + g2 * q[2]]
    }

    fn uniaxial_range(&self) -> StretchRange {
        self.locking
    }
}

/// The law of a cylinder: one variant per [`Hyperelastic`] type (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "law", rename_all = "kebab-case")]
pub enum Material {
    NeoHookean(NeoHookean),
    MooneyRivlin(MooneyRivlin),
    Gent(Gent),
}

impl Default for Material {
    fn default() -> Self {
        Self::NeoHookean(NeoHookean)
    }
}

/// Calls `$body` with `$law` bound to the variant's law, whatever its type.
macro_rules! dispatch {
    ($self:expr, $law:ident => $body:expr) => {
        match $self {
            Material::NeoHookean($law) => $body,
            Material::MooneyRivlin($law) => $body,
            Material::Gent($law) => $body,
        }
    };
}

impl Material {
    pub const NEO_HOOKEAN: Self = Self::NeoHookean(NeoHookean);

    /// Mooney-Rivlin with I2 fraction `f` in `[0, 1)`.
    pub fn mooney_rivlin(i2_fraction: f64) -> Result<Self, MaterialError> {
        MooneyRivlin::new(i2_fraction).map(Self::MooneyRivlin)
    }

    /// Gent with locking parameter `Jm > 0`.
    pub fn gent(jm: f64) -> Result<Self, MaterialError> {
        Gent::new(jm).map(Self::Gent)
    }

    pub fn is_neo_hookean(&self) -> bool {
        matches!(self, Self::NeoHookean(_))
    }

    /// The law's name as the command line and scene files spell it.
    pub fn name(&self) -> &'static str {
        match self {
            Self::NeoHookean(_) => "neo-hookean",
            Self::MooneyRivlin(_) => "mooney-rivlin",
            Self::Gent(_) => "gent",
        }
    }

    /// The law's parameter, named as in the docs (`None` for neo-Hookean).
    pub fn parameter(&self) -> Option<(&'static str, f64)> {
        match self {
            Self::NeoHookean(_) => None,
            Self::MooneyRivlin(m) => Some(("f", m.i2_fraction())),
            Self::Gent(g) => Some(("Jm", g.jm())),
        }
    }
}

impl std::fmt::Display for Material {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.parameter() {
            None => write!(f, "{}", self.name()),
            Some((name, value)) => write!(f, "{} ({name} = {})", self.name(), Short(value)),
        }
    }
}

impl Hyperelastic for Material {
    fn invariants(&self, i1: f64, i2: f64) -> InvariantDerivatives {
        dispatch!(self, law => law.invariants(i1, i2))
    }

    fn uniaxial(&self, stretch: f64) -> UniaxialJet {
        dispatch!(self, law => law.uniaxial(stretch))
    }

    fn gradient_modulus(&self, stretch: f64) -> [f64; 3] {
        dispatch!(self, law => law.gradient_modulus(stretch))
    }

    fn uniaxial_range(&self) -> StretchRange {
        dispatch!(self, law => law.uniaxial_range())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn laws() -> Vec<Material> {
        vec![
            Material::NEO_HOOKEAN,
            Material::mooney_rivlin(0.0).unwrap(),
            Material::mooney_rivlin(0.3).unwrap(),
            Material::mooney_rivlin(0.9).unwrap(),
            Material::gent(0.5).unwrap(),
            Material::gent(20.0).unwrap(),
            Material::gent(1e4).unwrap(),
        ]
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
    }

    #[test]
    fn uniaxial_derivatives_match_central_differences() {
        for law in laws() {
            let range = law.uniaxial_range();
            let stretches: Vec<f64> = [0.3, 0.7, 1.0, 1.26, 2.0, 4.5, 30.0]
                .into_iter()
                .filter(|&l| range.contains(l * 0.999) && range.contains(l * 1.001))
                .collect();
            for l in stretches {
                let jet = law.uniaxial(l);
                // Small enough for Gent's locking singularity (its scale is ~0.25 at Jm = 20,
                // lambda = 4.5): truncation ~(h / 0.25)^2 ~ 1e-9.
                let h = 2e-6 * l;
                let (up, down) = (law.uniaxial(l + h), law.uniaxial(l - h));
                for k in 0..4 {
                    let numeric = (up[k] - down[k]) / (2.0 * h);
                    assert!(
                        close(jet[k + 1], numeric, 1e-7),
                        "{law} lambda {l}: d^{} W/dlambda^{}: {} vs central difference {numeric} [mu]",
                        k + 1,
                        k + 1,
                        jet[k + 1]
                    );
                }
                // The gradient modulus: M = W_1 + W_2/lambda at the uniaxial invariants.
                let m = law.gradient_modulus(l);
                let inv = |l: f64| law.invariants(l * l + 2.0 / l, 2.0 * l + 1.0 / (l * l));
                let d = inv(l);
                assert!(close(m[0], d.w1 + d.w2 / l, 1e-14), "{law} lambda {l}: M {} [mu]", m[0]);
                let mm = |l: f64| law.gradient_modulus(l);
                assert!(close(m[1], (mm(l + h)[0] - mm(l - h)[0]) / (2.0 * h), 1e-7), "{law} {l}: M'");
                assert!(close(m[2], (mm(l + h)[1] - mm(l - h)[1]) / (2.0 * h), 1e-7), "{law} {l}: M''");
                // The uniaxial energy is W at the uniaxial invariants.
                assert!(close(jet[0], d.w, 1e-12), "{law} lambda {l}: W_uni {} vs W {} [mu]", jet[0], d.w);
            }
        }
    }

    #[test]
    fn invariant_derivatives_match_central_differences() {
        for law in laws() {
            for (i1, i2) in [(3.0, 3.0), (3.1, 3.05), (3.4, 3.2), (5.0, 4.1), (9.5, 5.0)] {
                let d = law.invariants(i1, i2);
                if let Material::Gent(g) = law
                    && i1 - 3.0 > 0.9 * g.jm()
                {
                    assert!(d.w.is_finite() == (i1 - 3.0 < g.jm()));
                    continue;
                }
                let h = 1e-6;
                let at = |a: f64, b: f64| law.invariants(a, b);
                let pairs = [
                    (d.w1, (at(i1 + h, i2).w - at(i1 - h, i2).w) / (2.0 * h), "W_1"),
                    (d.w2, (at(i1, i2 + h).w - at(i1, i2 - h).w) / (2.0 * h), "W_2"),
                    (d.w11, (at(i1 + h, i2).w1 - at(i1 - h, i2).w1) / (2.0 * h), "W_11"),
                    (d.w12, (at(i1, i2 + h).w1 - at(i1, i2 - h).w1) / (2.0 * h), "W_12"),
                    (d.w12, (at(i1 + h, i2).w2 - at(i1 - h, i2).w2) / (2.0 * h), "W_21"),
                    (d.w22, (at(i1, i2 + h).w2 - at(i1, i2 - h).w2) / (2.0 * h), "W_22"),
                ];
                for (exact, numeric, name) in pairs {
                    assert!(
                        close(exact, numeric, 1e-7),
                        "{law} I1 {i1} I2 {i2}: {name} {exact} vs {numeric} [mu]"
                    );
                }
            }
            // Small-strain shear modulus 1: W_uni''(1) = 3 mu (Young's modulus), for every law.
            assert!(close(law.uniaxial(1.0)[2], 3.0, 1e-15), "{law}: E = {}", law.uniaxial(1.0)[2]);
            assert_eq!(law.uniaxial(1.0)[0], 0.0);
        }
    }

    #[test]
    fn neo_hookean_limits_to_1e_10() {
        let nh = Material::NEO_HOOKEAN;
        let limits = [Material::mooney_rivlin(1e-12).unwrap(), Material::gent(1e15).unwrap()];
        for law in limits {
            for l in [0.2, 0.8, 1.3, 3.0, 10.0] {
                let (a, b) = (law.uniaxial(l), nh.uniaxial(l));
                for k in 0..5 {
                    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                    assert!(
                        (a[k] - b[k]).abs() <= 1e-10 * scale,
                        "{law} lambda {l}: derivative {k}: {} vs neo-Hookean {} [mu]",
                        a[k],
                        b[k]
                    );
                }
                // M = 1/2 + O(f / lambda) + O(1/Jm); its derivatives scale like 1/lambda^2, 1/lambda^3.
                let (ma, mb) = (law.gradient_modulus(l), nh.gradient_modulus(l));
                assert!(
                    (ma[0] - mb[0]).abs() <= 1e-10 * (1.0 + 1.0 / l)
                        && ma[1].abs() <= 1e-10 / (l * l)
                        && ma[2].abs() <= 1e-10 / (l * l * l),
                    "{law} lambda {l}: M {ma:?} vs neo-Hookean {mb:?} [mu]"
                );
            }
        }
        assert_eq!(Material::mooney_rivlin(0.0).unwrap().uniaxial(1.7), nh.uniaxial(1.7));
    }

    #[test]
    fn gent_locks_where_i1_minus_3_is_jm() {
        for jm in [1e-3, 0.5, 2.0, 20.0, 1e6] {
            let gent = Gent::new(jm).unwrap();
            let StretchRange { lower, upper } = gent.locking_stretches();
            for l in [lower, upper] {
                let q = l * l + 2.0 / l - 3.0;
                assert!(close(q, jm, 1e-13), "Jm {jm}: I1 - 3 = {q} at the locking stretch {l}");
            }
            assert!(lower < 1.0 && upper > 1.0);
            assert!(gent.uniaxial(upper * (1.0 + 1e-12)).iter().all(|v| v.is_nan()));
            assert!(gent.uniaxial(0.5 * (1.0 + upper)).iter().all(|v| v.is_finite()));
            assert!(gent.invariants(3.0 + jm * (1.0 + 1e-9), 3.0).w.is_nan());
        }
        // Jm = 2: lambda^3 - 5 lambda + 2 = (lambda - 2)(lambda^2 + 2 lambda - 1).
        let r = Gent::new(2.0).unwrap().locking_stretches();
        assert!(close(r.upper, 2.0, 1e-16) && close(r.lower, 2f64.sqrt() - 1.0, 1e-15), "{r:?}");
    }

    #[test]
    fn bad_parameters_name_the_limit() {
        for bad in [-0.1, 1.0, 1.5, f64::NAN, f64::INFINITY] {
            let e = Material::mooney_rivlin(bad).unwrap_err().to_string();
            assert!(e.contains("[0, 1)"), "{e}");
        }
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = Material::gent(bad).unwrap_err().to_string();
            assert!(e.contains("Jm") && e.contains("> 0"), "{e}");
        }
        assert_eq!(Material::gent(20.0).unwrap().to_string(), "gent (Jm = 20)");
    }
}
