//! The finite-element cylinder as a rig fidelity: quasi-static stretch stepping that carries the
//! state from command to command and lands every step on a *stable* equilibrium.
//!
//! # Path following
//!
//! A command is cut into sub-steps of at most `MAX_LOG_STEP` in `ln lambda` (the ramp is
//! quasi-static, so a loss of stability inside a long command is not jumped over). Each sub-step:
//!
//! 1. continues the current branch ([`Cylinder::step_to`]: secant or affine predictor, Newton,
//!    halving);
//! 2. tests the converged state for stability ([`Cylinder::is_stable`], the sparse Cholesky of
//!    the penalty-condensed stiffness); a stable state is the answer — this is what keeps a
//!    homogeneous cylinder homogeneous (metastable) past `lambda1` on loading, the hysteresis;
//! 3. a homogeneous state that has lost stability inside the plateau is separated directly: the
//!    1-D model's continuum wall placed by the lever rule, on a mesh fitted to it, solved by
//!    Newton and accepted if stable with the bead at the mirror plane
//!    ([`FemModel::separate_from_wall`]: the state the continuation below reaches, to 1e-14 in
//!    the cycles of tests/fem.rs, at a fraction of its cost). Above Gamma 20 Newton cannot start
//!    from the 1-D wall (its steps fold the surface at the bead's edge): the cylinder is separated
//!    at Gamma 20 and followed along a continuation in Gamma to its own ([`super::gamma_path`],
//!    [`FemModel::separate_along_gamma`]). A separated branch that cannot be
//!    followed where the homogeneous state is unstable has outrun its mesh: the sub-step is
//!    retried on the adaptive mesh refitted to the last stable state, then separated again
//!    directly, then the command is retried on a finer mesh; one that ends where the homogeneous
//!    state is stable (its fold near either end of the plateau) lands on the homogeneous state
//!    ([`FemModel::stable_homogeneous`]) — again where the continuation lands (the same cycles), without
//!    following the curve;
//! 4. otherwise, if it is unstable (the branch has passed the finite cylinder's spinodal), or the branch has
//!    ended (a fold, e.g. near `lambda2` where the finite wall no longer fits: Newton fails however
//!    small the sub-step), the state goes back to the last stable state and follows the
//!    equilibrium curve from there ([`Cylinder::continue_to_stable`]: pseudo-arclength
//!    continuation of the problem with a tiny imperfection load, through its folds, to the first
//!    stable state of the *perfect* problem at the sub-step's stretch — see [`super::arclength`]).
//!    That is where the cylinder snaps to; no guess of the new state is involved, and the answer
//!    does not depend on the imperfection's size.
//! 5. only if the continuation fails, the old ansatz jump is tried: candidates solved from the
//!    slowly-varying ansatz (the 1-D model's continuum wall, then tanh walls, placed by the lever
//!    rule; or the homogeneous state when a separated branch ended), the first stable one taken.
//!    [`FemCommandReport::ansatz_jumps`] counts these; the Gamma 8 and 10 cycles need none.
//!
//! The answer depends, to within one sub-step, on where along the ramp instability is detected.
//!
//! # Load control
//!
//! [`RigModel::step_tension`] ramps the grip force instead (`FemModel::command_at_tension`):
//! sub-steps of the load-controlled Newton ([`super::load`]), each accepted only if stable under
//! load; where the branch ends (a fold, to [`LOAD_TENSION_RESOLUTION`]) the cylinder snaps
//! through, found by marching the stretch with the path following above until the grip force
//! returns to the imposed one on a state stable under load (`FemModel::snap`). docs/fem.md,
//! "Load control".

use serde::Serialize;

use super::super::continuum_wall::ContinuumWall;
use super::super::hysteresis::Phase;
use super::super::material::Material;
use super::super::model::{AxialProfile, Checkpoint, ErrorEstimate, ModelError, RigModel, StepAnswer};
use super::super::theory::{Coexistence, GradientCoefficient, Theory};
use super::adapt::{
    ACCURACY_RANGE, AdaptiveMesh, MAX_ASPECT, MAX_STABILISED_ASPECT, Verdict, stabilisation, swept_bounds,
};
use super::arclength::{ArcReport, IMPERFECTION};
use super::estimate::{Estimator, FemEstimate, radius_spread};
use super::load::{LoadSolve, LoadStability};
use super::{Cylinder, FemConfig, FemError, FemStep};

/// A jump candidate: the stretch its ansatz is solved at, and its axial stretch field.
type Candidate = (f64, Box<dyn Fn(f64) -> f64>);

/// Largest sub-step of a command in `ln lambda`.
pub const MAX_LOG_STEP: f64 = 0.05;

/// The sub-steps of a command from `from` to `to`: equal in `ln lambda`, each at most
/// [`MAX_LOG_STEP`], the last exactly `to`.
fn substeps(from: f64, to: f64) -> Vec<f64> {
    let count = (((to / from).ln().abs() / MAX_LOG_STEP).ceil() as usize).max(1);
    (1..=count)
        .map(|i| if i == count { to } else { from * ((to / from).ln() * i as f64 / count as f64).exp() })
        .collect()
}

/// What one command did, besides the rig's answer.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FemCommandReport {
    pub substeps: usize,
    /// Sub-steps at which the carried branch was unstable or ended and the state jumped.
    pub jumps: usize,
    /// Of those, solved directly (separations from the 1-D model's continuum wall,
    /// [`FemModel::separate_from_wall`]; ends of a separated branch on the homogeneous state,
    /// [`FemModel::stable_homogeneous`]), without following the curve.
    pub direct_jumps: usize,
    /// Of those, jumps the arc-length continuation could not make, solved from the ansatz.
    pub ansatz_jumps: usize,
    /// Points of the equilibrium curve the arc-length continuation passed through.
    pub arc_steps: usize,
    /// One record per jump made by the continuation.
    pub arcs: Vec<ArcReport>,
    /// Newton iterations over all sub-steps (jump candidates included only when taken).
    pub newton_iterations: usize,
    pub last: FemStep,
}

/// The FEM fidelity of the rig.
pub struct FemModel {
    cylinder: Cylinder,
    theory: Theory,
    coexistence: Option<Coexistence>,
    /// Half-width of the tanh wall of the fallback ansatz, in `a`.
    wall_half_width: f64,
    /// The exact continuum wall of the 1-D model: the first separated ansatz.
    continuum: Option<std::sync::Arc<ContinuumWall>>,
    last_report: Option<FemCommandReport>,
    /// The accuracy-driven mesh; `None`: the fixed mesh of the configuration.
    adaptive: Option<AdaptiveMesh>,
    /// `None`: answers carry no error estimate (for benchmarks of the bare fixed mesh).
    estimator: Option<Estimator>,
    last_estimate: Option<FemEstimate>,
    /// Whether a homogeneous cylinder that loses stability is separated directly from the
    /// continuum wall ([`Self::separate_from_wall`]) before the continuation is tried.
    direct_jumps: bool,
    /// Amplitude of the imperfection load of the arc-length continuation ([`IMPERFECTION`]).
    imperfection: f64,
    last_load_report: Option<FemLoadReport>,
    /// Whether the adaptive mesh stabilises its long string elements ([`stabilisation`]): under
    /// stretch control. Under load it does not: Newton under load next to the homogeneous
    /// string's fold stagnated on stabilised elements (at a relative residual of 7e-8, Gamma 10),
    /// so the snap came 2.3e-5 above `T_min`; those meshes keep every element within
    /// [`MAX_ASPECT`] instead.
    stabilised: bool,
}

