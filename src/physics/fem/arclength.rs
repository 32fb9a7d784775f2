//! Pseudo-arclength continuation through folds and lost stability: how the path follower gets
//! from a state that has stopped being a minimum to the stable state the cylinder snaps to,
//! without guessing that state.
//!
//! # Why a path, and why an imperfection
//!
//! Under displacement control the perfect cylinder's equilibria at Gamma > sqrt(32) form a
//! closed loop in the (stretch, amplitude) plane: the homogeneous line, stable below the
//! finite cylinder's lower spinodal `c1` and above its upper one `c2`; the stable separated
//! branch (bead at the mirror plane, string at the grip) between its folds `f1 < f2`; and two
//! unstable separated branches joining `c1` to `f1` and `f2` to `c2`, which bifurcate
//! subcritically from the homogeneous line (pitchforks: the longest mode `cos(pi Z/(L/2))` and its
//! negative, the bead at the grip, are mirror images). At a pitchfork the loop is not a curve a
//! continuation method can follow. A small radial surface load `epsilon cos(pi Z/(L/2))` (the
//! *imperfection*, bead-at-the-centre sign) unfolds both pitchforks: the stable homogeneous
//! states below `c1` then turn at a fold into the unstable branch, through `f1` onto the stable
//! separated branch, through `f2` and the upper unstable branch and a fold near `c2` into the
//! stable homogeneous states above `c2` — one smooth curve through every state the cylinder
//! visits in a cycle. A pseudo-arclength method (Keller) follows it through every fold.
//!
//! # Independence of the imperfection
//!
//! The continuation only carries the state from the last stable state to a stable state of the
//! *perfect* problem at the target: wherever the curve crosses the target stretch, the
//! imperfection is removed, Newton solves the perfect problem from the crossing, and the perfect
//! state's own stability verdict decides (an unstable crossing is passed by). So the answer is a
//! stable equilibrium of the perfect problem and does not depend on `epsilon`; the test
//! `path_following_through_the_loading_jump_does_not_depend_on_the_imperfection` finds the same
//! state for `epsilon` = `3e-4`, `1e-3` and `3e-3` to `2e-14`.
//!
//! Finite-cylinder folds and bifurcations are not all unfolded by one mode (near `f2` the
//! perfect separated branch loses stability before its fold), so the curve is a means, not the
//! answer: stability is always judged on the perfect problem.
//!
//! # The method
//!
//! Unknowns `y` (free positions and pressures) and the stretch `lambda`; equations `R(y, lambda)
//! = 0` and the arc-length condition `t . (y - y_pred, lambda - lambda_pred) = 0` (the hyperplane
//! through the predicted point normal to the unit tangent `t`), in the metric `|(dy, dlambda)|^2 =
//! mean(dx^2) + dlambda^2` over the displacements. Each corrector iteration factorises the
//! saddle-point tangent `J` once (through `L D L^T` of its condensed stiffness where the branch is
//! unstable, see [`super::linear`]) and solves `J a = -R`,
//! `J b = -dR/dlambda` (Keller's bordering), then `dlambda = -(n + t_y . a) / (t_y . b + t_lambda)`,
//! `dy = a + dlambda b`; `dR/dlambda` is exact (the grip's columns of the tangent), and `b` at the
//! converged point is the next tangent. The step `ds` grows 1.5x after an easy step and halves
//! after a failed corrector, an inverted element, a turn of the tangent of more than ~37 degrees
//! (so the sharp corner a small imperfection leaves at a pitchfork is followed, not cut), or a
//! landing with the bead at the grip (a hop onto the mirror-image curve of the pitchfork).
//!
//! Where the curve, after a fold, heads for the target on a branch whose perfect state is stable,
//! natural continuation in the stretch (sub-steps of 0.05 in `ln lambda`, each tested for
//! stability) finishes the way: that is the branch the cylinder snaps onto.

use super::{Cylinder, FemError, FemStep, NewtonReport};

