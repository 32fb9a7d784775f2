//! The pure part of the Rerun bridge: rig messages to plain geometry (meshes, polylines, plot
//! frames, colours), with no Rerun types, so all of it is unit-tested in the default build.
//! [`super::archetypes`] turns these into Rerun archetypes.
//!
//! Coordinates of the 3-D scene: the cylinder's axis is `x` (current axial position `z`, in the
//! reference radius `a`), its cross-section is the `y`-`z` plane, `z` up.

use plotters::style::RGBColor;
use plotters::style::colors::colormaps::ViridisRGB;

use crate::physics::hysteresis::{HysteresisPredictor, cycle_protocol};
use crate::physics::material::Material;
use crate::physics::theory::Theory;
use crate::ros::msgs::{CylinderProfile, RigState};

/// Reference length (in `a`) of the cylinder drawn for models that publish no profile (the
/// closed-form theory): the 40 a of the `wall1d` and `fem` fidelities, so the pictures compare.
pub const THEORY_DRAWN_LENGTH: f64 = 40.0;

/// Segments around the axis of the revolved surface: the polygon's area is
/// `n sin(2 pi / n) / (2 pi)` of the circle's, 0.28 % short at 48.
pub const DEFAULT_SEGMENTS: usize = 48;

/// A triangle mesh with one normal and one colour per vertex.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SurfaceMesh {
    pub positions: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    pub colors: Vec<[u8; 4]>,
    pub triangles: Vec<[u32; 3]>,
}

impl SurfaceMesh {
    /// The enclosed volume by the divergence theorem (the mesh is closed, triangles outward).
    pub fn enclosed_volume(&self) -> f64 {
        let p = |i: u32| self.positions[i as usize].map(f64::from);
        self.triangles
            .iter()
            .map(|&[a, b, c]| {
                let (a, b, c) = (p(a), p(b), p(c));
                let cross = [b[1] * c[2] - b[2] * c[1], b[2] * c[0] - b[0] * c[2], b[0] * c[1] - b[1] * c[0]];
                (a[0] * cross[0] + a[1] * cross[1] + a[2] * cross[2]) / 6.0
            })
            .sum()
    }
}

/// What a surface is coloured by.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColourBy {
    /// The profile's axial pressure (models that have one).
    Pressure,
    /// The local on-axis stretch (when the profile carries no pressure).
    Stretch,
}

impl ColourBy {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Pressure => "pressure [mu]",
            Self::Stretch => "local stretch",
        }
    }

    /// Pressure when the profile has it (one value per node), else the local stretch.
    pub fn for_profile(profile: &CylinderProfile) -> Self {
        if !profile.pressure.is_empty() && profile.pressure.len() == profile.z.len() {
            Self::Pressure
        } else {
            Self::Stretch
        }
    }

    pub fn values(self, profile: &CylinderProfile) -> &[f64] {
        match self {
            Self::Pressure => &profile.pressure,
            Self::Stretch => &profile.stretch,
        }
    }
}

/// Why a profile cannot be drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    #[error(
        "profile of seq {seq}: z has {z} values, radius {radius}, stretch {stretch} (they must be equal)"
    )]
    Lengths { seq: u64, z: usize, radius: usize, stretch: usize },
    #[error("profile of seq {seq} has {0} nodes; at least 2 are needed", .nodes)]
    TooShort { seq: u64, nodes: usize },
    #[error("profile of seq {seq}: node {index} is not finite or has a negative radius")]
    NotFinite { seq: u64, index: usize },
    #[error("profile of seq {seq}: z decreases at node {index}")]
    Unordered { seq: u64, index: usize },
}

