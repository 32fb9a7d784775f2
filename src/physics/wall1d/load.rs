//! The 1-D wall model under an imposed tension (issue 17): the grip force as the natural boundary
//! condition.
//!
//! With the tension `T` imposed instead of the mean stretch, the half-cylinder minimises the
//! enthalpy `H(lambda) = E(lambda) - T b^T lambda` (`b^T lambda = int lambda dz` is the grip's
//! position, so `T b^T lambda` is the work of the dead load) with no constraint: the stationarity
//! condition `g = T b` is the discrete tension balance, and a state is **stable under load** iff the
//! Hessian `K` itself is positive definite, read off the banded `LDL^T` (no negative pivot). That is
//! stricter than stability under imposed stretch (`K` positive on `b^T dlambda = 0`): by
//! Haynsworth's formula the two differ exactly by the sign of `b^T K^-1 b`, the slope
//! `d<lambda>/dT` of the family of constrained equilibria. A homogeneous state is stable under load
//! iff `e'' > 0` (the uniform mode is now admissible), so the fold of the homogeneous branch is at
//! the spinodal tension for every length; a phase-separated state on a finite cylinder has
//! `dT/d<lambda> < 0` and is unstable (docs/theory.md, "Load control").
//!
//! [`Discretisation::minimise_at_tension`] is Newton on `K dlambda = T b - g`, with a
//! Levenberg shift `K + mu diag(b)` grown until the factorisation has no negative pivot (so every
//! step is a descent step of `H`), a backtracking line search on `H`, and at a converged saddle a
//! descent along the direction of most negative curvature. A fold in `T` is found by the same
//! solve: past it the previous state is no longer near a minimum, and the descent carries the
//! iterate (across the unstable region, the snap-through) to the next stable state, which is
//! accepted only with a positive-definite `K`.

use super::WallError;
use super::banded::{banded_ldlt, banded_ldlt_solve};
use super::discretisation::{Assembled, Discretisation};
use super::newton::{NewtonReport, NewtonSettings};
use crate::physics::model::{ModelError, StepAnswer};
use crate::physics::solver_settings::ShiftSchedule;

/// The largest Newton step under load, in `lambda2 - lambda1` (max norm): a trust region that keeps
/// the descent from hopping over the enthalpy barrier between a metastable branch and the other
/// well (near a fold the uniform-mode Newton step `dT / e''` is long, and a plain Armijo search
/// accepts any landing with a lower `H`, also one beyond the barrier). A safeguard: the measured
/// jumps were the same without it to the test's bisection (3e-8 on loading at Gamma = 8, L = 40 a).
/// Past a fold the snap-through takes about `(lambda_target - lambda_s) / (0.01 gap)` steps (156
/// at Gamma = 8).
pub const LOAD_STEP_LIMIT: f64 = 0.01;

impl Discretisation {
    /// `H = E - T b^T lambda`; `None` if a stretch is not positive.
    pub(super) fn enthalpy(&self, lambda: &[f64], tension: f64) -> Option<f64> {
        let work: f64 = self.b.iter().zip(lambda).map(|(b, l)| b * l).sum();
        self.energy(lambda).map(|e| e - tension * work)
    }

    /// The banded `K + shift diag(b)` and its `LDL^T`: the number of negative pivots and the
    /// factors (`None` on a zero pivot). Also the constrained solver's inertia test.
    pub(super) fn factor_shifted(&self, hessian: &[f64], shift: f64) -> Option<(usize, Vec<Vec<f64>>)> {
        let n = self.dofs();
        let p = self.degree();
        let m = p + 1;
        let mut band = vec![vec![0.0; m]; n];
        for e in 0..self.elements {
            for i in 0..m {
                for j in 0..=i {
                    band[e * p + i][i - j] += hessian[e * m * m + i * m + j];
                }
            }
        }
        for (row, b) in band.iter_mut().zip(&self.b) {
            row[0] += shift * b;
        }
        banded_ldlt(band, p)
    }

    /// Stable under load: `K` positive definite.
    pub(super) fn is_unconstrained_minimum(&self, hessian: &[f64]) -> bool {
        matches!(self.factor_shifted(hessian, 0.0), Some((0, _)))
    }