pub use super::imperfection::IMPERFECTION;
/// How many times the load is made tenfold smaller when the curve cannot be joined at the start.
const SMALLER_LOADS: usize = 2;
/// Arc-length steps before the continuation gives up.
const MAX_ARC_STEPS: usize = 400;
const MAX_CORRECTOR_ITERATIONS: usize = 10;
/// Relative residual of the intermediate points of the curve (the end point is solved to
/// [`TOLERANCE`](super::TOLERANCE) on the perfect problem).
const ARC_TOLERANCE: f64 = 1e-7;
/// Smallest cosine between consecutive secants of an accepted step.
const MIN_TURN_COSINE: f64 = 0.8;

/// What one continuation did.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ArcReport {
    /// Accepted points of the curve.
    pub steps: usize,
    /// Rejected steps (corrector failed, inverted element, too sharp a turn).
    pub rejected: usize,
    /// Corrector iterations (each one LU of the saddle-point tangent).
    pub iterations: usize,
    /// Folds passed (sign changes of `dlambda`).
    pub folds: usize,
    /// Range of stretch the curve covered.
    pub stretch_min: f64,
    pub stretch_max: f64,
    /// Crossings of the target stretch that were unstable (skipped).
    pub unstable_crossings: usize,
    /// Whether the last stretch of the way was natural continuation on the stable branch.
    pub switched: bool,
}

/// What natural continuation has made of the current segment of the curve (between folds).
struct Segment {
    /// Tried at the segment's first point heading for the target.
    tried: bool,
    /// Points until the one retry, after a first attempt that did not converge (near a fold or
    /// bifurcation of the perfect problem that the imperfection smooths); `None`: no retry (the
    /// perfect state was unstable there, or the retry has been made).
    retry_in: Option<usize>,
}

/// Points of the curve between a failed natural continuation and its retry.
const RETRY_AFTER: usize = 8;

/// Outcome of natural continuation from a point of the curve.
enum Natural {
    Reached(Vec<f64>, NewtonReport),
    Unstable,
    Failed,
}

impl std::fmt::Display for ArcReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} points of the curve ({} rejected, {} corrector iterations, {} folds, stretch {:.4}..{:.4}, \
             natural continuation at the end: {})",
            self.steps,
            self.rejected,
            self.iterations,
            self.folds,
            self.stretch_min,
            self.stretch_max,
            self.switched
        )
    }
}

impl Cylinder {
    /// Weighted inner product of the arc metric: mean over the free displacements, plus the
    /// stretch.
    fn arc_dot(&self, a: &[f64], b: &[f64], la: f64, lb: f64) -> f64 {
        let n = self.displacement_unknowns();
        let sum: f64 = a[..n].iter().zip(&b[..n]).map(|(x, y)| x * y).sum();
        sum / n as f64 + la * lb
    }

    fn displacement_unknowns(&self) -> usize {
        self.free[..2 * self.mesh.nodes()].iter().flatten().count()
    }

    /// The global state with free unknowns `y` and the grip at `stretch`.
    pub(super) fn compose(&self, y: &[f64], stretch: f64) -> Vec<f64> {
        let mut state = self.state.clone();
        for (k, f) in self.free.iter().enumerate() {
            if let Some(f) = f {
                state[k] = y[*f];
            }
        }
        for k in self.mesh.grip_nodes() {
            state[2 * k + 1] = stretch * self.mesh.half_length();
        }
        state
    }

    /// The stretch derivative `dy/dlambda` of the curve at a converged point, unnormalised.
    fn curve_tangent(&self, state: &[f64]) -> Result<Vec<f64>, FemError> {
        let a = self.assemble(state, true)?;
        let c = a.condensed.as_ref().expect("tangent assembled");
        let g: Vec<f64> = a.stretch_column.as_ref().expect("tangent assembled").iter().map(|c| -c).collect();
        self.solve_saddle(c, &self.factor(c)?, a.values.as_ref().expect("tangent assembled"), &g)
    }

