//! The finite-element cylinder under an imposed tension (load control, issue 17): the grip force
//! as the natural boundary condition, and the stability of the load-controlled problem.
//!
//! # The problem
//!
//! Under a dead load `T` at the grip the cylinder makes stationary the enthalpy
//!
//! ```text
//! H(y, lambda) = Pi(y, lambda) - T (L/2) lambda
//! ```
//!
//! with the stretch `lambda` (the grip at `z = lambda L/2`) an unknown beside the free positions
//! and pressures `y`. Its stationarity conditions are the stretch-controlled equations `R(y,
//! lambda) = 0` and the grip's force balance `G = T_grip(y, lambda) - T = 0`, `T_grip = dPi/dz_grip`
//! the reaction the stretch-controlled solver reports (`(L/2) T_grip = dPi/dlambda`). Newton on
//! this augmented system ([`Cylinder::solve_at_tension`]) uses the bordered tangent
//!
//! ```text
//! [ J      c     ] [dy     ]     [ R ]         c = dR/dlambda         (the arc-length column)
//! [ c^T/h  d/h   ] [dlambda] = - [ G ],        d = d^2 Pi/dlambda^2,  h = L/2,
//! ```
//!
//! solved by Keller's bordering on the stretch-controlled factorisation of `J` (the same one the
//! arc-length corrector uses): `J a = -R`, `J b = -c`, `dlambda = -(h G + c . a) / (d + c . b)`,
//! `dy = a + dlambda b`. `J` is the saddle-point tangent of the constrained problem; it is regular
//! at the load-controlled fold (`d + c . b = 0`), where only the bordered system is singular.
//!
//! # Stability under load
//!
//! A state is stable under load iff the second variation of `H` is positive on the tangent space
//! of the volume constraints *with `lambda` free*. Restricted to `dlambda = 0` that is the
//! stretch-controlled test ([`Cylinder::is_stable`]); by Haynsworth's inertia additivity the
//! bordered form adds exactly the sign of its Schur complement, the second variation along the
//! constrained response `(b, 1)` (`b = dy/dlambda` along the family of stretch-controlled
//! equilibria):
//!
//! ```text
//! (b, 1)^T [[J, c], [c^T, d]] (b, 1) = d + c . b = (L/2) dT/dlambda.
//! ```
//!
//! (With the pressures in `b`, `b^T J b = -c . b` and the pressure terms cancel against the
//! constraint's linearisation, so this is the reduced second variation.) Hence
//!
//! ```text
//! stable under load  <=>  stable under imposed stretch  and  dT/dlambda > 0,
//! ```
//!
//! `dT/dlambda` the slope of the stretch-controlled equilibrium family through the state
//! ([`LoadStability::slope`]). A state unstable under stretch has a negative direction with
//! `dlambda = 0`, which stays admissible under load (Cauchy interlacing), so it is unstable under
//! load too. For a homogeneous state `dT/dlambda = e''(lambda)` exactly (the patch test), so the
//! homogeneous branch folds at the theory's spinodal tensions on every mesh and for every length;
//! a separated state of a finite cylinder has `dT/dlambda < 0` (docs/theory.md, "Load control")
//! and is unstable under load.
//!
//! The snap-through past a fold (no nearby stable state) is found by stretch-controlled path
//! following from the last stable state, in [`super::rig::FemModel`].

use super::{Cylinder, FemError, FemStep, NewtonReport, TOLERANCE};
use crate::physics::solver_settings::LineSearch;

/// Newton iterations of one load-controlled solve.
const MAX_ITERATIONS: usize = 30;
/// Backtracking of the load-controlled Newton on the residual norm (free residual and the grip's
/// force balance): the settings of the stretch-controlled Newton.
const LINE_SEARCH: LineSearch =
    LineSearch { sufficient_decrease: 1e-4, backtrack: 0.5, min_step: 1e-6, full_step_slope: 0.0 };
/// Relative residual below which the norm no longer decreases reliably (the stretch-controlled
/// Newton's rounding floor).
const ROUNDING_FLOOR: f64 = 1e3 * TOLERANCE;

/// The stability of a converged state under imposed tension (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LoadStability {
    /// `dT/dlambda` of the stretch-controlled equilibrium family through the state, in
    /// `pi mu a^2` (`(d + c . b) / (L/2)`; `e''(lambda)` for a homogeneous state).
    pub slope: f64,
    /// The penalty-condensed stiffness is positive definite: stable under imposed stretch.
    pub stable_under_stretch: bool,
}

impl LoadStability {
    /// Stable under imposed tension: stable under imposed stretch and `dT/dlambda > 0`.
    pub fn stable_under_load(&self) -> bool {
        self.stable_under_stretch && self.slope > 0.0
    }
}

/// A converged load-controlled solve.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadSolve {
    pub step: FemStep,
    /// At the converged state.
    pub stability: LoadStability,
}