    /// The smallest shift of the schedule (0 first) that makes `K + shift diag(b)` positive
    /// definite, with its factors.
    fn positive_shift(&self, settings: &NewtonSettings, a: &Assembled) -> Option<(f64, Vec<Vec<f64>>)> {
        if let Some((0, ldl)) = self.factor_shifted(&a.hessian, 0.0) {
            return Some((0.0, ldl));
        }
        let b_max = self.b.iter().copied().fold(0.0, f64::max);
        let curvature = (a.hessian.iter().map(|v| v.abs()).fold(0.0, f64::max) / b_max).max(1.0);
        let ShiftSchedule { start, growth, limit } = settings.descent_shift;
        let mut shift = start * curvature;
        while shift <= limit * curvature {
            if let Some((0, ldl)) = self.factor_shifted(&a.hessian, shift) {
                return Some((shift, ldl));
            }
            shift *= growth;
        }
        None
    }

    /// Minimises `H = E - T b^T lambda` from `lambda` (see the module documentation). Returns the
    /// state and Newton's record; `minimum` says whether `K` is positive definite there.
    pub(super) fn minimise_at_tension(
        &self,
        settings: &NewtonSettings,
        mut lambda: Vec<f64>,
        tension: f64,
        max_step: f64,
    ) -> Result<(Vec<f64>, NewtonReport), WallError> {
        let p = self.degree();
        let search = settings.line_search;
        let mut shifted_steps = 0;
        let mut escapes = 0;
        let mut previous_residual = f64::INFINITY;
        let mut residual = f64::INFINITY;
        for iteration in 0..settings.max_iterations {
            let a = self.assemble(&lambda);
            let h = a.energy - tension * self.b.iter().zip(&lambda).map(|(b, l)| b * l).sum::<f64>();
            let residual_vector: Vec<f64> =
                a.gradient.iter().zip(&self.b).map(|(g, b)| g - tension * b).collect();
            let scale = a
                .gradient_scale
                .iter()
                .zip(&self.b)
                .map(|(s, b)| s + (tension * b).abs())
                .fold(0.0, f64::max);
            residual = residual_vector.iter().map(|r| r.abs()).fold(0.0, f64::max) / scale;
            let (shift, ldl) = self.positive_shift(settings, &a).ok_or(WallError::Stagnated {
                iterations: iteration,
                residual,
                tolerance: settings.tolerance,
            })?;
            if shift > 0.0 {
                shifted_steps += 1;
            }
            let neg: Vec<f64> = residual_vector.iter().map(|r| -r).collect();
            let mut step = banded_ldlt_solve(&ldl, p, &neg);
            let step_size = step.iter().map(|s| s.abs()).fold(0.0, f64::max);
            if step_size > max_step {
                // The trust region (a shorter step along a descent direction is one too).
                let scale = max_step / step_size;
                step.iter_mut().for_each(|s| *s *= scale);
            }
            let size = lambda.iter().map(|l| l.abs()).fold(0.0, f64::max);
            let small_step = step_size <= settings.step_tolerance * size;
            let at_noise_floor = residual <= settings.noise_floor
                && residual >= settings.stall * previous_residual
                && small_step;
            previous_residual = residual;
            if (residual <= settings.tolerance || at_noise_floor) && small_step {
                let minimum = shift == 0.0 && self.is_unconstrained_minimum(&a.hessian);
                if !minimum && escapes < settings.saddle_escapes {
                    if let Some(lowered) = self.descend_at_tension(settings, &a, &lambda, tension) {
                        escapes += 1;
                        lambda = lowered;
                        previous_residual = f64::INFINITY;
                        continue;
                    }
                }
                for (l, s) in lambda.iter_mut().zip(&step) {
                    *l += s;
                }
                let report = NewtonReport { iterations: iteration + 1, residual, shifted_steps, minimum };
                return Ok((lambda, report));
            }
            // Backtracking on H along the (descent, K + shift positive) direction.
            let slope: f64 = residual_vector.iter().zip(&step).map(|(r, s)| r * s).sum();
            lambda = search.backtrack(|x| self.enthalpy(x, tension), &lambda, &step, h, slope).ok_or(
                WallError::Stagnated { iterations: iteration, residual, tolerance: settings.tolerance },
            )?;
        }
        Err(WallError::Stagnated {
            iterations: settings.max_iterations,
            residual,
            tolerance: settings.tolerance,
        })
    }