    /// Follows the imperfect equilibrium curve from the current state (a stable state of the
    /// perfect problem) to the first stable state beyond `target`, and solves the perfect problem
    /// there (see the module docs). On success the state is the perfect stable state at `target`;
    /// on error it is unchanged.
    pub fn continue_to_stable(
        &mut self,
        target: f64,
        epsilon: f64,
    ) -> Result<(FemStep, ArcReport), FemError> {
        let target = self.check_stretch(target)?;
        if !(epsilon.is_finite() && epsilon > 0.0) {
            return Err(FemError::InvalidImperfection { value: epsilon });
        }
        let saved = (self.state.clone(), self.stretch, self.previous.take());
        self.imperfection = epsilon;
        let outcome = self.follow_curve(target);
        self.imperfection = 0.0;
        match outcome {
            Ok((state, newton, report)) => {
                self.state = state;
                self.stretch = target;
                self.previous = None;
                Ok((self.report(newton, report.steps)?, report))
            }
            Err(e) => {
                self.state = saved.0;
                self.stretch = saved.1;
                self.previous = saved.2;
                Err(e)
            }
        }
    }

    fn follow_curve(&mut self, target: f64) -> Result<(Vec<f64>, NewtonReport, ArcReport), FemError> {
        let start = self.stretch;
        let direction = if target >= start { 1.0 } else { -1.0 };
        let (lo, hi) = (0.25 * start.min(target), 4.0 * start.max(target));
        // The imperfect problem's state next to the (perfect) start. Next to a fold of the
        // imperfect problem (a start close to the finite cylinder's spinodal, as near the
        // critical point) Newton from the perfect state stagnates: a smaller load moves that fold
        // away (the answer does not depend on it, see the module docs).
        let mut smaller = 0;
        let state = loop {
            match self.newton(self.state.clone(), start) {
                Ok((state, _)) => break state,
                Err(FemError::Stagnated { .. } | FemError::InvertedElement { .. })
                    if smaller < SMALLER_LOADS =>
                {
                    smaller += 1;
                    self.imperfection *= 0.1;
                }
                Err(e) => return Err(e),
            }
        };
        let mut y = self.restrict(&state);
        let mut lambda = start;
        let mut dy = self.curve_tangent(&state)?;
        let mut dl = 1.0;
        let norm = self.arc_dot(&dy, &dy, dl, dl).sqrt();
        dy.iter_mut().for_each(|v| *v *= direction / norm);
        dl = direction / norm;
        // First step: half the distance to the target along the tangent.
        let ds_max = 1.0;
        let mut ds = (0.5 * (target - start).abs() * norm).clamp(1e-3, 0.05);
        let ds_min = 1e-7;
        let mut report = ArcReport {
            steps: 0,
            rejected: 0,
            iterations: 0,
            folds: 0,
            stretch_min: start.min(target),
            stretch_max: start.max(target),
            unstable_crossings: 0,
            switched: false,
        };
        let mut last_error: Option<FemError> = None;
        // The start's segment heads for the target and is stable: it is not the way.
        let mut segment = Segment { tried: true, retry_in: None };
        while report.steps < MAX_ARC_STEPS {
            if ds < ds_min {
                return Err(FemError::ArcStalled {
                    stretch: lambda,
                    steps: report.steps,
                    reason: last_error.map_or("step size below 1e-7".into(), |e| e.to_string()),
                });
            }
            let y_pred: Vec<f64> = y.iter().zip(&dy).map(|(y, t)| y + ds * t).collect();
            let l_pred = lambda + ds * dl;
            match self.correct(&y_pred, l_pred, &dy, dl, &mut report) {
                Ok((y_new, l_new, factorisations, db)) => {
                    // The unit tangent at the new point, oriented along the secant.
                    let (sy, sl) =
                        (y_new.iter().zip(&y).map(|(a, b)| a - b).collect::<Vec<f64>>(), l_new - lambda);
                    let length = self.arc_dot(&db, &db, 1.0, 1.0).sqrt();
                    let sign = if self.arc_dot(&db, &sy, 1.0, sl) >= 0.0 { 1.0 } else { -1.0 };
                    let (ty, tl): (Vec<f64>, f64) =
                        (db.iter().map(|v| sign * v / length).collect(), sign / length);
                    let cosine = self.arc_dot(&ty, &dy, tl, dl);
                    // A step that lands with the bead at the grip has hopped, near a pitchfork, onto
                    // the other (mirror-image) curve of the unfolded bifurcation.
                    let hopped = self.mode_amplitude(&self.compose(&y_new, l_new)) <= 0.0;
                    if !(length.is_finite() && cosine >= MIN_TURN_COSINE) || hopped {
                        report.rejected += 1;
                        ds *= 0.5;
                        continue;
                    }
                    report.steps += 1;
                    let fold = tl * dl < 0.0;
                    if fold {
                        report.folds += 1;
                    }
                    let (y_old, l_old) =
                        (std::mem::replace(&mut y, y_new), std::mem::replace(&mut lambda, l_new));
                    dy = ty;
                    dl = tl;
                    report.stretch_min = report.stretch_min.min(lambda);
                    report.stretch_max = report.stretch_max.max(lambda);
                    if (l_old - target) * (lambda - target) <= 0.0 && lambda != l_old {
                        if let Some(found) = self.stable_crossing(&y_old, l_old, &y, lambda, target)? {
                            return Ok((found.0, found.1, report));
                        }
                        report.unstable_crossings += 1;
                    }
                    // After a fold, a segment heading for the target whose perfect state is
                    // stable is the branch the cylinder snaps onto; natural continuation in the
                    // stretch takes it there faster than arc length. Tried once per segment (and
                    // retried once further on if it did not converge): the perfect problem's
                    // stability is not that of the imperfect curve near bifurcations the
                    // imperfection does not unfold, so a verdict is only ever taken from it.
                    if fold {
                        segment = Segment { tried: false, retry_in: None };
                    }
                    let heading = (target - lambda) * dl > 0.0;
                    let retry_due = segment.retry_in.is_some_and(|n| n == 0);
                    segment.retry_in = segment.retry_in.map(|n| n.saturating_sub(1));
                    if heading && (!segment.tried || retry_due) {
                        let first = !segment.tried;
                        segment.tried = true;
                        segment.retry_in = None;
                        match self.natural_from(&y, lambda, target)? {
                            Natural::Reached(state, newton) => {
                                report.switched = true;
                                return Ok((state, newton, report));
                            }
                            Natural::Unstable => {}
                            Natural::Failed if first => segment.retry_in = Some(RETRY_AFTER - 1),
                            Natural::Failed => {}
                        }
                    }
                    if !(lo..=hi).contains(&lambda) {
                        return Err(FemError::ArcStalled {
                            stretch: lambda,
                            steps: report.steps,
                            reason: format!(
                                "the curve left the stretch range [{lo:.4}, {hi:.4}] without a stable \
                                 state at {target}"
                            ),
                        });
                    }
                    if factorisations == 1 {
                        ds = (1.5 * ds).min(ds_max);
                    }
                }
                Err(e) => {
                    report.rejected += 1;
                    last_error = Some(e);
                    ds *= 0.5;
                }
            }
        }
        Err(FemError::ArcStalled {
            stretch: lambda,
            steps: report.steps,
            reason: format!("no stable state at {target} within {MAX_ARC_STEPS} steps"),
        })
    }

