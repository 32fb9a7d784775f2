//! The a posteriori estimate of an answer's discretisation error.
//!
//! # The estimator
//!
//! The error of a converged state on mesh `h` in a quantity `Q` (tension, amplitude) is
//! `Q_h - Q`, `Q` the exact solution of the same continuum problem (same Gamma, `L`, grips).
//! It is estimated by solving the problem once more on two nested refinements of the same
//! mesh, one with every element halved along `R` and one with every element halved along `Z`,
//! each started from the exact transfer of the coarse state ([`super::transfer`]: the coarse
//! spaces are subspaces of the refined ones) and solved by Newton at the same stretch:
//!
//! ```text
//! eta_Q = |Q_{h, R/2} - Q_h| + |Q_{h, Z/2} - Q_h|.
//! ```
//!
//! If the error behaves as `C_R h_R^p + C_Z h_Z^q`, each difference is its direction's share of
//! the error times `1 - 2^-p` (resp. `q`), so for the high observed orders of this element in
//! `T` and `A` (docs/fem.md) `eta` is close to the true error, and never below about `3/4` of it
//! for orders of at least 2 (the two shares can only cancel in the true error, which makes `eta`
//! larger, not smaller). The split tells the adaptive mesh which direction to refine. Its
//! effectivity (estimate over the error against a much finer solution) is measured in
//! tests/fem.rs and docs/fem.md.
//!
//! Why not a residual or hierarchical indicator: both need constants (or a saturation
//! assumption) that differ between the bulk and the surface term and across Gamma; the two
//! extra solves answer the question the user asks — what a finer mesh would change — and they
//! start from the answer itself, so Newton needs two or three iterations.

use serde::Serialize;

use super::{Cylinder, FemError, FemStep, NewtonReport};

/// Relative residual left by the refined solve's Newton step and chord steps above which the
/// step is taken to have started outside the quadratic basin and the refined solve goes on, for
/// estimates at [`CALIBRATED_ACCURACY`] and coarser. Measured after one Newton step (Gamma 10,
/// L 40 a, accuracy 1e-3): 5e-8 .. 7e-7 where the estimate's effectivity is 0.8-1.6; 1e-5 at
/// stretch 3.5 next to the fold of the separated branch, where one step overestimated the error
/// 17-fold. What the refined solve leaves is part of the estimate: on stiff cylinders this
/// threshold alone left overestimates of 10-35 at accuracies 1e-2 and 1e-3 (Gamma 50: a T
/// estimate of 1.3e-4 against a true 1.1e-5); the chord steps ([`CHORD_RESIDUAL`]) remove
/// them for about 1% of the cycle, where `1e-7` here cost Gamma 100's cycle 44.5 -> 65.6 s.
pub const ONE_STEP_RESIDUAL: f64 = 1e-6;

/// The accuracy down to which [`ONE_STEP_RESIDUAL`] holds; a finer accuracy asks for an estimate
/// that small, and the threshold scales with it (`bench accuracy`, Gamma 10, L 40 a: at 1e-5 the
/// unscaled threshold gave effectivity 0.39 and 0.46 at stretch 3.6 and 3.4, the separated branch
/// approaching its fold, T 6.7e-6 and 4.0e-6 off against estimates of 2.6e-6 and 1.8e-6; with the
/// stabilised string elements the same happened at 1e-4, so the scaling starts at 1e-3).
pub const CALIBRATED_ACCURACY: f64 = 1e-3;

/// Relative residual the refined solve's chord steps aim for after its Newton step (at
/// [`CALIBRATED_ACCURACY`] and coarser; it scales like [`ONE_STEP_RESIDUAL`]). `bench accuracy`
/// at accuracies 1e-2 and 1e-3: effectivities 0.61-2.95 at Gamma 20 with them, up to 23.5
/// without.
pub const CHORD_RESIDUAL: f64 = 1e-8;

/// Chord steps of a refined solve after its Newton step ([`Cylinder::newton_step_and_chords`]).
const CHORD_STEPS: usize = 3;

/// Further full Newton steps of a refined solve whose first step left a residual above
/// [`ONE_STEP_RESIDUAL`], before it is converged with the line search (a converged solve from
/// there takes two iterations and a residual evaluation more than one step).
const EXTRA_STEPS: usize = 2;

/// A state within this [`Cylinder::homogeneity_defect`] of the homogeneous stretch is taken as
/// homogeneous: its estimate is exactly zero (the patch test: the refined meshes carry the same
/// state as their exact solution), without the two refined solves. Converged homogeneous states
/// sit at `1e-16 .. 1e-14`.
pub const HOMOGENEOUS_DEFECT: f64 = 1e-12;

