//! The standalone solve at one mean stretch (`stretch-rig wall`, the figures, the benches): the
//! phase-separated candidate on a graded mesh adapted to its wall, the homogeneous candidate, the
//! verdict between them and the notes a user must see.

use std::time::Instant;

use serde::Serialize;

use super::discretisation::{Discretisation, graded_bounds, interpolate, profile};
use super::measure::{WallMeasurement, measure_wall};
use super::newton::{NewtonReport, NewtonSettings};
use super::{ContinuumWall, Profile, WallError};
use crate::physics::effective_energy::density_for;
use crate::physics::hysteresis::Phase;
use crate::physics::material::Material;
use crate::physics::theory::{Coexistence, GradientCoefficient, Theory};

/// The graded mesh of [`solve`]: this many elements across the expected wall ...
const ELEMENTS_ACROSS_WALL: f64 = 24.0;
/// ... growing by this factor per element away from it ...
const GROWTH: f64 = 1.04;
/// ... up to `half_length / COARSEST_PER_HALF_LENGTH`.
const COARSEST_PER_HALF_LENGTH: f64 = 8.0;
/// A measured wall narrower than this many elements of the mesh around it is regraded around it,
/// for at most `ADAPTIVE_PASSES` passes (and then reported as under-resolved).
const MIN_ELEMENTS_PER_WALL: f64 = 8.0;
const ADAPTIVE_PASSES: usize = 4;
/// The lever-rule bead fraction that places the starting wall, kept inside the domain.
const LEVER_RULE_RANGE: (f64, f64) = (0.02, 0.98);

/// What the wall model was asked to solve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WallConfig {
    pub gamma: f64,
    /// Imposed mean stretch; `None`: the middle of the plateau, `(lambda1 + lambda2) / 2`.
    pub mean_stretch: Option<f64>,
    /// Reference length `L` of the whole cylinder, in `a`; `None`: adapted to the wall
    /// (`L/2 = max(20, 30 l_wall)`).
    pub length: Option<f64>,
    /// Elements on the half-cylinder; `None`: adapted so the wall spans at least 16 of them.
    pub elements: Option<usize>,
    /// Polynomial degree of the elements (1 to 8).
    pub degree: usize,
    pub gradient: GradientCoefficient,
    /// The law (neo-Hookean by default).
    pub material: Material,
}

impl WallConfig {
    pub fn new(gamma: f64) -> Self {
        Self {
            gamma,
            mean_stretch: None,
            length: None,
            elements: None,
            degree: 4,
            gradient: GradientCoefficient::NeoHookean,
            material: Material::NEO_HOOKEAN,
        }
    }
}

/// The phase-separated candidate.
#[derive(Debug, Clone, Serialize)]
pub struct SeparatedState {
    pub energy: f64,
    pub tension: f64,
    pub newton: NewtonReport,
    /// `None` if the wall left the domain (the start relaxed to a homogeneous state).
    pub wall: Option<WallMeasurement>,
    pub profile: Profile,
}

/// The homogeneous candidate at the same mean stretch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HomogeneousState {
    pub energy: f64,
    pub tension: f64,
    /// Stable against the longest admissible modulation (wavelength `L`).
    pub stable: bool,
}

/// Everything the wall model found at one mean stretch.
#[derive(Debug, Clone, Serialize)]
pub struct WallReport {
    pub gamma: f64,
    pub eps: f64,
    pub mean_stretch: f64,
    /// Whole-cylinder reference length `L` (the domain is `L/2`), in `a`.
    pub length: f64,
    pub elements: usize,
    pub degree: usize,
    pub dofs: usize,
    pub gradient: GradientCoefficient,
    pub theory: Coexistence,
    pub l_wall_asymptotic: f64,
    /// The infinite-cylinder wall by quadrature of the first integral ([`ContinuumWall`]).
    pub l_wall_continuum: Option<f64>,
    pub wall_energy_continuum: Option<f64>,
    /// Which candidate has the lower energy among the stable ones.
    pub phase: Phase,
    pub tension: f64,
    pub separated: SeparatedState,
    pub homogeneous: HomogeneousState,
    /// Warnings a user must see: domain too short for the plateaus, mesh too coarse for the
    /// wall, slowly-varying approximation out of its validity.
    pub notes: Vec<String>,
    /// Wall-clock time of the whole solve, in seconds.
    pub seconds: f64,
}

