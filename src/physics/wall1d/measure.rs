//! What a converged phase-separated profile says about its wall: the plateau stretches, where
//! `lambda` crosses the mid stretch (in the reference and the current configuration), the width
//! between the `tanh(1)` levels, the energy above the infinite-cylinder common tangent, and how far
//! the profile is from the near-critical tanh law.

use serde::Serialize;

use super::Profile;
use super::discretisation::{Discretisation, integrate_local, interpolate};
use crate::physics::theory::{Coexistence, Theory};

/// Wall measurements of a phase-separated profile.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WallMeasurement {
    /// Stretch at the bead centre `z = 0` and at the end `z = L/2`.
    pub lambda_bead: f64,
    pub lambda_string: f64,
    /// Reference `z` where `lambda` is halfway between them, in `a`.
    pub position: f64,
    pub position_current: f64,
    /// Reference length over which `lambda` covers the central `tanh(1)` of its variation, in
    /// `a`; and the same interval in the current configuration.
    pub l_wall: f64,
    pub l_wall_current: f64,
    /// `E - (L/2) e_tangent(<lambda>)`: the energy of the wall above the infinite-cylinder
    /// common tangent, in `pi mu a^3`.
    pub energy: f64,
    /// Largest `|lambda - lambda_tanh|` over the nodes divided by `lambda2 - lambda1`, with the
    /// near-critical tanh law centred at `position` (0 is a perfect tanh).
    pub tanh_deviation: f64,
}

/// Reference `z` where the (monotone through the wall) interpolant crosses `level`.
pub(super) fn crossing(disc: &Discretisation, lambda: &[f64], level: f64) -> Option<f64> {
    let k = lambda.windows(2).position(|w| (w[0] - level) * (w[1] - level) <= 0.0)?;
    // Bracket on the node interval, then bisect on the interpolant (robust, 60 halvings).
    let (mut lo, mut hi) = (disc.z[k], disc.z[k + 1]);
    let rising = lambda[k + 1] >= lambda[k];
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        let above = interpolate(disc, lambda, mid) >= level;
        if above == rising {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// Current position `int_0^z lambda` at any reference `z`.
fn current_position(disc: &Discretisation, lambda: &[f64], profile: &Profile, z: f64) -> f64 {
    let p = disc.degree();
    let (e, xi) = disc.locate(z);
    profile.current_z[e * p]
        + integrate_local(&disc.basis, &lambda[e * p..=e * p + p], -1.0, xi) * 0.5 * disc.h(e)
}

pub(super) fn measure_wall(
    disc: &Discretisation,
    theory: &Theory,
    co: &Coexistence,
    lambda: &[f64],
    profile: &Profile,
    mean: f64,
    energy: f64,
) -> Option<WallMeasurement> {
    let lambda_bead = lambda[0];
    let lambda_string = lambda[lambda.len() - 1];
    let jump = lambda_string - lambda_bead;
    if jump < 1e-3 * (co.lambda2 - co.lambda1) {
        return None;
    }
    let mid = 0.5 * (lambda_bead + lambda_string);
    let half_span = 0.5 * 1f64.tanh() * jump;
    let position = crossing(disc, lambda, mid)?;
    let z_lo = crossing(disc, lambda, mid - half_span)?;
    let z_hi = crossing(disc, lambda, mid + half_span)?;
    let x = |z| current_position(disc, lambda, profile, z);
    let tangent = theory.energy(co.lambda1) + co.tension * (mean - co.lambda1);
    let gradient = disc.gradient;
    let gap = co.lambda2 - co.lambda1;
    let half_width = theory.wall_half_width_asymptotic(gradient)?;
    let tanh_deviation = disc
        .z
        .iter()
        .zip(lambda)
        .map(|(&z, &l)| {
            let h = ((z - position) / half_width).tanh();
            (l - (0.5 * (co.lambda1 + co.lambda2) + 0.5 * gap * h)).abs() / gap
        })
        .fold(0.0, f64::max);
    Some(WallMeasurement {
        lambda_bead,
        lambda_string,
        position,
        position_current: x(position),
        l_wall: z_hi - z_lo,
        l_wall_current: x(z_hi) - x(z_lo),
        energy: energy - disc.half_length * tangent,
        tanh_deviation,
    })
}
