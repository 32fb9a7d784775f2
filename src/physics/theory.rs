//! The phase-separation theory of Xuan & Biggins (PRE 95, 053106, 2017): the exact reference
//! every other model in this crate is checked against.
//!
//! A cylinder of radius `a`, shear modulus `mu` and surface tension `gamma`, stretched
//! homogeneously by `lambda` at constant volume, stores per unit reference length
//!
//! ```text
//! e(lambda) = 2 Gamma sqrt(lambda) + (lambda^2 + 2/lambda) / 2        [pi mu a^2]
//! ```
//!
//! with `Gamma = gamma / (mu a)` (the paper's E_el prints `2/lambda^2`; the deformation
//! gradient `diag(lambda^-1/2, lambda^-1/2, lambda)` gives `2/lambda`). The tension is
//! `T = e'(lambda)` in `pi mu a^2`. For `Gamma > sqrt(32)` the energy is concave between the
//! spinodals `lambda_-` and `lambda_+`, and the Maxwell (common-tangent) construction gives the
//! coexisting bead and string stretches `lambda1 < lambda_- < lambda_+ < lambda2` at the plateau
//! tension `T*`, with amplitude `A = a (1/sqrt(lambda1) - 1/sqrt(lambda2))`.
//!
//! # How the binodals are computed
//!
//! With `x = sqrt(lambda)`, `T(lambda) = T*` is the polynomial equation
//! `x^6 - T* x^4 + Gamma x^3 - 1 = 0`, and the equal-area rule
//! `int_{lambda1}^{lambda2} (T - T*) dlambda = 0` is a closed-form antiderivative of it. For a
//! trial plateau tension the outer and inner roots of the polynomial are found by safeguarded
//! Newton; the equal-area residual is then monotone in `T*` (its derivative is
//! `-(lambda2 - lambda1)`), so a safeguarded Newton on `T*` converges globally.
//!
//! Two parametrisations keep this cancellation-free:
//!
//! * **near the critical point** (`eps = Gamma - sqrt(32) <= 1`) the three roots merge at
//!   `lambda_c = 2^(1/3)`, where the unscaled system is singular. Writing `v = x / 2^(1/6)`,
//!   `u = v - 1 = delta w` with `delta = (sqrt(2) eps)^(1/2)` and
//!   `2^(2/3) T* - 9 = delta^2 (1 + delta s)`, the polynomial divided by `delta^3` is
//!   `w^3 (12 + 21u + 12u^2 + 2u^3) - v^3 (w + s v)`, exactly, with an `O(1)` solution
//!   (`w = +-1/sqrt(12)`, `s = 0` at `eps -> 0`). Every output is formed from `w` and `s` without
//!   subtracting nearly equal numbers, so the relative accuracy is that of f64 at any `eps > 0`,
//!   limited only by how well `eps` itself is known (see [`eps_above_critical`]).
//! * **far from it** (`eps > 1`, up to `Gamma ~ 1e8`) the roots are simple and well separated,
//!   and the variables are `v` and `t = 2^(2/3) T*` directly (relative precision at every scale:
//!   at `Gamma = 1e4`, `lambda2 / lambda1 ~ 3e5`).
//!
//! [`common_tangent_newton`] solves the textbook two-equation system in `(lambda1, lambda2)`
//! independently; the tests cross-check the two and compare both with a 40-digit reference.
//!
//! # Other laws
//!
//! [`Theory::with_material`] takes any [`Material`]: `e(lambda) = 2 Gamma sqrt(lambda) +
//! W_uni(lambda) + 3/2`, with the critical point, spinodals and binodals solved numerically by
//! [`super::law_theory`] (neo-Hookean keeps the closed-form solve above, bit for bit). The free
//! functions [`energy`], [`tension`], [`stiffness`] and [`bead_string_divide`] are the
//! neo-Hookean ones; [`Theory`]'s methods are the law's.

use serde::Serialize;

pub use super::law_theory::CriticalPoint;
use super::law_theory::{self, homogeneous};
use super::material::{Hyperelastic, Material, MaterialError, StretchRange};
use super::roots::newton_bracketed;
use crate::numfmt::Short;

/// `sqrt(32)`: the critical elastocapillary number, below which the energy is convex.
pub const GAMMA_CRITICAL: f64 = 5.656_854_249_492_381;
/// `2^(1/3)`: the stretch at which the concave region is born.
pub const LAMBDA_CRITICAL: f64 = 1.259_921_049_894_873_2;
/// `9 / 2^(2/3)`: the plateau tension at the critical point, in `pi mu a^2`.
pub const TENSION_CRITICAL: f64 = 5.669_644_724_526_929;

/// `2^(1/6)`: the critical surface radius ratio, `sqrt(LAMBDA_CRITICAL)`.
const X_CRITICAL: f64 = 1.122_462_048_309_373;
/// `2^(2/3)`.
const TWO_TO_TWO_THIRDS: f64 = 1.587_401_051_968_199_4;
/// Where the binodal solve switches from the near-critical to the far-field parametrisation.
/// Both are accurate on `0.2 < eps < 5` (checked by a test); 1 keeps `v > 0.5` on the near side.
const EPS_SWITCH: f64 = 1.0;