    /// The corrector: Newton-chord on `R = 0` and the hyperplane through the predicted point
    /// normal to the tangent `(ty, tl)`, by bordering: with the factorisation of `J` and `b = -J^-1
    /// dR/dlambda` (factorised at the predicted point and kept while the residual falls at least
    /// fourfold per iteration; refactorised otherwise), each iteration solves `J a = -R` and takes
    /// `dlambda = -(n + t_y . a) / (t_y . b + t_lambda)`, `dy = a + dlambda b`. Chord iterations
    /// need only the residual, not the tangent: the arc's cost is mostly factorisations and
    /// tangent assemblies. Returns the point, the iterations and `b` (the tangent `dy/dlambda`
    /// where it was last factorised).
    fn correct(
        &self,
        y_pred: &[f64],
        l_pred: f64,
        ty: &[f64],
        tl: f64,
        report: &mut ArcReport,
    ) -> Result<(Vec<f64>, f64, usize, Vec<f64>), FemError> {
        let (mut y, mut lambda) = (y_pred.to_vec(), l_pred);
        let mut previous = f64::INFINITY;
        // The assembly whose tangent is factorised, its factorisation, and `b`.
        let mut factorisation: Option<(super::Assembled, super::linear::Factor, Vec<f64>)> = None;
        let mut fresh_iterations = 0;
        let mut iteration = 0;
        loop {
            let state = self.compose(&y, lambda);
            let fresh = factorisation.is_none();
            let a = self.assemble(&state, fresh)?;
            let relative = self.relative_residual(&a);
            report.iterations += 1;
            let a = if fresh {
                let c = a.condensed.as_ref().expect("tangent assembled");
                let factor = self.factor(c)?;
                let g: Vec<f64> =
                    a.stretch_column.as_ref().expect("tangent assembled").iter().map(|c| -c).collect();
                let db = self.solve_saddle(c, &factor, a.values.as_ref().expect("tangent assembled"), &g)?;
                fresh_iterations += 1;
                let residual = a.residual.clone();
                factorisation = Some((a, factor, db));
                residual
            } else {
                a.residual
            };
            let (tangent, factor, db) = factorisation.as_ref().expect("factorised");
            if relative < ARC_TOLERANCE {
                return Ok((y, lambda, fresh_iterations, db.clone()));
            }
            if iteration >= 2 * MAX_CORRECTOR_ITERATIONS
                || fresh_iterations > MAX_CORRECTOR_ITERATIONS
                || (fresh && fresh_iterations >= 4 && relative > 0.5 * previous)
            {
                return Err(FemError::Stagnated {
                    stretch: lambda,
                    iterations: iteration,
                    residual: relative,
                    tolerance: ARC_TOLERANCE,
                });
            }
            if !fresh && relative > 0.25 * previous {
                // The chord has slowed down: refactorise at this point.
                factorisation = None;
                continue;
            }
            previous = relative;
            iteration += 1;
            let f: Vec<f64> = self.restrict(&a).iter().map(|r| -r).collect();
            let da = self.solve_saddle(
                tangent.condensed.as_ref().expect("tangent assembled"),
                factor,
                tangent.values.as_ref().expect("tangent assembled"),
                &f,
            )?;
            let offset: Vec<f64> = y.iter().zip(y_pred).map(|(a, b)| a - b).collect();
            let n = self.arc_dot(&offset, ty, lambda - l_pred, tl);
            let dl = -(n + self.arc_dot(ty, &da, tl, 0.0)) / (self.arc_dot(ty, db, 0.0, 0.0) + tl);
            if !dl.is_finite() {
                return Err(FemError::Singular { reason: "degenerate arc-length bordering".into() });
            }
            y.iter_mut().zip(da.iter().zip(db)).for_each(|(y, (a, b))| *y += a + dl * b);
            lambda += dl;
        }
    }