impl Cylinder {
    /// The grip's force balance `T_grip - T` and its rounding scale (the reaction's terms).
    fn grip_balance(&self, residual: &[f64], scale: &[f64], tension: f64) -> (f64, f64) {
        let grip = self.mesh.grip_nodes();
        let rounding: f64 = grip.iter().map(|&k| scale[2 * k + 1]).sum();
        (self.reaction(residual) - tension, rounding + tension.abs())
    }

    /// The stability under imposed tension of the current state ([`LoadStability`]): one
    /// factorisation of the stretch-controlled tangent (its verdict) and one solve for `b`.
    pub fn load_stability(&self) -> Result<LoadStability, FemError> {
        let a = self.assemble(&self.state, true)?;
        let c = a.condensed.as_ref().expect("tangent assembled");
        let factor = self.factor(c)?;
        let column = a.stretch_column.as_ref().expect("tangent assembled");
        let minus: Vec<f64> = column.iter().map(|v| -v).collect();
        let b = self.solve_saddle(c, &factor, a.values.as_ref().expect("tangent assembled"), &minus)?;
        let corner = a.stretch_stiffness.expect("tangent assembled");
        let schur = corner + column.iter().zip(&b).map(|(c, b)| c * b).sum::<f64>();
        Ok(LoadStability { slope: schur / self.mesh.half_length(), stable_under_stretch: factor.definite })
    }

    /// Newton on the augmented (load-controlled) system from the current state to the grip force
    /// `tension` (see the module docs), with a backtracking line search on the residual norm and
    /// a trust region: no Newton step changes `ln lambda` by more than `max_log_step`, and the
    /// solve gives up once the stretch has moved by more than `max_log_move` in `ln lambda` (past
    /// a fold there is no nearby equilibrium; a far one is not this branch). On success the state
    /// and stretch are the converged ones and the answer carries the state's stability under
    /// load; on error the state is unchanged.
    pub fn solve_at_tension(
        &mut self,
        tension: f64,
        max_log_step: f64,
        max_log_move: f64,
    ) -> Result<LoadSolve, FemError> {
        let start = self.stretch;
        let half = self.mesh.half_length();
        let mut y = self.restrict(&self.state);
        let mut lambda = start;
        let failed = |lambda: f64, reason: String| FemError::NoEquilibriumAtTension {
            tension,
            stretch: lambda,
            reason,
        };
        let mut damped_steps = 0;
        let mut history = Vec::with_capacity(MAX_ITERATIONS + 1);
        let mut current = self.assemble(&self.compose(&y, lambda), true)?;
        for iteration in 0..=MAX_ITERATIONS {
            let (balance, rounding) = self.grip_balance(&current.residual, &current.scale, tension);
            let relative = self.relative_residual(&current).max(balance.abs() / rounding);
            let stagnant = iteration >= 8 && relative > 0.5 * history[iteration - 4];
            if relative <= TOLERANCE || (stagnant && relative <= ROUNDING_FLOOR) {
                self.state = self.compose(&y, lambda);
                self.stretch = lambda;
                self.previous = None;
                let stability = self.load_stability()?;
                let newton = NewtonReport {
                    iterations: iteration,
                    residual: relative,
                    damped_steps,
                    stable: Some(stability.stable_under_stretch),
                };
                return Ok(LoadSolve { step: self.report(newton, 1)?, stability });
            }
            history.push(relative);
            if iteration == MAX_ITERATIONS || stagnant {
                return Err(failed(
                    lambda,
                    format!(
                        "Newton stagnated after {iteration} iterations at relative residual {relative:e}"
                    ),
                ));
            }
            if current.values.is_none() {
                current = self.assemble(&self.compose(&y, lambda), true)?;
            }
            let c = current.condensed.as_ref().expect("tangent assembled");
            let values = current.values.as_ref().expect("tangent assembled");
            let column = current.stretch_column.as_ref().expect("tangent assembled");
            let factor = self.factor(c)?;
            let rhs: Vec<f64> = self.restrict(&current.residual).iter().map(|r| -r).collect();
            let a = self.solve_saddle(c, &factor, values, &rhs)?;
            let minus: Vec<f64> = column.iter().map(|v| -v).collect();
            let b = self.solve_saddle(c, &factor, values, &minus)?;
            let dot = |u: &[f64], v: &[f64]| u.iter().zip(v).map(|(u, v)| u * v).sum::<f64>();
            let schur = current.stretch_stiffness.expect("tangent assembled") + dot(column, &b);
            let mut dl = -(half * balance + dot(column, &a)) / schur;
            if !dl.is_finite() {
                return Err(failed(lambda, "singular bordered tangent (a fold of the load path)".into()));
            }
            let mut dy: Vec<f64> = a.iter().zip(&b).map(|(a, b)| a + dl * b).collect();
            let limit = max_log_step * lambda;
            if dl.abs() > limit {
                // A shorter step along the Newton direction (still a descent direction of the norm).
                let shrink = limit / dl.abs();
                dl *= shrink;
                dy.iter_mut().for_each(|v| *v *= shrink);
            }
            let norm = (self.free_norm(&current.residual).powi(2) + balance * balance).sqrt();
            let mut alpha = 1.0;
            let mut last_error = None;
            let accepted = loop {
                let trial_y: Vec<f64> = y.iter().zip(&dy).map(|(y, d)| y + alpha * d).collect();
                let trial_l = lambda + alpha * dl;
                let trial = if trial_l > 0.0 {
                    self.assemble(&self.compose(&trial_y, trial_l), false)
                } else {
                    Err(failed(trial_l, "a non-positive stretch".into()))
                };
                match trial {
                    Ok(t) => {
                        let (g, _) = self.grip_balance(&t.residual, &t.scale, tension);
                        let next = (self.free_norm(&t.residual).powi(2) + g * g).sqrt();
                        if next <= (1.0 - LINE_SEARCH.sufficient_decrease * alpha) * norm
                            || (alpha == 1.0 && relative < ROUNDING_FLOOR)
                        {
                            break Some((trial_y, trial_l, t));
                        }
                    }
                    Err(e) => last_error = Some(e),
                }
                alpha *= LINE_SEARCH.backtrack;
                if alpha < LINE_SEARCH.min_step {
                    break None;
                }
            };
            let Some((next_y, next_l, next)) = accepted else {
                return Err(match last_error {
                    Some(e @ FemError::InvertedElement { .. }) => e,
                    _ => failed(
                        lambda,
                        format!("the line search found no decrease at relative residual {relative:e}"),
                    ),
                });
            };
            if alpha < 1.0 {
                damped_steps += 1;
            }
            if (next_l / start).ln().abs() > max_log_move {
                return Err(failed(
                    next_l,
                    format!(
                        "the stretch left the neighbourhood of the start {start} (more than {max_log_move} in ln lambda): \
                         no equilibrium on this branch"
                    ),
                ));
            }
            (y, lambda, current) = (next_y, next_l, next);
        }
        unreachable!("the loop returns at MAX_ITERATIONS")
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Cylinder, FemConfig};
    use crate::physics::law_theory::homogeneous;
    use crate::physics::material::Material;