/// Checks that a profile can be drawn: equal lengths, at least two nodes, finite values, z
/// non-decreasing (equal z is a sharp wall).
pub fn check_profile(profile: &CylinderProfile) -> Result<(), GeometryError> {
    let seq = profile.seq;
    let (z, radius, stretch) = (profile.z.len(), profile.radius.len(), profile.stretch.len());
    if z != radius || z != stretch {
        return Err(GeometryError::Lengths { seq, z, radius, stretch });
    }
    if z < 2 {
        return Err(GeometryError::TooShort { seq, nodes: z });
    }
    for i in 0..z {
        let finite =
            profile.z[i].is_finite() && profile.radius[i].is_finite() && profile.stretch[i].is_finite();
        if !finite || profile.radius[i] < 0.0 {
            return Err(GeometryError::NotFinite { seq, index: i });
        }
        if i > 0 && profile.z[i] < profile.z[i - 1] {
            return Err(GeometryError::Unordered { seq, index: i });
        }
    }
    Ok(())
}

/// The exact volume of the surface of revolution of the piecewise-linear meridian (a stack of
/// conical frustums), in `a^3`.
pub fn frustum_volume(z: &[f64], radius: &[f64]) -> f64 {
    z.windows(2)
        .zip(radius.windows(2))
        .map(|(z, r)| std::f64::consts::PI * (z[1] - z[0]) * (r[0] * r[0] + r[0] * r[1] + r[1] * r[1]) / 3.0)
        .sum()
}

/// The nodes of a meridian to draw: the Douglas-Peucker simplification of the polyline
/// `(z, r)` to within `tolerance` (in `a`), first and last node always kept, in order. The
/// models' profiles carry hundreds of nodes, mostly on flat plateaus; a mesh ring per node
/// would make each frame megabytes.
pub fn simplify(z: &[f64], r: &[f64], tolerance: f64) -> Vec<usize> {
    let n = z.len();
    if n <= 2 {
        return (0..n).collect();
    }
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[n - 1] = true;
    let mut stack = vec![(0usize, n - 1)];
    while let Some((a, b)) = stack.pop() {
        let (dz, dr) = (z[b] - z[a], r[b] - r[a]);
        let length = dz.hypot(dr);
        let (mut worst, mut at) = (0.0f64, a);
        for i in a + 1..b {
            let (pz, pr) = (z[i] - z[a], r[i] - r[a]);
            // Distance from the chord (or from its start when the chord has no length).
            let distance = if length > 0.0 { (pz * dr - pr * dz).abs() / length } else { pz.hypot(pr) };
            if distance > worst {
                worst = distance;
                at = i;
            }
        }
        if worst > tolerance {
            keep[at] = true;
            stack.push((a, at));
            stack.push((at, b));
        }
    }
    (0..n).filter(|&i| keep[i]).collect()
}

/// The closed surface of revolution of a checked profile about the `x` axis: one ring of
/// `segments` vertices per node, and a flat cap at each end. `colors` has one colour per node.
pub fn revolve(z: &[f64], radius: &[f64], colors: &[[u8; 4]], segments: usize) -> SurfaceMesh {
    let segments = segments.max(3);
    let nodes = z.len();
    let mut mesh = SurfaceMesh::default();
    let angle = |j: usize| 2.0 * std::f64::consts::PI * j as f64 / segments as f64;
    for i in 0..nodes {
        // Meridian normal from the chord through the neighbours: (-dr, dz) in (axial, radial). A
        // sharp wall (equal z) gets a purely axial normal.
        let (lo, hi) = (i.saturating_sub(1), (i + 1).min(nodes - 1));
        let (dz, dr) = (z[hi] - z[lo], radius[hi] - radius[lo]);
        let norm = dz.hypot(dr).max(f64::MIN_POSITIVE);
        let (n_axial, n_radial) = (-dr / norm, dz / norm);
        for j in 0..segments {
            let (s, c) = angle(j).sin_cos();
            mesh.positions.push([z[i] as f32, (radius[i] * c) as f32, (radius[i] * s) as f32]);
            mesh.normals.push([n_axial as f32, (n_radial * c) as f32, (n_radial * s) as f32]);
            mesh.colors.push(colors[i]);
        }
    }
    let ring = |i: usize, j: usize| (i * segments + j % segments) as u32;
    for i in 0..nodes - 1 {
        for j in 0..segments {
            // Counter-clockwise seen from outside (normals outward).
            mesh.triangles.push([ring(i, j), ring(i, j + 1), ring(i + 1, j + 1)]);
            mesh.triangles.push([ring(i, j), ring(i + 1, j + 1), ring(i + 1, j)]);
        }
    }
    for (end, i, axial) in [(0usize, 0usize, -1.0f32), (1, nodes - 1, 1.0)] {
        let centre = mesh.positions.len() as u32;
        mesh.positions.push([z[i] as f32, 0.0, 0.0]);
        mesh.normals.push([axial, 0.0, 0.0]);
        mesh.colors.push(colors[i]);
        for j in 0..segments {
            if end == 0 {
                mesh.triangles.push([centre, ring(i, j + 1), ring(i, j)]);
            } else {
                mesh.triangles.push([centre, ring(i, j), ring(i, j + 1)]);
            }
        }
    }
    mesh
}

