//! The 1-D wall model behind the rig's [`RigModel`] seam.

use super::discretisation::{Discretisation, profile};
use super::measure::crossing;
use super::newton::NewtonSettings;
use super::{ContinuumWall, WallError};
use crate::physics::hysteresis::Phase;
use crate::physics::material::Material;
use crate::physics::model::{AxialProfile, Checkpoint, ModelError, RigModel, StepAnswer};
use crate::physics::theory::{Coexistence, GradientCoefficient, Theory};

/// Size of the imperfection of every start, in `lambda2 - lambda1` (see [`Wall1dModel`]).
pub const IMPERFECTION: f64 = 1e-7;
/// The rig's uniform mesh: elements of this degree, this many across the exact wall, and a
/// total within this range.
const DEGREE: usize = 4;
const ELEMENTS_PER_WALL: f64 = 16.0;
const ELEMENTS: (usize, usize) = (40, 200_000);

/// The 1-D wall model as a rig fidelity ([`RigModel`]): one fixed cylinder whose stretch
/// profile is carried from command to command, so that metastable states persist (hysteresis).
///
/// Each step scales the previous profile to the new mean stretch (which keeps it positive and
/// feasible) and minimises from there. A homogeneous profile is an exact equilibrium even where it
/// is unstable, so every start carries a documented imperfection: `1e-7 (lambda2 - lambda1)` times
/// `cos(pi z / (L/2))`, the longest admissible mode. Where the homogeneous state is stable it
/// decays; where it is not, the solver's negative-curvature descent grows it into a bead. The
/// answer does not depend on its size (a test varies it by 1e4).
pub struct Wall1dModel {
    pub(super) disc: Discretisation,
    pub(super) theory: Theory,
    pub(super) coexistence: Coexistence,
    pub(super) lambda: Vec<f64>,
    pub(super) stretch: f64,
    pub(super) imperfection: f64,
}

impl Wall1dModel {
    /// A cylinder of reference length `length` (in `a`) at rest (zero tension, homogeneous),
    /// meshed uniformly with degree-4 elements, 16 across the exact wall (at least 40 in all),
    /// with the imperfection [`IMPERFECTION`].
    pub fn new(gamma: f64, length: f64, gradient: GradientCoefficient) -> Result<Self, WallError> {
        Self::with_imperfection(gamma, length, gradient, IMPERFECTION)
    }

    /// [`Wall1dModel::new`] with an imperfection of another size (in `lambda2 - lambda1`).

    pub fn with_imperfection(
        gamma: f64,
        length: f64,
        gradient: GradientCoefficient,
        imperfection: f64,
    ) -> Result<Self, WallError> {
        Self::with_material(gamma, length, gradient, Material::NEO_HOOKEAN, imperfection)
    }

    /// [`Wall1dModel::with_imperfection`] for a cylinder of `material`.
    pub fn with_material(
        gamma: f64,
        length: f64,
        gradient: GradientCoefficient,
        material: Material,
        imperfection: f64,
    ) -> Result<Self, WallError> {
        let theory = Theory::with_material(gamma, material)?;
        let coexistence = theory.coexistence().ok_or_else(|| WallError::no_phase_separation(&theory))?;
        if !(length.is_finite() && length > 0.0) {
            return Err(WallError::InvalidLength { value: length });
        }
        let half_length = 0.5 * length;
        let l_wall = ContinuumWall::with_material(gamma, gradient, material)?.l_wall;
        let elements =
            ((ELEMENTS_PER_WALL * half_length / l_wall).ceil() as usize).clamp(ELEMENTS.0, ELEMENTS.1);
        let bounds = (0..=elements).map(|i| half_length * i as f64 / elements as f64).collect();
        let disc = Discretisation::new(gamma, material, gradient, bounds, DEGREE);
        let stretch = theory.lambda_min();
        let lambda = vec![stretch; disc.dofs()];
        Ok(Self { disc, theory, coexistence, lambda, stretch, imperfection })
    }
}