/// Solves the wall model as configured.
pub fn solve(config: &WallConfig) -> Result<WallReport, WallError> {
    let start = Instant::now();
    let theory = Theory::with_material(config.gamma, config.material)?;
    let co = theory.coexistence().ok_or_else(|| WallError::no_phase_separation(&theory))?;
    if !(1..=8).contains(&config.degree) {
        return Err(WallError::InvalidDegree { value: config.degree });
    }
    let mean = match config.mean_stretch {
        Some(s) => theory.check_stretch(s)?,
        None => 0.5 * (co.lambda1 + co.lambda2),
    };
    let l_asym = theory
        .wall_length_asymptotic(config.gradient)
        .unwrap_or_else(|| unreachable!("the coexistence exists, so does its asymptotic wall"));
    let half_length = match config.length {
        Some(l) if l.is_finite() && l > 0.0 => 0.5 * l,
        Some(l) => return Err(WallError::InvalidLength { value: l }),
        None => default_half_length(&theory, &co, config.gradient, l_asym),
    };
    if let Some(n @ (0 | 10_000_001..)) = config.elements {
        return Err(WallError::InvalidElements { value: n });
    }
    // Graded mesh: 24 elements across the wall where it is expected (lever rule, continuum
    // width), growing by 4% per element away from it. The size then stays ~ 0.04 x the distance
    // d to the wall, which resolves the approach to each plateau, `~ exp(-d / xi)`, to ~1e-9 of
    // the jump with degree-4 elements wherever it is not already below that (d > 20 xi).
    // The exact infinite-cylinder wall gives the width to mesh for and the starting profile.
    let continuum = ContinuumWall::with_material(config.gamma, config.gradient, config.material).ok();
    let width = continuum.as_ref().map_or(l_asym, |w| w.l_wall);
    let mut wall_guess = (lever_rule_fraction(&co, mean) * half_length, width.min(half_length));
    let mut notes = Vec::new();
    let mut previous: Option<(Discretisation, Vec<f64>)> = None;
    let mut pass = 0;
    loop {
        pass += 1;
        let bounds = match config.elements {
            Some(n) => (0..=n).map(|i| half_length * i as f64 / n as f64).collect(),
            None => {
                let fine = wall_guess.1 / ELEMENTS_ACROSS_WALL;
                graded_bounds(half_length, wall_guess.0, fine, half_length / COARSEST_PER_HALF_LENGTH, GROWTH)
            }
        };
        let disc = Discretisation::new(config.gamma, config.material, config.gradient, bounds, config.degree);
        let initial = previous
            .as_ref()
            .map(|(old, lambda)| disc.z.iter().map(|&z| interpolate(old, lambda, z)).collect());
        let separated = solve_separated(&disc, &theory, &co, mean, l_asym, continuum.as_ref(), initial)?;
        // Adapt: if the measured wall is narrower than the mesh made room for, or sits where the
        // mesh is coarse, regrade around it and redo from this solution (a few passes at most).
        if config.elements.is_none()
            && pass <= ADAPTIVE_PASSES
            && let Some(w) = separated.wall
            && w.l_wall < MIN_ELEMENTS_PER_WALL * disc.h_near(w.position, w.l_wall)
        {
            wall_guess = (w.position, w.l_wall);
            previous = Some((disc, separated.profile.stretch));
            continue;
        }
        let homogeneous = homogeneous_state(&disc, &theory, mean);
        let separated_wins = separated.wall.is_some()
            && separated.newton.minimum
            && (separated.energy < homogeneous.energy || !homogeneous.stable);
        let (phase, tension) = if separated_wins {
            (Phase::Separated, separated.tension)
        } else {
            (Phase::Homogeneous, homogeneous.tension)
        };
        if let Some(w) = separated.wall {
            let gap = co.lambda2 - co.lambda1;
            let off =
                ((w.lambda_bead - co.lambda1) / gap).abs().max(((w.lambda_string - co.lambda2) / gap).abs());
            if off > 1e-3 && mean > co.lambda1 && mean < co.lambda2 {
                notes.push(format!(
                    "domain too short for this wall: the plateaus miss lambda1, lambda2 by {:.1}% of \
                     their gap (half-length {half_length:.4} a vs l_wall {:.4} a); lengthen the cylinder",
                    100.0 * off,
                    w.l_wall
                ));
            }
            let h_wall = disc.h_near(w.position, w.l_wall);
            if w.l_wall < MIN_ELEMENTS_PER_WALL * h_wall {
                notes.push(format!(
                    "mesh too coarse for the wall: l_wall {:.4} a spans {:.1} elements (want >= {MIN_ELEMENTS_PER_WALL})",
                    w.l_wall,
                    w.l_wall / h_wall
                ));
            }
            if w.l_wall_current < 2.0 {
                notes.push(format!(
                    "the wall ({:.3} a long in the current configuration) is shorter than the \
                     cylinder's diameter: the slowly-varying approximation is outside its validity",
                    w.l_wall_current
                ));
            }
        }
        if separated.wall.is_none() && mean > co.lambda1 && mean < co.lambda2 {
            notes.push(format!(
                "no wall fits: the phase-separated start relaxed to a homogeneous state; the cylinder \
                 (half-length {half_length:.4} a) is too short for a wall of ~{l_asym:.4} a{}",
                if homogeneous.stable { ", and the homogeneous state is stable at this length" } else { "" }
            ));
        }
        if !separated.newton.minimum {
            notes.push("the phase-separated equilibrium found is not a constrained minimum (saddle)".into());
        }
        return Ok(WallReport {
            gamma: config.gamma,
            eps: theory.eps(),
            mean_stretch: mean,
            length: 2.0 * half_length,
            elements: disc.elements,
            degree: config.degree,
            dofs: disc.dofs(),
            gradient: config.gradient,
            theory: co,
            l_wall_asymptotic: l_asym,
            l_wall_continuum: continuum.as_ref().map(|w| w.l_wall),
            wall_energy_continuum: continuum.as_ref().map(|w| w.energy),
            phase,
            tension,
            separated,
            homogeneous,
            notes,
            seconds: start.elapsed().as_secs_f64(),
        });
    }
}