/// The whole cylinder's values from the computed half's (`z >= 0`, from the bead centre): the
/// half mirrored to `z < 0` ahead of it, so the bead sits in the middle. A node at `z = 0` is not
/// doubled. `mirror(z, z)` with the sign flipped gives the positions: see [`mirror_z`].
pub fn mirror<T: Copy>(z: &[f64], values: &[T]) -> Vec<T> {
    let skip = usize::from(z.first() == Some(&0.0));
    values.iter().skip(skip).rev().chain(values.iter()).copied().collect()
}

/// The positions of [`mirror`]: `-z` reversed, then `z`.
pub fn mirror_z(z: &[f64]) -> Vec<f64> {
    let skip = usize::from(z.first() == Some(&0.0));
    z.iter().skip(skip).rev().map(|&v| -v).chain(z.iter().copied()).collect()
}

/// The largest radius of the drawn cylinder, as a share of its drawn half-length (1).
pub const DRAWN_RADIUS_SHARE: f64 = 0.8;

/// The uniform scale the 3-D view draws a cylinder of `half_length` and largest radius `r_max`
/// (in `a`) at: its ends at +-1 (or its largest radius at [`DRAWN_RADIUS_SHARE`], when that is
/// the larger), so one fixed eye frames every state, from the thick short cylinder at lambda_min
/// to a long thin string, shapes undistorted. 1 for a degenerate profile.
pub fn drawn_scale(half_length: f64, r_max: f64) -> f64 {
    let extent = half_length.abs().max(r_max / DRAWN_RADIUS_SHARE);
    if extent.is_finite() && extent > 0.0 { 1.0 / extent } else { 1.0 }
}

/// The viridis colour map (plotters' `ViridisRGB`, matplotlib's default): `lo` is dark
/// blue-violet, `hi` yellow. Values outside clamp; a degenerate or NaN range gives the middle
/// (plotters itself would panic on a NaN).
pub fn colormap(value: f64, lo: f64, hi: f64) -> [u8; 4] {
    let t = if hi > lo && value.is_finite() { ((value - lo) / (hi - lo)).clamp(0.0, 1.0) } else { 0.5 };
    let RGBColor(r, g, b) = ViridisRGB::get_color(t);
    [r, g, b, 255]
}

/// A running colour range, so one run's frames share one scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColourRange {
    pub lo: f64,
    pub hi: f64,
}

impl ColourRange {
    pub fn empty() -> Self {
        Self { lo: f64::INFINITY, hi: f64::NEG_INFINITY }
    }

    pub fn include(&mut self, values: &[f64]) {
        for &v in values.iter().filter(|v| v.is_finite()) {
            self.lo = self.lo.min(v);
            self.hi = self.hi.max(v);
        }
    }
}