/// Largest `Gamma` at which a homogeneous cylinder that lost stability is separated from the
/// 1-D model's wall directly; above it, along a continuation in `Gamma` from this one
/// ([`super::gamma_path`]). At Gamma 20 Newton converges from the wall; at Gamma 50 every Newton
/// step from it folds the surface at the bead's edge.
const DIRECT_SEPARATION_GAMMA: f64 = 20.0;
/// First, smallest and largest step of that continuation in `ln Gamma`.
const GAMMA_PATH_STEP: (f64, f64, f64) = (0.1, 1e-3, 0.4);
/// Shortest reference length of either phase, in `a`, at the start of that continuation.
const MIN_PHASE_LENGTH: f64 = 2.0;
/// Steps a sub-step that lost a separated branch where the homogeneous state is stable is
/// retried in, before the branch is taken to have ended (Gamma 50: a sub-step of 0.5 from 13.16
/// lost a branch that steps of 0.1 follow to its fold at 14.7).
const BRANCH_END_SUBSTEPS: usize = 8;
/// `|ln(stretch / start)|` from the command's start beyond which a separated branch lost where
/// the homogeneous state is stable is also retried on the refitted mesh (the mesh was fitted to
/// the wall's sweep at the start; a long command moves the wall further than it foresaw).
const LONG_COMMAND_LOG: f64 = 0.5;
/// Halvings of a sub-step along the separated branch after that continuation.
const MAX_HALVINGS_ON_BRANCH: usize = 2;
/// Newton iterations up to which a step of the continuation counts as easy (the next doubles).
const GAMMA_PATH_EASY: usize = 4;

/// Rounds of refinement within one command before the best answer is given with its estimate.
const MAX_ROUNDS: usize = 8;
/// Finer meshes a failed command is retried on.
const MAX_FAILURE_REFINEMENTS: usize = 3;
/// Axial boundaries that moved by less than this share of their neighbouring elements are left
/// where they are (a transfer and a re-solve cost more than the monitor's small drift gains).
const REMESH_THRESHOLD: f64 = 0.2;

impl FemModel {
    /// A cylinder at rest (zero tension, homogeneous) on the given mesh.
    pub fn new(config: FemConfig) -> Result<Self, FemError> {
        let theory = Theory::with_material(config.gamma, config.material)?;
        let mut cylinder = Cylinder::new(config)?;
        cylinder.step_to(theory.lambda_min())?;
        // The exact continuum wall of the 1-D model (where there is phase separation).
        let continuum =
            ContinuumWall::with_material(config.gamma, GradientCoefficient::NeoHookean, config.material).ok();
        let wall_half_width = continuum.as_ref().map_or(1.0, |w| (0.5 * w.l_wall).clamp(0.2, 5.0));
        Ok(Self {
            cylinder,
            coexistence: theory.coexistence(),
            theory,
            wall_half_width,
            continuum: continuum.map(std::sync::Arc::new),
            last_report: None,
            adaptive: None,
            estimator: Some(Estimator::default()),
            last_estimate: None,
            direct_jumps: true,
            imperfection: IMPERFECTION,
            last_load_report: None,
            stabilised: true,
        })
    }

    /// A cylinder at rest whose mesh the solver chooses and adapts command by command so that
    /// every answer's estimated relative error in tension and amplitude is at most `accuracy`
    /// (see [`super::adapt`]).
    pub fn adaptive(gamma: f64, length: f64, accuracy: f64) -> Result<Self, FemError> {
        Self::adaptive_with_material(gamma, length, accuracy, Material::NEO_HOOKEAN)
    }

    /// [`FemModel::adaptive`] for a cylinder of `material`.
    pub fn adaptive_with_material(
        gamma: f64,
        length: f64,
        accuracy: f64,
        material: Material,
    ) -> Result<Self, FemError> {
        if !(accuracy.is_finite() && (ACCURACY_RANGE.0..=ACCURACY_RANGE.1).contains(&accuracy)) {
            return Err(FemError::InvalidAccuracy {
                value: accuracy,
                min: ACCURACY_RANGE.0,
                max: ACCURACY_RANGE.1,
            });
        }
        let l_wall = ContinuumWall::with_material(gamma, GradientCoefficient::NeoHookean, material)
            .ok()
            .map(|w| w.l_wall);
        let mesh = AdaptiveMesh::new(accuracy, length, l_wall);
        let mut model =
            Self::new(FemConfig::new(gamma, length, mesh.radial, mesh.axial).with_material(material))?;
        model.adaptive = Some(mesh);
        model.estimator = Some(Estimator::for_accuracy(accuracy));
        Ok(model)
    }

    /// Turns the per-command error estimate off (fixed meshes only: the adaptive mesh needs it).
    pub fn with_estimates(mut self, on: bool) -> Self {
        if self.adaptive.is_none() {
            self.estimator = on.then(Estimator::default);
        }
        self
    }

    /// Separations by the arc-length continuation only (`false`): the reference the direct
    /// separation is checked against.
    pub fn with_direct_jumps(mut self, on: bool) -> Self {
        self.direct_jumps = on;
        self
    }

    /// The continuation's imperfection load (default [`IMPERFECTION`]): the answers do not depend
    /// on it (tests/fem.rs, tests/fem_load.rs compare sizes).
    pub fn with_imperfection(mut self, epsilon: f64) -> Result<Self, FemError> {
        if !(epsilon.is_finite() && epsilon > 0.0) {
            return Err(FemError::InvalidImperfection { value: epsilon });
        }
        self.imperfection = epsilon;
        Ok(self)
    }

    /// The estimate of the last successful command's answer.
    pub fn last_estimate(&self) -> Option<&FemEstimate> {
        self.last_estimate.as_ref()
    }

    /// The adaptive mesh's current counts and accuracy (`None` on a fixed mesh).
    pub fn adaptive_mesh(&self) -> Option<&AdaptiveMesh> {
        self.adaptive.as_ref()
    }

    /// Moves the cylinder onto an `nr` x `nz` mesh fitted to its current state (uniform in `R`,
    /// axial boundaries from the monitor, more of them where the aspect bound at the command's
    /// `target` stretch asks) and re-solves it there; `mesh` takes `nr` and the monitor's `nz`.
    /// `None` when the mesh already fits (same counts, boundaries within [`REMESH_THRESHOLD`]).
    fn fit_mesh(
        &mut self,
        mesh: &mut AdaptiveMesh,
        nr: usize,
        nz: usize,
        target: f64,
    ) -> Result<Option<FemStep>, FemError> {
        let half = 0.5 * self.cylinder.config.length;
        // The aspect bound looks ahead to the command's stretch (affinely: the state ahead is not
        // known yet).
        let ahead = (target / self.cylinder.stretch).max(1.0);
        let axis: Vec<(f64, f64)> =
            self.cylinder.axis_stretch().into_iter().map(|(z, l)| (z, l * ahead)).collect();
        // A separated state's walls move by the lever rule during the command (the bead at the
        // mirror plane shrinks as the stretch grows).
        let sweep = match self.coexistence {
            Some(co) if self.separated_now() => {
                -half * (target - self.cylinder.stretch) / (co.lambda2 - co.lambda1)
            }
            _ => 0.0,
        };
        let (r_bounds, z_bounds, kappa) = self.fitted_bounds(&axis, sweep, nr, nz);
        mesh.set_counts((nr, nz));
        mesh.note_elements((nr, z_bounds.len() - 1));
        let nz = z_bounds.len() - 1;
        let (old_r, old_z) = self.cylinder.bounds();
        if old_r.len() == r_bounds.len()
            && old_z.len() == z_bounds.len()
            && kappa == self.cylinder.stabilisation()
        {
            let drift = (1..nz)
                .map(|j| {
                    let local = (old_z[j] - old_z[j - 1]).min(old_z[j + 1] - old_z[j]);
                    (z_bounds[j] - old_z[j]).abs() / local
                })
                .fold(0.0, f64::max);
            if drift < REMESH_THRESHOLD {
                return Ok(None);
            }
        }
        let mut moved = self.cylinder.on_mesh(r_bounds, z_bounds, Some(&self.cylinder))?;
        moved.set_stabilisation(kappa)?;
        let step = moved.relax()?;
        self.cylinder = moved;
        Ok(Some(step))
    }

