//! The wall of the continuum 1-D model on an infinite cylinder, exact to quadrature accuracy.
//!
//! `f` does not depend on `z`, so along an equilibrium `F = f - lambda' f_s` is conserved
//! (Noether); with the multiplier, `F - T lambda` takes its plateau value, so through the wall
//! `F(lambda, s) = e(lambda1) + T* (lambda - lambda1)` at `T = T*`. Solving that for the slope
//! `s(lambda) > 0` at each stretch turns the wall into quadratures: `dz = dlambda / s`, and the
//! wall energy above the tangent is `int (f - F) dz = int f_s dlambda`. No mesh is involved, so
//! this is the reference the finite-element solution converges to on a long cylinder.
//!
//! The 1-D model ([`super::wall1d`]), the FEM ([`super::fem`]) and the scenes take its width as
//! the scale to mesh for and its profile as the start to solve from.

use serde::Serialize;

use super::effective_energy::density_for;
use super::material::Material;
use super::theory::{Coexistence, GradientCoefficient, Theory, TheoryError};

/// Why there is no continuum wall.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ContinuumWallError {
    #[error(transparent)]
    Theory(#[from] TheoryError),
    #[error(
        "Gamma = {gamma} <= sqrt(32): the energy is convex, there is no phase separation and no \
         domain wall to resolve"
    )]
    NoPhaseSeparation { gamma: f64 },
    #[error(
        "Gamma = {gamma} <= {gamma_critical}, the critical Gamma of the {material} law: the energy \
         is convex, there is no phase separation and no domain wall to resolve"
    )]
    NoPhaseSeparationFor { gamma: f64, material: Material, gamma_critical: f64 },
}

impl ContinuumWallError {
    /// The no-phase-separation error of `theory` (the neo-Hookean wording for neo-Hookean).
    pub fn no_phase_separation(theory: &Theory) -> Self {
        if theory.material().is_neo_hookean() {
            Self::NoPhaseSeparation { gamma: theory.gamma() }
        } else {
            Self::NoPhaseSeparationFor {
                gamma: theory.gamma(),
                material: theory.material(),
                gamma_critical: theory.critical().gamma,
            }
        }
    }
}

/// The wall of the continuum 1-D model on an infinite cylinder (see the module documentation).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContinuumWall {
    pub gamma: f64,
    pub material: Material,
    pub gradient: GradientCoefficient,
    pub coexistence: Coexistence,
    /// Reference length over which `lambda` covers the central `tanh(1)` of `lambda2 - lambda1`.
    pub l_wall: f64,
    /// Energy of one wall above the common tangent, in `pi mu a^3`.
    pub energy: f64,
    /// The profile as a table `(z, lambda)`, `z = 0` at the mid stretch, ascending, covering
    /// the wall until `lambda` is within `1e-6 (lambda2 - lambda1)` of each plateau.
    pub table: Vec<(f64, f64)>,
}

impl ContinuumWall {
    pub fn new(gamma: f64, gradient: GradientCoefficient) -> Result<Self, ContinuumWallError> {
        Self::with_material(gamma, gradient, Material::NEO_HOOKEAN)
    }

    /// The wall of a cylinder of `material` (see [`crate::physics::effective_energy`] for its
    /// density).
    pub fn with_material(
        gamma: f64,
        gradient: GradientCoefficient,
        material: Material,
    ) -> Result<Self, ContinuumWallError> {
        let theory = Theory::with_material(gamma, material)?;
        let co = theory.coexistence().ok_or_else(|| ContinuumWallError::no_phase_separation(&theory))?;
        let c = gradient.denominator();
        let gap = co.lambda2 - co.lambda1;
        let tangent = |l: f64| theory.energy(co.lambda1) + co.tension * (l - co.lambda1);
        let slope = |l: f64| wall_slope(&material, gamma, c, l, tangent(l));
        // Stretch as lambda1 + gap (1 - cos theta) / 2: the sqrt-like ends become smooth in theta.
        let at = |theta: f64| co.lambda1 + 0.5 * gap * (1.0 - theta.cos());
        let dl = |theta: f64| 0.5 * gap * theta.sin();
        let (gx, gw) = super::quadrature::gauss_legendre(12);
        let integrate = |f: &dyn Fn(f64) -> f64, a: f64, b: f64, panels: usize| -> f64 {
            let h = (b - a) / panels as f64;
            (0..panels)
                .map(|k| {
                    let a = a + k as f64 * h;
                    gx.iter().zip(&gw).map(|(x, w)| 0.5 * h * w * f(a + 0.5 * h * (x + 1.0))).sum::<f64>()
                })
                .sum()
        };
        // l_wall between the tanh(1) levels, where the slope is bounded away from zero.
        let half_span = 0.5 * 1f64.tanh() * gap;
        let mid = co.lambda1 + 0.5 * gap;
        let l_wall = integrate(&|l: f64| 1.0 / slope(l), mid - half_span, mid + half_span, 64);
        // Wall energy: f_s -> 0 at the plateaus like their sqrt distance, smooth in theta.
        let energy = integrate(
            &|theta: f64| {
                let l = at(theta);
                let s = slope(l);
                density_for(&material, gamma, c, l, s).f_s * dl(theta)
            },
            0.0,
            std::f64::consts::PI,
            64,
        );
        // Profile table: z(theta) from the middle outwards, up to 1e-6 of the gap from each end
        // (z diverges logarithmically at the plateaus, and closer in the excess energy that sets
        // the slope drowns in the rounding of e).
        let theta_end = 2.0 * (1e-6f64).sqrt();
        let mut table = Vec::new();
        for (from, to) in [
            (0.5 * std::f64::consts::PI, theta_end),
            (0.5 * std::f64::consts::PI, std::f64::consts::PI - theta_end),
        ] {
            let steps = 400;
            let mut z = 0.0;
            let mut side = vec![(0.0, at(from))];
            for k in 0..steps {
                // Geometric spacing in theta towards the end, where z changes fastest.
                let t0 = from + (to - from) * (1.0 - (1.0 - k as f64 / steps as f64).powi(3));
                let t1 = from + (to - from) * (1.0 - (1.0 - (k + 1) as f64 / steps as f64).powi(3));
                let dz = integrate(&|theta: f64| dl(theta) / slope(at(theta)), t0, t1, 1);
                if !dz.is_finite() {
                    break;
                }
                z += dz;
                side.push((z, at(t1)));
            }
            if to < from {
                table.extend(side.into_iter().rev());
            } else {
                table.extend(side.into_iter().skip(1));
            }
        }
        Ok(Self { gamma, material, gradient, coexistence: co, l_wall, energy, table })
    }