/// The shape the infinite-cylinder theory implies for a state, on a cylinder of reference length
/// `reference_length`: homogeneous at the imposed stretch, or a bead (stretch `lambda1`, radius
/// `1/sqrt(lambda1)`, reference fraction `bead_fraction`) and a string (`lambda2`) joined by a
/// sharp wall (two nodes at one z), the bead at z = 0. Volume is conserved exactly. `None` for an
/// error state or a state the theory cannot place.
pub fn theory_profile(
    state: &RigState,
    material: Material,
    reference_length: f64,
) -> Option<CylinderProfile> {
    if state.is_error() || !(state.stretch.is_finite() && state.stretch > 0.0) {
        return None;
    }
    let piece = |stretch: f64| (1.0 / stretch.sqrt(), stretch);
    let mut profile = CylinderProfile {
        header: state.header.clone(),
        seq: state.seq,
        z: vec![],
        radius: vec![],
        stretch: vec![],
        pressure: vec![],
    };
    let mut push = |z: f64, (r, s): (f64, f64)| {
        profile.z.push(z);
        profile.radius.push(r);
        profile.stretch.push(s);
    };
    if state.phase == RigState::PHASE_SEPARATED {
        let c = Theory::with_material(state.gamma, material).ok()?.coexistence()?;
        let f = state.bead_fraction.clamp(0.0, 1.0);
        let bead_end = f * reference_length * c.lambda1;
        let total = bead_end + (1.0 - f) * reference_length * c.lambda2;
        push(0.0, piece(c.lambda1));
        push(bead_end, piece(c.lambda1));
        push(bead_end, piece(c.lambda2));
        push(total, piece(c.lambda2));
    } else {
        push(0.0, piece(state.stretch));
        push(reference_length * state.stretch, piece(state.stretch));
    }
    Some(profile)
}

/// Maps data coordinates into a fixed on-screen box for Rerun's 2-D views, whose `y` points
/// down: data `y` is drawn upwards. The box is `width` x `height` view units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlotFrame {
    pub x: (f64, f64),
    pub y: (f64, f64),
    pub width: f64,
    pub height: f64,
}

/// One labelled tick (or axis title) of a plot frame, in view coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotLabel {
    pub position: [f32; 2],
    pub text: String,
}

/// A plot frame's axes: the two axis lines and tick marks as polylines, and the labels.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlotAxes {
    pub lines: Vec<Vec<[f32; 2]>>,
    pub labels: Vec<PlotLabel>,
}

impl PlotFrame {
    /// A frame over nice rounded ranges containing `x` and `y` (each widened if degenerate).
    pub fn around(x: (f64, f64), y: (f64, f64), width: f64, height: f64) -> Self {
        Self { x: nice_range(x), y: nice_range(y), width, height }
    }

    pub fn map(&self, x: f64, y: f64) -> [f32; 2] {
        let u = (x - self.x.0) / (self.x.1 - self.x.0) * self.width;
        let v = (y - self.y.0) / (self.y.1 - self.y.0) * self.height;
        [u as f32, (-v) as f32]
    }

    pub fn contains(&self, x: f64, y: f64) -> bool {
        x >= self.x.0 && x <= self.x.1 && y >= self.y.0 && y <= self.y.1
    }

    /// A polyline in data coordinates, mapped; non-finite points are left out.
    pub fn polyline(&self, points: impl IntoIterator<Item = (f64, f64)>) -> Vec<[f32; 2]> {
        points
            .into_iter()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .map(|(x, y)| self.map(x, y))
            .collect()
    }

    /// Axes along the bottom and left edges with ticks at round values, and the axis titles.
    pub fn axes(&self, x_title: &str, y_title: &str) -> PlotAxes {
        let mut axes = PlotAxes::default();
        let (x0, x1, y0, y1) = (self.x.0, self.x.1, self.y.0, self.y.1);
        axes.lines.push(vec![self.map(x0, y1), self.map(x0, y0), self.map(x1, y0)]);
        let tick = (self.width.min(self.height) * 0.02) as f32;
        for x in nice_ticks(x0, x1, 6) {
            let [u, v] = self.map(x, y0);
            axes.lines.push(vec![[u, v], [u, v + tick]]);
            axes.labels.push(PlotLabel { position: [u, v + 3.0 * tick], text: format_tick(x) });
        }
        for y in nice_ticks(y0, y1, 5) {
            let [u, v] = self.map(x0, y);
            axes.lines.push(vec![[u, v], [u - tick, v]]);
            axes.labels.push(PlotLabel { position: [u - 4.0 * tick, v], text: format_tick(y) });
        }
        let [u, v] = self.map(x1, y0);
        axes.labels.push(PlotLabel { position: [u, v + 7.0 * tick], text: x_title.to_owned() });
        let [u, v] = self.map(x0, y1);
        axes.labels.push(PlotLabel { position: [u, v - 3.0 * tick], text: y_title.to_owned() });
        axes
    }
}