/// Invalid inputs to the theory: every public constructor and stepping function validates its
/// arguments and names the offending value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TheoryError {
    #[error(
        "elastocapillary number Gamma = gamma/(mu a) must be finite and > 0, got {} \
         (Gamma <= sqrt(32) = 5.657 is valid: it has no phase separation)",
        Short(*value)
    )]
    InvalidGamma { value: f64 },
    #[error(
        "elastocapillary number Gamma = {} is above {}, the largest the theory solves to full \
         precision",
        Short(*value), Short(GAMMA_MAX)
    )]
    GammaTooLarge { value: f64 },
    #[error("distance above the critical point eps = Gamma - sqrt(32) must be finite and > 0, got {value}")]
    InvalidEps { value: f64 },
    #[error("stretch lambda must be finite and > 0, got {}", Short(*value))]
    InvalidStretch { value: f64 },
    #[error(
        "stretch lambda = {} is outside [{}, {}], the stretches whose energy, tension and \
         stiffness are finite and accurate in f64",
        Short(*value), Short(STRETCH_MIN), Short(STRETCH_MAX)
    )]
    StretchOutOfRange { value: f64 },
    #[error(
        "stretch lambda = {} is beyond the locking stretches of the {material} law: its chains \
         lock at lambda = {} (compression) and {} (tension), so the stretch must lie strictly \
         between them",
        Short(*value), Short(range.lower), Short(range.upper)
    )]
    StretchBeyondLocking { value: f64, material: Material, range: StretchRange },
    #[error(transparent)]
    Material(#[from] MaterialError),
    #[error(
        "the {material} law has no critical point: its homogeneous energy does not lose convexity \
         at a finite Gamma (2 lambda^(3/2) W_uni'' has no interior minimum)"
    )]
    NoCriticalPoint { material: Material },
}

/// The smallest stretch the models take: `e`, `T` and `e''` are finite and keep full relative
/// precision in f64 on `[STRETCH_MIN, STRETCH_MAX]` (`1/lambda^2` in `T` overflows below
/// ~7e-155 and `2/lambda^3` in `e''` below ~2e-103; `lambda^2` in `e` overflows above ~1e154).
/// A margin of three decades on the stiffness side keeps products of them (Newton updates,
/// jump ratios, up to 1e200) finite too.
pub const STRETCH_MIN: f64 = 1e-100;
/// The largest stretch the models take (see [`STRETCH_MIN`]).
pub const STRETCH_MAX: f64 = 1e100;

/// The largest elastocapillary number: the far-field binodal solve is accurate up to about it
/// (see the module docs), and the zero-tension stretch `~Gamma^(-2/3)` stays well inside
/// [`STRETCH_MIN`, `STRETCH_MAX`].
pub const GAMMA_MAX: f64 = 1e8;

/// Checks an elastocapillary number without solving anything: finite, positive, at most
/// [`GAMMA_MAX`].
pub fn check_gamma(gamma: f64) -> Result<f64, TheoryError> {
    if !(gamma.is_finite() && gamma > 0.0) {
        Err(TheoryError::InvalidGamma { value: gamma })
    } else if gamma > GAMMA_MAX {
        Err(TheoryError::GammaTooLarge { value: gamma })
    } else {
        Ok(gamma)
    }
}

/// Checks a stretch: finite, positive and within [`STRETCH_MIN`, `STRETCH_MAX`].
pub fn check_stretch(stretch: f64) -> Result<f64, TheoryError> {
    if !(stretch.is_finite() && stretch > 0.0) {
        Err(TheoryError::InvalidStretch { value: stretch })
    } else if !(STRETCH_MIN..=STRETCH_MAX).contains(&stretch) {
        Err(TheoryError::StretchOutOfRange { value: stretch })
    } else {
        Ok(stretch)
    }
}

/// The stretch at the inflection of the homogeneous tension (the minimum of `e''`):
/// `e''' = 0` at `lambda^(3/2) = 8 / Gamma`. It lies between the spinodals when they exist (at
/// the critical point it is `2^(1/3)`), so it splits homogeneous states into bead-like (below)
/// and string-like (above) for every Gamma.
pub fn bead_string_divide(gamma: f64) -> f64 {
    (8.0 / gamma).powf(2.0 / 3.0)
}

/// The `bead_fraction` of a homogeneous state, the same rule in every model: 1 for a bead
/// state (stretch below [`bead_string_divide`]), 0 for a string state. A finite cylinder that
/// drops to the string early (before `lambda2`) thus reports 0, not 1.
pub fn homogeneous_bead_fraction(gamma: f64, stretch: f64) -> f64 {
    if stretch < bead_string_divide(gamma) { 1.0 } else { 0.0 }
}

/// Energy per unit reference length of a homogeneously stretched cylinder, in `pi mu a^2`.
pub fn energy(gamma: f64, stretch: f64) -> f64 {
    2.0 * gamma * stretch.sqrt() + 0.5 * (stretch * stretch + 2.0 / stretch)
}

/// Tension `T = de/dlambda` of a homogeneously stretched cylinder, in `pi mu a^2`.
pub fn tension(gamma: f64, stretch: f64) -> f64 {
    gamma / stretch.sqrt() + stretch - 1.0 / (stretch * stretch)
}

/// Stiffness `d2e/dlambda2` (negative between the spinodals), in `pi mu a^2`.
pub fn stiffness(gamma: f64, stretch: f64) -> f64 {
    1.0 + 2.0 / (stretch * stretch * stretch) - 0.5 * gamma / (stretch * stretch.sqrt())
}