    /// From a point of the imperfect curve: if the perfect problem's state there is stable, the
    /// perfect branch continued naturally (in the stretch) to `target`, if that ends stable.
    fn natural_from(&mut self, y: &[f64], lambda: f64, target: f64) -> Result<Natural, FemError> {
        let epsilon = std::mem::replace(&mut self.imperfection, 0.0);
        let kept = (self.state.clone(), self.stretch, self.previous.take());
        let start = self.compose(y, lambda);
        let outcome = self.newton(start, lambda).and_then(|(state, _)| {
            self.state = state;
            self.stretch = lambda;
            if !self.is_stable()? {
                return Ok(Natural::Unstable);
            }
            // Sub-steps of at most 0.05 in ln lambda, each tested: a branch that loses
            // stability on the way is not the path.
            let count = (((target / lambda).ln().abs() / 0.05).ceil() as usize).max(1);
            let mut newton = None;
            for i in 1..=count {
                let at = lambda * ((target / lambda).ln() * i as f64 / count as f64).exp();
                let at = if i == count { target } else { at };
                let step = self.step_to_with(at, 1)?;
                if !self.verdict(&step.newton)? {
                    return Ok(Natural::Failed);
                }
                newton = Some(step.newton);
            }
            Ok(Natural::Reached(self.state.clone(), newton.expect("at least one sub-step")))
        });
        self.state = kept.0;
        self.stretch = kept.1;
        self.previous = kept.2;
        self.imperfection = epsilon;
        match outcome {
            Ok(found) => Ok(found),
            // The natural continuation failing is no verdict on the curve: go on along it.
            Err(
                FemError::Stagnated { .. } | FemError::InvertedElement { .. } | FemError::StepFailed { .. },
            ) => Ok(Natural::Failed),
            Err(e) => Err(e),
        }
    }