    /// The adaptive mesh's element boundaries for the on-axis stretch `axis` with walls moving by
    /// `sweep` ([`swept_bounds`]; uniform in `R`) and each element's stabilisation: under stretch
    /// control long string elements are stabilised ([`stabilisation`]) and bounded by
    /// [`MAX_STABILISED_ASPECT`], under load none is and every element stays within
    /// [`MAX_ASPECT`] ([`Self::stabilised`]).
    fn fitted_bounds(
        &self,
        axis: &[(f64, f64)],
        sweep: f64,
        nr: usize,
        nz: usize,
    ) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let half = 0.5 * self.cylinder.config.length;
        let max_aspect = if self.stabilised { MAX_STABILISED_ASPECT } else { MAX_ASPECT };
        let z_bounds = swept_bounds(axis, sweep, half, nz, nr, max_aspect);
        let r_bounds: Vec<f64> = (0..=nr).map(|i| i as f64 / nr as f64).collect();
        let kappa = if self.stabilised {
            stabilisation(axis, &r_bounds, &z_bounds, |l| self.cylinder.homogeneous_pressure(l))
        } else {
            vec![0.0; nr * (z_bounds.len() - 1)]
        };
        (r_bounds, z_bounds, kappa)
    }

    /// One command and its estimate on the fixed mesh, or on the adaptive mesh refined until the
    /// estimate meets the accuracy (or the largest mesh is reached: then the answer carries the
    /// estimate it has). On error the caller restores the state.
    fn solve_command(&mut self, target: f64) -> Result<(FemCommandReport, Option<FemEstimate>), FemError> {
        let Some(mut mesh) = self.adaptive else {
            let report = self.command(target, true)?;
            // An estimate whose refined solve breaks down (the mesh is far too coarse for this
            // state) leaves the answer without one, which says so, rather than failing it.
            let estimate = self.estimator.as_mut().and_then(|e| e.estimate(&self.cylinder).ok());
            return Ok((report, estimate));
        };
        // A refit whose re-solve fails (the moved mesh is a worse start) keeps the mesh it has.
        let (nr, nz) = (mesh.radial, mesh.axial);
        let _ = self.fit_mesh(&mut mesh, nr, nz, target);
        let mut start = self.cylinder.clone();
        let mut carried: Option<FemCommandReport> = None;
        let mut last_error = None;
        let mut refitted = false;
        let mut failures = 0;
        for _ in 0..MAX_ROUNDS {
            // A command that failed is retried on a finer mesh, at most MAX_FAILURE_REFINEMENTS
            // times (a failure a finer mesh does not cure must not grow it to the limit).
            let retry = (failures < MAX_FAILURE_REFINEMENTS).then(|| mesh.after_failure(failures)).flatten();
            let mut report = match carried.take() {
                Some(report) => report,
                // The ansatz fallback only on the last try: a continuation that fails on a
                // coarse mesh succeeds on a finer one at a fraction of the fallback's cost.
                None => match self.command(target, retry.is_none()) {
                    Ok(report) => {
                        // A direct separation fits the mesh to its wall (and the string's aspect
                        // bound), which may change the element count.
                        mesh.note_elements((
                            self.cylinder.config.radial_elements,
                            self.cylinder.config.axial_elements,
                        ));
                        report
                    }
                    Err(e) => {
                        let Some(next) = retry else { return Err(e) };
                        mesh.record_insufficient(mesh.axial);
                        failures += 1;
                        if self.restart_on(&mut mesh, &mut start, next, target).is_err() {
                            return Err(e);
                        }
                        last_error = Some(e);
                        continue;
                    }
                },
            };
            let estimate =
                match self.estimator.get_or_insert_with(Estimator::default).estimate(&self.cylinder) {
                    Ok(estimate) => estimate,
                    // The refined solve broke down (an element inverted in its Newton step): the
                    // mesh is far too coarse for this state.
                    Err(e) => {
                        let Some(next) = mesh.after_failure(failures) else { return Err(e) };
                        last_error = Some(e);
                        refitted = true;
                        carried = self.refine_to(&mut mesh, &mut start, next, target, report)?;
                        continue;
                    }
                };
            let amplitude = self.answer(&report.last).amplitude;
            match mesh.judge(&estimate, report.last.tension, amplitude) {
                Verdict::Met { coarsen_radial, coarsen_axial } => {
                    mesh.age();
                    let homogeneous = !self.separated(&report.last);
                    if homogeneous || coarsen_radial || coarsen_axial < 1.0 {
                        mesh.set_counts(mesh.coarsened(homogeneous, coarsen_radial, coarsen_axial));
                    }
                    self.adaptive = Some(mesh);
                    return Ok((report, Some(estimate)));
                }
                Verdict::Refine(None) => {
                    mesh.age();
                    self.adaptive = Some(mesh);
                    return Ok((report, Some(estimate)));
                }
                Verdict::Refine(Some(next)) => {
                    if next.1 > mesh.axial {
                        mesh.record_insufficient(mesh.axial);
                    }
                    // First the same counts refitted to the state the command reached (its walls
                    // moved), when that moves the mesh.
                    let same = (mesh.radial, mesh.axial);
                    if !refitted
                        && let Ok(Some(step)) = self.fit_mesh(&mut mesh, same.0, same.1, target)
                        && self.cylinder.verdict(&step.newton)?
                    {
                        refitted = true;
                        report.newton_iterations += step.newton.iterations;
                        report.last = step;
                        carried = Some(report);
                        continue;
                    }
                    refitted = true;
                    carried = self.refine_to(&mut mesh, &mut start, next, target, report)?;
                }
            }
        }
        Err(last_error.unwrap_or(FemError::NoStableState {
            stretch: target,
            reason: format!("the adaptive mesh did not settle in {MAX_ROUNDS} rounds"),
        }))
    }

    /// The converged state of `report` moved onto `next` counts and re-solved there: the report
    /// carried on if that is a stable state; if not (the coarse mesh misjudged the path), the
    /// command restarts from `start` on the finer mesh (`None`).
    fn refine_to(
        &mut self,
        mesh: &mut AdaptiveMesh,
        start: &mut Cylinder,
        next: (usize, usize),
        target: f64,
        mut report: FemCommandReport,
    ) -> Result<Option<FemCommandReport>, FemError> {
        let refined = match self.fit_mesh(mesh, next.0, next.1, target) {
            Ok(Some(step)) if self.cylinder.verdict(&step.newton)? => Some(step),
            Ok(None) => Some(report.last.clone()),
            _ => None,
        };
        match refined {
            Some(step) => {
                report.newton_iterations += step.newton.iterations;
                report.last = step;
                Ok(Some(report))
            }
            None => {
                self.restart_on(mesh, start, next, target)?;
                Ok(None)
            }
        }
    }

    /// Back to the command's start, moved onto `next` counts (the command is then redone there).
    fn restart_on(
        &mut self,
        mesh: &mut AdaptiveMesh,
        start: &mut Cylinder,
        next: (usize, usize),
        target: f64,
    ) -> Result<(), FemError> {
        mesh.set_counts(next);
        self.cylinder = start.clone();
        if self.fit_mesh(mesh, next.0, next.1, target).is_err() {
            // The start interpolated onto the refitted nodes did not re-solve: the nested
            // refinement of its own mesh carries it exactly (`after_failure` doubles the axial
            // count), a closer start.
            if next.0 != start.config().radial_elements {
                return Err(FemError::NoStableState {
                    stretch: start.stretch(),
                    reason: "the command's start did not re-solve on a finer mesh".into(),
                });
            }
            let mut nested = start.refined(false, true, None)?;
            nested.relax()?;
            mesh.note_elements((nested.config.radial_elements, nested.config.axial_elements));
            self.cylinder = nested;
        }
        *start = self.cylinder.clone();
        Ok(())
    }

    pub fn cylinder(&self) -> &Cylinder {
        &self.cylinder
    }

    /// The record of the last successful command.
    pub fn last_report(&self) -> Option<&FemCommandReport> {
        self.last_report.as_ref()
    }

    /// Surface radius spread above which a state counts as phase-separated: `1e-3` of the
    /// theory's amplitude (`1e-6 a` without phase separation).
    fn separation_threshold(&self) -> f64 {
        self.coexistence.map_or(1e-6, |co| 1e-3 * co.amplitude)
    }

    /// Whether the state of `step` is phase-separated.
    fn separated(&self, step: &FemStep) -> bool {
        step.radius_max - step.radius_min > self.separation_threshold()
    }

    /// Whether the cylinder's current state is phase-separated.
    fn separated_now(&self) -> bool {
        radius_spread(&self.cylinder) > self.separation_threshold()
    }

    /// The phase-separated state a homogeneous cylinder that has lost stability at `stretch`
    /// snaps to, solved directly from the 1-D model's continuum wall placed by the lever rule:
    /// `Some` if Newton converges from it to a stable state with the bead at the mirror plane.
    /// Inside the plateau that state is the cylinder's one stable separated state with its bead
    /// there (the wall's place is fixed by the lever rule and the finite-`L` wall energy), the
    /// same state the arc-length continuation reaches at the end of its path (the cycles of
    /// tests/fem.rs land on the same tension to 1e-9 either way); the continuation remains where
    /// this fails. At Gamma 20 the continuation took 299 points of the curve (2,273 corrector
    /// iterations) for the unloading jump. On failure the state is left as it was.
    fn separate_from_wall(&mut self, stretch: f64) -> Option<FemStep> {
        let co = self.coexistence?;
        if !(stretch > co.lambda1 && stretch < co.lambda2) {
            return None;
        }
        let gamma = self.cylinder.gamma();
        if gamma <= DIRECT_SEPARATION_GAMMA {
            let wall = self.continuum.clone()?;
            return self.separate_on_fitted_mesh(wall, stretch, true);
        }
        let kept = self.cylinder.clone();
        let solved = self.separate_along_gamma(co, stretch);
        if solved.is_none() {
            self.cylinder = kept;
        }
        solved
    }

    /// [`Self::separate_from_wall`] at the `Gamma` of the 1-D `wall` (the cylinder's): Newton from
    /// the wall placed by the lever rule, on a mesh fitted to it, and the
    /// pseudo-transient continuation where Newton fails (if `pseudo_transient`). On failure the
    /// state is left as it was.
    fn separate_on_fitted_mesh(
        &mut self,
        wall: std::sync::Arc<ContinuumWall>,
        stretch: f64,
        pseudo_transient: bool,
    ) -> Option<FemStep> {
        let half = 0.5 * self.cylinder.config.length;
        let bead = wall.centre_for(stretch, half);
        let profile = move |z: f64| wall.stretch_at(z - bead);
        // The mesh fitted to the ansatz (its wall, and the aspect bound in the string), as the
        // adaptive mesh would fit it to the separated state: on the homogeneous state's uniform
        // mesh a wall of Gamma 20 (0.48 a) spans two elements and Newton does not converge.
        // The cylinder's own counts (a retry of the command has already made them finer than
        // the adaptive mesh's, which is updated when the command is answered).
        let (nr, nz) = (self.cylinder.config.radial_elements, self.cylinder.config.axial_elements);
        let mut fitted = if self.adaptive.is_some() {
            // The on-axis stretch of the ansatz: the profile scaled to the mean `stretch`, as
            // `solve_from_ansatz` scales it (the profile's own mean is close to it already).
            let samples = 1000;
            let shape: Vec<(f64, f64)> = (0..samples)
                .map(|i| {
                    let z = (i as f64 + 0.5) * half / samples as f64;
                    (z, profile(z))
                })
                .collect();
            let scale = stretch * samples as f64 / shape.iter().map(|s| s.1).sum::<f64>();
            let axis: Vec<(f64, f64)> = shape.into_iter().map(|(z, l)| (z, scale * l)).collect();
            let (r_bounds, z_bounds, kappa) = self.fitted_bounds(&axis, 0.0, nr, nz);
            let mut fitted = self.cylinder.on_mesh(r_bounds, z_bounds, Some(&self.cylinder)).ok()?;
            fitted.set_stabilisation(kappa).ok()?;
            fitted
        } else {
            self.cylinder.clone()
        };
        let solved = if pseudo_transient {
            fitted.solve_from_ansatz(stretch, profile)
        } else {
            fitted.newton_from_ansatz(stretch, profile)
        }
        .ok()?;
        let landed = fitted.verdict(&solved.newton).unwrap_or(false)
            && fitted.mode_amplitude(&fitted.state) > 0.0
            && self.separated(&solved);
        landed.then(|| {
            fitted.previous = None;
            self.cylinder = fitted;
            solved
        })
    }

    /// [`Self::separate_from_wall`] above [`DIRECT_SEPARATION_GAMMA`]: separated there, then
    /// continued in `Gamma` to the cylinder's `Gamma` (the path of [`super::gamma_path`]) at the
    /// lever rule's string fraction of `stretch`, and along the separated branch to `stretch`
    /// where that fraction had to be moved to keep either phase at least [`MIN_PHASE_LENGTH`]
    /// long (a shorter one has no separated state at the start's `Gamma`; along the path in
    /// `Gamma` a moving fraction cost 5-10 times the steps at Gamma 100). Steps in `ln Gamma`
    /// double after an easy step; a failed step is retried once on the adaptive mesh refitted to
    /// the state, then halved. The answer is accepted as the direct separation's is. On failure
    /// the cylinder is left anywhere on the path (the caller restores it).
    fn separate_along_gamma(&mut self, co: Coexistence, stretch: f64) -> Option<FemStep> {
        let material = self.cylinder.config.material;
        let gamma = self.cylinder.gamma();
        let half = 0.5 * self.cylinder.config.length;
        let fraction = (stretch - co.lambda1) / (co.lambda2 - co.lambda1);
        let margin = (MIN_PHASE_LENGTH / half).min(0.5);
        let start_fraction = fraction.clamp(margin, 1.0 - margin);
        let start_gamma = DIRECT_SEPARATION_GAMMA;
        let (ln_start, ln_end) = (start_gamma.ln(), gamma.ln());
        // The path's `Gamma` and stretch at `u` in [0, 1].
        let on_path = |u: f64| -> Option<(f64, f64)> {
            let g = (ln_start + u * (ln_end - ln_start)).exp();
            let c = Theory::with_material(g, material).ok()?.coexistence()?;
            Some((g, c.lambda1 + start_fraction * (c.lambda2 - c.lambda1)))
        };
        // Where the path in `Gamma` ends: the command's stretch, or the start's fraction's.
        let path_end = if start_fraction == fraction {
            stretch
        } else {
            co.lambda1 + start_fraction * (co.lambda2 - co.lambda1)
        };
        let (_, start_stretch) = on_path(0.0)?;
        let start_wall =
            ContinuumWall::with_material(start_gamma, GradientCoefficient::NeoHookean, material).ok()?;
        self.cylinder.set_gamma(start_gamma).ok()?;
        let mut last = self.separate_on_fitted_mesh(std::sync::Arc::new(start_wall), start_stretch, false)?;
        let mut iterations = last.newton.iterations;
        let counts = (self.cylinder.config.radial_elements, self.cylinder.config.axial_elements);
        let mut u = 0.0;
        let mut du = GAMMA_PATH_STEP.0 / (ln_end - ln_start);
        // The state one step back on the current mesh and that step's length, for the secant.
        let mut back: Option<(Vec<f64>, f64)> = None;
        // Whether the mesh has been refitted since the last step (a refit moves the wall's
        // elements to where it has gone, but loses the secant, so it waits for a failed step).
        let mut refitted = false;
        while u < 1.0 {
            let next = (u + du).min(1.0);
            let (g, s) = if next == 1.0 { (gamma, path_end) } else { on_path(next)? };
            let here = self.cylinder.state.clone();
            let secant = back.as_ref().map(|(x0, h)| (x0.as_slice(), (next - u) / h));
            match self.cylinder.step_in_gamma(g, s, secant) {
                Ok(step) if self.separated(&step) => {
                    iterations += step.newton.iterations;
                    back = Some((here, next - u));
                    u = next;
                    refitted = false;
                    if step.newton.iterations <= GAMMA_PATH_EASY {
                        du = (2.0 * du).min(GAMMA_PATH_STEP.2 / (ln_end - ln_start));
                    }
                    last = step;
                }
                _ => {
                    if !refitted
                        && let Some(mut mesh) = self.adaptive
                        && let Ok(Some(step)) =
                            self.fit_mesh(&mut mesh, counts.0, counts.1, self.cylinder.stretch)
                    {
                        iterations += step.newton.iterations;
                        back = None;
                        refitted = true;
                        continue;
                    }
                    du *= 0.5;
                    if du * (ln_end - ln_start) < GAMMA_PATH_STEP.1 {
                        return None;
                    }
                }
            }
        }
        // The mesh fitted to the state reached and to the walls' sweep on to `stretch`.
        if let Some(mut mesh) = self.adaptive
            && let Ok(Some(step)) = self.fit_mesh(&mut mesh, counts.0, counts.1, stretch)
        {
            iterations += step.newton.iterations;
            last = step;
        }
        if path_end != stretch {
            last = self.follow_separated_branch(stretch, counts, &mut iterations)?;
        }
        let landed = self.cylinder.is_stable().unwrap_or(false)
            && self.cylinder.mode_amplitude(&self.cylinder.state) > 0.0
            && self.separated(&last);
        last.newton.iterations = iterations;
        landed.then_some(last)
    }

    /// From a separated state along its branch to `stretch` in the command's sub-steps, the
    /// adaptive mesh (`counts`) refitted where a sub-step fails (the wall outran its elements) and
    /// at the end; `None` where the branch is lost.
    fn follow_separated_branch(
        &mut self,
        stretch: f64,
        counts: (usize, usize),
        iterations: &mut usize,
    ) -> Option<FemStep> {
        let substeps = substeps(self.cylinder.stretch, stretch);
        let mut last = None;
        let mut i = 0;
        let mut refitted = false;
        while i < substeps.len() {
            let s = substeps[i];
            match self.cylinder.step_to_with(s, MAX_HALVINGS_ON_BRANCH) {
                Ok(step) if self.separated(&step) => {
                    *iterations += step.newton.iterations;
                    last = Some(step);
                    refitted = false;
                    i += 1;
                }
                _ if !refitted => {
                    let mut mesh = self.adaptive?;
                    let step = self.fit_mesh(&mut mesh, counts.0, counts.1, stretch).ok()??;
                    *iterations += step.newton.iterations;
                    refitted = true;
                }
                _ => return None,
            }
        }
        if let Some(mut mesh) = self.adaptive
            && let Ok(Some(step)) = self.fit_mesh(&mut mesh, counts.0, counts.1, stretch)
        {
            *iterations += step.newton.iterations;
            last = Some(step);
        }
        last
    }

    /// The sub-step to `stretch` of a command to `target` again, on the adaptive mesh refitted to
    /// the current state: `Some` if it lands on a stable separated state; otherwise the state is
    /// left as it was.
    fn refit_and_retry(&mut self, stretch: f64, target: f64) -> Option<FemStep> {
        let mut mesh = self.adaptive?;
        let kept = self.cylinder.clone();
        let counts = (self.cylinder.config.radial_elements, mesh.axial);
        let landed =
            match self.fit_mesh(&mut mesh, counts.0, counts.1, target) {
                Ok(Some(_)) => self.cylinder.step_to_with(stretch, 2).ok().filter(|step| {
                    self.separated(step) && self.cylinder.verdict(&step.newton).unwrap_or(false)
                }),
                _ => None,
            };
        if landed.is_none() {
            self.cylinder = kept;
        }
        landed
    }

    /// The sub-step to `stretch` again in [`BRANCH_END_SUBSTEPS`] equal steps in `ln lambda`,
    /// each allowed two halvings: `Some` if it lands on a stable separated state; otherwise the
    /// state is left as it was. Where the branch has ended this costs the march to its fold
    /// and three failed Newton solves there, not the halvings of the full sub-step again.
    fn follow_in_finer_steps(&mut self, stretch: f64) -> Option<FemStep> {
        let kept = self.cylinder.clone();
        let from = self.cylinder.stretch;
        let mut last = None;
        for i in 1..=BRANCH_END_SUBSTEPS {
            let next = if i == BRANCH_END_SUBSTEPS {
                stretch
            } else {
                from * (stretch / from).powf(i as f64 / BRANCH_END_SUBSTEPS as f64)
            };
            match self.cylinder.step_to_with(next, 2) {
                Ok(step) if self.separated(&step) => last = Some(step),
                _ => {
                    last = None;
                    break;
                }
            }
        }
        let landed = last.filter(|step| self.cylinder.verdict(&step.newton).unwrap_or(false));
        if landed.is_none() {
            self.cylinder = kept;
        }
        landed
    }

    /// The homogeneous state at `stretch` on the current mesh if it is stable: its step and
    /// state (the cylinder's own state is left as it was, so the caller decides whether to take it).
    fn stable_homogeneous(&mut self, stretch: f64) -> Result<Option<(FemStep, Vec<f64>)>, FemError> {
        let kept = (self.cylinder.state.clone(), self.cylinder.stretch, self.cylinder.previous.take());
        let solved = self
            .cylinder
            .solve_from_ansatz(stretch, |_| 1.0)
            .and_then(|step| Ok(self.cylinder.is_stable()?.then(|| (step, self.cylinder.state.clone()))));
        (self.cylinder.state, self.cylinder.stretch, self.cylinder.previous) = kept;
        solved
    }

    /// Solves the jump candidates at `stretch` and keeps the stable one of lowest energy.
    fn jump(&mut self, stretch: f64, from_separated: bool) -> Result<FemStep, FemError> {
        let saddle = (self.cylinder.state.clone(), self.cylinder.stretch);
        let mut best: Option<(FemStep, Vec<f64>)> = None;
        let from_separated = from_separated
            || self.coexistence.is_none_or(|co| stretch <= co.lambda1 || stretch >= co.lambda2);
        let mut last_error = None;
        // Candidates: (ansatz stretch, profile). A separated start solved at the target directly,
        // and, as the fallback, solved mid-plateau (where the ansatz is closest to the solution)
        // and continued along the separated branch to the target: the ansatz neglects the shear,
        // and near the ends of the plateau Newton from it can run into inverted elements.
        // A separated branch that ends goes homogeneous; a homogeneous one that loses stability
        // separates (its own ansatz would only find the saddle again).
        let mut candidates: Vec<Candidate> = Vec::new();
        if from_separated {
            candidates.push((stretch, Box::new(|_| 1.0)));
        } else if let Some(co) = self.coexistence
            && stretch > co.lambda1
            && stretch < co.lambda2
        {
            let half = 0.5 * self.cylinder.config.length;
            let mid = 0.5 * (co.lambda1 + co.lambda2);
            // First the exact continuum wall of the 1-D model (no width to choose; Newton
            // converges from it on every mesh of the bench but 1 x 20), at the target and
            // mid-plateau. Newton from a tanh ansatz is sensitive to its width (at Gamma = 10,
            // L = 40, 2 x 40 it converges from half-widths 0.8-1.0 a only): a few are tried after.
            if let Some(wall) = &self.continuum {
                for start in [stretch, mid] {
                    let bead = wall.centre_for(start, half);
                    let wall = wall.clone();
                    candidates.push((start, Box::new(move |z: f64| wall.stretch_at(z - bead))));
                }
            }
            for (start, factor) in [(stretch, 1.0), (mid, 1.0), (stretch, 1.25), (mid, 1.25), (mid, 0.8)] {
                let w = factor * self.wall_half_width;
                let bead = (co.lambda2 - start) / (co.lambda2 - co.lambda1) * half;
                candidates.push((
                    start,
                    Box::new(move |z: f64| {
                        co.lambda1 + (co.lambda2 - co.lambda1) * 0.5 * (1.0 + ((z - bead) / w).tanh())
                    }),
                ));
            }
        }
        for (start, profile) in &candidates {
            if best.is_some() {
                break;
            }
            self.cylinder.state.clone_from(&saddle.0);
            self.cylinder.stretch = saddle.1;
            let solved = self
                .cylinder
                .solve_from_ansatz(*start, profile)
                .and_then(|step| if *start == stretch { Ok(step) } else { self.cylinder.step_to(stretch) });
            match solved {
                Ok(step) => match self.cylinder.is_stable() {
                    Ok(true) => best = Some((step, self.cylinder.state.clone())),
                    Ok(false) => {}
                    Err(e) => last_error = Some(e),
                },
                Err(e) => last_error = Some(e),
            }
        }
        match best {
            Some((step, state)) => {
                self.cylinder.state = state;
                self.cylinder.stretch = stretch;
                self.cylinder.previous = None;
                Ok(step)
            }
            None => {
                self.cylinder.state = saddle.0;
                self.cylinder.stretch = saddle.1;
                self.cylinder.previous = None;
                Err(FemError::NoStableState {
                    stretch,
                    reason: last_error
                        .map_or("no candidate applies".into(), |e| format!("last candidate: {e}")),
                })
            }
        }
    }

    /// One command: sub-steps with stability checks (see the module docs); `ansatz`: whether a
    /// jump the continuation cannot make is tried from the ansatz (step 5).
    fn command(&mut self, target: f64, ansatz: bool) -> Result<FemCommandReport, FemError> {
        let from = self.cylinder.stretch;
        let substeps = substeps(from, target);
        let count = substeps.len();
        let mut jumps = 0;
        let mut direct_jumps = 0;
        let mut ansatz_jumps = 0;
        let mut arc_steps = 0;
        let mut arcs = Vec::new();
        let mut newton_iterations = 0;
        let mut last = None;
        for stretch in substeps {
            let from_separated = self.separated_now();
            // Sub-steps are already small: two halvings, then the branch is taken to have ended.
            // The stability verdict of Newton's last factorisation (one correction before the
            // converged state) saves a factorisation per sub-step; a fresh one when Newton
            // did not need to iterate.
            let stable_before = (self.cylinder.state.clone(), self.cylinder.stretch);
            let outcome = match self.cylinder.step_to_with(stretch, 2) {
                Ok(step) if self.cylinder.verdict(&step.newton)? => Ok(step),
                Ok(_) => Err(None),
                Err(e) => Err(Some(e)),
            };
            let step = match outcome {
                Ok(step) => step,
                // Unstable, or the branch has ended (a fold: no equilibrium continues it, so
                // Newton fails however small the step): follow the equilibrium curve from the
                // last stable state to the next stable state at this stretch.
                Err(branch_ended) => {
                    self.cylinder.state = stable_before.0;
                    self.cylinder.stretch = stable_before.1;
                    self.cylinder.previous = None;
                    // A separated branch that cannot be followed where the homogeneous state is
                    // unstable has not ended: the cylinder must stay separated there, and what
                    // stopped Newton is the mesh (a wall pinned by its elements makes folds of the
                    // discrete branch that the continuum one does not have). A finer mesh follows
                    // it for a fraction of the continuation's cost, and without the pinning's
                    // error in the answer.
                    let homogeneous = if from_separated { self.stable_homogeneous(stretch)? } else { None };
                    // Where the homogeneous state is stable the branch may have ended (the finite
                    // cylinder's fold, Gamma 50 at 14.7) or only outrun a long sub-step: followed
                    // in finer steps first. The homogeneous string is metastable over half of
                    // Gamma 50's plateau (8.6 to 18.9): without this, a sub-step of 0.5 from
                    // 11.2 lost to it a bead 40% of the cylinder long, on a branch that steps of
                    // 0.1 follow to 14.67.
                    if from_separated
                        && homogeneous.is_some()
                        && let Some(step) = self.follow_in_finer_steps(stretch)
                    {
                        newton_iterations += step.newton.iterations;
                        last = Some(step);
                        continue;
                    }
                    // A separated branch lost on an adaptive mesh fitted at the command's start:
                    // the wall has moved out of its elements over the sub-steps (Gamma 100 on
                    // loading, 62 sub-steps from 0.046 to 0.994; Gamma 50 from rest to 11.15,
                    // where the homogeneous string is metastable). Refitted to the last stable
                    // state and the sub-step retried. Where the homogeneous state is stable only
                    // in a long command: at a fold a command of a cycle crosses, the refit costs
                    // seconds and finds nothing (Gamma 100's cycle: 57 s without, 73 s with).
                    if from_separated
                        && (homogeneous.is_none() || (stretch / from).ln().abs() > LONG_COMMAND_LOG)
                        && let Some(step) = self.refit_and_retry(stretch, target)
                    {
                        newton_iterations += step.newton.iterations;
                        last = Some(step);
                        continue;
                    }
                    // Inside the plateau the stable separated state with the bead at the mirror
                    // plane is what the direct separation solves for, from scratch: where the
                    // branch is lost from a neighbouring state (Gamma 50 at 8.0, one sub-step
                    // after its separation at 8.28, on the separation's own mesh), it is found
                    // again directly.
                    if self.direct_jumps
                        && from_separated
                        && homogeneous.is_none()
                        && let Some(step) = self.separate_from_wall(stretch)
                    {
                        jumps += 1;
                        direct_jumps += 1;
                        newton_iterations += step.newton.iterations;
                        last = Some(step);
                        continue;
                    }
                    if !ansatz && from_separated && homogeneous.is_none() {
                        return Err(FemError::NoStableState {
                            stretch,
                            reason: format!(
                                "the separated branch could not be followed on {} x {} elements ({}) where the \
                                 homogeneous state is unstable: the mesh pins the wall",
                                self.cylinder.config.radial_elements,
                                self.cylinder.config.axial_elements,
                                branch_ended.map_or("it lost stability".into(), |e| e.to_string())
                            ),
                        });
                    }
                    jumps += 1;
                    if self.direct_jumps
                        && !from_separated
                        && let Some(step) = self.separate_from_wall(stretch)
                    {
                        direct_jumps += 1;
                        newton_iterations += step.newton.iterations;
                        last = Some(step);
                        continue;
                    }
                    // A separated branch that ends where the homogeneous state is stable (its
                    // fold near either end of the plateau; Newton from the translated wall found
                    // no separated state at this stretch): the homogeneous state, which is where
                    // the continuation lands. (Newton from the continuum wall as a second opinion
                    // fails there too, and its pseudo-transient fallback cost 12 s at Gamma 10.)
                    if self.direct_jumps
                        && let Some((step, state)) = homogeneous
                        && !self.separated(&step)
                    {
                        self.cylinder.state = state;
                        self.cylinder.stretch = stretch;
                        self.cylinder.previous = None;
                        direct_jumps += 1;
                        newton_iterations += step.newton.iterations;
                        last = Some(step);
                        continue;
                    }
                    match self.cylinder.continue_to_stable(stretch, self.imperfection) {
                        Ok((step, arc)) => {
                            arc_steps += arc.steps;
                            arcs.push(arc);
                            newton_iterations += arc.iterations;
                            step
                        }
                        Err(arc_error) if !ansatz => {
                            return Err(FemError::NoStableState {
                                stretch,
                                reason: format!("the equilibrium path could not be followed ({arc_error})"),
                            });
                        }
                        Err(arc_error) => {
                            ansatz_jumps += 1;
                            self.jump(stretch, from_separated).map_err(|e| FemError::NoStableState {
                                stretch,
                                reason: format!(
                                    "{}the equilibrium path could not be followed ({arc_error}), and the \
                                     ansatz fallback failed ({})",
                                    branch_ended
                                        .map_or(String::new(), |b| format!("the branch ended ({b}); ")),
                                    match e {
                                        FemError::NoStableState { reason, .. } => reason,
                                        other => other.to_string(),
                                    }
                                ),
                            })?
                        }
                    }
                }
            };
            newton_iterations += step.newton.iterations;
            last = Some(step);
        }
        Ok(FemCommandReport {
            substeps: count,
            jumps,
            direct_jumps,
            ansatz_jumps,
            arc_steps,
            arcs,
            newton_iterations,
            last: last.expect("at least one sub-step"),
        })
    }

    fn answer(&self, step: &FemStep) -> StepAnswer {
        let separated = self.separated(step);
        let axis = self.cylinder.axis_stretch();
        let half = 0.5 * self.cylinder.config.length;
        let bead_fraction = if separated {
            let (lo, hi) = (axis[0].1, axis[axis.len() - 1].1);
            let mid = 0.5 * (lo + hi);
            axis.windows(2).find(|w| (w[0].1 - mid) * (w[1].1 - mid) <= 0.0).map_or(0.0, |w| {
                let t = (mid - w[0].1) / (w[1].1 - w[0].1);
                (w[0].0 + t * (w[1].0 - w[0].0)) / half
            })
        } else {
            self.theory.homogeneous_bead_fraction(step.stretch)
        };
        let surface = self.cylinder.surface();
        // On-axis stretch at the surface nodes' heights (the axis difference quotients sit at
        // the node midpoints; the ends take their neighbour's value).
        let mut stretch = Vec::with_capacity(surface.len());
        for j in 0..surface.len() {
            let left = if j > 0 { Some(axis[j - 1].1) } else { None };
            let right = axis.get(j).map(|a| a.1);
            stretch.push(match (left, right) {
                (Some(l), Some(r)) => 0.5 * (l + r),
                (Some(l), None) => l,
                (None, Some(r)) => r,
                (None, None) => step.stretch,
            });
        }
        StepAnswer {
            stretch: step.stretch,
            tension: step.tension,
            amplitude: if separated { step.radius_max - step.radius_min } else { 0.0 },
            bead_fraction,
            phase: if separated { Phase::Separated } else { Phase::Homogeneous },
            newton_iterations: step.newton.iterations as u32,
            residual: step.newton.residual,
            profile: Some(AxialProfile {
                z: surface.iter().map(|s| s.0).collect(),
                radius: surface.iter().map(|s| s.1).collect(),
                stretch,
                pressure: self.cylinder.axis_pressure(),
            }),
            error_estimate: None,
        }
    }
}

