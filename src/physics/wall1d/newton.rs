//! Newton on the bordered (KKT) system of the constrained minimisation
//! `min E(lambda)` on `b^T lambda = target`:
//! `[K b; b^T 0] [dlambda; -T] = [-g; -c]`, with faer's sparse LU of the banded `K` (symbolic
//! factorisation once per mesh) and the border by its Schur complement. The bordered matrix stays
//! well conditioned when `K` is singular along the wall-translation mode (the constraint pins the
//! wall), which a Schur complement on `K` alone would not be, so two rounds of iterative
//! refinement on the whole bordered system recover the accuracy.
//!
//! Iterates stay feasible (the constraint is linear), so a backtracking line search on `E` makes
//! every step a descent step; where the Newton direction is not one (`K` not positive on the
//! constraint's tangent space, e.g. near a saddle) the diagonal is shifted until it is, and the
//! direction of most negative curvature is tried first. A converged state is checked to be a
//! constrained *minimum* by the KKT inertia (Haynsworth): exactly one negative eigenvalue iff `K`
//! is positive definite on `b^T dlambda = 0`, read off the banded `LDL^T` of [`super::banded`] and
//! the sign of `b^T K^-1 b`. Every tolerance, limit and step rule is a field of
//! [`NewtonSettings`].

use faer::sparse::SparseColMat;
use faer::sparse::linalg::solvers::Lu;
use faer::{Mat, linalg::solvers::SolveCore};
use serde::Serialize;

use super::WallError;
use super::banded::banded_ldlt_quadratic_inverse;
use super::discretisation::{Assembled, Discretisation};
pub use crate::physics::solver_settings::{LineSearch, ShiftSchedule};

/// The escape from a saddle along the direction of most negative curvature.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NegativeCurvatureSearch {
    /// Inverse iterations with the shifted `K` that find the direction.
    pub inverse_iterations: usize,
    /// The first move: this fraction of the stretch range, or of `first_move_of_mean` times the
    /// mean stretch when that is larger (a flat start) ...
    pub first_move: f64,
    pub first_move_of_mean: f64,
    /// ... halved until `E` drops, at most this many times.
    pub halvings: usize,
    /// A move is taken when it lowers `E` by more than this fraction of `|E|`.
    pub decrease: f64,
}

/// Every constant of the Newton solver, with the defaults the measured results were made with
/// ([`NewtonSettings::DEFAULT`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NewtonSettings {
    /// Iterations before a solve is reported as stagnated. Far from the critical point
    /// (Gamma ~ 100) the last stage crawls along a very soft mode of the bordered system (the
    /// bead's decay length is ~56 a) and needs ~190 iterations.
    pub max_iterations: usize,
    /// Converged when `max |g - T b|`, relative to the magnitude of the terms that make up the
    /// gradient (its rounding scale), is at most this ...
    pub tolerance: f64,
    /// ... and the step is at most this fraction of the largest stretch.
    pub step_tolerance: f64,
    /// Or (stiff cases, where the rounding of `g` exceeds the tolerance) when the residual is at
    /// most `noise_floor` and stopped falling (above `stall` times the previous one), with the same
    /// negligible step: the noise floor.
    pub noise_floor: f64,
    pub stall: f64,
    /// Or when the residual stopped falling and the Newton step is at most this fraction of the
    /// largest stretch: a correction in the last bits of `lambda`, so nothing is left to gain.
    /// The floor of a stiff gradient term: at Gamma = 50 on a homogeneous state at
    /// `lambda_min`, `f_ss ~ 3e6` turns the rounding of `lambda'` into a residual of 6e-8 that
    /// the term magnitudes do not show (`|f_s| ~ 0`), with steps of 1e-14 of the stretch
    /// (issue 13).
    pub rounding_step: f64,
    /// Below this residual an ascent slope is rounding noise and the Newton step is kept unshifted.
    pub slope_noise_residual: f64,
    /// Rounds of iterative refinement of each bordered solve.
    pub refinement_rounds: usize,
    /// Escapes from a converged saddle before it is reported as not a minimum.
    pub saddle_escapes: usize,
    /// Where `K` is not positive on the tangent space (a saddle, or a Newton step that is not a
    /// descent step): the bracket search for the smallest shift `sigma*` that makes
    /// `K + sigma diag(b)` positive there, read off the KKT inertia. It must start far below the
    /// negative curvature it is to find, which does not scale with the largest curvature: at
    /// Gamma = 20 that scale is 4e8 (the stiff bead's gradient term on a fine mesh) and the
    /// negative curvature of a growing string 0.07 (issue 13).
    pub inertia_shift: ShiftSchedule,
    /// ... then this many geometric bisections of the bracket's last factor ...
    pub shift_bisections: usize,
    /// ... and the shift used is this multiple of the bracket's upper end: positive on the tangent
    /// space with a margin, yet close enough to `sigma*` that inverse iteration with it converges
    /// to the negative-curvature direction (by `(sigma - sigma*) / (sigma + mu_2)` per iteration).
    pub shift_margin: f64,
    /// The fallback (Levenberg-Marquardt on the constraint manifold) where `K` is positive on the
    /// tangent space and the Newton step is still not a descent step (rounding).
    pub descent_shift: ShiftSchedule,
    pub line_search: LineSearch,
    pub negative_curvature: NegativeCurvatureSearch,
}