/// `Gamma - sqrt(32)` to full relative precision even when the two nearly cancel: `sqrt(32)`
/// is carried as a double-double, so for a given f64 `Gamma` the result is exact to rounding.
/// (`Gamma` itself is only known to 1.1e-16 relative, so at `eps = 1e-10` the *input* already
/// limits lambda1 to ~2e-11 relative; use [`Theory::from_eps`] to give `eps` directly.)
pub fn eps_above_critical(gamma: f64) -> f64 {
    let hi = GAMMA_CRITICAL;
    let lo = -hi.mul_add(hi, -32.0) / (2.0 * hi);
    (gamma - hi) - lo
}

/// The stretch of the free (zero-tension) cylinder: the unique minimum of `e`.
/// `T = 0` is `s^2 + Gamma s - 1 = 0` in `s = lambda^(3/2)`, solved cancellation-free.
pub fn zero_tension_stretch(gamma: f64) -> f64 {
    let s = 2.0 / (gamma + (gamma * gamma + 4.0).sqrt());
    s.powf(2.0 / 3.0)
}

/// The coexisting phases of the Maxwell construction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Coexistence {
    /// Bead stretch `lambda1` (the less stretched, thicker phase).
    pub lambda1: f64,
    /// String stretch `lambda2`.
    pub lambda2: f64,
    /// Plateau tension `T*` in `pi mu a^2`.
    pub tension: f64,
    /// Bead-minus-string radius `a (1/sqrt(lambda1) - 1/sqrt(lambda2))`, in `a`.
    pub amplitude: f64,
}

/// The spinodal stretches bounding the concave region of `e`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spinodals {
    pub lambda_minus: f64,
    pub lambda_plus: f64,
}

/// Which of the two (equivalent at the root) gradient coefficients of the 1-D wall theory to
/// use. The elastic gradient term is `(1/2) a^2 lambda'^2 / (c lambda^3)` in `pi mu a^2`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum GradientCoefficient {
    /// `c = 8`: what the neo-Hookean energy of the ansatz
    /// `(r, z) -> (r / sqrt(lambda(z)), int lambda dz)` gives (the shear `F_rz` averaged over
    /// the cross-section). Leads to the paper's `sqrt(17)` wall-width formula.
    #[default]
    NeoHookean,
    /// `c = 16`, as printed in the paper's E_el; walls `sqrt(33/34)` narrower.
    PaperPrinted,
}

impl GradientCoefficient {
    /// The `c` in `a^2 lambda'^2 / (c lambda^3)`.
    pub fn denominator(self) -> f64 {
        match self {
            Self::NeoHookean => 8.0,
            Self::PaperPrinted => 16.0,
        }
    }

    /// The number under the square root of the near-critical wall width: 17 or 33/2. At the
    /// critical point (`Gamma = 2^(5/2)`, `lambda_c^3 = 2`) the surface term
    /// `Gamma a^2 lambda'^2 / (4 lambda^(9/2))` contributes `1/2` and the bulk term
    /// `a^2 lambda'^2 / (2 c lambda^3)` contributes `1/(4c)` to the coefficient of
    /// `a^2 lambda'^2`; `kappa = 32 x (1/2 + 1/(4c)) = 16 + 8/c`.
    pub fn kappa(self) -> f64 {
        16.0 + 8.0 / self.denominator()
    }
}

/// Near-critical expansions in `eps = Gamma - sqrt(32) > 0` (paper, eqs. 9-10 and 14): the
/// leading terms the exact solution must approach as `eps -> 0`.
pub mod near_critical {
    use super::{GradientCoefficient, LAMBDA_CRITICAL, TENSION_CRITICAL};

    /// `2^(7/12) / sqrt(3)`: half the binodal gap over `sqrt(eps)`.
    const BINODAL_GAP: f64 = 0.865_047_994_163_473_4;
    /// `2^(1/12) / sqrt(3)`: the amplitude over `sqrt(eps)`.
    const AMPLITUDE: f64 = 0.611_681_302_724_813;

    /// `(lambda1, lambda2) = 2^(1/3) -+ 2^(7/12) sqrt(eps) / sqrt(3)`; error `O(eps)`.
    pub fn binodals(eps: f64) -> (f64, f64) {
        let gap = BINODAL_GAP * eps.sqrt();
        (LAMBDA_CRITICAL - gap, LAMBDA_CRITICAL + gap)
    }

    /// `A = 2^(1/12) sqrt(eps) / sqrt(3)` in `a`; relative error `O(eps)`.
    pub fn amplitude(eps: f64) -> f64 {
        AMPLITUDE * eps.sqrt()
    }

    /// `T* = (9 + sqrt(2) eps) / 2^(2/3)` in `pi mu a^2`; error `O(eps^2)`.
    pub fn tension(eps: f64) -> f64 {
        TENSION_CRITICAL + std::f64::consts::SQRT_2 * eps / super::TWO_TO_TWO_THIRDS
    }

    /// The tanh half-width `w = sqrt(kappa) a / (2^(3/4) sqrt(eps))` in `a`, with `kappa = 17`
    /// (neo-Hookean gradient term) or `33/2` (the paper's printed one).
    pub fn wall_half_width(eps: f64, gradient: GradientCoefficient) -> f64 {
        gradient.kappa().sqrt() / (2f64.powf(0.75) * eps.sqrt())
    }