/// Largest change of `ln lambda` of one Newton iteration under load (a trust region: near a fold
/// the bordered step `dT / (dT/dlambda)` is long, and a landing beyond the enthalpy barrier would
/// skip the snap-through's detection).
pub const LOAD_NEWTON_STEP: f64 = 0.02;
/// Largest change of `ln lambda` of one load-controlled solve: a tension sub-step is sized to move
/// the stretch by at most [`MAX_LOG_STEP`], so a solve that wanders further has left its branch.
pub const LOAD_MOVE: f64 = 2.0 * MAX_LOG_STEP;
/// The tension sub-step below which a failed sub-step is taken as the end of the branch (a fold
/// between the last held tension and the next), relative to `max(1, |T|)`: the resolution of the
/// snap-through's tension.
pub const LOAD_TENSION_RESOLUTION: f64 = 1e-6;
/// Tension sub-steps of one command before it gives up (a ramp sized by the stretch it moves:
/// 0.05 in `ln lambda` each).
pub const MAX_TENSION_SUBSTEPS: usize = 2000;
/// Stretch steps of [`MAX_LOG_STEP`] a snap-through may march (Gamma 10: about 45 from
/// `lambda_-` to the string's state at `T_max`).
pub const MAX_MARCH_STEPS: usize = 400;

