//! The adaptive mesh: a tolerance instead of a mesh.
//!
//! # Design
//!
//! The mesh stays a tensor product (`nr` uniform elements across the radius, `nz` along `L/2`),
//! and adapts in two ways:
//!
//! * **moving nodes** (r-adaptivity): before every command the axial element boundaries are
//!   placed by equidistributing a monitor of the current state's on-axis stretch `lambda(Z)`
//!   ([`equidistributed_bounds`]), so the elements follow the walls as they move, through every
//!   jump, and to the grip when the string nucleates there. Moving nodes keeps the sparsity
//!   pattern, so the symbolic factorisations are reused; the state is transferred in the
//!   reference configuration ([`super::transfer`]) and re-solved.
//! * **element counts** (h-adaptivity): after every command the error estimate
//!   ([`super::estimate`]) is compared with the accuracy; where it is not met, the direction whose
//!   share dominates gets more elements (by the factor the estimate asks for, assuming order 4),
//!   the converged state is transferred and re-solved, and the estimate repeated; where it is
//!   met with a wide margin, the next command runs on fewer.
//!
//! Why not h-refinement with hanging nodes: the walls move with every command (by the lever
//! rule, `L/2 dlambda / (lambda2 - lambda1)`), so a locally refined patch would be rebuilt at every
//! command, with a new sparsity pattern and new symbolic factorisations each time; the moving
//! tensor-product mesh keeps one pattern for as long as its counts stay, and resolves the only
//! features this problem has (walls across the whole section, the bulk is homogeneous and exact
//! on any mesh by the patch test).
//!
//! # The monitor
//!
//! Element density `rho(Z) = (1 - w) / (L/2) + w |lambda'|^q / int |lambda'|^q` with
//! `w = WALL_SHARE` of the elements on the walls, `q = 1/2` (between `1`, which crowds the wall's
//! centre, and the `1/3` of the Q2 interpolation bound, which spreads the elements over three
//! wall lengths), then spread by an exponential envelope of one wall length
//! (`rho(Z) >= rho(Z') exp(-|Z - Z'| / l)`), which bounds the size ratio of neighbouring
//! elements and keeps a wall that moves within a command on refined elements.

use serde::Serialize;

use super::estimate::FemEstimate;

/// Accuracies the adaptive solver accepts (finer is below the Newton tolerance's reach).
pub const ACCURACY_RANGE: (f64, f64) = (1e-8, 0.1);
/// Share of the axial elements that the monitor puts on the walls.
pub const WALL_SHARE: f64 = 0.6;
/// Exponent of `|lambda'|` in the monitor.
const MONITOR_EXPONENT: f64 = 0.5;
/// Samples of the monitor along `L/2` for the equidistribution.
const MONITOR_SAMPLES: usize = 4000;
/// Most translates of the monitor along a wall's sweep.
const SWEEP_TRANSLATES: usize = 24;
/// The convergence order assumed when the estimate sets the new element count (lower than
/// the observed ones: a count that overshoots costs less than another round).
const ASSUMED_ORDER: f64 = 4.0;
/// Growth of an element count in one round: at least, at most.
const GROWTH: (f64, f64) = (1.3, 3.0);
/// An answer whose axial share of the estimate is below `1 / COARSEN_MARGIN` of the accuracy
/// lets the next command run on fewer axial elements, so many that the share at order 4 stays
/// below the accuracy by that margin (no oscillation); one whose radial share is below
/// `1 / RADIAL_COARSEN_MARGIN` on one radial element fewer (3 -> 2 raises it about 5-fold).
const COARSEN_MARGIN: f64 = 10.0;
const RADIAL_COARSEN_MARGIN: f64 = 30.0;
/// Largest element counts of the adaptive mesh.
pub const MAX_RADIAL: usize = 12;
pub const MAX_AXIAL: usize = 2048;
/// Largest ratio of an element's current axial to radial size without stabilisation: long thin
/// elements give the discrete homogeneous state spurious soft modes (a saddle where the
/// continuum is stable; seen at aspect ratios of about 17, gone below 10). The modes change `J`
/// inside an element in ways its linear pressure does not see, so the geometric stiffness
/// `-2 p J_vv` of a string's large pressure (`p ~ Gamma sqrt(lambda)`) makes them negative;
/// a volume stabilisation `kappa (J - 1)^2` with `kappa` of about twice `p` removes them
/// (measured, homogeneous strings on 2 x 40 ... 4 x 160 at L 40 a: Gamma 10 stable to aspect 17
/// with `kappa = 0`, to 31 with 10, to 253 (stretch 40) with 100; Gamma 100 at stretch 31.6 and 38
/// unstable at aspect 44 with `kappa` up to 100, stable at aspect 234 with 1000).
pub const MAX_ASPECT: f64 = 8.0;
/// Largest aspect ratio of a stabilised element: longer elements get `kappa`
/// ([`stabilisation`]) and may be up to this long.
pub const MAX_STABILISED_ASPECT: f64 = 64.0;
/// `kappa` over the element's homogeneous pressure: twice is the measured edge, four the margin
/// (then rounded up to a power of two: a string stretched a little more from one command to the
/// next keeps its `kappa`, and with it its discrete problem and its mesh).
pub const STABILISATION_FACTOR: f64 = 4.0;