    /// `l_wall = 2 w`: the reference-length interval over which `lambda` covers the central
    /// `tanh(1) = 0.76` of its variation, in `a`.
    pub fn wall_length(eps: f64, gradient: GradientCoefficient) -> f64 {
        2.0 * wall_half_width(eps, gradient)
    }

    /// Energy of one wall above the common tangent, `(8/3) sqrt(alpha beta)` of the `phi^4` form
    /// `alpha h'^2 + beta (1 - h^2)^2`: `4 sqrt(kappa) eps^(3/2) / (9 2^(25/12))`, in
    /// `pi mu a^3`.
    pub fn wall_energy(eps: f64, gradient: GradientCoefficient) -> f64 {
        4.0 * gradient.kappa().sqrt() * eps.powf(1.5) / (9.0 * 2f64.powf(25.0 / 12.0))
    }

    /// The wall profile `h(z) = tanh(z / w)` between `h = -1` (bead) and `h = +1` (string), with
    /// `lambda(z) = 2^(1/3) + 2^(7/12) sqrt(eps) h(z) / sqrt(3)`; `z` in `a`.
    pub fn wall_profile(z: f64, eps: f64, gradient: GradientCoefficient) -> f64 {
        (z / wall_half_width(eps, gradient)).tanh()
    }

    /// The stretch through a wall centred at `z = 0`, from the profile above.
    pub fn wall_stretch(z: f64, eps: f64, gradient: GradientCoefficient) -> f64 {
        LAMBDA_CRITICAL + BINODAL_GAP * eps.sqrt() * wall_profile(z, eps, gradient)
    }
}

/// The neo-Hookean critical point `(sqrt 32, 2^(1/3), 9/2^(2/3))`, with `e'''' = 9/(2 lambda_c^2)`
/// and the gradient modulus `1/2`.
pub const NEO_HOOKEAN_CRITICAL: CriticalPoint = CriticalPoint {
    gamma: GAMMA_CRITICAL,
    stretch: LAMBDA_CRITICAL,
    tension: TENSION_CRITICAL,
    // 4.5 / 2^(2/3)
    quartic: 2.834_822_362_263_464_5,
    gradient_modulus: 0.5,
};

/// The theory at one elastocapillary number: everything precomputed at construction
/// (a few microseconds), then queried.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Theory {
    gamma: f64,
    eps: f64,
    lambda_min: f64,
    spinodals: Option<Spinodals>,
    coexistence: Option<Coexistence>,
    material: Material,
    critical: CriticalPoint,
    divide: f64,
}

impl Theory {
    /// The theory at `Gamma = gamma / (mu a)`. Any finite `Gamma > 0` is valid; at or below
    /// `sqrt(32)` there is no phase separation (the spinodal and binodal queries return `None`).
    pub fn new(gamma: f64) -> Result<Self, TheoryError> {
        let gamma = check_gamma(gamma)?;
        Ok(Self::build(gamma, eps_above_critical(gamma)))
    }

    /// The theory at `Gamma = sqrt(32) + eps`, with `eps > 0` given exactly (for the
    /// near-critical regime, where `Gamma` as an f64 would lose the digits of `eps`).
    pub fn from_eps(eps: f64) -> Result<Self, TheoryError> {
        if !(eps.is_finite() && eps > 0.0) {
            return Err(TheoryError::InvalidEps { value: eps });
        }
        Ok(Self::build(GAMMA_CRITICAL + eps, eps))
    }

    fn build(gamma: f64, eps: f64) -> Self {
        let (spinodals, coexistence) = if eps > 0.0 {
            let binodals =
                if eps <= EPS_SWITCH { NearCritical::new(eps).solve() } else { FarField::new(gamma).solve() };
            (Some(spinodals(gamma, eps)), Some(binodals))
        } else {
            (None, None)
        };
        Self {
            gamma,
            eps,
            lambda_min: zero_tension_stretch(gamma),
            spinodals,
            coexistence,
            material: Material::NEO_HOOKEAN,
            critical: NEO_HOOKEAN_CRITICAL,
            divide: bead_string_divide(gamma),
        }
    }

    /// The theory of a cylinder of `material` at `Gamma = gamma / (mu a)`, `mu` the law's
    /// small-strain shear modulus. Neo-Hookean is [`Theory::new`] exactly; every other law is
    /// solved numerically ([`super::law_theory`]), to ~1e-15 relative away from its critical point
    /// and ~`1e-16 / sqrt(eps)` close to it (`eps = Gamma - Gamma_c` of the law).
    pub fn with_material(gamma: f64, material: Material) -> Result<Self, TheoryError> {
        if material.is_neo_hookean() {
            return Self::new(gamma);
        }
        let gamma = check_gamma(gamma)?;
        let critical =
            law_theory::critical_point(&material).map_err(|_| TheoryError::NoCriticalPoint { material })?;
        Ok(Self::build_for(gamma, gamma - critical.gamma, material, critical))
    }