impl NewtonSettings {
    pub const DEFAULT: Self = Self {
        max_iterations: 1000,
        tolerance: 1e-12,
        step_tolerance: 1e-9,
        noise_floor: 1e-8,
        stall: 0.5,
        rounding_step: 1e-13,
        slope_noise_residual: 1e-8,
        refinement_rounds: 2,
        saddle_escapes: 4,
        inertia_shift: ShiftSchedule { start: 1e-16, growth: 4.0, limit: 1e8 },
        shift_bisections: 4,
        shift_margin: 2.0,
        descent_shift: ShiftSchedule { start: 1e-6, growth: 10.0, limit: 1e12 },
        line_search: LineSearch {
            sufficient_decrease: 1e-4,
            backtrack: 0.5,
            min_step: 1e-12,
            full_step_slope: 1e-11,
        },
        negative_curvature: NegativeCurvatureSearch {
            inverse_iterations: 12,
            first_move: 0.1,
            first_move_of_mean: 0.1,
            halvings: 40,
            decrease: 1e-12,
        },
    };
}

impl Default for NewtonSettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Newton's record for one candidate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NewtonReport {
    pub iterations: usize,
    /// Final `max |g - T b|` relative to the largest gradient entry's term magnitudes.
    pub residual: f64,
    /// Diagonal shifts that were needed to get descent directions.
    pub shifted_steps: usize,
    /// Whether the KKT inertia confirmed a constrained minimum.
    pub minimum: bool,
}

/// One factorisation of the bordered matrix `[K + shift diag(b), b; b^T, 0]` for any number of
/// solves ([`KktFactor::solve`]): the inverse iteration of the negative-curvature escape and the
/// shifted Newton step share the shift, and the LU is the cost of an iteration.
struct KktFactor<'a> {
    disc: &'a Discretisation,
    hessian: &'a [f64],
    shift: f64,
    refinement_rounds: usize,
    lu: Lu<usize, f64>,
    /// `(K + shift diag(b))^-1 b` and `b^T` of it (the border's Schur complement).
    v: Vec<f64>,
    schur: f64,
}

impl KktFactor<'_> {
    fn solve_k(&self, r: &[f64]) -> Vec<f64> {
        let n = r.len();
        let mut x = Mat::<f64>::from_fn(n, 1, |i, _| r[i]);
        self.lu.solve_in_place_with_conj(faer::Conj::No, x.as_mut());
        (0..n).map(|i| x[(i, 0)]).collect()
    }

    /// One bordered solve: `x = K^-1 (r - b y)`, `b^T x = r_c`.
    fn bordered(&self, r: &[f64], r_c: f64) -> (Vec<f64>, f64) {
        let u = self.solve_k(r);
        let y = (dot(&self.disc.b, &u) - r_c) / self.schur;
        (u.iter().zip(&self.v).map(|(u, v)| u - v * y).collect(), y)
    }

    /// Solves `[K + shift diag(b), b; b^T, 0] [x; y] = [rhs; rhs_c]`, with `refinement_rounds`
    /// rounds of iterative refinement on the whole bordered system.
    fn solve(&self, rhs: &[f64], rhs_constraint: f64) -> Result<(Vec<f64>, f64), String> {
        let b = &self.disc.b;
        let (mut x, mut y) = self.bordered(rhs, rhs_constraint);
        for _ in 0..self.refinement_rounds {
            let kx = self.disc.hessian_times(self.hessian, &x);
            let r: Vec<f64> =
                (0..rhs.len()).map(|i| rhs[i] - kx[i] - self.shift * b[i] * x[i] - b[i] * y).collect();
            let r_c = rhs_constraint - dot(b, &x);
            let (dx, dy) = self.bordered(&r, r_c);
            x.iter_mut().zip(&dx).for_each(|(x, d)| *x += d);
            y += dy;
        }
        if x.iter().any(|v| !v.is_finite()) || !y.is_finite() {
            return Err("non-finite solution (singular matrix)".into());
        }
        Ok((x, y))
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(a, b)| a * b).sum()
}