/// The volume stabilisation of each element (`e = ez nr + er`) of the mesh with boundaries
/// `r_bounds` x `z_bounds` in the state whose on-axis stretch is `axis` (as for
/// [`swept_bounds`]): `STABILISATION_FACTOR |pressure(lambda)|`, rounded up to a power of two,
/// where the element is more than
/// [`MAX_ASPECT`] times longer than wide in the current configuration, 0 elsewhere (walls and
/// beads keep the unstabilised discretisation, and so their answers).
pub fn stabilisation(
    axis: &[(f64, f64)],
    r_bounds: &[f64],
    z_bounds: &[f64],
    pressure: impl Fn(f64) -> f64,
) -> Vec<f64> {
    let nr = r_bounds.len() - 1;
    let h_r = r_bounds.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
    let mut kappa = Vec::with_capacity(nr * (z_bounds.len() - 1));
    for w in z_bounds.windows(2) {
        let lambda = stretch_at(0.5 * (w[0] + w[1]), axis).max(1e-6);
        let aspect = (w[1] - w[0]) * lambda.powf(1.5) / h_r;
        let k = STABILISATION_FACTOR * pressure(lambda).abs();
        let k = if aspect > MAX_ASPECT && k > 0.0 { 2f64.powf(k.log2().ceil()) } else { 0.0 };
        kappa.extend(std::iter::repeat_n(k, nr));
    }
    kappa
}

/// The on-axis stretch at `z`, linear between the samples of `axis` (constant beyond them; 1
/// without samples). Also interpolates any other `(Z, value)` samples (the monitor's slopes).
fn stretch_at(z: f64, axis: &[(f64, f64)]) -> f64 {
    if axis.is_empty() {
        return 1.0;
    }
    let i = axis.partition_point(|s| s.0 < z);
    match i {
        0 => axis[0].1,
        i if i == axis.len() => axis[axis.len() - 1].1,
        i => {
            let (a, b) = (axis[i - 1], axis[i]);
            a.1 + (b.1 - a.1) * (z - a.0) / (b.0 - a.0)
        }
    }
}
/// Floors of the error scales: tension in `pi mu a^2`, amplitude in `a` (near zero tension and
/// for vanishing beads a relative accuracy means nothing).
pub const TENSION_FLOOR: f64 = 1.0;
pub const AMPLITUDE_FLOOR: f64 = 1e-2;

/// Axial element boundaries `0 = Z_0 < ... < Z_n = half` that equidistribute the monitor of the
/// on-axis stretch `axis` (pairs `(Z, lambda)` ordered along the axis, e.g.
/// [`super::Cylinder::axis_stretch`]) over `nz` elements, uniform when `lambda` is constant, and
/// keep every element within [`MAX_STABILISED_ASPECT`] of the radial size `1/nr` in the current
/// configuration (`h_Z lambda <= MAX_STABILISED_ASPECT h_R / sqrt(lambda)`; the longer ones than
/// [`MAX_ASPECT`] are stabilised, [`stabilisation`]); where that asks for more
/// elements than the monitor's `nz` put there, they are added (`n >= nz`).
pub fn equidistributed_bounds(axis: &[(f64, f64)], half: f64, nz: usize, nr: usize) -> Vec<f64> {
    swept_bounds(axis, 0.0, half, nz, nr, MAX_STABILISED_ASPECT)
}