/// A tick label: few digits, no trailing zeros.
fn format_tick(value: f64) -> String {
    let text = format!("{value:.3}");
    let text = text.trim_end_matches('0').trim_end_matches('.');
    if text == "-0" { "0".to_owned() } else { text.to_owned() }
}

/// The step of about `target` round ticks (1, 2 or 5 times a power of ten) over `[lo, hi]`.
fn tick_step(lo: f64, hi: f64, target: usize) -> f64 {
    let raw = (hi - lo) / target.max(1) as f64;
    let power = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0].into_iter().map(|m| m * power).find(|s| *s >= raw).unwrap_or(10.0 * power)
}

/// Round values in `[lo, hi]`, about `target` of them.
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite() && hi > lo) {
        return vec![];
    }
    let step = tick_step(lo, hi, target);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// `[lo, hi]` widened to multiples of a round tick step (a degenerate range gets +-1 or +-10 %).
pub fn nice_range((lo, hi): (f64, f64)) -> (f64, f64) {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() { (lo.min(hi), lo.max(hi)) } else { (0.0, 1.0) };
    let (lo, hi) = if hi - lo > 1e-12 * hi.abs().max(1.0) {
        (lo, hi)
    } else {
        let pad = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        (lo - pad, hi + pad)
    };
    let step = tick_step(lo, hi, 5);
    ((lo / step).floor() * step, (hi / step).ceil() * step)
}

/// The theory's quasi-static loop `lambda_min -> to -> lambda_min` at `gamma` for `material`
/// (about `points` commands each way), as `(stretch, tension, amplitude)`.
pub fn theory_loop(gamma: f64, material: Material, to: f64, points: usize) -> Option<Vec<(f64, f64, f64)>> {
    let theory = Theory::with_material(gamma, material).ok()?;
    let from = theory.lambda_min();
    if !(to.is_finite() && to > from) {
        return None;
    }
    let stretches = cycle_protocol(from, to, (to - from) / points.max(1) as f64).ok()?;
    let mut predictor = HysteresisPredictor::new(theory);
    stretches
        .into_iter()
        .map(|s| predictor.step(s).ok().map(|p| (p.stretch, p.tension, p.amplitude)))
        .collect()
}

/// Points per homogeneous branch of [`load_control_loop`].
const BRANCH_POINTS: usize = 200;

/// The theory's load-controlled Z-loop at `gamma` for `material`, as one polyline in
/// `(stretch, tension)`: the bead branch from `lo` up to `lambda_-` (`T_max`), the loading jump to
/// the string branch, the string branch up to `hi` and back down to `lambda_+` (`T_min`), the
/// unloading jump to the bead side; and the Maxwell plateau `(lambda1, T*) - (lambda2, T*)`.
/// `None` without phase separation (no loop).
pub fn load_control_loop(
    gamma: f64,
    material: Material,
    lo: f64,
    hi: f64,
) -> Option<(Vec<(f64, f64)>, [(f64, f64); 2])> {
    let theory = Theory::with_material(gamma, material).ok()?;
    let (snap, co) = (theory.load_control()?, theory.coexistence()?);
    let branch = |from: f64, to: f64| -> Vec<(f64, f64)> {
        (0..=BRANCH_POINTS)
            .map(|k| from + (to - from) * k as f64 / BRANCH_POINTS as f64)
            .map(|l| (l, theory.tension(l)))
            .collect()
    };
    let (load, unload) = (snap.loading, snap.unloading);
    let (lo, hi) = (lo.min(unload.to).min(load.from), hi.max(load.to));
    let mut points = branch(lo, load.from);
    points.extend(branch(load.to, hi));
    points.extend(branch(hi, unload.from));
    points.push((unload.to, unload.tension));
    Some((points, [(co.lambda1, co.tension), (co.lambda2, co.tension)]))
}