    /// The theory of `material` at `Gamma = Gamma_c + eps`, `eps > 0` given exactly: near the
    /// critical point an f64 `Gamma` (and the f64 `Gamma_c`) would limit the binodals' gap to
    /// `~1e-16 Gamma_c / eps` relative (see [`Theory::from_eps`] for neo-Hookean, which this is).
    pub fn with_material_from_eps(eps: f64, material: Material) -> Result<Self, TheoryError> {
        if material.is_neo_hookean() {
            return Self::from_eps(eps);
        }
        if !(eps.is_finite() && eps > 0.0) {
            return Err(TheoryError::InvalidEps { value: eps });
        }
        let critical =
            law_theory::critical_point(&material).map_err(|_| TheoryError::NoCriticalPoint { material })?;
        let gamma = check_gamma(critical.gamma + eps)?;
        Ok(Self::build_for(gamma, eps, material, critical))
    }

    /// [`Theory::with_material`] with the law's numerical solve even for neo-Hookean (the tests
    /// check that solve against the closed-form one).
    pub fn with_material_numerical(gamma: f64, material: Material) -> Result<Self, TheoryError> {
        let gamma = check_gamma(gamma)?;
        let critical =
            law_theory::critical_point(&material).map_err(|_| TheoryError::NoCriticalPoint { material })?;
        Ok(Self::build_for(gamma, gamma - critical.gamma, material, critical))
    }

    fn build_for(gamma: f64, eps: f64, material: Material, critical: CriticalPoint) -> Self {
        let (spinodals, coexistence) = if eps > 0.0 {
            let (sp, co) = law_theory::phase_separation(&material, &critical, gamma, eps);
            (Some(sp), Some(co))
        } else {
            (None, None)
        };
        Self {
            gamma,
            eps,
            lambda_min: law_theory::zero_tension_stretch(&material, gamma),
            spinodals,
            coexistence,
            material,
            critical,
            divide: law_theory::bead_string_divide(&material, gamma),
        }
    }

    /// The law.
    pub fn material(&self) -> Material {
        self.material
    }

    /// The law's critical point (neo-Hookean: [`NEO_HOOKEAN_CRITICAL`]).
    pub fn critical(&self) -> CriticalPoint {
        self.critical
    }

    /// Checks a stretch for this law: [`check_stretch`], and strictly inside the law's locking
    /// stretches (Gent).
    pub fn check_stretch(&self, stretch: f64) -> Result<f64, TheoryError> {
        let stretch = check_stretch(stretch)?;
        let range = self.material.uniaxial_range();
        if range.contains(stretch) {
            Ok(stretch)
        } else {
            Err(TheoryError::StretchBeyondLocking { value: stretch, material: self.material, range })
        }
    }

    /// The inflection of the homogeneous tension, `e''' = 0` (see the free
    /// [`bead_string_divide`], which is the neo-Hookean one).
    pub fn bead_string_divide(&self) -> f64 {
        self.divide
    }

    /// The `bead_fraction` of a homogeneous state (see the free [`homogeneous_bead_fraction`]).
    pub fn homogeneous_bead_fraction(&self, stretch: f64) -> f64 {
        if stretch < self.divide { 1.0 } else { 0.0 }
    }

    /// `d3e/dlambda3` and `d4e/dlambda4`, in `pi mu a^2`.
    pub fn higher_derivatives(&self, stretch: f64) -> (f64, f64) {
        let h = homogeneous(&self.material, self.gamma, stretch);
        (h[3], h[4])
    }

    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// `Gamma - Gamma_c` (`Gamma - sqrt(32)` for neo-Hookean; negative below the critical point).
    pub fn eps(&self) -> f64 {
        self.eps
    }

    /// Whether the energy has a concave region (`Gamma > sqrt(32)`).
    pub fn phase_separates(&self) -> bool {
        self.coexistence.is_some()
    }

    /// Zero-tension stretch (the free cylinder).
    pub fn lambda_min(&self) -> f64 {
        self.lambda_min
    }

    pub fn spinodals(&self) -> Option<Spinodals> {
        self.spinodals
    }

    pub fn coexistence(&self) -> Option<Coexistence> {
        self.coexistence
    }

    /// `e(lambda) = 2 Gamma sqrt(lambda) + W_uni(lambda) + 3/2`, in `pi mu a^2` (NaN beyond a
    /// locking stretch).
    pub fn energy(&self, stretch: f64) -> f64 {
        if self.material.is_neo_hookean() {
            energy(self.gamma, stretch)
        } else {
            homogeneous(&self.material, self.gamma, stretch)[0]
        }
    }

    pub fn tension(&self, stretch: f64) -> f64 {
        if self.material.is_neo_hookean() {
            tension(self.gamma, stretch)
        } else {
            homogeneous(&self.material, self.gamma, stretch)[1]
        }
    }

    pub fn stiffness(&self, stretch: f64) -> f64 {
        if self.material.is_neo_hookean() {
            stiffness(self.gamma, stretch)
        } else {
            homogeneous(&self.material, self.gamma, stretch)[2]
        }
    }

    /// The convexified energy: `e` outside `[lambda1, lambda2]`, the common-tangent chord inside.
    /// What an infinitely long cylinder pays at mean stretch `stretch`.
    pub fn energy_convexified(&self, stretch: f64) -> f64 {
        match self.coexistence {
            Some(c) if stretch > c.lambda1 && stretch < c.lambda2 => {
                self.energy(c.lambda1) + c.tension * (stretch - c.lambda1)
            }
            _ => self.energy(stretch),
        }
    }