/// [`equidistributed_bounds`] for walls that will move by `sweep` along `Z` during the command
/// (negative: towards the mirror plane): the monitor is the largest of the state's and of its
/// translates by fractions of `sweep`, so the walls stay on refined elements all the way.
///
/// `max_aspect`: [`MAX_STABILISED_ASPECT`] for a mesh whose long elements are stabilised,
/// [`MAX_ASPECT`] for one without stabilisation.
pub fn swept_bounds(
    axis: &[(f64, f64)],
    sweep: f64,
    half: f64,
    nz: usize,
    nr: usize,
    max_aspect: f64,
) -> Vec<f64> {
    let m = MONITOR_SAMPLES;
    let dz = half / m as f64;
    let samples: Vec<f64> = (0..m).map(|i| (i as f64 + 0.5) * dz).collect();
    // Elements per unit length the aspect bound asks for.
    let floor: Vec<f64> = samples
        .iter()
        .map(|&z| {
            let lambda = stretch_at(z, axis).max(1e-6);
            lambda.powf(1.5) * nr as f64 / max_aspect
        })
        .collect();
    // The monitor density (integrating to 1 over L/2).
    let variation: f64 = axis.windows(2).map(|w| (w[1].1 - w[0].1).abs()).sum();
    let scale = axis.iter().map(|a| a.1.abs()).fold(0.0, f64::max);
    let monitor: Vec<f64> = if axis.len() < 2 || !(variation > 1e-9 * scale.max(1.0)) {
        vec![1.0 / half; m]
    } else {
        let slopes: Vec<(f64, f64)> = axis
            .windows(2)
            .map(|w| (0.5 * (w[0].0 + w[1].0), ((w[1].1 - w[0].1) / (w[1].0 - w[0].0)).abs()))
            .collect();
        let max_slope = slopes.iter().map(|s| s.1).fold(0.0, f64::max);
        // Length of the steepest wall: the variation it makes over its steepest slope.
        let wall_length = (variation / max_slope).clamp(1e-6 * half, half);
        // Translates a third of a wall apart cover the sweep (at most SWEEP_TRANSLATES).
        let translates = ((sweep.abs() / (wall_length / 3.0)).ceil() as usize).min(SWEEP_TRANSLATES);
        // The slope on the sample grid once; a translate by `shift` is then a shift of indices
        // (to the nearest sample, `dz = L/2 / MONITOR_SAMPLES` apart).
        let sampled: Vec<f64> = samples.iter().map(|&z| stretch_at(z, &slopes)).collect();
        let mut wall = sampled.clone();
        for k in 1..=translates {
            let offset = (sweep * k as f64 / translates as f64 / dz).round() as isize;
            for (i, w) in wall.iter_mut().enumerate() {
                let j = (i as isize - offset).clamp(0, m as isize - 1) as usize;
                *w = w.max(sampled[j]);
            }
        }
        for w in wall.iter_mut() {
            *w = w.powf(MONITOR_EXPONENT);
        }
        let decay = (-dz / wall_length).exp();
        for i in 1..m {
            wall[i] = wall[i].max(wall[i - 1] * decay);
        }
        for i in (0..m - 1).rev() {
            wall[i] = wall[i].max(wall[i + 1] * decay);
        }
        let wall_total: f64 = wall.iter().sum::<f64>() * dz;
        wall.iter().map(|w| (1.0 - WALL_SHARE) / half + WALL_SHARE * w / wall_total).collect()
    };
    // Elements per unit length max(c monitor, floor), c such that they add up to the count:
    // `nz` elements distributed by the monitor, and the elements the aspect floor adds where it
    // asks for more (a string growing along the plateau takes its elements from the floor, not
    // from the walls).
    let count_for =
        |c: f64| -> f64 { monitor.iter().zip(&floor).map(|(d, f)| (c * d).max(*f)).sum::<f64>() * dz };
    // (The monitor alone sums to `nz` up to rounding, which must not add an element.)
    let n = axial_count(nz.max((count_for(nz as f64) * (1.0 - 1e-9)).ceil() as usize));
    let (mut lo, mut hi) = (0.0, n as f64);
    // 2^-60 of the bracket: far below an element boundary's rounding.
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if count_for(mid) < n as f64 { lo = mid } else { hi = mid }
    }
    let density: Vec<f64> = monitor.iter().zip(&floor).map(|(d, f)| (hi * d).max(*f)).collect();
    let mut cumulative = Vec::with_capacity(m + 1);
    cumulative.push(0.0);
    for d in &density {
        cumulative.push(cumulative.last().unwrap() + d * dz);
    }
    let total = cumulative[m];
    let mut bounds = Vec::with_capacity(n + 1);
    bounds.push(0.0);
    let mut i = 0;
    for j in 1..n {
        let target = total * j as f64 / n as f64;
        while i + 1 < m && cumulative[i + 1] < target {
            i += 1;
        }
        let t = ((target - cumulative[i]) / (cumulative[i + 1] - cumulative[i])).clamp(0.0, 1.0);
        bounds.push((i as f64 + t) * dz);
    }
    bounds.push(half);
    bounds
}