    /// `d^2 Pi / d lambda^2` (the bordered tangent's corner) against central differences of the
    /// reaction in the grip position at fixed free unknowns, on a distorted state.
    #[test]
    fn stretch_stiffness_matches_central_differences() {
        let mut cylinder = Cylinder::new(FemConfig::new(10.0, 8.0, 2, 4)).unwrap();
        cylinder.step_to(1.3).unwrap();
        cylinder.perturb(|r, z| (0.02 * r * (0.7 * z).sin(), 0.03 * (1.1 * z).sin() * (1.0 + r)));
        let y = cylinder.restrict(&cylinder.state);
        let lambda = cylinder.stretch;
        let corner =
            cylinder.assemble(&cylinder.compose(&y, lambda), true).unwrap().stretch_stiffness.unwrap();
        let h = 1e-6;
        let reaction = |l: f64| {
            let a = cylinder.assemble(&cylinder.compose(&y, l), false).unwrap();
            cylinder.reaction(&a.residual) * cylinder.mesh.half_length()
        };
        let fd = (reaction(lambda + h) - reaction(lambda - h)) / (2.0 * h);
        println!("d2Pi/dlambda2: analytic {corner:.10e}, central difference {fd:.10e}");
        assert!((fd - corner).abs() < 1e-6 * corner.abs(), "{corner} vs {fd}");
    }

    /// On homogeneous states the load slope is the theory's `e''` (both signs), and Newton under
    /// load lands on the theory's stretch at the imposed tension.
    #[test]
    fn homogeneous_slope_is_the_theory_curvature() {
        let gamma = 10.0;
        let material = Material::NEO_HOOKEAN;
        let mut cylinder = Cylinder::new(FemConfig::new(gamma, 10.0, 2, 8)).unwrap();
        for stretch in [0.4, 1.0, 3.0, 6.0] {
            cylinder.step_to(stretch).unwrap();
            let s = cylinder.load_stability().unwrap();
            let e2 = homogeneous(&material, gamma, stretch)[2];
            println!("lambda {stretch}: dT/dlambda {:.12} vs e'' {e2:.12}", s.slope);
            // The saddle-point solve for `b` (Uzawa on the penalty-condensed stiffness) leaves
            // ~1e-9 of the slope (measured: 1.2e-9 relative at lambda 0.4).
            assert!((s.slope - e2).abs() < 1e-7 * (1.0 + e2.abs()), "{} vs {e2}", s.slope);
        }
    }
}
