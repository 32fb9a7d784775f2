//! The 1-D wall model behind the rig's [`RigModel`] seam.

use super::discretisation::{Discretisation, interpolate, profile};
use super::measure::crossing;
use super::newton::NewtonSettings;
use super::solve::{BeadAt, wall_start};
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
/// Bisections of the bead fraction that places the jump's starting wall on the constraint
/// (to `2^-30` of the half-length).
const WALL_PLACEMENT_BISECTIONS: usize = 30;

/// The 1-D wall model as a rig fidelity ([`RigModel`]): one fixed cylinder whose stretch
/// profile is carried from command to command, so that metastable states persist (hysteresis).
///
/// Each step moves the previous profile to the new mean stretch (`carried_start`:
/// a homogeneous one is scaled, a phase-separated one keeps its plateaus and moves its wall by the
/// lever rule) and minimises from there. A homogeneous profile is an exact equilibrium even where
/// it is unstable, so every start carries a documented imperfection: `1e-7 (lambda2 - lambda1)`
/// times `cos(pi z / (L/2))`, the longest admissible mode. Where the homogeneous state is stable
/// it decays; where it is not, the step jumps: Newton from one exact continuum wall placed where
/// it holds the mean stretch (`separate_by_lever_rule`), the minimum taken if it is
/// a verified one below the abandoned saddle. Only if it is not does the solver's
/// negative-curvature descent grow the imperfection into a bead (the slide: ~1000 Newton
/// iterations at Gamma = 50 against ~40 for the jump, docs/theory.md "Stiff cycles"). Where the
/// homogeneous state is abandoned is the KKT inertia's verdict on it alone, whichever start
/// follows; the answer does not depend on the imperfection's size (a test varies it by 1e4).
pub struct Wall1dModel {
    pub(super) disc: Discretisation,
    pub(super) theory: Theory,
    pub(super) coexistence: Coexistence,
    pub(super) lambda: Vec<f64>,
    pub(super) stretch: f64,
    pub(super) imperfection: f64,
    /// The exact infinite-cylinder wall, the profile of the lever-rule start.
    pub(super) wall: ContinuumWall,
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
        let wall = ContinuumWall::with_material(gamma, gradient, material)?;
        let elements =
            ((ELEMENTS_PER_WALL * half_length / wall.l_wall).ceil() as usize).clamp(ELEMENTS.0, ELEMENTS.1);
        let bounds = (0..=elements).map(|i| half_length * i as f64 / elements as f64).collect();
        let disc = Discretisation::new(gamma, material, gradient, bounds, DEGREE);
        let stretch = theory.lambda_min();
        let lambda = vec![stretch; disc.dofs()];
        Ok(Self { disc, theory, coexistence, lambda, stretch, imperfection, wall })
    }
}