fn homogeneous_state(disc: &Discretisation, theory: &Theory, mean: f64) -> HomogeneousState {
    let d = density_for(&disc.material, theory.gamma(), disc.c, mean, 0.0);
    let k = std::f64::consts::PI / disc.half_length;
    HomogeneousState {
        energy: disc.half_length * theory.energy(mean),
        tension: theory.tension(mean),
        stable: d.f_ll + d.f_ss * k * k > 0.0,
    }
}

/// The decay length of a small disturbance of a uniform phase at stretch `l`:
/// `sqrt(f_ss / e'')`, the distance over which the profile relaxes to its plateau.
fn decay_length(theory: &Theory, gradient: GradientCoefficient, l: f64) -> f64 {
    let d = density_for(&theory.material(), theory.gamma(), gradient.denominator(), l, 0.0);
    (d.f_ss / d.f_ll).sqrt()
}

/// Half-length that lets both plateaus converge to ~1e-11 at a mid-plateau mean stretch: the
/// wall sits mid-domain and each phase gets 26 decay lengths (`e^-26 ~ 5e-12`) besides the wall.
/// Near the critical point the decay lengths are `l_wall / 4`; far from it the bead's is the
/// longest length of the problem (at Gamma = 10, ~5 a against l_wall ~ 1.6 a).
fn default_half_length(theory: &Theory, co: &Coexistence, gradient: GradientCoefficient, l_asym: f64) -> f64 {
    let xi = decay_length(theory, gradient, co.lambda1).max(decay_length(theory, gradient, co.lambda2));
    (2.0 * (26.0 * xi + l_asym)).max(20.0)
}

fn solve_separated(
    disc: &Discretisation,
    theory: &Theory,
    co: &Coexistence,
    mean: f64,
    l_asym: f64,
    continuum: Option<&ContinuumWall>,
    start: Option<Vec<f64>>,
) -> Result<SeparatedState, WallError> {
    let lh = disc.half_length;
    let mut lambda = start.unwrap_or_else(|| {
        wall_start(disc, co, continuum, l_asym, lever_rule_fraction(co, mean), BeadAt::Centre)
    });
    let target = mean * lh;
    disc.make_feasible(&mut lambda, target);
    // Keep the start positive even for a mean stretch far below the plateau.
    if lambda.iter().any(|l| *l <= 0.0) {
        lambda.iter_mut().for_each(|l| *l = mean);
    }
    let (lambda, tension, newton) = disc.minimise(&NewtonSettings::DEFAULT, lambda, target)?;
    let energy = disc.energy(&lambda).unwrap_or(f64::NAN);
    let profile = profile(disc, &lambda);
    let wall = measure_wall(disc, theory, co, &lambda, &profile, mean, energy);
    Ok(SeparatedState { energy, tension, newton, wall, profile })
}

/// Which mirror plane of the half-cylinder a lever-rule start puts its bead at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum BeadAt {
    /// `z = 0`, the mirror plane through the middle of the cylinder.
    Centre,
    /// `z = L/2`, the end grip.
    End,
}

/// The lever rule's bead fraction at mean stretch `mean`, `(lambda2 - mean) / (lambda2 - lambda1)`,
/// kept inside the domain.
pub(super) fn lever_rule_fraction(co: &Coexistence, mean: f64) -> f64 {
    ((co.lambda2 - mean) / (co.lambda2 - co.lambda1)).clamp(LEVER_RULE_RANGE.0, LEVER_RULE_RANGE.1)
}

/// A phase-separated start: one wall with the bead over `bead_fraction` of the half-cylinder at
/// `bead`, with the exact infinite-cylinder profile `continuum` or, without it, a tanh of half
/// the asymptotic width `l_asym`. Not yet on the constraint. The standalone solve places it by
/// [`lever_rule_fraction`]; the rig model's jump off an unstable homogeneous state places it
/// where it holds the mean stretch.
pub(super) fn wall_start(
    disc: &Discretisation,
    co: &Coexistence,
    continuum: Option<&ContinuumWall>,
    l_asym: f64,
    bead_fraction: f64,
    bead: BeadAt,
) -> Vec<f64> {
    let lh = disc.half_length;
    let gap = co.lambda2 - co.lambda1;
    // Signed distance from the wall, negative in the bead.
    let from_wall = |z: f64| match bead {
        BeadAt::Centre => z - bead_fraction * lh,
        BeadAt::End => (1.0 - bead_fraction) * lh - z,
    };
    match continuum {
        Some(wall) => disc.z.iter().map(|&z| wall.stretch_at(from_wall(z))).collect(),
        None => {
            let w = (0.5 * l_asym).clamp(lh * 1e-4, lh / 8.0);
            let mid = 0.5 * (co.lambda1 + co.lambda2);
            disc.z.iter().map(|&z| mid + 0.5 * gap * (from_wall(z) / w).tanh()).collect()
        }
    }
}