    /// Reference-length fractions of bead and string at an imposed mean stretch, in equilibrium
    /// (the Maxwell construction, no hysteresis): `phi1 lambda1 + phi2 lambda2 = mean`.
    pub fn phase_fractions(&self, mean_stretch: f64) -> Result<PhaseFractions, TheoryError> {
        let mean = self.check_stretch(mean_stretch)?;
        Ok(match self.coexistence {
            Some(c) if mean > c.lambda1 && mean < c.lambda2 => {
                let string = (mean - c.lambda1) / (c.lambda2 - c.lambda1);
                PhaseFractions { bead: 1.0 - string, string }
            }
            Some(c) if mean >= c.lambda2 => PhaseFractions { bead: 0.0, string: 1.0 },
            _ => PhaseFractions { bead: 1.0, string: 0.0 },
        })
    }

    /// The near-critical tanh-law wall length `l_wall = 2 sqrt(kappa) a / (2^(3/4) sqrt(eps))`
    /// in `a`; `None` without phase separation. Asymptotic: exact only as `eps -> 0`.
    pub fn wall_length_asymptotic(&self, gradient: GradientCoefficient) -> Option<f64> {
        if self.material.is_neo_hookean() {
            self.coexistence.map(|_| near_critical::wall_length(self.eps, gradient))
        } else {
            self.coexistence.map(|_| self.critical.wall_length(self.eps, gradient))
        }
    }

    /// The near-critical tanh half-width `w` (`l_wall / 2`) of this law, in `a`; `None` without
    /// phase separation.
    pub fn wall_half_width_asymptotic(&self, gradient: GradientCoefficient) -> Option<f64> {
        if self.material.is_neo_hookean() {
            self.coexistence.map(|_| near_critical::wall_half_width(self.eps, gradient))
        } else {
            self.coexistence.map(|_| self.critical.wall_half_width(self.eps, gradient))
        }
    }
}

/// Fractions of the reference length in each phase (they sum to one; a homogeneous state that is
/// not phase-separated counts as all bead below the plateau and all string above it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PhaseFractions {
    pub bead: f64,
    pub string: f64,
}

/// `lambda_+- = [(Gamma +- sqrt(Gamma^2 - 32)) / 4]^(2/3)` with `Gamma^2 - 32 = eps (Gamma +
/// sqrt 32)` and the smaller root from the product of roots (2), so no digit is lost.
fn spinodals(gamma: f64, eps: f64) -> Spinodals {
    let s_plus = 0.25 * (gamma + (eps * (gamma + GAMMA_CRITICAL)).sqrt());
    let s_minus = 2.0 / s_plus;
    Spinodals { lambda_minus: s_minus.powf(2.0 / 3.0), lambda_plus: s_plus.powf(2.0 / 3.0) }
}

/// `cbrt(1 + m) - 1` without cancellation for small `m`.
fn cbrt1p_minus_one(m: f64) -> f64 {
    let c = (1.0 + m).cbrt();
    m / (c * c + c + 1.0)
}

/// Near-critical parametrisation (see the module docs): root variable `w`, tension variable
/// `s`, small parameter `delta = (sqrt(2) eps)^(1/2)`.
struct NearCritical {
    delta: f64,
    /// Spinodals in `w` (local maximum and minimum of the tension).
    w_minus: f64,
    w_plus: f64,
}

impl NearCritical {
    fn new(eps: f64) -> Self {
        let delta = (std::f64::consts::SQRT_2 * eps).sqrt();
        // v at the spinodals: v^3 = s_pm / sqrt(2) = 1 + (eps -+ sqrt(eps (Gamma + sqrt 32))) / sqrt 32.
        let root = (eps * (2.0 * GAMMA_CRITICAL + eps)).sqrt();
        let w_at = |m: f64| cbrt1p_minus_one(m) / delta;
        Self {
            delta,
            w_minus: w_at((eps - root) / GAMMA_CRITICAL),
            w_plus: w_at((eps + root) / GAMMA_CRITICAL),
        }
    }

    /// The scaled polynomial `P/delta^3` (positive where `T(lambda) > T*`) and its `w`-derivative.
    fn residual(&self, w: f64, s: f64) -> (f64, f64) {
        let d = self.delta;
        let u = d * w;
        let v = 1.0 + u;
        let q = 12.0 + u * (21.0 + u * (12.0 + 2.0 * u));
        let dq = 21.0 + u * (24.0 + 6.0 * u);
        let v3 = v * v * v;
        let inner = w + s * v;
        let value = w * w * w * q - v3 * inner;
        let slope = 3.0 * w * w * q + w * w * w * d * dq - 3.0 * d * v * v * inner - v3 * (1.0 + s * d);
        (value, slope)
    }

    /// The tension variable `s` at which `w` is a root: tension at a given stretch.
    fn tension_variable_at(&self, w: f64) -> f64 {
        let u = self.delta * w;
        let v = 1.0 + u;
        let q = 12.0 + u * (21.0 + u * (12.0 + 2.0 * u));
        (w * w * w * q / (v * v * v) - w) / v
    }

    /// Antiderivative of `w^3 q(u) / v^3`: `H(u) / delta^4` with `H = u^4 (u^2 + 6u + 6) / (2 v^2)`.
    fn area_primitive(&self, w: f64) -> f64 {
        let u = self.delta * w;
        let v = 1.0 + u;
        let w2 = w * w;
        w2 * w2 * (u * u + 6.0 * u + 6.0) / (2.0 * v * v)
    }