/// The far end of the drawn theory loop: past the observed stretches and past the theory's
/// string binodal `lambda2` (so the loop closes), at least 5 (the default protocol's top).
pub fn theory_loop_end(gamma: f64, material: Material, observed_max: f64) -> f64 {
    let lambda2 =
        Theory::with_material(gamma, material).ok().and_then(|t| t.coexistence()).map_or(0.0, |c| c.lambda2);
    let end = observed_max.max(1.1 * lambda2).max(5.0);
    (end * 2.0).ceil() / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::msgs::Header;

    fn state(stretch: f64, phase: u8, bead_fraction: f64) -> RigState {
        let mut s = RigState::rejection(1, stretch, 10.0, "theory", String::new());
        s.phase = phase;
        s.bead_fraction = bead_fraction;
        s.tension = 1.0;
        s.amplitude = 0.0;
        s
    }

    #[test]
    fn the_revolved_mesh_is_a_polygonal_frustum_stack_converging_at_second_order() {
        // A bead-like meridian: r(z) = 1 + 0.5 sin(z), z in [0, 6].
        let n = 61;
        let z: Vec<f64> = (0..n).map(|i| 6.0 * i as f64 / (n - 1) as f64).collect();
        let r: Vec<f64> = z.iter().map(|z| 1.0 + 0.5 * z.sin()).collect();
        let exact = frustum_volume(&z, &r);
        let colors = vec![[0, 0, 0, 255]; n];
        let mut errors = vec![];
        for segments in [12, 24, 48, 96] {
            let mesh = revolve(&z, &r, &colors, segments);
            assert_eq!(mesh.positions.len(), n * segments + 2);
            assert_eq!(mesh.triangles.len(), 2 * (n - 1) * segments + 2 * segments);
            // Each planar quad strip is a polygonal frustum: the area ratio of the inscribed
            // regular polygon, exactly (up to f32 vertex rounding).
            let ratio = segments as f64 * (2.0 * std::f64::consts::PI / segments as f64).sin()
                / (2.0 * std::f64::consts::PI);
            let volume = mesh.enclosed_volume();
            assert!(
                (volume / (exact * ratio) - 1.0).abs() < 1e-6,
                "{segments}: {volume} vs {}",
                exact * ratio
            );
            errors.push((volume / exact - 1.0).abs());
        }
        let orders: Vec<f64> = errors.windows(2).map(|e| (e[0] / e[1]).log2()).collect();
        println!("mesh volume relative errors {errors:?}, observed orders {orders:?}");
        for order in orders {
            assert!((order - 2.0).abs() < 0.02, "observed order {order}");
        }
    }

    #[test]
    fn simplified_meridians_stay_within_the_tolerance() {
        // A tanh wall between a bead (r = 1.68) and a string (r = 0.47) on 2001 nodes.
        let n = 2001;
        let z: Vec<f64> = (0..n).map(|i| 100.0 * i as f64 / (n - 1) as f64).collect();
        let r: Vec<f64> = z.iter().map(|z| 1.075 - 0.605 * ((z - 10.0) / 0.8).tanh()).collect();
        let tolerance = 2e-3;
        let kept = simplify(&z, &r, tolerance);
        assert_eq!((kept[0], *kept.last().unwrap()), (0, n - 1));
        assert!(kept.len() < 60, "{} nodes kept", kept.len());
        // Every dropped node is within the tolerance of the kept polyline.
        let mut worst = 0.0f64;
        for w in kept.windows(2) {
            for i in w[0]..=w[1] {
                let t = (z[i] - z[w[0]]) / (z[w[1]] - z[w[0]]);
                let along = r[w[0]] + t * (r[w[1]] - r[w[0]]);
                worst = worst.max((r[i] - along).abs());
            }
        }
        println!("simplify: {n} -> {} nodes, worst radial deviation {worst:.2e} a", kept.len());
        assert!(worst <= 2.0 * tolerance, "{worst}");
        assert_eq!(simplify(&[0.0, 1.0, 2.0], &[1.0, 1.0, 1.0], 1e-9), vec![0, 2]);
        assert_eq!(simplify(&[0.0, 1.0, 1.0, 2.0], &[1.0, 1.0, 0.5, 0.5], 1e-9), vec![0, 1, 2, 3]);
    }

    #[test]
    fn normals_are_unit_and_outward() {
        let z = [0.0, 1.0, 1.0, 3.0];
        let r = [1.5, 1.5, 0.5, 0.5];
        let mesh = revolve(&z, &r, &[[0; 4]; 4], 16);
        for (p, n) in mesh.positions.iter().zip(&mesh.normals) {
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!((len - 1.0).abs() < 1e-6);
            // Outward: radial part along the position's radial direction, never inward.
            assert!(n[1] * p[1] + n[2] * p[2] >= -1e-6);
        }
        assert!(mesh.enclosed_volume() > 0.0, "triangles are oriented outward");
    }

    #[test]
    fn theory_profiles_conserve_volume_exactly() {
        let theory = Theory::new(10.0).unwrap();
        let c = theory.coexistence().unwrap();
        let l = THEORY_DRAWN_LENGTH;
        for (stretch, phase, f) in [
            (0.5, RigState::PHASE_HOMOGENEOUS, 1.0),
            (4.8, RigState::PHASE_HOMOGENEOUS, 0.0),
            (2.5, RigState::PHASE_SEPARATED, (c.lambda2 - 2.5) / (c.lambda2 - c.lambda1)),
        ] {
            let p = theory_profile(&state(stretch, phase, f), Material::NEO_HOOKEAN, l).unwrap();
            check_profile(&p).unwrap();
            // Incompressible: the deformed volume is the reference pi a^2 L.
            let volume = frustum_volume(&p.z, &p.radius);
            let reference = std::f64::consts::PI * l;
            assert!((volume / reference - 1.0).abs() < 1e-12, "{stretch}: {volume} vs {reference}");
            // The current length is the imposed mean stretch times L.
            let length = p.z.last().unwrap() - p.z[0];
            assert!((length / (stretch * l) - 1.0).abs() < 1e-12, "{stretch}: length {length}");
        }
        assert!(
            theory_profile(
                &RigState::rejection(2, 1.0, 10.0, "theory", "bad".into()),
                Material::NEO_HOOKEAN,
                l
            )
            .is_none()
        );
    }

    #[test]
    fn bad_profiles_are_named() {
        let mut p = CylinderProfile {
            header: Header::now(),
            seq: 9,
            z: vec![0.0, 1.0],
            radius: vec![1.0],
            stretch: vec![1.0, 1.0],
            pressure: vec![],
        };
        assert!(check_profile(&p).unwrap_err().to_string().contains("seq 9"));
        p.radius.push(f64::NAN);
        assert!(matches!(check_profile(&p), Err(GeometryError::NotFinite { index: 1, .. })));
        p.radius[1] = 1.0;
        p.z = vec![1.0, 0.0];
        assert!(matches!(check_profile(&p), Err(GeometryError::Unordered { index: 1, .. })));
        p.z = vec![0.0, 1.0];
        check_profile(&p).unwrap();
        assert_eq!(ColourBy::for_profile(&p), ColourBy::Stretch);
        p.pressure = vec![0.5, 0.7];
        assert_eq!(ColourBy::for_profile(&p), ColourBy::Pressure);
    }

    #[test]
    fn the_mirrored_cylinder_has_the_bead_in_the_middle() {
        let (z, r) = ([0.0, 1.0, 3.0], [1.5, 1.2, 0.5]);
        assert_eq!(mirror_z(&z), [-3.0, -1.0, 0.0, 1.0, 3.0]);
        assert_eq!(mirror(&z, &r), [0.5, 1.2, 1.5, 1.2, 0.5]);
        // A half that does not start on the bead centre keeps every node.
        assert_eq!(mirror_z(&[0.5, 1.0]), [-1.0, -0.5, 0.5, 1.0]);
        let mesh = revolve(&mirror_z(&z), &mirror(&z, &r), &[[0, 0, 0, 255]; 5], 8);
        let xs: Vec<f32> = mesh.positions.iter().map(|p| p[0]).collect();
        assert_eq!(xs.iter().copied().fold(f32::MAX, f32::min), -3.0);
        assert_eq!(xs.iter().copied().fold(f32::MIN, f32::max), 3.0);
    }

    #[test]
    fn the_drawn_scale_puts_the_ends_at_one_unless_the_radius_is_larger() {
        // A thick short cylinder at lambda_min (L 40, stretch 0.4) and a long string (stretch 6).
        assert_eq!(drawn_scale(8.0, 1.6), 1.0 / 8.0);
        assert_eq!(drawn_scale(120.0, 0.4), 1.0 / 120.0);
        // A short FEM cylinder whose bead is wider than it is long: the radius decides.
        assert_eq!(drawn_scale(2.0, 2.4), DRAWN_RADIUS_SHARE / 2.4);
        assert_eq!(drawn_scale(0.0, 0.0), 1.0);
        assert_eq!(drawn_scale(f64::NAN, f64::NAN), 1.0);
        assert_eq!(drawn_scale(f64::INFINITY, 1.0), 1.0);
    }

    #[test]
    fn colormap_ends_and_clamps() {
        assert_eq!(colormap(0.0, 0.0, 1.0), [68, 1, 84, 255]);
        assert_eq!(colormap(1.0, 0.0, 1.0), [254, 232, 37, 255]);
        assert_eq!(colormap(-5.0, 0.0, 1.0), colormap(0.0, 0.0, 1.0));
        assert_eq!(colormap(f64::NAN, 0.0, 1.0), colormap(0.5, 0.0, 1.0));
        assert_eq!(colormap(3.0, 1.0, 1.0), colormap(0.5, 0.0, 1.0));
    }

    #[test]
    fn plot_frames_put_data_up_and_ticks_on_round_values() {
        let frame = PlotFrame::around((0.353, 5.0), (0.0, 9.43), 100.0, 60.0);
        assert_eq!(frame.x, (0.0, 5.0));
        assert_eq!(frame.y, (0.0, 10.0));
        assert_eq!(frame.map(0.0, 0.0), [0.0, 0.0]);
        assert_eq!(frame.map(5.0, 10.0), [100.0, -60.0]);
        assert_eq!(nice_ticks(0.0, 5.0, 6), vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        let axes = frame.axes("stretch", "tension");
        assert!(axes.labels.iter().any(|l| l.text == "2.5" || l.text == "2"));
        assert_eq!(axes.labels.last().unwrap().text, "tension");
        let (lo, hi) = nice_range((1.0, 1.0));
        assert!(lo < 1.0 && hi > 1.0, "a degenerate range is widened: {lo} {hi}");
        assert_eq!(format_tick(-0.0), "0");
        assert_eq!(format_tick(0.25), "0.25");
    }

    #[test]
    fn the_theory_loop_is_the_hysteresis_predictor_cycle() {
        let theory = Theory::new(10.0).unwrap();
        let c = theory.coexistence().unwrap();
        let end = theory_loop_end(10.0, Material::NEO_HOOKEAN, 5.0);
        assert_eq!(end, 5.0);
        let lp = theory_loop(10.0, Material::NEO_HOOKEAN, end, 400).unwrap();
        assert_eq!(lp.len(), 801);
        // Loading jumps onto the plateau at lambda_-, unloading leaves it at lambda1.
        let on_plateau =
            |&(_, t, a): &(f64, f64, f64)| (t - c.tension).abs() < 1e-12 && (a - c.amplitude).abs() < 1e-12;
        let (loading, unloading) = lp.split_at(401);
        let first = loading.iter().find(|p| on_plateau(p)).unwrap().0;
        let last = unloading.iter().rev().find(|p| on_plateau(p)).unwrap().0;
        let sp = theory.spinodals().unwrap();
        assert!(first >= sp.lambda_minus && first - sp.lambda_minus < 0.02, "{first}");
        assert!(last >= c.lambda1 && last - c.lambda1 < 0.02, "{last}");
        assert!(
            theory_loop(2.0, Material::NEO_HOOKEAN, 5.0, 100).unwrap().iter().all(|p| p.2 == 0.0),
            "no separation below sqrt(32)"
        );
        assert!(theory_loop(-1.0, Material::NEO_HOOKEAN, 5.0, 100).is_none());
    }
}