impl Wall1dModel {
    /// Whether a profile is phase-separated: its stretch varies by more than `1e-3` of the gap.
    fn is_separated(&self, lambda: &[f64]) -> bool {
        let (lo, hi) =
            lambda.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &l| (lo.min(l), hi.max(l)));
        hi - lo > 1e-3 * (self.coexistence.lambda2 - self.coexistence.lambda1)
    }

    /// The jump off a homogeneous state that is a saddle at `stretch`: Newton from one exact
    /// continuum wall ([`wall_start`]) placed where it holds the mean stretch (the lever rule on
    /// the continuum profile, which on a short cylinder differs from the plateaus' lever rule by
    /// the long decay of the bead), the bead at the mirror plane where the imperfection lowers the
    /// stretch (where the slide would grow it). `None` unless it converges to a verified
    /// constrained minimum that is phase-separated and lies below the saddle (a state the slide
    /// could reach); the caller then slides.
    fn separate_by_lever_rule(&mut self, stretch: f64) -> Option<StepAnswer> {
        let target = stretch * self.disc.half_length;
        let bead = if self.imperfection > 0.0 { BeadAt::End } else { BeadAt::Centre };
        let co = self.coexistence;
        let start_at =
            |fraction: f64| wall_start(&self.disc, &co, Some(&self.wall), self.wall.l_wall, fraction, bead);
        // The start's mean falls as the bead grows: all string (fraction 0) is above the target
        // inside the plateau, all bead (1) below it.
        let excess = |fraction: f64| self.disc.constraint(&start_at(fraction), target);
        let (mut string, mut bead_side) = (0.0, 1.0);
        if !(excess(string) > 0.0 && excess(bead_side) < 0.0) {
            return None;
        }
        for _ in 0..WALL_PLACEMENT_BISECTIONS {
            let mid = 0.5 * (string + bead_side);
            if excess(mid) > 0.0 {
                string = mid;
            } else {
                bead_side = mid;
            }
        }
        let mut start = start_at(0.5 * (string + bead_side));
        self.disc.make_feasible(&mut start, target);
        if start.iter().any(|l| *l <= 0.0) {
            return None;
        }
        let (lambda, tension, newton) = self.disc.minimise(&NewtonSettings::DEFAULT, start, target).ok()?;
        let saddle = self.disc.energy(&vec![stretch; self.disc.dofs()])?;
        let below_saddle = self.disc.energy(&lambda)? < saddle;
        (newton.minimum && below_saddle && self.is_separated(&lambda))
            .then(|| self.accept(lambda, stretch, tension, &newton))
    }

    /// The carried state moved to the new mean stretch `stretch` (before the imperfection):
    ///
    /// - a homogeneous profile is scaled (it stays homogeneous);
    /// - a phase-separated one keeps its profile and moves its wall by
    ///   `(stretch - <lambda>) (L/2) / (lambda_string - lambda_bead)` (the lever rule on the
    ///   profile's own plateaus), mirrored at both ends (`lambda' = 0` there): each phase stays on
    ///   its plateau, where scaling the whole profile moves both off it and into states where
    ///   Newton needs shifted steps (~80 iterations a command at Gamma = 50 against 6-10);
    /// - where that wall would leave the domain, the phase it bounded is gone: homogeneous.
    fn carried_start(&self, stretch: f64) -> Vec<f64> {
        let lambda = &self.lambda;
        if !self.is_separated(lambda) {
            let scale = stretch / self.stretch;
            return lambda.iter().map(|l| l * scale).collect();
        }
        let (lo, hi) =
            lambda.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &l| (lo.min(l), hi.max(l)));
        let half_length = self.disc.half_length;
        // The bead grows (the wall moves into the string) as the stretch falls.
        let bead_at_centre = lambda[0] <= lambda[lambda.len() - 1];
        let shift = (stretch - self.stretch) * half_length / (hi - lo);
        let shift = if bead_at_centre { -shift } else { shift };
        match crossing(&self.disc, lambda, 0.5 * (lo + hi)) {
            Some(wall) if (0.0..=half_length).contains(&(wall + shift)) => {
                let mirrored = |z: f64| {
                    let z = if z < 0.0 {
                        -z
                    } else if z > half_length {
                        2.0 * half_length - z
                    } else {
                        z
                    };
                    interpolate(&self.disc, lambda, z.clamp(0.0, half_length))
                };
                self.disc.z.iter().map(|&z| mirrored(z - shift)).collect()
            }
            _ => vec![stretch; lambda.len()],
        }
    }

    /// Keeps a converged profile as the new state and reports it (the stretch- and the
    /// tension-controlled steps share this).
    pub(super) fn accept(
        &mut self,
        lambda: Vec<f64>,
        stretch: f64,
        tension: f64,
        newton: &super::newton::NewtonReport,
    ) -> StepAnswer {
        let half_length = self.disc.half_length;
        let (lo, hi) =
            lambda.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &l| (lo.min(l), hi.max(l)));
        let separated = self.is_separated(&lambda);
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
        let carried = self.carried_start(stretch);
        // A homogeneous start that the KKT inertia says is no longer a minimum (that test alone
        // decides where a homogeneous state is abandoned): jump to the separated state.
        if !self.is_separated(&carried)
            && !self.disc.homogeneous_is_minimum(stretch)
            && let Some(answer) = self.separate_by_lever_rule(stretch)
        {
            return Ok(answer);
        }
        let gap = self.coexistence.lambda2 - self.coexistence.lambda1;
        let half_length = self.disc.half_length;
        let mut start: Vec<f64> = self
            .disc
            .z
            .iter()
            .zip(&carried)
            .map(|(&z, &l)| l + self.imperfection * gap * (std::f64::consts::PI * z / half_length).cos())
            .collect();
        let target = stretch * half_length;
        self.disc.make_feasible(&mut start, target);
        let failed = |reason: String| ModelError::SolverFailed { model: "wall1d", stretch, reason };
        if start.iter().any(|l| *l <= 0.0) {
            return Err(failed("the carried profile is not positive".into()));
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::effective_energy::density_for;

    #[test]
    fn the_homogeneous_state_is_abandoned_at_the_finite_cylinders_stability_limit() {
        // The discrete KKT inertia that decides the jump against the continuum criterion
        // `e'' + f_ss (pi / (L/2))^2 = 0` (the first admissible modulation), on both branches.
        let gamma = 50.0;
        let model = Wall1dModel::new(gamma, 40.0, GradientCoefficient::NeoHookean).unwrap();
        let sp = model.theory.spinodals().unwrap();
        let k = std::f64::consts::PI / model.disc.half_length;
        let criterion = |l: f64| {
            let d = density_for(&model.theory.material(), gamma, model.disc.c, l, 0.0);
            d.f_ll + d.f_ss * k * k
        };
        let mid = 0.5 * (sp.lambda_minus + sp.lambda_plus);
        assert!(criterion(mid) < 0.0);
        for (stable, unstable) in [(sp.lambda_minus, mid), (sp.lambda_plus, mid)] {
            let (mut a, mut b) = (stable, unstable);
            // The finite cylinder is stable a little inside the infinite one's spinodals.
            assert!(criterion(a) > 0.0);
            for _ in 0..60 {
                let m = 0.5 * (a + b);
                if criterion(m) > 0.0 { a = m } else { b = m }
            }
            let limit = 0.5 * (a + b);
            let outside = limit + (stable - limit).signum() * 1e-6 * limit;
            let inside = limit - (stable - limit).signum() * 1e-6 * limit;
            assert!(model.disc.homogeneous_is_minimum(outside), "stable at {outside} (limit {limit})");
            assert!(!model.disc.homogeneous_is_minimum(inside), "unstable at {inside} (limit {limit})");
        }
    }

    #[test]
    fn the_carried_wall_moves_by_the_lever_rule_and_keeps_its_plateaus() {
        // Gamma = 10 on L = 40 a separates at 0.668 on loading.
        let mut model = Wall1dModel::new(10.0, 40.0, GradientCoefficient::NeoHookean).unwrap();
        for stretch in [0.5, 1.0, 1.5, 2.0] {
            model.step(stretch).unwrap();
        }
        assert!(model.is_separated(&model.lambda));
        let extremes =
            |l: &[f64]| l.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
        let plateaus = extremes(&model.lambda);
        let half_length = model.disc.half_length;
        let gap = model.coexistence.lambda2 - model.coexistence.lambda1;
        for next in [1.8, 2.2] {
            let start = model.carried_start(next);
            let moved = extremes(&start);
            // Each phase stays on its plateau (scaling by 2.2 / 2 would move the string's by 10%
            // of its stretch, 12% of the gap); at the mirror planes the profile is not quite flat.
            let off = (moved.0 - plateaus.0).abs().max((moved.1 - plateaus.1).abs());
            assert!(off < 1e-2 * gap, "plateaus moved by {off:e}");
            // The wall moved the right way by the right amount: the mean is the new one to a
            // small part of the step (the ends are mirrored, not exactly flat).
            let mean = model.disc.b.iter().zip(&start).map(|(b, l)| b * l).sum::<f64>() / half_length;
            assert!((mean - next).abs() < 0.05 * (next - 2.0_f64).abs(), "{mean} for {next}");
        }
        // A wall pushed out of the domain leaves the homogeneous state.
        assert!(model.carried_start(0.3).iter().all(|&l| l == 0.3));
    }
}