/// One direction's share of an estimate: the refined minus the coarse value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Share {
    /// In `pi mu a^2`.
    pub tension: f64,
    /// Of the surface radius spread (max minus min), in `a`.
    pub amplitude: f64,
    /// Stability verdict of the refined state (`None` when Newton did not need to iterate).
    pub stable: Option<bool>,
    pub newton_iterations: usize,
}

/// The estimated absolute errors of a state and their radial and axial shares.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FemEstimate {
    /// `|dT_R| + |dT_Z|`, in `pi mu a^2`.
    pub tension: f64,
    /// `|dA_R| + |dA_Z|`, in `a`.
    pub amplitude: f64,
    pub radial: Share,
    pub axial: Share,
}

/// The refined cylinders of the last estimate, kept so that the next estimate on a mesh with
/// the same element counts reuses their symbolic factorisations.
#[derive(Clone)]
pub struct Estimator {
    radial: Option<Cylinder>,
    axial: Option<Cylinder>,
    /// The refined solves go on past their first Newton step above this residual.
    one_step_residual: f64,
    /// Their chord steps aim for this one.
    chord_residual: f64,
}

impl Default for Estimator {
    fn default() -> Self {
        Self {
            radial: None,
            axial: None,
            one_step_residual: ONE_STEP_RESIDUAL,
            chord_residual: CHORD_RESIDUAL,
        }
    }
}

/// Surface radius spread (max minus min) of a cylinder's current state, in `a`.
pub fn radius_spread(cylinder: &Cylinder) -> f64 {
    let (lo, hi) = cylinder
        .surface()
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| (lo.min(s.1), hi.max(s.1)));
    hi - lo
}

impl Estimator {
    /// An estimator for answers asked to meet `accuracy` (relative): below
    /// [`CALIBRATED_ACCURACY`] its refined solves go on until the residual is that much smaller.
    pub fn for_accuracy(accuracy: f64) -> Self {
        let scale = (accuracy / CALIBRATED_ACCURACY).min(1.0);
        Self {
            one_step_residual: ONE_STEP_RESIDUAL * scale,
            chord_residual: CHORD_RESIDUAL * scale,
            ..Self::default()
        }
    }

    /// Estimates the error of `coarse`'s current (converged) state.
    pub fn estimate(&mut self, coarse: &Cylinder) -> Result<FemEstimate, FemError> {
        if coarse.homogeneity_defect() <= HOMOGENEOUS_DEFECT {
            let exact = Share { tension: 0.0, amplitude: 0.0, stable: None, newton_iterations: 0 };
            return Ok(FemEstimate { tension: 0.0, amplitude: 0.0, radial: exact, axial: exact });
        }
        let tension = coarse.tension()?;
        let spread = radius_spread(coarse);
        let (threshold, chord_residual) = (self.one_step_residual, self.chord_residual);
        let share = |slot: &mut Option<Cylinder>, radial: bool| -> Result<Share, FemError> {
            let mut fine = coarse.refined(radial, !radial, slot.as_ref())?;
            // One Newton step from the exact transfer: the remaining error of the refined
            // solution is of the order of the square of the estimate itself. On stiff cylinders
            // that is still a large share of a small estimate (at Gamma 50 a residual of 1e-6
            // leaves 1e-4 in T, ten times the true error), which chord steps on the same
            // factorisation remove.
            let mut step = fine.newton_step_and_chords(chord_residual, CHORD_STEPS)?;
            // Far from the quadratic basin (next to a fold, where the refined tangent is nearly
            // singular) one step overshoots: there the refined solve takes further full steps
            // while they reduce the residual (one is almost always enough: 1e-5 -> 1e-10), and
            // is converged with the line search if they do not get below the threshold.
            for _ in 0..EXTRA_STEPS {
                if step.newton.residual <= threshold {
                    break;
                }
                let kept = (fine.state.clone(), step.clone());
                match fine.newton_step() {
                    Ok(next) if next.newton.residual < step.newton.residual => {
                        step = FemStep {
                            newton: NewtonReport { iterations: step.newton.iterations + 1, ..next.newton },
                            ..next
                        };
                    }
                    _ => {
                        (fine.state, step) = kept;
                        break;
                    }
                }
            }
            if step.newton.residual > threshold
                && let Ok(converged) = fine.relax()
            {
                step = FemStep {
                    newton: NewtonReport { iterations: converged.newton.iterations + 1, ..converged.newton },
                    ..converged
                };
            }
            let result = Share {
                tension: step.tension - tension,
                amplitude: (step.radius_max - step.radius_min) - spread,
                stable: step.newton.stable,
                newton_iterations: step.newton.iterations,
            };
            *slot = Some(fine);
            Ok(result)
        };
        let radial = share(&mut self.radial, true)?;
        let axial = share(&mut self.axial, false)?;
        Ok(FemEstimate {
            tension: radial.tension.abs() + axial.tension.abs(),
            amplitude: radial.amplitude.abs() + axial.amplitude.abs(),
            radial,
            axial,
        })
    }
}