/// The axial count the adaptive mesh uses for at least `n` elements: `n` up to 16, above that
/// the next of 8 counts per octave (`16, 18, ..., 30` times a power of two, 6-12% apart). The
/// mesh, its two refinements for the estimate and the failure retries (twice the count) then
/// move among a few counts whose symbolic factorisations are memoised, instead of building new
/// ones whenever the aspect bound or a wall asks for one element more.
pub fn axial_count(n: usize) -> usize {
    if n <= 16 {
        return n;
    }
    let mut octave = 1;
    while 32 * octave < n {
        octave *= 2;
    }
    (16..32).step_by(2).map(|m| m * octave).find(|&c| c >= n).unwrap_or(32 * octave)
}

/// The element counts of the adaptive mesh and the accuracy they serve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AdaptiveMesh {
    /// Relative error target on tension and amplitude.
    pub accuracy: f64,
    pub radial: usize,
    /// Axial elements distributed by the monitor; the aspect floor adds its own where it asks
    /// for more ([`swept_bounds`]), so the cylinder may have more. The error estimate's axial
    /// share scales this count (it measures the walls' resolution).
    pub axial: usize,
    pub min_radial: usize,
    pub min_axial: usize,
    /// The largest element counts of the cylinder so far (radial, axial).
    pub largest: (usize, usize),
    /// The largest axial count that missed the accuracy (or failed a command) within the last
    /// [`COARSEN_MEMORY`] commands, and how many commands ago: coarsening stays above it.
    pub insufficient: Option<(usize, usize)>,
}

/// Commands for which an axial count that missed the accuracy is not coarsened back to. Next to
/// a jump the error grows far faster as the mesh coarsens than the assumed order says (Gamma 10,
/// L 40 a, stretch 2.9: 2.5e-6 on 2 x 48, 7.6e-3 on 2 x 32), so a margin that allows halving is
/// no guide there, and a command on too coarse a mesh may fail outright (the continuation's
/// failure and retry cost 1.6 s at stretch 3.0 without this memory).
pub const COARSEN_MEMORY: usize = 4;

/// What the estimate says of an answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// Met; whether the next command may run on fewer radial elements, and the share of the
    /// axial elements it may run on (1: as many).
    Met { coarsen_radial: bool, coarsen_axial: f64 },
    /// Not met: the counts to try next (`None` when already at the largest mesh).
    Refine(Option<(usize, usize)>),
}

impl AdaptiveMesh {
    /// The starting mesh of a cylinder of reference length `length` whose walls are `l_wall` long
    /// (`None` without phase separation): axial elements no longer than half a wall, so that a
    /// wall the continuation forms is resolved at least coarsely before the estimate refines it
    /// (on longer ones the continuation through the jump fails: 2 x 13 at Gamma 10, L 40 a).
    pub fn new(accuracy: f64, length: f64, l_wall: Option<f64>) -> Self {
        let half = 0.5 * length;
        let (min_radial, min_axial) = match l_wall {
            Some(l) => (2, ((2.0 * half / l).ceil() as usize).clamp(4, MAX_AXIAL / 4)),
            None => (1, 4),
        };
        Self {
            accuracy,
            radial: min_radial,
            axial: min_axial,
            min_radial,
            min_axial,
            largest: (min_radial, min_axial),
            insufficient: None,
        }
    }