    /// At a saddle of `H`: the direction of most negative curvature by inverse iteration with the
    /// positive `K + shift diag(b)`, then a backtracking search along it for a lower `H`.
    fn descend_at_tension(
        &self,
        settings: &NewtonSettings,
        a: &Assembled,
        lambda: &[f64],
        tension: f64,
    ) -> Option<Vec<f64>> {
        let search = settings.negative_curvature;
        let p = self.degree();
        let (_, ldl) = self.positive_shift(settings, a)?;
        let n = self.dofs();
        let mut v: Vec<f64> = (0..n).map(|i| ((i as f64 + 0.5) * 2.399_963).sin()).collect();
        for _ in 0..search.inverse_iterations {
            let rhs: Vec<f64> = v.iter().zip(&self.b).map(|(v, b)| v * b).collect();
            let next = banded_ldlt_solve(&ldl, p, &rhs);
            let norm = next.iter().map(|x| x.abs()).fold(0.0, f64::max);
            if !(norm.is_finite() && norm > 0.0) {
                return None;
            }
            v = next.iter().map(|x| x / norm).collect();
        }
        let kv = self.hessian_times(&a.hessian, &v);
        if v.iter().zip(&kv).map(|(v, k)| v * k).sum::<f64>() >= 0.0 {
            return None;
        }
        let h = self.enthalpy(lambda, tension)?;
        let slope: f64 =
            a.gradient.iter().zip(&self.b).zip(&v).map(|((g, b), v)| (g - tension * b) * v).sum();
        let sign = if slope > 0.0 { -1.0 } else { 1.0 };
        let range = lambda.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - lambda.iter().copied().fold(f64::INFINITY, f64::min);
        let mean = lambda.iter().sum::<f64>() / n as f64;
        let mut alpha = search.first_move * range.max(search.first_move_of_mean * mean);
        for _ in 0..search.halvings {
            let trial: Vec<f64> = lambda.iter().zip(&v).map(|(l, v)| l + sign * alpha * v).collect();
            if let Some(e) = self.enthalpy(&trial, tension)
                && e < h - search.decrease * h.abs()
            {
                return Some(trial);
            }
            alpha *= 0.5;
        }
        None
    }
}

impl super::Wall1dModel {
    /// One quasi-static step of the rig's cylinder to the imposed tension `tension`, from its
    /// current state plus the model's imperfection (see [`super::Wall1dModel`]). The answer is a
    /// state stable under load (`K` positive definite), or an error that keeps the state: past a
    /// fold the descent carries the cylinder to the next stable branch (the snap-through).
    pub(super) fn step_at_tension(&mut self, tension: f64) -> Result<StepAnswer, ModelError> {
        let tension = self.theory.check_tension(tension)?;
        let gap = self.coexistence.lambda2 - self.coexistence.lambda1;
        let half_length = self.disc.half_length;
        let start: Vec<f64> = self
            .disc
            .z
            .iter()
            .zip(&self.lambda)
            .map(|(&z, &l)| l + self.imperfection * gap * (std::f64::consts::PI * z / half_length).cos())
            .collect();
        let failed = |reason: String| ModelError::TensionSolveFailed { model: "wall1d", tension, reason };
        let (lambda, newton) = self
            .disc
            .minimise_at_tension(&NewtonSettings::DEFAULT, start, tension, LOAD_STEP_LIMIT * gap)
            .map_err(|e| failed(e.to_string()))?;
        if !newton.minimum {
            return Err(failed(
                "the equilibrium found is not stable under load (K not positive definite)".into(),
            ));
        }
        let stretch = self.disc.b.iter().zip(&lambda).map(|(b, l)| b * l).sum::<f64>() / half_length;
        Ok(self.accept(lambda, stretch, tension, &newton))
    }
}