/// One snap-through under load: the branch held up to `held` and ended before `at`; the
/// stretch-controlled march from the last held state found the stable state at `at`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoadSnap {
    /// Last tension the branch held, in `pi mu a^2` (`NaN` when the command started from a state
    /// the load cannot hold, e.g. a separated one left by stretch control).
    pub held: f64,
    /// The tension the cylinder snapped at (within [`LOAD_TENSION_RESOLUTION`] of `held`).
    pub at: f64,
    pub from_stretch: f64,
    pub to_stretch: f64,
    /// Stretch-controlled steps of the march.
    pub march_steps: usize,
    /// Of the march's states, how many were phase-separated (the finite cylinder passes through
    /// its separated branch, unstable under load, on the way).
    pub separated_on_the_way: usize,
}

/// What one tension command did, besides the rig's answer.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FemLoadReport {
    /// Imposed tension, in `pi mu a^2`.
    pub tension: f64,
    /// The grip force of the answer's state (equal to `tension` to the solver's tolerance).
    pub grip_force: f64,
    /// Tension sub-steps accepted on a branch.
    pub substeps: usize,
    /// Sub-steps that failed and were halved (near a fold).
    pub halvings: usize,
    pub snaps: Vec<LoadSnap>,
    pub newton_iterations: usize,
    /// The answer's stability under load (`slope > 0` and stable under stretch).
    pub stability: LoadStability,
    /// Estimated absolute error of the answer's mean stretch: the estimator's tension error over
    /// `dT/dlambda` (the error at fixed tension, to first order); `None` without an estimate.
    /// Exactly 0 for a homogeneous answer (the patch test).
    pub stretch_error: Option<f64>,
    pub last: FemStep,
}