    /// Records that `nz` axial elements missed the accuracy (or failed the command).
    pub fn record_insufficient(&mut self, nz: usize) {
        let worst = self.insufficient.map_or(nz, |(n, _)| n.max(nz));
        self.insufficient = Some((worst, 0));
    }

    /// One command has been answered: the memory of insufficient counts ages.
    pub fn age(&mut self) {
        self.insufficient =
            self.insufficient.and_then(|(n, age)| (age + 1 < COARSEN_MEMORY).then_some((n, age + 1)));
    }

    /// Switches to `nr` radial elements and `nz` axial ones distributed by the monitor.
    pub fn set_counts(&mut self, (nr, nz): (usize, usize)) {
        (self.radial, self.axial) = (nr, nz);
    }

    /// Records that a mesh of `nr` x `nz` elements was used (with the aspect floor's elements).
    pub fn note_elements(&mut self, (nr, nz): (usize, usize)) {
        self.largest = (self.largest.0.max(nr), self.largest.1.max(nz));
    }

    /// The error each quantity may have at this answer.
    pub fn allowed(&self, tension: f64, amplitude: f64) -> (f64, f64) {
        (
            self.accuracy * tension.abs().max(TENSION_FLOOR),
            self.accuracy * amplitude.abs().max(AMPLITUDE_FLOOR),
        )
    }

    /// The verdict on an answer with tension `tension`, amplitude `amplitude` and estimate `e`.
    pub fn judge(&self, e: &FemEstimate, tension: f64, amplitude: f64) -> Verdict {
        let (t_ok, a_ok) = self.allowed(tension, amplitude);
        let ratio = (e.tension / t_ok).max(e.amplitude / a_ok);
        let share = |s: &super::estimate::Share| (s.tension.abs() / t_ok).max(s.amplitude.abs() / a_ok);
        let (radial, axial) = (share(&e.radial), share(&e.axial));
        if ratio <= 1.0 {
            // Fewer axial elements by the factor the margin allows at the assumed order (the
            // estimate grows as n^-4), at least 4/5 and at most half as many in one command: a
            // mesh refined for a jump comes back down in a few commands, not dozens.
            let coarsen_axial = if self.axial > self.min_axial && axial < 1.0 / COARSEN_MARGIN {
                (axial.max(1e-300) * COARSEN_MARGIN).powf(1.0 / ASSUMED_ORDER).clamp(0.5, 0.8)
            } else {
                1.0
            };
            return Verdict::Met {
                coarsen_radial: self.radial > self.min_radial && radial < 1.0 / RADIAL_COARSEN_MARGIN,
                coarsen_axial,
            };
        }
        let factor = |r: f64| (1.2 * r.max(1.0)).powf(1.0 / ASSUMED_ORDER).clamp(GROWTH.0, GROWTH.1);
        let grow = |n: usize, r: f64, max: usize| ((n as f64 * factor(r)).ceil() as usize).min(max);
        let mut next = (self.radial, self.axial);
        // The dominant direction is refined, and the other one too if its share alone is over
        // the accuracy and at least a third of the dominant one.
        if radial >= axial || (radial > 1.0 && radial >= axial / 3.0) {
            next.0 = grow(self.radial, radial, MAX_RADIAL).max(self.radial + 1).min(MAX_RADIAL);
        }
        if axial >= radial || (axial > 1.0 && axial >= radial / 3.0) {
            next.1 = grow(self.axial, axial, MAX_AXIAL);
        }
        if next == (self.radial, self.axial) { Verdict::Refine(None) } else { Verdict::Refine(Some(next)) }
    }

    /// The counts after an answer that met the accuracy with a wide margin: the smallest for a
    /// homogeneous state (exact on any mesh, and long thin elements give spurious soft modes),
    /// otherwise one radial element fewer and 4/5 of the axial count, as the verdict says.
    pub fn coarsened(&self, homogeneous: bool, radial: bool, axial: f64) -> (usize, usize) {
        if homogeneous {
            return (self.min_radial, self.min_axial);
        }
        let nr = if radial { (self.radial - 1).max(self.min_radial) } else { self.radial };
        let nz = if axial < 1.0 {
            let above = self.insufficient.map_or(0, |(n, _)| axial_count(n + 1));
            ((self.axial as f64 * axial).floor() as usize).max(self.min_axial).max(above).min(self.axial)
        } else {
            self.axial
        };
        (nr, nz)
    }