impl Discretisation {
    /// Factorises `[K + shift diag(b), b; b^T, 0]` for [`KktFactor::solve`]: sparse LU of the
    /// banded `K` (pivoting, so an indefinite `K` is fine), the border by its Schur complement;
    /// each solve then takes `settings.refinement_rounds` rounds of iterative refinement on the
    /// whole bordered system. The refinement is what keeps the answer accurate when `K` is nearly
    /// singular along the wall-translation mode (the bordered matrix is not: the constraint pins
    /// the wall), and a banded factorisation keeps the cost linear in the mesh, which a sparse LU
    /// of the bordered matrix (a dense row and column) does not.
    fn factor_kkt<'a>(
        &'a self,
        settings: &NewtonSettings,
        hessian: &'a [f64],
        shift: f64,
    ) -> Result<KktFactor<'a>, String> {
        let p = self.degree();
        let m = p + 1;
        let mut values = Vec::with_capacity(hessian.len());
        for e in 0..self.elements {
            for i in 0..m {
                for j in 0..m {
                    let mut v = hessian[e * m * m + i * m + j];
                    if i == j {
                        // Shared end nodes get the shift once in total: half from each element.
                        let node = e * p + i;
                        let shared = (i == 0 && e > 0) || (i == p && e + 1 < self.elements);
                        v += shift * self.b[node] * if shared { 0.5 } else { 1.0 };
                    }
                    values.push(v);
                }
            }
        }
        let matrix = SparseColMat::new_from_argsort(self.symbolic.clone(), &self.argsort, &values)
            .map_err(|e| format!("{e:?}"))?;
        let lu = Lu::try_new_with_symbolic(self.lu_symbolic.clone(), matrix.as_ref())
            .map_err(|e| format!("{e:?}"))?;
        let mut factor = KktFactor {
            disc: self,
            hessian,
            shift,
            refinement_rounds: settings.refinement_rounds,
            lu,
            v: Vec::new(),
            schur: 0.0,
        };
        factor.v = factor.solve_k(&self.b);
        factor.schur = dot(&self.b, &factor.v);
        if !(factor.schur.is_finite() && factor.schur != 0.0) {
            return Err(format!("zero or non-finite Schur complement b^T K^-1 b = {}", factor.schur));
        }
        Ok(factor)
    }

    /// Minimises `E` on `b^T lambda = target` from a feasible start.
    pub(super) fn minimise(
        &self,
        settings: &NewtonSettings,
        mut lambda: Vec<f64>,
        target: f64,
    ) -> Result<(Vec<f64>, f64, NewtonReport), WallError> {
        let NewtonSettings { tolerance, step_tolerance, line_search: search, .. } = *settings;
        let b_max = self.b.iter().copied().fold(0.0, f64::max);
        // The shift schedules scale with the largest curvature per unit of b (at least 1).
        let curvature =
            |a: &Assembled| (a.hessian.iter().map(|v| v.abs()).fold(0.0, f64::max) / b_max).max(1.0);
        let mut shifted_steps = 0;
        let mut previous_residual = f64::INFINITY;
        let mut escapes = 0;
        let mut residual = f64::INFINITY;
        for iteration in 0..settings.max_iterations {
            let a = self.assemble(&lambda);
            let c = self.constraint(&lambda, target);
            let neg_g: Vec<f64> = a.gradient.iter().map(|g| -g).collect();
            let singular = |reason: String| WallError::Singular { iteration, reason };
            let (mut step, nu) = self
                .factor_kkt(settings, &a.hessian, 0.0)
                .and_then(|f| f.solve(&neg_g, -c))
                .map_err(singular)?;
            let tension = -nu;
            let scale = a
                .gradient_scale
                .iter()
                .zip(&self.b)
                .map(|(s, b)| s + (tension * b).abs())
                .fold(0.0, f64::max);
            residual =
                a.gradient.iter().zip(&self.b).map(|(g, b)| (g - tension * b).abs()).fold(0.0, f64::max)
                    / scale;
            let step_size = step.iter().map(|s| s.abs()).fold(0.0, f64::max);
            let scale = lambda.iter().map(|l| l.abs()).fold(0.0, f64::max);
            // Converged: residual at tolerance with a negligible step, or (stiff cases, where the
            // rounding of g exceeds the tolerance) a small residual that stopped falling: the
            // noise floor, where Newton's steps are themselves below `step_tolerance` of the stretch.
            let small_step = step_size <= step_tolerance * scale;
            let stalled = residual >= settings.stall * previous_residual;
            let at_noise_floor = stalled
                && small_step
                && (residual <= settings.noise_floor || step_size <= settings.rounding_step * scale);
            previous_residual = residual;
            if (residual <= tolerance || at_noise_floor) && small_step {
                let minimum = self.is_constrained_minimum(&a.hessian, 0.0);
                // A saddle (e.g. a homogeneous state inside the spinodal region, which is an exact
                // equilibrium): find the shift that makes K positive on the tangent space, and
                // descend along the negative-curvature direction it exposes.
                if !minimum && escapes < settings.saddle_escapes {
                    let shift = self.tangent_shift(settings, &a.hessian, curvature(&a)).unwrap_or(0.0);
                    if shift > 0.0
                        && let Ok(factor) = self.factor_kkt(settings, &a.hessian, shift)
                        && let Some(lowered) =
                            self.descend_negative_curvature(settings, &a, &factor, &lambda, target)
                    {
                        escapes += 1;
                        lambda = lowered;
                        previous_residual = f64::INFINITY;
                        continue;
                    }
                }
                // Take the last (tiny) step: Newton is quadratic here.
                for (l, s) in lambda.iter_mut().zip(&step) {
                    *l += s;
                }
                let report = NewtonReport { iterations: iteration + 1, residual, shifted_steps, minimum };
                return Ok((lambda, tension, report));
            }
            // Directional derivative of the Lagrangian (of E on the constraint manifold).
            let descent = |step: &[f64]| -> f64 {
                a.gradient.iter().zip(&self.b).zip(step).map(|((g, b), s)| (g - tension * b) * s).sum()
            };
            let mut slope = descent(&step);
            // Not a descent direction: K is not positive on the tangent space. Shift the
            // diagonal (a Levenberg-Marquardt step on the constraint manifold) until it is.
            // Near convergence the slope is rounding noise and the Newton step is kept.
            let mut shift = 0.0;
            // The factorisation of the last shift tried, reused by the escape below.
            let mut shifted_factor = None;
            if slope >= 0.0 && residual > settings.slope_noise_residual {
                // K is not positive on the tangent space: the smallest shift that makes it so
                // (with its margin) turns the step into a descent step and exposes the
                // negative-curvature direction to the escape below.
                if let Some(tangent) = self.tangent_shift(settings, &a.hessian, curvature(&a)) {
                    let factor = self.factor_kkt(settings, &a.hessian, tangent).map_err(singular)?;
                    let (shifted, _) = factor.solve(&neg_g, -c).map_err(singular)?;
                    shifted_factor = Some(factor);
                    shift = tangent;
                    step = shifted;
                    slope = descent(&step);
                    shifted_steps += 1;
                }
            }
            while slope >= 0.0 && residual > settings.slope_noise_residual {
                let ShiftSchedule { start, growth, limit } = settings.descent_shift;
                let curvature = curvature(&a);
                shift = if shift == 0.0 { start * curvature } else { growth * shift };
                if shift > limit * curvature {
                    return Err(WallError::Stagnated { iterations: iteration, residual, tolerance });
                }
                let factor = self.factor_kkt(settings, &a.hessian, shift).map_err(singular)?;
                let (shifted, _) = factor.solve(&neg_g, -c).map_err(singular)?;
                shifted_factor = Some(factor);
                step = shifted;
                slope = descent(&step);
                shifted_steps += 1;
            }
            // Where the plain Newton step was not a descent step, K has negative curvature on the
            // tangent space and the iterate may sit near a saddle, where shifted steps crawl.
            // Descend along the most negative curvature direction instead, when it lowers E.
            if let Some(factor) = &shifted_factor
                && let Some(lowered) = self.descend_negative_curvature(settings, &a, factor, &lambda, target)
            {
                lambda = lowered;
                continue;
            }
            // Backtracking line search on E (the iterates stay feasible). Close to the solution
            // the predicted decrease is below the rounding of E, so full steps are taken there.
            lambda = search
                .backtrack(|x| self.energy(x), &lambda, &step, a.energy, slope)
                .ok_or(WallError::Stagnated { iterations: iteration, residual, tolerance })?;
        }
        Err(WallError::Stagnated { iterations: settings.max_iterations, residual, tolerance })
    }

    /// The direction of most negative curvature of `K` on the tangent space `b^T v = 0`, by
    /// inverse iteration with the factored `K + shift diag(b)` (positive there: the shift made the
    /// Newton step a descent step), then a backtracking search along it. Returns the lowered iterate, or `None`
    /// if the curvature along the direction is not negative or no step lowers `E`.
    fn descend_negative_curvature(
        &self,
        settings: &NewtonSettings,
        a: &Assembled,
        factor: &KktFactor,
        lambda: &[f64],
        target: f64,
    ) -> Option<Vec<f64>> {
        let search = settings.negative_curvature;
        let n = self.dofs();
        // A deterministic start with every mode in it (sines at the golden angle's steps).
        let mut v: Vec<f64> = (0..n).map(|i| ((i as f64 + 0.5) * 2.399_963).sin()).collect();
        for _ in 0..search.inverse_iterations {
            let rhs: Vec<f64> = v.iter().zip(&self.b).map(|(v, b)| v * b).collect();
            let (next, _) = factor.solve(&rhs, 0.0).ok()?;
            let norm = next.iter().map(|x| x.abs()).fold(0.0, f64::max);
            if norm.is_nan() || norm <= 0.0 {
                return None;
            }
            v = next.iter().map(|x| x / norm).collect();
        }
        let kv = self.hessian_times(&a.hessian, &v);
        let curvature: f64 = v.iter().zip(&kv).map(|(v, k)| v * k).sum();
        if curvature >= 0.0 {
            return None;
        }
        let slope: f64 = a.gradient.iter().zip(&v).map(|(g, v)| g * v).sum();
        let sign = if slope > 0.0 { -1.0 } else { 1.0 };
        // Start with a move of a fraction of the stretch range, halve until E drops.
        let range = lambda.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - lambda.iter().copied().fold(f64::INFINITY, f64::min);
        let mut alpha = search.first_move * range.max(search.first_move_of_mean * target / self.half_length);
        for _ in 0..search.halvings {
            let mut trial: Vec<f64> = lambda.iter().zip(&v).map(|(l, v)| l + sign * alpha * v).collect();
            // Re-impose the constraint exactly (the direction satisfies it to rounding).
            self.make_feasible(&mut trial, target);
            if let Some(e) = self.energy(&trial)
                && e < a.energy - search.decrease * a.energy.abs()
            {
                return Some(trial);
            }
            alpha *= 0.5;
        }
        None
    }

    /// The shift `sigma` with which `K + sigma diag(b)` is positive on the tangent space
    /// `b^T x = 0`, `shift_margin` times the smallest such shift to within the bisected bracket
    /// (`inertia_shift`, relative to `curvature`); `None` where `K` is already positive there (no
    /// shift needed) or no shift of the schedule suffices.
    fn tangent_shift(&self, settings: &NewtonSettings, hessian: &[f64], curvature: f64) -> Option<f64> {
        if self.is_constrained_minimum(hessian, 0.0) {
            return None;
        }
        let ShiftSchedule { start, growth, limit } = settings.inertia_shift;
        let mut high = start * curvature;
        while !self.is_constrained_minimum(hessian, high) {
            if high > limit * curvature {
                return None;
            }
            high *= growth;
        }
        // sigma* lies in (high / growth, high] (or below the start): bisect geometrically.
        let mut low = high / growth;
        for _ in 0..settings.shift_bisections {
            let mid = (low * high).sqrt();
            if self.is_constrained_minimum(hessian, mid) {
                high = mid;
            } else {
                low = mid;
            }
        }
        Some(settings.shift_margin * high)
    }

    /// Whether the homogeneous state at `stretch` (an exact equilibrium) is a constrained
    /// minimum: the KKT inertia at it, the test by which Newton from a slightly imperfect
    /// homogeneous start stays there or escapes, and so where the rig abandons a homogeneous state.
    pub(super) fn homogeneous_is_minimum(&self, stretch: f64) -> bool {
        let a = self.assemble(&vec![stretch; self.dofs()]);
        self.is_constrained_minimum(&a.hessian, 0.0)
    }

    /// KKT inertia test: `K` positive definite on `b^T x = 0`.
    pub(super) fn is_constrained_minimum(&self, hessian: &[f64], shift: f64) -> bool {
        let p = self.degree();
        let Some((negatives, ldl)) = self.factor_shifted(hessian, shift) else {
            return false;
        };
        match negatives {
            0 => true,
            1 => banded_ldlt_quadratic_inverse(&ldl, p, &self.b) < 0.0,
            _ => false,
        }
    }
}