    /// The wall's dividing surface, in `a` from its centre (the mid stretch): where a sharp step
    /// from `lambda1` to `lambda2` holds the same length of cylinder as the wall,
    /// `int (lambda - step) dz = 0` (a Gibbs dividing surface). The profile is asymmetric (it
    /// leaves the bead faster than it reaches the string), so the two differ by a fraction of
    /// `l_wall`, and it is the dividing surface, not the centre, that the lever rule places.
    pub fn dividing_surface(&self) -> f64 {
        let t = &self.table;
        let (first, last) = (t[0], t[t.len() - 1]);
        // The table's profile is piecewise linear: the trapezoid rule integrates it exactly.
        let area: f64 = t.windows(2).map(|w| 0.5 * (w[0].1 + w[1].1) * (w[1].0 - w[0].0)).sum();
        let (l1, l2) = (self.coexistence.lambda1, self.coexistence.lambda2);
        (l2 * last.0 - l1 * first.0 - area) / (l2 - l1)
    }

    /// The wall centre of the separated state with the bead at `Z = 0` and the string at
    /// `half`, of mean stretch `mean`: the lever rule puts the dividing surface
    /// ([`Self::dividing_surface`]) at `(lambda2 - mean) / (lambda2 - lambda1) half`, so that
    /// `stretch_at(z - centre)` has the mean `mean` with both phases at their binodals (while the
    /// wall lies inside `(0, half)`). On a long cylinder the wall's place is the problem's softest
    /// mode and Newton's basin in it shrinks like `1 / L`: at Gamma 10, stretch 2.67, L 400 a, a
    /// start with the centre at the lever rule (0.35 a off) does not converge, one with the
    /// dividing surface there does (docs/fem.md, "bench stiff").
    pub fn centre_for(&self, mean: f64, half: f64) -> f64 {
        let co = &self.coexistence;
        (co.lambda2 - mean) / (co.lambda2 - co.lambda1) * half - self.dividing_surface()
    }

    /// The stretch at `z` from the wall's centre (plateau values beyond the table).
    pub fn stretch_at(&self, z: f64) -> f64 {
        let t = &self.table;
        if z <= t[0].0 {
            return self.coexistence.lambda1;
        }
        if z >= t[t.len() - 1].0 {
            return self.coexistence.lambda2;
        }
        let k = t.partition_point(|&(zk, _)| zk <= z).min(t.len() - 1);
        let ((z0, l0), (z1, l1)) = (t[k - 1], t[k]);
        l0 + (l1 - l0) * (z - z0) / (z1 - z0)
    }
}

/// The slope `s > 0` at which `F(lambda, s) = f - s f_s` equals `level` (below `e(lambda)`):
/// `F` falls monotonically in `s` (`dF/ds = -s f_ss < 0`), so the root is bracketed by doubling.
fn wall_slope(material: &Material, gamma: f64, c: f64, l: f64, level: f64) -> f64 {
    let first_integral = |s: f64| {
        let d = density_for(material, gamma, c, l, s);
        (d.f - s * d.f_s, -s * d.f_ss)
    };
    let excess = (first_integral(0.0).0 - level).max(0.0);
    if excess == 0.0 {
        return 0.0;
    }
    let guess = (2.0 * excess / density_for(material, gamma, c, l, 0.0).f_ss).sqrt();
    let mut hi = guess.max(1e-300);
    while first_integral(hi).0 > level {
        hi *= 2.0;
    }
    super::roots::newton_bracketed(
        |s| {
            let (value, slope) = first_integral(s);
            (level - value, -slope)
        },
        0.0,
        hi,
        guess.min(0.5 * hi),
        1e-15,
        0.0,
    )
    .x
}