    /// Between two points of the curve on either side of `target`: the perfect problem solved at
    /// `target` from the interpolated point, if it converges to a stable state.
    fn stable_crossing(
        &mut self,
        y0: &[f64],
        l0: f64,
        y1: &[f64],
        l1: f64,
        target: f64,
    ) -> Result<Option<(Vec<f64>, NewtonReport)>, FemError> {
        let t = (target - l0) / (l1 - l0);
        let y: Vec<f64> = y0.iter().zip(y1).map(|(a, b)| a + t * (b - a)).collect();
        let start = self.compose(&y, target);
        let epsilon = std::mem::replace(&mut self.imperfection, 0.0);
        let outcome = self.newton(start, target).and_then(|(state, newton)| {
            let stable = match newton.stable {
                Some(verdict) => verdict,
                None => {
                    let kept = std::mem::replace(&mut self.state, state.clone());
                    let verdict = self.is_stable();
                    self.state = kept;
                    verdict?
                }
            };
            Ok(stable.then_some((state, newton)))
        });
        self.imperfection = epsilon;
        match outcome {
            Ok(found) => Ok(found),
            // A crossing the perfect problem does not converge from is not the answer: go on.
            Err(FemError::Stagnated { .. } | FemError::InvertedElement { .. }) => Ok(None),
            Err(e) => Err(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Cylinder, FemConfig};

    /// `dR/dlambda` from the tangent's grip columns against central differences of the residual
    /// in the grip position, on a distorted state with the imperfection on.
    #[test]
    fn stretch_column_matches_central_differences() {
        let mut cylinder = Cylinder::new(FemConfig::new(10.0, 8.0, 2, 4)).unwrap();
        cylinder.step_to(1.3).unwrap();
        cylinder.perturb(|r, z| (0.02 * r * (0.7 * z).sin(), 0.03 * (1.1 * z).sin() * (1.0 + r)));
        cylinder.imperfection = 1e-2;
        let y = cylinder.restrict(&cylinder.state);
        let lambda = cylinder.stretch;
        let column = cylinder.assemble(&cylinder.compose(&y, lambda), true).unwrap().stretch_column.unwrap();
        let h = 1e-6;
        let at =
            |l: f64| cylinder.restrict(&cylinder.assemble(&cylinder.compose(&y, l), false).unwrap().residual);
        let (plus, minus) = (at(lambda + h), at(lambda - h));
        let mut worst: f64 = 0.0;
        let mut largest: f64 = 0.0;
        for i in 0..column.len() {
            let fd = (plus[i] - minus[i]) / (2.0 * h);
            worst = worst.max((fd - column[i]).abs());
            largest = largest.max(column[i].abs());
        }
        println!("dR/dlambda: max |analytic - central difference| {worst:.1e} on entries up to {largest:.1}");
        assert!(largest > 1.0 && worst < 1e-6 * largest, "{worst} vs {largest}");
    }

    #[test]
    fn bad_input_to_the_continuation_is_a_clear_error_and_keeps_the_state() {
        let mut cylinder = Cylinder::new(FemConfig::new(10.0, 8.0, 1, 4)).unwrap();
        cylinder.step_to(0.45).unwrap();
        let before = cylinder.state.clone();
        for (target, epsilon) in [(f64::NAN, 1e-3), (-1.0, 1e-3), (0.5, f64::NAN), (0.5, 0.0), (0.5, -1e-3)] {
            let e = cylinder.continue_to_stable(target, epsilon).unwrap_err().to_string();
            assert!(e.contains("stretch") || e.contains("imperfection"), "{e}");
        }
        assert_eq!(cylinder.state, before);
        assert_eq!(cylinder.stretch, 0.45);
    }
}