    /// Counts for a retry after a failed command (a mesh too coarse for the jump it had to make),
    /// the `failures`-th of this command: twice the axial elements, and from the second retry on
    /// one radial element more up to 4 (the continuation's failures at Gamma >= 20 are elements
    /// inverted under the surface at a steep wall, which axial refinement alone does not cure; at
    /// Gamma 10 the first doubling suffices and a radial element more would double its cost).
    pub fn after_failure(&self, failures: usize) -> Option<(usize, usize)> {
        let radial = if failures > 0 && self.radial < 4 { self.radial + 1 } else { self.radial };
        let next = (radial.min(MAX_RADIAL), (2 * self.axial).min(MAX_AXIAL));
        (next != (self.radial, self.axial)).then_some(next)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axial_counts_lie_on_a_ladder_of_eight_per_octave() {
        assert_eq!((1..=16).map(axial_count).collect::<Vec<_>>(), (1..=16).collect::<Vec<_>>());
        assert_eq!([17, 26, 27, 31, 33, 61, 65, 1000].map(axial_count), [18, 26, 28, 32, 36, 64, 72, 1024]);
        for n in 1..3000 {
            let c = axial_count(n);
            assert!(c >= n && (c as f64) <= 1.125 * n as f64 + 1.0, "{n} -> {c}");
            assert_eq!(axial_count(c), c);
            assert_eq!(axial_count(2 * c), 2 * c, "twice a ladder count is on the ladder");
        }
    }

    #[test]
    fn equidistribution_is_uniform_for_a_homogeneous_state_and_crowds_a_wall() {
        let flat: Vec<(f64, f64)> = (0..40).map(|i| (0.25 + 0.5 * i as f64, 2.0)).collect();
        let b = equidistributed_bounds(&flat, 20.0, 10, 1);
        assert!(b.iter().enumerate().all(|(j, z)| (z - 2.0 * j as f64).abs() < 1e-12), "{b:?}");
        let wall: Vec<(f64, f64)> = (0..400)
            .map(|i| 0.025 + 0.05 * i as f64)
            .map(|z| (z, 1.0 + 0.5 * ((z - 8.0) / 0.8).tanh()))
            .collect();
        let b = equidistributed_bounds(&wall, 20.0, 20, 1);
        assert_eq!(b.len(), 21);
        let string: Vec<(f64, f64)> = flat.iter().map(|&(z, _)| (z, 16.0)).collect();
        let stretched = equidistributed_bounds(&string, 20.0, 10, 2);
        let longest = stretched.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
        assert!(
            stretched.len() > 30 && longest <= MAX_STABILISED_ASPECT / (16f64.powf(1.5) * 2.0) + 1e-12,
            "aspect floor at stretch 16 on 2 radial elements: {stretched:?}"
        );
        let r_bounds = [0.0, 0.5, 1.0];
        let kappa = stabilisation(&string, &r_bounds, &stretched, |l| 1.0 / l + 10.0 * l.sqrt());
        assert!(
            kappa.iter().all(|&k| k == 256.0 && k >= STABILISATION_FACTOR * (1.0 / 16.0 + 40.0)),
            "every element of the string is stabilised: {kappa:?}"
        );
        // Stretch 2 on elements 0.5 a long and wide: aspect 2.8.
        let uniform = equidistributed_bounds(&flat, 20.0, 40, 2);
        let short = stabilisation(&flat, &r_bounds, &uniform, |l| 1.0 / l + 10.0 * l.sqrt());
        assert!(short.iter().all(|&k| k == 0.0), "elements within MAX_ASPECT are not: {short:?}");
        assert!(b.windows(2).all(|w| w[1] > w[0]));
        let inside = b.iter().filter(|&&z| (z - 8.0).abs() < 1.6).count();
        assert!(inside >= 6, "{inside} of 21 boundaries within two wall half-widths: {b:?}");
        let widths: Vec<f64> = b.windows(2).map(|w| w[1] - w[0]).collect();
        let ratio = widths.windows(2).map(|w| (w[1] / w[0]).max(w[0] / w[1])).fold(0.0, f64::max);
        assert!(ratio < 2.0, "neighbouring elements differ by {ratio}");
    }
}