    fn roots(&self, s: f64, guess: (f64, f64)) -> (f64, f64) {
        let bead =
            newton_bracketed(|w| self.residual(w, s), -1.0 / self.delta, self.w_minus, guess.0, 1e-15, 1e-16);
        // Upper end of the string bracket: step out until the tension exceeds T*.
        let mut hi = self.w_plus + (self.w_plus - self.w_minus).max(1.0);
        while self.residual(hi, s).0 <= 0.0 {
            hi = self.w_plus + 2.0 * (hi - self.w_plus);
        }
        let string = newton_bracketed(|w| self.residual(w, s), self.w_plus, hi, guess.1, 1e-15, 1e-16);
        (bead.x, string.x)
    }

    fn solve(&self) -> Coexistence {
        let mut roots = (-1.0 / 12f64.sqrt(), 1.0 / 12f64.sqrt());
        let lo = self.tension_variable_at(self.w_plus);
        let hi = self.tension_variable_at(self.w_minus);
        let outer = newton_bracketed(
            |s| {
                roots = self.roots(s, roots);
                let (wa, wc) = roots;
                let mean = 0.5 * (wa + wc);
                let d = self.delta;
                let area = self.area_primitive(wc)
                    - self.area_primitive(wa)
                    - (wc - wa) * (mean + s * (1.0 + d * mean));
                // The equal-area residual falls with T*; negate it for an increasing function.
                (-area, (wc - wa) * (1.0 + d * mean))
            },
            lo,
            hi,
            0.0,
            1e-15,
            1e-16,
        );
        let s = outer.x;
        let (wa, wc) = self.roots(s, roots);
        let d = self.delta;
        let (va, vc) = (1.0 + d * wa, 1.0 + d * wc);
        Coexistence {
            lambda1: LAMBDA_CRITICAL * va * va,
            lambda2: LAMBDA_CRITICAL * vc * vc,
            tension: (9.0 + d * d * (1.0 + d * s)) / TWO_TO_TWO_THIRDS,
            amplitude: d * (wc - wa) / (X_CRITICAL * va * vc),
        }
    }
}

/// Far-field parametrisation: root variable `v = sqrt(lambda / lambda_c)`, tension variable
/// `t = 2^(2/3) T*`, polynomial `2v^6 - t v^4 + g v^3 - 1` with `g = sqrt(2) Gamma`.
struct FarField {
    g: f64,
    v_minus: f64,
    v_plus: f64,
}

impl FarField {
    fn new(gamma: f64) -> Self {
        let eps = eps_above_critical(gamma);
        let sp = spinodals(gamma, eps);
        Self {
            g: std::f64::consts::SQRT_2 * gamma,
            v_minus: (sp.lambda_minus / LAMBDA_CRITICAL).sqrt(),
            v_plus: (sp.lambda_plus / LAMBDA_CRITICAL).sqrt(),
        }
    }

    fn residual(&self, v: f64, t: f64) -> (f64, f64) {
        let v2 = v * v;
        let v3 = v2 * v;
        let value = (2.0 * v3 - t * v + self.g) * v3 - 1.0;
        let slope = (12.0 * v3 - 4.0 * t * v + 3.0 * self.g) * v2;
        (value, slope)
    }

    fn tension_variable_at(&self, v: f64) -> f64 {
        let v3 = v * v * v;
        (2.0 * v3 * v3 + self.g * v3 - 1.0) / (v3 * v)
    }

    /// Where in its bracket (0 at the tension's local minimum, 1 at its maximum) the plateau
    /// tension lies: a power-law fit (`0.245 (Gamma/10)^-0.68`, good to ~20% on 7..1e4) that
    /// puts Newton in its quadratic regime from the first step.
    fn plateau_position_guess(&self) -> f64 {
        let gamma = self.g / std::f64::consts::SQRT_2;
        (0.245 * (gamma / 10.0).powf(-0.68)).clamp(1e-9, 0.45)
    }

    fn roots(&self, t: f64, guess: (f64, f64)) -> (f64, f64) {
        let bead = newton_bracketed(|v| self.residual(v, t), 0.0, self.v_minus, guess.0, 1e-15, 0.0);
        // lambda >= T* + 1 (and >= 1) has T >= T*.
        let mut hi = ((t / TWO_TO_TWO_THIRDS + 1.0).max(1.0) / LAMBDA_CRITICAL).sqrt().max(self.v_plus * 2.0);
        while self.residual(hi, t).0 <= 0.0 {
            hi *= 2.0;
        }
        let string = newton_bracketed(|v| self.residual(v, t), self.v_plus, hi, guess.1, 1e-15, 0.0);
        (bead.x, string.x)
    }

    fn solve(&self) -> Coexistence {
        let lo = self.tension_variable_at(self.v_plus);
        let hi = self.tension_variable_at(self.v_minus);
        let mut roots = (0.5 * self.v_minus, 2.0 * self.v_plus);
        let outer = newton_bracketed(
            |t| {
                roots = self.roots(t, roots);
                let (va, vc) = roots;
                let (a2, c2) = (va * va, vc * vc);
                let area = 0.5 * (c2 * c2 - a2 * a2) - 0.5 * t * (c2 - a2)
                    + self.g * (vc - va)
                    + 0.5 * (1.0 / c2 - 1.0 / a2);
                (-area, 0.5 * (c2 - a2))
            },
            lo,
            hi,
            lo + self.plateau_position_guess() * (hi - lo),
            1e-15,
            0.0,
        );
        let t = outer.x;
        let (va, vc) = self.roots(t, roots);
        Coexistence {
            lambda1: LAMBDA_CRITICAL * va * va,
            lambda2: LAMBDA_CRITICAL * vc * vc,
            tension: t / TWO_TO_TWO_THIRDS,
            amplitude: (vc - va) / (X_CRITICAL * va * vc),
        }
    }
}