impl FemModel {
    /// The record of the last successful tension command.
    pub fn last_load_report(&self) -> Option<&FemLoadReport> {
        self.last_load_report.as_ref()
    }

    /// One tension command: a quasi-static ramp from the current grip force to `tension` in
    /// sub-steps, each a load-controlled Newton solve from the last state ([`Cylinder::solve_at_tension`])
    /// accepted only if the state is stable under load; a sub-step that fails is halved down to
    /// [`LOAD_TENSION_RESOLUTION`], below which the branch has ended (a fold: the tension maximum
    /// on loading, the minimum on unloading) and the cylinder snaps through ([`Self::snap`]). A
    /// sub-step moves the stretch by about [`MAX_LOG_STEP`] (`dT = dT/dlambda lambda MAX_LOG_STEP`),
    /// as a stretch command's sub-step does. On error the caller restores the state.
    fn command_at_tension(&mut self, tension: f64) -> Result<FemLoadReport, FemError> {
        let resolution = LOAD_TENSION_RESOLUTION * tension.abs().max(1.0);
        let mut now = self.cylinder.tension()?;
        let mut stability = self.cylinder.load_stability()?;
        let mut report = FemLoadReport {
            tension,
            grip_force: f64::NAN,
            substeps: 0,
            halvings: 0,
            snaps: Vec::new(),
            newton_iterations: 0,
            stability,
            stretch_error: None,
            last: self.cylinder.report(
                super::NewtonReport { iterations: 0, residual: 0.0, damped_steps: 0, stable: None },
                0,
            )?,
        };
        let mut last: Option<LoadSolve> = None;
        if !stability.stable_under_load() {
            // A state the load cannot hold (left by stretch control: separated, or homogeneous
            // between the spinodals): it goes at once, towards the imposed tension.
            let (solve, snap) = self.snap(f64::NAN, now, tension)?;
            report.snaps.push(snap);
            report.newton_iterations += solve.step.newton.iterations;
            (now, stability) = (tension, solve.stability);
            last = Some(solve);
        }
        let mut cap = f64::INFINITY;
        while now != tension {
            if report.substeps + report.halvings >= MAX_TENSION_SUBSTEPS {
                return Err(FemError::NoStableStateAtTension {
                    tension,
                    reason: format!(
                        "the ramp from {now} needs more than {MAX_TENSION_SUBSTEPS} sub-steps (each moves ln lambda by \
                         at most {MAX_LOG_STEP})"
                    ),
                });
            }
            let size = (stability.slope * self.cylinder.stretch() * MAX_LOG_STEP).max(resolution).min(cap);
            let next =
                if (tension - now).abs() <= size { tension } else { now + size.copysign(tension - now) };
            let kept = self.cylinder.clone();
            match self.cylinder.solve_at_tension(next, LOAD_NEWTON_STEP, LOAD_MOVE) {
                Ok(solve) if solve.stability.stable_under_load() => {
                    report.substeps += 1;
                    report.newton_iterations += solve.step.newton.iterations;
                    (now, stability) = (next, solve.stability);
                    last = Some(solve);
                }
                _ => {
                    self.cylinder = kept;
                    if (next - now).abs() > resolution {
                        report.halvings += 1;
                        cap = 0.5 * (next - now).abs();
                        continue;
                    }
                    // No stable state next to the last one within the resolution: the branch has
                    // ended between `now` and `next`.
                    let (solve, snap) = self.snap(now, now, next)?;
                    report.snaps.push(snap);
                    report.newton_iterations += solve.step.newton.iterations;
                    (now, stability) = (next, solve.stability);
                    last = Some(solve);
                    cap = f64::INFINITY;
                }
            }
        }
        let solve = match last {
            Some(solve) => solve,
            // Already at the tension (a repeated command): the state re-solved in place.
            None => self.cylinder.solve_at_tension(tension, LOAD_NEWTON_STEP, LOAD_MOVE)?,
        };
        report.grip_force = solve.step.tension;
        report.stability = solve.stability;
        report.last = solve.step;
        Ok(report)
    }