impl Wall1dModel {
    /// Keeps a converged profile as the new state and reports it (the stretch- and the
    /// tension-controlled steps share this).
    pub(super) fn accept(
        &mut self,
        lambda: Vec<f64>,
        stretch: f64,
        tension: f64,
        newton: &super::newton::NewtonReport,
    ) -> StepAnswer {
        let co = self.coexistence;
        let gap = co.lambda2 - co.lambda1;
        let half_length = self.disc.half_length;
        let (lo, hi) =
            lambda.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &l| (lo.min(l), hi.max(l)));
        let separated = hi - lo > 1e-3 * gap;
        let profile = profile(&self.disc, &lambda);
        // Bead fraction: reference length where the stretch is below the mid stretch.
        let mid = 0.5 * (lo + hi);
        // (The bead may sit at either mirror plane: at the end grip when it grew from the
        // imperfection's other sign.)
        let bead_at_centre = lambda[0] <= lambda[lambda.len() - 1];
        let bead_fraction = if separated {
            crossing(&self.disc, &lambda, mid).map_or(0.0, |z| {
                let below = z / half_length;
                if bead_at_centre { below } else { 1.0 - below }
            })
        } else {
            // Not `stretch < lambda2`: after the early drop the homogeneous string sits below it.
            self.theory.homogeneous_bead_fraction(stretch)
        };
        self.lambda = lambda;
        self.stretch = stretch;
        StepAnswer {
            stretch,
            tension,
            amplitude: if separated { 1.0 / lo.sqrt() - 1.0 / hi.sqrt() } else { 0.0 },
            bead_fraction,
            phase: if separated { Phase::Separated } else { Phase::Homogeneous },
            newton_iterations: newton.iterations as u32,
            residual: newton.residual,
            profile: Some(AxialProfile {
                z: profile.current_z,
                radius: profile.radius,
                stretch: profile.stretch,
                pressure: Vec::new(),
            }),
            error_estimate: None,
        }
    }
}

impl RigModel for Wall1dModel {
    fn name(&self) -> &'static str {
        "wall1d"
    }

    fn gamma(&self) -> f64 {
        self.theory.gamma()
    }

    fn material(&self) -> Material {
        self.theory.material()
    }

    fn stretch(&self) -> f64 {
        self.stretch
    }

    fn step(&mut self, stretch: f64) -> Result<StepAnswer, ModelError> {
        let stretch = self.theory.check_stretch(stretch)?;
        let co = self.coexistence;
        let gap = co.lambda2 - co.lambda1;
        let half_length = self.disc.half_length;
        let scale = stretch / self.stretch;
        let mut start: Vec<f64> = self
            .disc
            .z
            .iter()
            .zip(&self.lambda)
            .map(|(&z, &l)| {
                l * scale + self.imperfection * gap * (std::f64::consts::PI * z / half_length).cos()
            })
            .collect();
        let target = stretch * half_length;
        self.disc.make_feasible(&mut start, target);
        let failed = |reason: String| ModelError::SolverFailed { model: "wall1d", stretch, reason };
        if start.iter().any(|l| *l <= 0.0) {
            return Err(failed("the scaled profile is not positive".into()));
        }
        let (lambda, tension, newton) =
            self.disc.minimise(&NewtonSettings::DEFAULT, start, target).map_err(|e| failed(e.to_string()))?;
        // Every answer is a verified constrained minimum (the KKT inertia), never a saddle the
        // escapes could not leave.
        if !newton.minimum {
            return Err(failed("the equilibrium found is not a constrained minimum (saddle)".into()));
        }
        Ok(self.accept(lambda, stretch, tension, &newton))
    }

    fn step_tension(&mut self, tension: f64) -> Result<StepAnswer, ModelError> {
        self.step_at_tension(tension)
    }

    fn checkpoint(&self) -> Option<Checkpoint> {
        Some(Checkpoint::new((self.lambda.clone(), self.stretch)))
    }

    fn restore(&mut self, checkpoint: Checkpoint) -> bool {
        checkpoint
            .take::<(Vec<f64>, f64)>()
            .map(|(lambda, stretch)| (self.lambda, self.stretch) = (lambda, stretch))
            .is_some()
    }
}