/// The textbook common-tangent system `T(l1) = T(l2)`, `e(l2) - e(l1) = T(l1) (l2 - l1)`, solved
/// by damped Newton in `(ln l1, ln l2)` from the given guess. An independent check on
/// [`Theory`]'s equal-area solve; its Jacobian is singular at the critical point, so it loses
/// about `log10(1/eps)` digits there. Returns `None` if it does not converge.
pub fn common_tangent_newton(gamma: f64, guess: (f64, f64)) -> Option<(f64, f64)> {
    let (mut p, mut q) = (guess.0.ln(), guess.1.ln());
    let residual = |p: f64, q: f64| {
        let (l1, l2) = (p.exp(), q.exp());
        let t1 = tension(gamma, l1);
        let chord = (energy(gamma, l2) - energy(gamma, l1)) / (l2 - l1);
        (t1 - tension(gamma, l2), chord - t1)
    };
    for _ in 0..100 {
        let (l1, l2) = (p.exp(), q.exp());
        let (r1, r2) = residual(p, q);
        // Jacobian in log variables: d/dp = l1 d/dl1.
        let (k1, k2) = (stiffness(gamma, l1), stiffness(gamma, l2));
        let (t1, t2) = (tension(gamma, l1), tension(gamma, l2));
        let chord = (energy(gamma, l2) - energy(gamma, l1)) / (l2 - l1);
        let j11 = l1 * k1;
        let j12 = -l2 * k2;
        let j21 = l1 * ((chord - t1) / (l2 - l1) - k1);
        let j22 = l2 * (t2 - chord) / (l2 - l1);
        let det = j11 * j22 - j12 * j21;
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let dp = -(r1 * j22 - r2 * j12) / det;
        let dq = -(j11 * r2 - j21 * r1) / det;
        if dp.abs().max(dq.abs()) < 1e-11 {
            // Newton is quadratic here: the error after this step is ~1e-22, far below the
            // rounding noise of the residual (further steps would only wander in that noise).
            return Some(((p + dp).exp(), (q + dq).exp()));
        }
        let norm = |r: (f64, f64)| r.0.hypot(r.1);
        let mut step = 1.0;
        let before = norm((r1, r2));
        while step > 1e-6 && norm(residual(p + step * dp, q + step * dq)) > before && before > 0.0 {
            step *= 0.5;
        }
        p += step * dp;
        q += step * dq;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constants_are_what_they_claim() {
        assert_eq!(GAMMA_CRITICAL, 32f64.sqrt());
        assert!((LAMBDA_CRITICAL - 2f64.cbrt()).abs() <= f64::EPSILON);
        assert!((X_CRITICAL - 2f64.powf(1.0 / 6.0)).abs() <= f64::EPSILON);
        assert!((TENSION_CRITICAL - 9.0 / 2f64.powf(2.0 / 3.0)).abs() <= 4.0 * f64::EPSILON);
        assert!((TWO_TO_TWO_THIRDS - 2f64.powf(2.0 / 3.0)).abs() <= 2.0 * f64::EPSILON);
        let gap = near_critical::binodals(1.0).1 - LAMBDA_CRITICAL;
        assert!((gap - 2f64.powf(7.0 / 12.0) / 3f64.sqrt()).abs() <= 2.0 * f64::EPSILON);
        let amplitude = near_critical::amplitude(1.0);
        assert!((amplitude - 2f64.powf(1.0 / 12.0) / 3f64.sqrt()).abs() <= 2.0 * f64::EPSILON);
        assert_eq!(GradientCoefficient::NeoHookean.kappa(), 17.0);
        assert_eq!(GradientCoefficient::PaperPrinted.kappa(), 16.5);
        // At the critical point the tension has an inflection with zero slope at lambda_c.
        assert!((tension(GAMMA_CRITICAL, LAMBDA_CRITICAL) - TENSION_CRITICAL).abs() < 1e-14);
        assert!(stiffness(GAMMA_CRITICAL, LAMBDA_CRITICAL).abs() < 1e-14);
        assert!((NEO_HOOKEAN_CRITICAL.quartic - 4.5 / 2f64.powf(2.0 / 3.0)).abs() <= 4.0 * f64::EPSILON);
    }

    #[test]
    fn both_parametrisations_agree_where_they_overlap() {
        for eps in [0.2, 0.5, 1.0, 2.0, 5.0] {
            let gamma = GAMMA_CRITICAL + eps;
            let near = NearCritical::new(eps_above_critical(gamma)).solve();
            let far = FarField::new(gamma).solve();
            for (a, b) in [
                (near.lambda1, far.lambda1),
                (near.lambda2, far.lambda2),
                (near.tension, far.tension),
                (near.amplitude, far.amplitude),
            ] {
                assert!(((a - b) / b).abs() < 1e-14, "eps {eps}: near {a} vs far {b}");
            }
        }
    }
}