    /// The snap-through from the current state, which holds `held` (`NaN`: none) but no state
    /// next to it holds `at`: the stable state at `at` found by stretch control. The march steps
    /// the mean stretch by [`MAX_LOG_STEP`] (up if `at` is above the current grip force
    /// `now`, down otherwise) with the stretch-controlled path following (its jumps included:
    /// the finite cylinder passes through its separated branch), until the grip force has come
    /// back to `at` on a state stable under load; Newton under load then solves the crossing from
    /// there. The state before the march is not kept (the caller restores on error).
    fn snap(&mut self, held: f64, now: f64, at: f64) -> Result<(LoadSolve, LoadSnap), FemError> {
        let direction = if at >= now { 1.0 } else { -1.0 };
        let from_stretch = self.cylinder.stretch();
        let mut separated_on_the_way = 0;
        for march_steps in 1..=MAX_MARCH_STEPS {
            let next = self.cylinder.stretch() * (direction * MAX_LOG_STEP).exp();
            if self.theory.check_stretch(next).is_err() {
                return Err(FemError::NoStableStateAtTension {
                    tension: at,
                    reason: format!(
                        "no state stable under load between stretch {from_stretch} and the model's limit {}",
                        self.cylinder.stretch()
                    ),
                });
            }
            let step = if self.adaptive.is_some() {
                self.solve_command(next)?.0.last
            } else {
                self.command(next, true)?.last
            };
            if self.separated(&step) {
                separated_on_the_way += 1;
            }
            if (step.tension - at) * direction < 0.0 {
                continue;
            }
            if !self.cylinder.load_stability()?.stable_under_load() {
                continue;
            }
            // Past the imposed tension on a branch stable under load: the crossing lies within
            // the last march step.
            let kept = self.cylinder.clone();
            match self.cylinder.solve_at_tension(at, LOAD_NEWTON_STEP, LOAD_MOVE) {
                Ok(solve) if solve.stability.stable_under_load() => {
                    let snap = LoadSnap {
                        held,
                        at,
                        from_stretch,
                        to_stretch: self.cylinder.stretch(),
                        march_steps,
                        separated_on_the_way,
                    };
                    return Ok((solve, snap));
                }
                _ => self.cylinder = kept,
            }
        }
        Err(FemError::NoStableStateAtTension {
            tension: at,
            reason: format!(
                "the stretch-controlled march from {from_stretch} found no state stable under load within \
                 {MAX_MARCH_STEPS} steps of {MAX_LOG_STEP} in ln lambda"
            ),
        })
    }
}

impl RigModel for FemModel {
    fn name(&self) -> &'static str {
        "fem"
    }

    fn gamma(&self) -> f64 {
        self.theory.gamma()
    }

    fn material(&self) -> Material {
        self.theory.material()
    }

    fn stretch(&self) -> f64 {
        self.cylinder.stretch
    }

    fn checkpoint(&self) -> Option<Checkpoint> {
        Some(Checkpoint::new((self.cylinder.clone(), self.adaptive)))
    }

    fn restore(&mut self, checkpoint: Checkpoint) -> bool {
        checkpoint
            .take::<(Cylinder, Option<AdaptiveMesh>)>()
            .map(|(cylinder, adaptive)| {
                self.cylinder = cylinder;
                self.adaptive = adaptive;
            })
            .is_some()
    }

    /// Load control (module [`super::load`]): the answer's `stretch` is the mean stretch the
    /// cylinder takes, `tension` the imposed one (the state's grip force equals it to the
    /// solver's tolerance: [`FemLoadReport::grip_force`]), and the error estimate's `tension` is
    /// exactly 0 (imposed); its `amplitude` is the amplitude's estimated error, and the mean
    /// stretch's is [`FemLoadReport::stretch_error`] (the rig's state has no field for it).
    fn step_tension(&mut self, tension: f64) -> Result<StepAnswer, ModelError> {
        let tension = self.theory.check_tension(tension)?;
        let saved = (self.cylinder.clone(), self.adaptive);
        self.stabilised = false;
        if let Some(mut mesh) = self.adaptive
            && self.cylinder.stabilisation().iter().any(|&k| k > 0.0)
        {
            // Onto an unstabilised mesh first: the string gets the elements MAX_ASPECT asks for,
            // and the state, moved there, is re-solved without stabilisation (`fit_mesh`).
            let (nr, nz) = (mesh.radial, mesh.axial);
            let stretch = self.cylinder.stretch;
            if self.fit_mesh(&mut mesh, nr, nz, stretch).is_ok() {
                self.adaptive = Some(mesh);
            }
        }
        match self.command_at_tension(tension) {
            Ok(mut report) => {
                let mut answer = self.answer(&report.last);
                answer.tension = tension;
                answer.newton_iterations = report.newton_iterations as u32;
                let estimate = self.estimator.as_mut().and_then(|e| e.estimate(&self.cylinder).ok());
                let separated = answer.phase == Phase::Separated;
                answer.error_estimate = estimate.map(|e| ErrorEstimate {
                    tension: 0.0,
                    amplitude: if separated { e.amplitude } else { 0.0 },
                });
                report.stretch_error = estimate.map(|e| e.tension / report.stability.slope);
                self.last_estimate = estimate;
                self.last_load_report = Some(report);
                Ok(answer)
            }
            Err(e) => {
                (self.cylinder, self.adaptive) = saved;
                self.cylinder.previous = None;
                Err(ModelError::TensionSolveFailed { model: "fem", tension, reason: e.to_string() })
            }
        }
    }

    fn step(&mut self, stretch: f64) -> Result<StepAnswer, ModelError> {
        let stretch = self.theory.check_stretch(stretch)?;
        let saved = (self.cylinder.clone(), self.adaptive);
        self.stabilised = true;
        match self.solve_command(stretch) {
            Ok((report, estimate)) => {
                let mut answer = self.answer(&report.last);
                answer.newton_iterations = report.newton_iterations as u32;
                answer.error_estimate = estimate.map(|e| ErrorEstimate {
                    tension: e.tension,
                    // A homogeneous answer's amplitude is 0 by definition, exactly.
                    amplitude: if answer.phase == Phase::Separated { e.amplitude } else { 0.0 },
                });
                self.last_report = Some(report);
                self.last_estimate = estimate;
                Ok(answer)
            }
            Err(e) => {
                (self.cylinder, self.adaptive) = saved;
                self.cylinder.previous = None;
                Err(ModelError::SolverFailed { model: "fem", stretch, reason: e.to_string() })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Where both reach it, the continuation in `Gamma` lands on the state the direct separation
    /// finds: Gamma 30, mid-plateau, from a homogeneous cylinder on the adaptive mesh.
    #[test]
    fn the_path_in_gamma_lands_where_the_direct_separation_does() {
        let (gamma, stretch) = (30.0, 4.0);
        let solve = |along_gamma: bool| {
            let mut model = FemModel::adaptive(gamma, 40.0, 1e-3).unwrap();
            let co = model.coexistence.unwrap();
            let step = if along_gamma {
                model.separate_along_gamma(co, stretch)
            } else {
                let wall = model.continuum.clone().unwrap();
                model.separate_on_fitted_mesh(wall, stretch, true)
            }
            .unwrap_or_else(|| panic!("along Gamma: {along_gamma}"));
            assert_eq!(model.cylinder.gamma(), gamma);
            assert_eq!(model.cylinder.stretch, stretch);
            assert!(model.cylinder.is_stable().unwrap());
            let estimate = Estimator::default().estimate(&model.cylinder).unwrap();
            (step, estimate)
        };
        let ((direct, e_direct), (path, e_path)) = (solve(false), solve(true));
        let dt = (direct.tension - path.tension).abs();
        let da = ((direct.radius_max - direct.radius_min) - (path.radius_max - path.radius_min)).abs();
        println!(
            "T {:.9} / {:.9} (difference {dt:.2e}, estimates {:.1e} / {:.1e}), A difference {da:.2e} a",
            direct.tension, path.tension, e_direct.tension, e_path.tension
        );
        // The two meshes are fitted to the same state; the answers differ by their discretisation
        // errors, not by a different state (another wall position would move T by ~1e-2).
        assert!(dt <= 2.0 * (e_direct.tension + e_path.tension) + 1e-9, "{dt}");
        assert!(da <= 2.0 * (e_direct.amplitude + e_path.amplitude) + 1e-9, "{da}");
    }
}
