//! Axisymmetric finite elements for the incompressible hyperelastic cylinder with surface
//! energy: the first-principles model the theory and the 1-D wall model are approximations of.
//! Written below for the neo-Hookean law (the default); any [`Material`] (Mooney-Rivlin, Gent)
//! replaces `I1 - 3` by `2 W(I1, I2)` ([`FemConfig::with_material`], [`element`],
//! [`homogeneous_pressure_for`]; docs/fem.md, "Material laws").
//!
//! # The problem
//!
//! A cylinder of reference radius `a` and length `L`, shear modulus `mu`, surface tension
//! `gamma`, stores
//!
//! ```text
//! E = gamma * (current lateral area) + int (mu/2) (tr(F F^T) - 3) dV,     det F = 1.
//! ```
//!
//! Lengths are in `a`, `Gamma = gamma / (mu a)`, energies in `pi mu a^3` (so energy per unit
//! length and forces are in `pi mu a^2`, the theory's units). The reference domain is the
//! meridian half-plane `(R, Z) in [0, 1] x [0, L/2]`: `Z = 0` is the mirror plane through the
//! bead centre, `Z = L/2` the grip. Incompressibility is imposed exactly by a Lagrange multiplier,
//! the pressure `p` (in `mu`): we seek stationary points of
//!
//! ```text
//! Pi(x, p) = int [ I1 - 3 - 2 p (J - 1) ] R dR dZ  +  2 Gamma int_{R=1} r ds
//! ```
//!
//! with `I1 = a^2 + b^2 + c^2 + d^2 + (r/R)^2` and `J = (a d - b c) r/R`, `(a, b, c, d)` the
//! meridian gradient of the current position `(r, z)` (see [`element`]). The unknowns are the
//! current nodal positions (the displacement plus the reference position: the same thing, and the
//! element algebra is simpler) and the pressure coefficients.
//!
//! # Boundary conditions
//!
//! * axis `R = 0`: `r = 0` (`u_r = 0`); `z` free;
//! * mirror plane `Z = 0`: `z = 0` (`u_z = 0`); `r` free;
//! * grip `Z = L/2`: `z = lambda L/2` (the imposed mean stretch `lambda`), `r` free (the end
//!   slides radially, so it too is a mirror plane);
//! * lateral surface `R = 1`: traction-free apart from the surface tension, which is in `Pi`.
//!
//! The tension is the axial reaction at the grip, `T = dPi/d(z_grip)`: the sum of the residual
//! entries of the grip's `z` unknowns, in `pi mu a^2` (for the homogeneous state, `e'(lambda)`).
//!
//! # Discretisation: why Q2 / P1-discontinuous
//!
//! Displacement-only elements lock at `J = 1` (too many volume constraints per displacement
//! unknown); the mixed formulation removes the constraint from the displacement space and puts it
//! on a pressure space, which must be small enough to satisfy the inf-sup (LBB) condition and rich
//! enough to conserve volume well. The biquadratic (9-node) displacement with a *discontinuous*
//! linear pressure `p = p_0 + p_1 xi + p_2 eta` per element (Q2/P1-disc, as in deal.II step-44's
//! Q2-DGP1 choice) is inf-sup stable and locking-free, and its constant pressure mode makes every
//! element conserve its own volume: `int_e (J - 1) R dR dZ = 0` is one of the discrete equations.
//! On the structured mesh of rectangles used here, `J R = (a d - b c) r` is a polynomial of degree
//! 5 in each reference coordinate, which the 3 x 3 Gauss rule integrates exactly, so the discrete
//! per-element volume constraint *is* exact conservation of each element's volume of revolution
//! (checked independently by `pi int r^2 dz` along the surface, [`Cylinder::volume`]).
//! A homogeneous stretch `r = R / sqrt(lambda)`, `z = lambda Z`, `p = 1/lambda + Gamma
//! sqrt(lambda)` (any law: [`homogeneous_pressure_for`]) is in the discrete space and, with constant stresses, satisfies the discrete
//! equations exactly (the quadrature integrates them exactly), so homogeneous states are
//! reproduced to rounding: the patch test of this problem.
//!
//! The pressure is not condensed exactly: with `Pi` linear in `p`, the element pressure-pressure
//! block is zero (condensation as in step-44 needs its three-field `(u, p, J~)` form). The Newton
//! system is solved through the penalty-condensed stiffness `H = K + k B M^-1 B^T` instead: its
//! sparse Cholesky (where `H` is positive definite: a stable state) or its `L D L^T` (where it is
//! not: the unstable branches), and Uzawa iterations on the pressure, recover the exact
//! saddle-point step ([`linear`]). The symbolic factorisation is computed once per element count
//! and reused by every Newton iteration of every step. See docs/fem.md.
//!
//! # Solver
//!
//! Newton on the full residual with the exact tangent ([`element`]), a backtracking line search
//! on the Euclidean residual norm (the Lagrangian of a saddle point is no merit function), and
//! every trial point checked for inverted elements (`J <= 0`, `dr/dR <= 0` or `r/R <= 0` at a
//! quadrature point), which are rejected by the line search. Converged: the largest residual entry
//! below `1e-12` of the largest term magnitude making up the residual (its rounding scale). A
//! stretch step of a phase-separated state starts from its wall translated by the lever rule
//! ([`Cylinder::translated_wall`](transfer)), then from the secant through the last two states,
//! then from the previous state scaled affinely (`z *= lambda'/lambda`, `r *= sqrt(lambda/lambda')`,
//! pressure shifted by the homogeneous increment, exact for homogeneous states), and halves the
//! stretch increment (in `ln lambda`) when Newton fails. On any failure the previous state is
//! kept.
//!
//! Newton finds stationary points of either kind: the homogeneous state stays an equilibrium
//! past its spinodal. [`Cylinder::is_stable`] tells a minimum from a saddle (sparse Cholesky of the
//! penalty-condensed stiffness; the last Newton iteration's factorisation gives the same verdict,
//! [`NewtonReport::stable`]), and [`rig::FemModel`] uses it to follow the energy-minimising
//! path: sub-stepped commands, a stability test after every sub-step, and, when the branch
//! loses stability or ends, pseudo-arclength continuation of the slightly imperfect problem
//! from the last stable state through the folds to the next stable state ([`arclength`]).
//! Under an imposed tension the stretch is an unknown and the grip force the natural boundary
//! condition: [`load`] (bordered Newton, stability under load), [`rig::FemModel`] (the ramp and
//! the snap-through).
//!
//! # Measured (tests/fem.rs, 2-core machine)
//!
//! * tangent vs central differences: `6e-9` absolute on entries up to `58` (`1e-10` relative);
//! * homogeneous states at Gamma 3 and 10: tension to `7e-14` relative, surface radius to
//!   `3e-13 a`, volume to `6e-14`;
//! * Gamma 10, L = 40 a, mid-plateau: T within `5.5e-4` of T*, amplitude `8.5%` below the
//!   infinite-cylinder theory and `0.8%` above the 1-D wall model on the same cylinder, converged
//!   to `1e-5` already on 2 x 40 elements; `max |J - 1|` 0.11, 0.025, 0.0047 on 2 x 40, 3 x 80,
//!   4 x 160 (order about 2.2 in h); the total volume to `1e-15`;
//! * the Gamma 10, L = 40 a cycle 0.3 -> 5 -> 0.3 (95 commands, 2 x 40 elements, 4 jumps by
//!   arc-length continuation): 3.0-3.7 s, median command 11 ms (`stretch-rig bench fem`,
//!   docs/fem.md).

#![allow(clippy::needless_range_loop)]

pub mod adapt;
pub mod arclength;
pub mod element;
pub mod estimate;
mod gamma_path;
mod imperfection;
mod linear;
pub mod load;
pub mod rig;
pub mod transfer;

use super::solver_settings::LineSearch;
use std::sync::Arc;

use faer::sparse::SparseColMat;
use serde::Serialize;

use super::material::{Hyperelastic, Material};
use super::theory::{TheoryError, check_gamma, check_stretch};
use element::{Geometry, Inverted, LOCAL, NODES, Reference};
use linear::{Condensed, System};

/// The mesh and material of a cylinder.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FemConfig {
    /// `Gamma = gamma / (mu a)`.
    pub gamma: f64,
    /// Whole-cylinder reference length `L`, in `a` (the mesh covers `L/2`).
    pub length: f64,
    /// Elements across the radius.
    pub radial_elements: usize,
    /// Elements along `L/2`.
    pub axial_elements: usize,
    /// Ratio of consecutive axial element lengths, from the mirror plane outwards (1: uniform;
    /// `> 1`: finer at the bead centre).
    pub axial_grading: f64,
    /// The hyperelastic law (neo-Hookean unless set by [`FemConfig::with_material`]).
    pub material: Material,
}

impl FemConfig {
    /// A neo-Hookean cylinder on a uniform mesh.
    pub fn new(gamma: f64, length: f64, radial_elements: usize, axial_elements: usize) -> Self {
        Self {
            gamma,
            length,
            radial_elements,
            axial_elements,
            axial_grading: 1.0,
            material: Material::NEO_HOOKEAN,
        }
    }

    /// The same cylinder of another law (its parameters are checked where the law is made:
    /// [`Material::gent`], [`Material::mooney_rivlin`]).
    pub fn with_material(self, material: Material) -> Self {
        Self { material, ..self }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FemError {
    #[error(transparent)]
    Invalid(#[from] TheoryError),
    #[error("cylinder length L must be finite and > 0 (in a), got {value}")]
    InvalidLength { value: f64 },
    #[error("element counts must be between 1 and {MAX_ELEMENTS} (radial {radial}, axial {axial})")]
    InvalidElements { radial: usize, axial: usize },
    #[error(
        "axial grading (ratio of consecutive element lengths) must be finite and in [0.5, 2], got {value}"
    )]
    InvalidGrading { value: f64 },
    #[error(
        "inverted element at (R, Z) = ({r:.6}, {z:.6}) a: J = {jacobian:e}, dr/dR = {dr_dr:e}, \
         r/R = {hoop:e} at a quadrature point"
    )]
    InvertedElement { r: f64, z: f64, jacobian: f64, dr_dr: f64, hoop: f64 },
    #[error(
        "accuracy must be finite and in [{min:e}, {max:e}] (relative error of tension and amplitude), got {value}"
    )]
    InvalidAccuracy { value: f64, min: f64, max: f64 },
    #[error("invalid mesh: {reason}")]
    InvalidMesh { reason: String },
    #[error("the saddle-point matrix could not be factorised: {reason}")]
    Singular { reason: String },
    #[error(
        "Newton stagnated at stretch {stretch} after {iterations} iterations with relative residual \
         {residual:e} (tolerance {tolerance:e}) in pi mu a^2"
    )]
    Stagnated { stretch: f64, iterations: usize, residual: f64, tolerance: f64 },
    #[error("no stable state found at stretch {stretch}: {reason}")]
    NoStableState { stretch: f64, reason: String },
    #[error("no equilibrium at tension {tension} (pi mu a^2) near stretch {stretch}: {reason}")]
    NoEquilibriumAtTension { tension: f64, stretch: f64, reason: String },
    #[error("no state stable under the imposed tension {tension} (pi mu a^2): {reason}")]
    NoStableStateAtTension { tension: f64, reason: String },
    #[error("imperfection amplitude must be finite and > 0 (in mu), got {value}")]
    InvalidImperfection { value: f64 },
    #[error("arc-length continuation stopped at stretch {stretch} after {steps} steps: {reason}")]
    ArcStalled { stretch: f64, steps: usize, reason: String },
    #[error(
        "stretch step {from} -> {to} failed even after {halvings} halvings of the increment; last \
         error: {last}"
    )]
    StepFailed { from: f64, to: f64, halvings: usize, last: Box<FemError> },
}

impl From<Inverted> for FemError {
    fn from(e: Inverted) -> Self {
        Self::InvertedElement { r: e.r, z: e.z, jacobian: e.jacobian, dr_dr: e.dr_dr, hoop: e.hoop }
    }
}

/// Newton's record for one solve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NewtonReport {
    pub iterations: usize,
    /// Final `max |residual|` over the rounding scale of its terms (dimensionless).
    pub residual: f64,
    /// Line-search step lengths below 1 that were taken.
    pub damped_steps: usize,
    /// Whether the penalty-condensed stiffness at the last factorised iterate was positive
    /// definite (the stability verdict, see [`Cylinder::is_stable`], up to the last Newton
    /// correction); `None` when no iteration was needed.
    pub stable: Option<bool>,
}

/// Incompressibility diagnostics of a state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VolumeReport {
    /// `V / V0 - 1` of the whole half-cylinder, with `V = pi int r^2 dz` along the surface
    /// (independent of the quadrature of `J`).
    pub total_change: f64,
    /// `max_e |V_e / V_e0 - 1|` over the elements (quadrature of `J R`).
    pub max_element_change: f64,
    /// `max |J - 1|` over all quadrature points (dimensionless).
    pub max_j_error: f64,
}

/// The answer to a stretch step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FemStep {
    pub stretch: f64,
    /// Axial reaction at the grip, in `pi mu a^2`.
    pub tension: f64,
    /// `Pi / (L/2)`: the Lagrangian per unit reference length, in `pi mu a^2` (equal to the
    /// energy at a solution; the theory's `e(lambda) - 3/2` for a homogeneous state).
    pub energy_per_length: f64,
    /// Largest and smallest surface radius, in `a`.
    pub radius_max: f64,
    pub radius_min: f64,
    pub newton: NewtonReport,
    /// Sub-steps the stretch increment was cut into.
    pub substeps: usize,
    pub volume: VolumeReport,
}

/// Where each global unknown goes: positions `(r, z)` of node `k` at `2k`, `2k + 1`, then 3
/// pressure coefficients per element.
#[derive(Debug, Clone)]
struct Mesh {
    nr: usize,
    nz: usize,
    /// Element boundaries in `R` and `Z`.
    r_bounds: Vec<f64>,
    z_bounds: Vec<f64>,
    /// Reference nodal coordinates.
    node_r: Vec<f64>,
    node_z: Vec<f64>,
    /// Volume stabilisation of each element ([`Geometry::stabilisation`]; all 0 unless set).
    stabilisation: Vec<f64>,
}

impl Mesh {
    /// The mesh of `config`: uniform in `R`, geometrically graded in `Z`.
    fn new(config: &FemConfig) -> Self {
        let (nr, nz) = (config.radial_elements, config.axial_elements);
        let r_bounds: Vec<f64> = (0..=nr).map(|i| i as f64 / nr as f64).collect();
        let half = 0.5 * config.length;
        let g = config.axial_grading;
        let mut widths: Vec<f64> = (0..nz).map(|j| g.powi(j as i32)).collect();
        let total: f64 = widths.iter().sum();
        widths.iter_mut().for_each(|w| *w *= half / total);
        let mut z_bounds = vec![0.0];
        for w in &widths {
            z_bounds.push(z_bounds.last().unwrap() + w);
        }
        z_bounds[nz] = half;
        Self::from_bounds(r_bounds, z_bounds)
    }

    /// The tensor-product mesh with the given element boundaries (increasing, from 0).
    fn from_bounds(r_bounds: Vec<f64>, z_bounds: Vec<f64>) -> Self {
        let (nr, nz) = (r_bounds.len() - 1, z_bounds.len() - 1);
        let (cols, rows) = (2 * nr + 1, 2 * nz + 1);
        let mut node_r = vec![0.0; cols * rows];
        let mut node_z = vec![0.0; cols * rows];
        for j in 0..rows {
            let z = if j % 2 == 0 { z_bounds[j / 2] } else { 0.5 * (z_bounds[j / 2] + z_bounds[j / 2 + 1]) };
            for i in 0..cols {
                let r =
                    if i % 2 == 0 { r_bounds[i / 2] } else { 0.5 * (r_bounds[i / 2] + r_bounds[i / 2 + 1]) };
                node_r[j * cols + i] = r;
                node_z[j * cols + i] = z;
            }
        }
        Self { nr, nz, r_bounds, z_bounds, node_r, node_z, stabilisation: vec![0.0; nr * nz] }
    }

    fn cols(&self) -> usize {
        2 * self.nr + 1
    }

    fn nodes(&self) -> usize {
        self.node_r.len()
    }

    fn elements(&self) -> usize {
        self.nr * self.nz
    }

    fn unknowns(&self) -> usize {
        2 * self.nodes() + 3 * self.elements()
    }

    fn half_length(&self) -> f64 {
        self.z_bounds[self.nz]
    }

    /// Global node of local node `n = 3 b + a` of element `(er, ez)`.
    fn node(&self, er: usize, ez: usize, n: usize) -> usize {
        let (a, b) = (n % 3, n / 3);
        (2 * ez + b) * self.cols() + 2 * er + a
    }

    /// The 21 global unknowns of element `e = ez nr + er`, in the element's local order.
    fn element_dofs(&self, e: usize) -> [usize; LOCAL] {
        let (er, ez) = (e % self.nr, e / self.nr);
        let mut dofs = [0; LOCAL];
        for n in 0..NODES {
            let k = self.node(er, ez, n);
            dofs[2 * n] = 2 * k;
            dofs[2 * n + 1] = 2 * k + 1;
        }
        for m in 0..3 {
            dofs[2 * NODES + m] = 2 * self.nodes() + 3 * e + m;
        }
        dofs
    }

    fn geometry(&self, e: usize) -> Geometry {
        let (er, ez) = (e % self.nr, e / self.nr);
        Geometry {
            r0: self.r_bounds[er],
            hr: self.r_bounds[er + 1] - self.r_bounds[er],
            z0: self.z_bounds[ez],
            hz: self.z_bounds[ez + 1] - self.z_bounds[ez],
            on_surface: er + 1 == self.nr,
            stabilisation: self.stabilisation[e],
        }
    }

    /// Nodes on the surface `R = 1`, ordered by `Z`.
    fn surface_nodes(&self) -> Vec<usize> {
        (0..2 * self.nz + 1).map(|j| j * self.cols() + 2 * self.nr).collect()
    }

    /// Whether element `e` has nodes on the grip (its tangent has columns of the grip's `z`).
    fn touches_grip(&self, e: usize) -> bool {
        e / self.nr + 1 == self.nz
    }

    /// Nodes on the grip `Z = L/2`.
    fn grip_nodes(&self) -> Vec<usize> {
        (0..self.cols()).map(|i| 2 * self.nz * self.cols() + i).collect()
    }
}

/// One assembly of the residual (and tangent) at a state.
struct Assembled {
    lagrangian: f64,
    /// Residual of every global unknown (constrained ones included: the reactions).
    residual: Vec<f64>,
    /// Rounding scale of each residual entry.
    scale: Vec<f64>,
    /// Free-free tangent entries, in the order of the sparsity pattern's pairs.
    values: Option<Vec<f64>>,
    /// With the tangent: the penalty-condensed stiffness `K + k B M^-1 B^T` (stiffness
    /// pattern), and per element `B` (18 x 3) and `M^-1`, for the Uzawa solve.
    condensed: Option<Condensed>,
    /// With the tangent: `dR/dlambda` of the free unknowns (the grip's `z = lambda L/2`
    /// columns of the tangent times `L/2`), for the arc-length continuation.
    stretch_column: Option<Vec<f64>>,
    /// With the tangent: `d^2 Pi / d lambda^2` at fixed free unknowns (the grip-grip block of the
    /// tangent times `(L/2)^2`), the corner of the load-controlled problem's bordered tangent
    /// ([`load`]).
    stretch_stiffness: Option<f64>,
    volume: VolumeReport,
}

/// Element counts must lie in `1..=MAX_ELEMENTS`.
pub const MAX_ELEMENTS: usize = 100_000;

fn check_elements(radial: usize, axial: usize) -> Result<(), FemError> {
    let ok = |n: usize| (1..=MAX_ELEMENTS).contains(&n);
    if ok(radial) && ok(axial) { Ok(()) } else { Err(FemError::InvalidElements { radial, axial }) }
}

/// A finite-element cylinder and its current state.
#[derive(Clone)]
pub struct Cylinder {
    config: FemConfig,
    mesh: Mesh,
    reference: Reference,
    /// `free[global] = Some(index)` for unknowns that are solved for.
    free: Vec<Option<usize>>,
    free_count: usize,
    system: Arc<System>,
    /// Current global unknowns.
    state: Vec<f64>,
    stretch: f64,
    /// The converged state before the current one on the same branch, with its stretch: the
    /// secant predictor's other point (cleared whenever the state is set by other means).
    previous: Option<(Vec<f64>, f64)>,
    /// Amplitude `epsilon` of the imperfection load (0 but inside the arc-length continuation,
    /// see [`arclength`]).
    imperfection: f64,
}

/// Relative residual below which Newton has converged.
pub const TOLERANCE: f64 = 1e-12;
const MAX_ITERATIONS: usize = 25;
/// Relative residual below which Newton is at the rounding floor: the line search takes a full
/// step there whatever the norm does, and a stagnation there counts as converged.
const ROUNDING_FLOOR: f64 = 1e3 * TOLERANCE;
const MAX_HALVINGS: usize = 6;
/// Steps of the pseudo-transient continuation before it gives up.
const PSEUDO_TRANSIENT_ITERATIONS: usize = 200;
/// Largest diagonal shift `sigma` of the pseudo-transient continuation.
const MAX_SHIFT: f64 = 1e8;
/// Newton's backtracking on the Euclidean residual norm (the Lagrangian of a saddle point is no
/// merit), in the settings group the 1-D model's line search uses. `full_step_slope` is 0 (never
/// by slope): here the full step is taken below [`ROUNDING_FLOOR`] instead.
const LINE_SEARCH: LineSearch =
    LineSearch { sufficient_decrease: 1e-4, backtrack: 0.5, min_step: 1e-6, full_step_slope: 0.0 };

/// The inverse of a symmetric positive 3 x 3 matrix by cofactors; `None` if singular.
fn invert3(m: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let c = |i: usize, j: usize| {
        let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
        let (j1, j2) = ((j + 1) % 3, (j + 2) % 3);
        m[i1][j1] * m[i2][j2] - m[i1][j2] * m[i2][j1]
    };
    let det = m[0][0] * c(0, 0) + m[0][1] * c(0, 1) + m[0][2] * c(0, 2);
    if !(det.is_finite() && det != 0.0) {
        return None;
    }
    let mut inv = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            inv[i][j] = c(j, i) / det;
        }
    }
    Some(inv)
}

/// Homogeneous pressure of the neo-Hookean cylinder at stretch `lambda`, in `mu`: the radial
/// balance `mu/lambda - p = -gamma sqrt(lambda)/a` at the surface.
pub fn homogeneous_pressure(gamma: f64, stretch: f64) -> f64 {
    1.0 / stretch + gamma * stretch.sqrt()
}

/// Homogeneous pressure (the element's multiplier `p`) of a cylinder of `material` at stretch
/// `lambda`, in `mu`. The element's stress is `sigma = 2 W_1 B + 2 W_2 (I1 B - B^2) - p I`
/// (`I2 = (I1^2 - tr C^2)/2`); with `B = diag(1/lambda, 1/lambda, lambda^2)` the radial stress is
/// `2 W_1 / lambda + 2 W_2 (lambda + 1/lambda^2) - p`, and the radial balance at the surface,
/// `sigma_rr = -gamma sqrt(lambda) / a`, gives
///
/// ```text
/// p = 2 W_1 / lambda + 2 W_2 (lambda + 1/lambda^2) + Gamma sqrt(lambda)
/// ```
///
/// at the uniaxial invariants (neo-Hookean: `1/lambda + Gamma sqrt(lambda)`, exactly
/// [`homogeneous_pressure`]). NaN beyond a locking stretch.
pub fn homogeneous_pressure_for(material: &Material, gamma: f64, stretch: f64) -> f64 {
    if material.is_neo_hookean() {
        return homogeneous_pressure(gamma, stretch);
    }
    let l = stretch;
    let m = material.invariants(l * l + 2.0 / l, 2.0 * l + 1.0 / (l * l));
    2.0 * m.w1 / l + 2.0 * m.w2 * (l + 1.0 / (l * l)) + gamma * l.sqrt()
}

/// Checks a stretch for `material`: [`check_stretch`], and strictly inside the law's locking
/// stretches (the error names them).
pub fn check_stretch_for(material: &Material, stretch: f64) -> Result<f64, TheoryError> {
    let stretch = check_stretch(stretch)?;
    let range = material.uniaxial_range();
    if range.contains(stretch) {
        Ok(stretch)
    } else {
        Err(TheoryError::StretchBeyondLocking { value: stretch, material: *material, range })
    }
}

impl Cylinder {
    /// A cylinder at stretch 1 in its homogeneous equilibrium (`r = R`, `z = Z`, `p = 1 + Gamma`
    /// for neo-Hookean, [`homogeneous_pressure_for`] in general).
    pub fn new(config: FemConfig) -> Result<Self, FemError> {
        check_gamma(config.gamma)?;
        if !(config.length.is_finite() && config.length > 0.0) {
            return Err(FemError::InvalidLength { value: config.length });
        }
        check_elements(config.radial_elements, config.axial_elements)?;
        if !(config.axial_grading.is_finite() && (0.5..=2.0).contains(&config.axial_grading)) {
            return Err(FemError::InvalidGrading { value: config.axial_grading });
        }
        Self::build(config, Mesh::new(&config), None)
    }

    /// A cylinder on `mesh` at rest; `system` is reused when given (it depends only on the
    /// element counts, so a mesh whose nodes moved keeps its symbolic factorisations).
    fn build(config: FemConfig, mesh: Mesh, system: Option<Arc<System>>) -> Result<Self, FemError> {
        let mut free = vec![None; mesh.unknowns()];
        let cols = mesh.cols();
        let mut count = 0;
        for (k, slot) in free.iter_mut().enumerate() {
            let fixed = if k < 2 * mesh.nodes() {
                let node = k / 2;
                let (i, j) = (node % cols, node / cols);
                if k % 2 == 0 { i == 0 } else { j == 0 || j == 2 * mesh.nz }
            } else {
                false
            };
            if !fixed {
                *slot = Some(count);
                count += 1;
            }
        }
        let system = match system {
            Some(system) if system.nr == mesh.nr && system.nz == mesh.nz => system,
            _ => System::shared(&mesh, &free, count)?,
        };
        let mut state = vec![0.0; mesh.unknowns()];
        for k in 0..mesh.nodes() {
            state[2 * k] = mesh.node_r[k];
            state[2 * k + 1] = mesh.node_z[k];
        }
        for e in 0..mesh.elements() {
            state[2 * mesh.nodes() + 3 * e] = homogeneous_pressure_for(&config.material, config.gamma, 1.0);
        }
        Ok(Self {
            config,
            mesh,
            reference: Reference::new(),
            free,
            free_count: count,
            system,
            state,
            stretch: 1.0,
            previous: None,
            imperfection: 0.0,
        })
    }

    pub fn config(&self) -> &FemConfig {
        &self.config
    }

    /// The cylinder's law.
    pub fn material(&self) -> Material {
        self.config.material
    }

    /// The homogeneous pressure of this cylinder's law at `stretch` ([`homogeneous_pressure_for`]).
    pub fn homogeneous_pressure(&self, stretch: f64) -> f64 {
        homogeneous_pressure_for(&self.config.material, self.config.gamma, stretch)
    }

    /// Checks a stretch for this cylinder's law ([`check_stretch_for`]: Gent's locking stretches
    /// are refused, naming them).
    pub fn check_stretch(&self, stretch: f64) -> Result<f64, FemError> {
        Ok(check_stretch_for(&self.config.material, stretch)?)
    }

    pub fn stretch(&self) -> f64 {
        self.stretch
    }

    /// Unknowns solved for (positions off the constrained boundaries, and pressures).
    pub fn free_unknowns(&self) -> usize {
        self.free_count
    }

    /// The free unknowns of the current state, in solver order.
    pub fn free_values(&self) -> Vec<f64> {
        let mut x = vec![0.0; self.free_count];
        for (k, f) in self.free.iter().enumerate() {
            if let Some(f) = f {
                x[*f] = self.state[k];
            }
        }
        x
    }

    /// Overwrites the free unknowns (the constrained ones keep the current stretch's values).
    pub fn set_free_values(&mut self, x: &[f64]) {
        assert_eq!(x.len(), self.free_count, "one value per free unknown");
        self.previous = None;
        for (k, f) in self.free.iter().enumerate() {
            if let Some(f) = f {
                self.state[k] = x[*f];
            }
        }
    }

    /// Adds `(dr, dz)(R, Z)` to every free nodal position: an imperfection or a distortion.
    pub fn perturb(&mut self, displacement: impl Fn(f64, f64) -> (f64, f64)) {
        self.previous = None;
        for k in 0..self.mesh.nodes() {
            let (dr, dz) = displacement(self.mesh.node_r[k], self.mesh.node_z[k]);
            if self.free[2 * k].is_some() {
                self.state[2 * k] += dr;
            }
            if self.free[2 * k + 1].is_some() {
                self.state[2 * k + 1] += dz;
            }
        }
    }

    /// The residual of the free unknowns at the current state.
    pub fn residual(&self) -> Result<Vec<f64>, FemError> {
        let a = self.assemble(&self.state, false)?;
        Ok(self.restrict(&a.residual))
    }

    /// The tangent of the free unknowns as a dense matrix (for tests on small meshes).
    pub fn tangent_dense(&self) -> Result<Vec<Vec<f64>>, FemError> {
        let a = self.assemble(&self.state, true)?;
        let values = a.values.expect("asked for");
        let matrix =
            SparseColMat::new_from_argsort(self.system.symbolic.clone(), &self.system.argsort, &values)
                .map_err(|e| FemError::Singular { reason: format!("{e:?}") })?;
        let mut dense = vec![vec![0.0; self.free_count]; self.free_count];
        let m = matrix.as_ref();
        for j in 0..self.free_count {
            for (i, v) in m.row_idx_of_col(j).zip(m.val_of_col(j)) {
                dense[i][j] += v;
            }
        }
        Ok(dense)
    }

    /// Whether the current state is a stable equilibrium: the Hessian of the Lagrangian in the
    /// displacements is positive definite on the tangent space of the volume constraints. By
    /// Finsler's lemma that holds iff the penalty-condensed stiffness
    /// `K + k sum_e B_e M_e^-1 B_e^T` (`B_e` the element's displacement-pressure coupling, `M_e`
    /// its pressure mass matrix) is positive definite for a large enough `k`; it is tested by a
    /// sparse Cholesky (symbolic factorisation once per mesh), which fails iff it is not.
    /// `k = 1e4 (1 + max |p|)` dominates the geometric (pressure) stiffness `-2 p J_vv` that
    /// is the only source of negative curvature off the constraint's tangent space.
    pub fn is_stable(&self) -> Result<bool, FemError> {
        let a = self.assemble(&self.state, true)?;
        Ok(self.cholesky(a.condensed.as_ref().expect("tangent assembled"))?.is_some())
    }

    /// The stability verdict of the current state after a solve that reported `newton`: Newton's
    /// last factorisation when it iterated (one correction before the converged state), a fresh
    /// test when it did not.
    pub fn verdict(&self, newton: &NewtonReport) -> Result<bool, FemError> {
        newton.stable.map_or_else(|| self.is_stable(), Ok)
    }

    /// The penalty `k = 1e4 (1 + max |p|)` of the condensed stiffness.
    fn penalty(&self, state: &[f64]) -> f64 {
        let p_max = state[2 * self.mesh.nodes()..].iter().fold(0.0f64, |m, p| m.max(p.abs()));
        1e4 * (1.0 + p_max)
    }

    /// The axial reaction at the grip, in `pi mu a^2`.
    pub fn tension(&self) -> Result<f64, FemError> {
        let a = self.assemble(&self.state, false)?;
        Ok(self.reaction(&a.residual))
    }

    /// How far the current state is from the homogeneous stretch at its grip stretch: the largest
    /// node displacement from `r = R / sqrt(lambda)`, `z = lambda Z` over the grip's height, and
    /// the largest pressure coefficient's difference from the law's homogeneous pressure
    /// (`1/lambda + Gamma sqrt(lambda)` for neo-Hookean, [`homogeneous_pressure_for`]) over
    /// that pressure (dimensionless). Homogeneous states are exact solutions on every mesh (the
    /// patch test), so a state within rounding of one needs no error estimate.
    pub fn homogeneity_defect(&self) -> f64 {
        let lambda = self.stretch;
        let radial = 1.0 / lambda.sqrt();
        let height = lambda * self.mesh.half_length();
        let mut worst: f64 = 0.0;
        for k in 0..self.mesh.nodes() {
            let dr = self.state[2 * k] - radial * self.mesh.node_r[k];
            let dz = self.state[2 * k + 1] - lambda * self.mesh.node_z[k];
            worst = worst.max(dr.abs().max(dz.abs()) / height);
        }
        let p = self.homogeneous_pressure(lambda);
        for (i, &value) in self.state[2 * self.mesh.nodes()..].iter().enumerate() {
            let expected = if i % 3 == 0 { p } else { 0.0 };
            worst = worst.max((value - expected).abs() / p.abs().max(1.0));
        }
        worst
    }

    /// Current surface nodes `(z, r)`, ordered along the axis, in `a`.
    pub fn surface(&self) -> Vec<(f64, f64)> {
        self.mesh.surface_nodes().iter().map(|&k| (self.state[2 * k + 1], self.state[2 * k])).collect()
    }

    /// Current volume of the half-cylinder over `pi a^3`: `int r^2 dz` along the surface (the axis,
    /// the mirror plane and the grip contribute nothing: `r = 0` or `dz = 0` there). Exact for the
    /// piecewise-quadratic surface (degree 5 per element, 4 Gauss points).
    pub fn volume(&self) -> f64 {
        self.volume_from(&self.state)
    }

    /// Incompressibility diagnostics of the current state.
    pub fn volume_report(&self) -> Result<VolumeReport, FemError> {
        Ok(self.assemble(&self.state, false)?.volume)
    }

    fn restrict(&self, full: &[f64]) -> Vec<f64> {
        let mut x = vec![0.0; self.free_count];
        for (k, f) in self.free.iter().enumerate() {
            if let Some(f) = f {
                x[*f] = full[k];
            }
        }
        x
    }

    fn reaction(&self, residual: &[f64]) -> f64 {
        self.mesh.grip_nodes().iter().map(|&k| residual[2 * k + 1]).sum()
    }

    fn assemble(&self, state: &[f64], with_tangent: bool) -> Result<Assembled, FemError> {
        let n = state.len();
        let mut residual = vec![0.0; n];
        let mut scale = vec![0.0; n];
        // Reserved in full: growing a vector of this size costs page faults and copies.
        let mut values = with_tangent.then(|| Vec::with_capacity(self.system.pairs));
        let penalty = self.penalty(state);
        let mut condensed = with_tangent.then(|| Condensed {
            penalty,
            values: Vec::with_capacity(self.system.stiffness_pairs),
            coupling: Vec::with_capacity(self.mesh.elements()),
            m_inv: Vec::with_capacity(self.mesh.elements()),
        });
        let mut stretch_column = with_tangent.then(|| vec![0.0; self.free_count]);
        let mut stretch_stiffness = with_tangent.then_some(0.0);
        let grip_row = 2 * self.mesh.nz;
        let is_grip_z =
            |d: usize| d < 2 * self.mesh.nodes() && d % 2 == 1 && (d / 2) / self.mesh.cols() == grip_row;
        let half_length = self.mesh.half_length();
        let mut lagrangian = 0.0;
        let mut max_j_error: f64 = 0.0;
        let mut max_element_change: f64 = 0.0;
        for e in 0..self.mesh.elements() {
            let dofs = self.mesh.element_dofs(e);
            let mut x = [0.0; LOCAL];
            for (x, &d) in x.iter_mut().zip(&dofs) {
                *x = state[d];
            }
            let out = element::evaluate(
                &self.reference,
                &self.mesh.geometry(e),
                self.config.gamma,
                &self.config.material,
                &x,
                with_tangent,
            )?;
            lagrangian += out.lagrangian;
            max_j_error = max_j_error.max(out.max_j_error);
            max_element_change = max_element_change.max((out.volume_change / out.volume).abs());
            for (i, &d) in dofs.iter().enumerate() {
                residual[d] += out.residual[i];
                scale[d] += out.scale[i];
            }
            if let (Some(values), Some(t)) = (values.as_mut(), out.tangent.as_ref()) {
                for (i, &di) in dofs.iter().enumerate() {
                    for (j, &dj) in dofs.iter().enumerate() {
                        if self.free[di].is_some() && self.free[dj].is_some() {
                            values.push(t[i * LOCAL + j]);
                        }
                    }
                }
            }
            if let (Some(column), Some(t)) = (stretch_column.as_mut(), out.tangent.as_ref())
                && self.mesh.touches_grip(e)
            {
                let corner = stretch_stiffness.as_mut().expect("with the column");
                for (i, &di) in dofs.iter().enumerate() {
                    for (j, &dj) in dofs.iter().enumerate() {
                        if !is_grip_z(dj) {
                            continue;
                        }
                        if let Some(fi) = self.free[di] {
                            column[fi] += t[i * LOCAL + j] * half_length;
                        } else if is_grip_z(di) {
                            *corner += t[i * LOCAL + j] * half_length * half_length;
                        }
                    }
                }
            }
            if let (Some(c), Some(t)) = (condensed.as_mut(), out.tangent.as_ref()) {
                let m_inv = invert3(&out.pressure_mass)
                    .ok_or_else(|| FemError::Singular { reason: "singular pressure mass matrix".into() })?;
                let mut b = [[0.0; 3]; 2 * NODES];
                let mut bm = [[0.0; 3]; 2 * NODES];
                for i in 0..2 * NODES {
                    for l in 0..3 {
                        b[i][l] = t[i * LOCAL + 2 * NODES + l];
                    }
                    for l in 0..3 {
                        bm[i][l] = (0..3).map(|m| b[i][m] * m_inv[m][l]).sum();
                    }
                }
                for i in 0..2 * NODES {
                    if self.free[dofs[i]].is_none() {
                        continue;
                    }
                    for j in 0..2 * NODES {
                        if self.free[dofs[j]].is_some() {
                            let penalty_term: f64 = (0..3).map(|l| bm[i][l] * b[j][l]).sum();
                            c.values.push(t[i * LOCAL + j] + c.penalty * penalty_term);
                        }
                    }
                }
                c.coupling.push(b);
                c.m_inv.push(m_inv);
            }
        }
        if self.imperfection != 0.0 {
            lagrangian += self.add_imperfection(state, &mut residual, &mut scale);
        }
        if !lagrangian.is_finite() || residual.iter().any(|r| !r.is_finite()) {
            return Err(FemError::Singular { reason: "non-finite residual".into() });
        }
        let v0 = self.mesh.half_length();
        let volume = VolumeReport {
            total_change: (self.volume_from(state) - v0) / v0,
            max_element_change,
            max_j_error,
        };
        Ok(Assembled {
            lagrangian,
            residual,
            scale,
            values,
            condensed,
            stretch_column,
            stretch_stiffness,
            volume,
        })
    }

    fn volume_from(&self, state: &[f64]) -> f64 {
        let nodes = self.mesh.surface_nodes();
        let reference = &self.reference;
        let mut volume = 0.0;
        for ez in 0..self.mesh.nz {
            let hz = self.mesh.z_bounds[ez + 1] - self.mesh.z_bounds[ez];
            for q in 0..reference.edge_points.len() {
                let (l, dl) = (&reference.edge_shape[q], &reference.edge_derivative[q]);
                let (mut r, mut zp) = (0.0, 0.0);
                for b in 0..3 {
                    let k = nodes[2 * ez + b];
                    r += l[b] * state[2 * k];
                    zp += dl[b] * 2.0 / hz * state[2 * k + 1];
                }
                volume += reference.edge_weights[q] * 0.5 * hz * r * r * zp;
            }
        }
        volume
    }

    /// Relative residual: largest free residual entry over the largest rounding scale.
    fn relative_residual(&self, a: &Assembled) -> f64 {
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for (k, f) in self.free.iter().enumerate() {
            if f.is_some() {
                worst = worst.max(a.residual[k].abs());
                scale = scale.max(a.scale[k]);
            }
        }
        worst / scale.max(f64::MIN_POSITIVE)
    }

    /// `state` moved by `alpha` times a solver-ordered step of the free unknowns.
    fn stepped(&self, state: &[f64], step: &[f64], alpha: f64) -> Vec<f64> {
        let mut moved = state.to_vec();
        for (k, f) in self.free.iter().enumerate() {
            if let Some(f) = f {
                moved[k] += alpha * step[*f];
            }
        }
        moved
    }

    fn free_norm(&self, residual: &[f64]) -> f64 {
        self.free.iter().zip(residual).filter(|(f, _)| f.is_some()).map(|(_, r)| r * r).sum::<f64>().sqrt()
    }

    /// The Newton step of the saddle-point system `[K B; B^T 0] [dx; dp] = [f; g]` ([`linear`]),
    /// and whether the penalty-condensed stiffness is positive definite (the stability verdict).
    fn solve_linear(&self, a: &Assembled, rhs: &[f64]) -> Result<(Vec<f64>, bool), FemError> {
        let c = a.condensed.as_ref().expect("tangent assembled");
        let factor = self.factor(c)?;
        let x = self.solve_saddle(c, &factor, a.values.as_ref().expect("tangent assembled"), rhs)?;
        Ok((x, factor.definite))
    }

    /// Newton with backtracking on the residual norm from `state` (constrained unknowns already
    /// at their prescribed values). Returns the converged state.
    fn newton(&self, mut state: Vec<f64>, stretch: f64) -> Result<(Vec<f64>, NewtonReport), FemError> {
        // Trial points are assembled without the tangent: the line search and the convergence
        // test need only the residual, and the converged point's tangent would go unused.
        let mut current = self.assemble(&state, false)?;
        let mut damped_steps = 0;
        let mut stable = None;
        let mut history = Vec::with_capacity(MAX_ITERATIONS + 1);
        for iteration in 0..=MAX_ITERATIONS {
            let relative = self.relative_residual(&current);
            if relative <= TOLERANCE {
                return Ok((
                    state,
                    NewtonReport { iterations: iteration, residual: relative, damped_steps, stable },
                ));
            }
            history.push(relative);
            // Stagnation: not even halved over the last 4 iterations (a fold, or a start outside
            // the basin): give up early rather than spend the whole budget.
            let stagnant = iteration >= 8 && relative > 0.5 * history[iteration - 4];
            // Stagnation within a few orders of the tolerance is the rounding floor, not a fold:
            // a cylinder compressed 20-fold (Gamma 100's lambda_min, 0.046) sums terms whose
            // cancellation leaves ~3e-12. Converged there, and as soon as a full step fails to
            // halve the residual (a quadratic step from there would have left nothing), without
            // the four iterations of the stagnation test (at 0.046 every homogeneous sub-step
            // took 8 iterations, 108 ms, to reach the same state).
            let not_halved = iteration >= 1 && relative > 0.5 * history[iteration - 1];
            if (stagnant || not_halved) && relative <= ROUNDING_FLOOR {
                return Ok((
                    state,
                    NewtonReport { iterations: iteration, residual: relative, damped_steps, stable },
                ));
            }
            if iteration == MAX_ITERATIONS || stagnant {
                return Err(FemError::Stagnated {
                    stretch,
                    iterations: iteration,
                    residual: relative,
                    tolerance: TOLERANCE,
                });
            }
            if current.values.is_none() {
                current = self.assemble(&state, true)?;
            }
            let rhs: Vec<f64> = self.restrict(&current.residual).iter().map(|r| -r).collect();
            let (step, factorised) = self.solve_linear(&current, &rhs)?;
            stable = Some(factorised);
            let norm = self.free_norm(&current.residual);
            let mut alpha = 1.0;
            let mut last_error = None;
            let accepted = loop {
                let trial = self.stepped(&state, &step, alpha);
                match self.assemble(&trial, false) {
                    Ok(a)
                        if self.free_norm(&a.residual)
                            <= (1.0 - LINE_SEARCH.sufficient_decrease * alpha) * norm =>
                    {
                        break Some((trial, a));
                    }
                    // Within a few orders of the rounding floor the norm no longer decreases
                    // reliably: take the full step and let the convergence test decide.
                    Ok(a) if alpha == 1.0 && relative < ROUNDING_FLOOR => break Some((trial, a)),
                    Ok(_) => {}
                    Err(e) => last_error = Some(e),
                }
                alpha *= LINE_SEARCH.backtrack;
                if alpha < LINE_SEARCH.min_step {
                    break None;
                }
            };
            match accepted {
                Some((trial, a)) => {
                    if alpha < 1.0 {
                        damped_steps += 1;
                    }
                    state = trial;
                    current = a;
                }
                None => {
                    return Err(match last_error {
                        Some(e @ FemError::InvertedElement { .. }) => e,
                        _ => FemError::Stagnated {
                            stretch,
                            iterations: iteration,
                            residual: relative,
                            tolerance: TOLERANCE,
                        },
                    });
                }
            }
        }
        unreachable!("the loop returns at MAX_ITERATIONS")
    }

    /// The affine predictor from the current state to `stretch`: exact for homogeneous states.
    fn predict(&self, from_state: &[f64], from: f64, to: f64) -> Vec<f64> {
        let mut state = from_state.to_vec();
        let (axial, radial) = (to / from, (from / to).sqrt());
        for k in 0..self.mesh.nodes() {
            state[2 * k] *= radial;
            state[2 * k + 1] *= axial;
        }
        let dp = self.homogeneous_pressure(to) - self.homogeneous_pressure(from);
        for e in 0..self.mesh.elements() {
            state[2 * self.mesh.nodes() + 3 * e] += dp;
        }
        // The grip exactly at lambda L/2.
        for k in self.mesh.grip_nodes() {
            state[2 * k + 1] = to * self.mesh.half_length();
        }
        state
    }

    /// One full Newton step at the current stretch from the current state (no line search): from
    /// a start within the quadratic basin, e.g. a coarse solution transferred to a refinement,
    /// it removes all but the square of the start's error, which is what the error estimate
    /// needs at a third of a converged solve's cost. Reports the residual reached.
    pub fn newton_step(&mut self) -> Result<FemStep, FemError> {
        self.newton_step_and_chords(f64::INFINITY, 0)
    }

    /// [`Self::newton_step`], then up to `chords` chord steps (the first step's factorised
    /// tangent, the residual re-evaluated) while the relative residual is above `target` and
    /// each step reduces it. A chord step costs a residual and a solve, no tangent assembly and
    /// no factorisation. Measured on the error estimate's refined solves (Gamma 50, accuracy
    /// 1e-2): the Newton step leaves `1e-7` (`1e-6 .. 1e-5` next to a fold), and each chord
    /// step takes about a factor 10 off it. Each chord step counts as an iteration.
    pub fn newton_step_and_chords(&mut self, target: f64, chords: usize) -> Result<FemStep, FemError> {
        let current = self.assemble(&self.state, true)?;
        let relative = self.relative_residual(&current);
        if relative <= TOLERANCE {
            let newton = NewtonReport { iterations: 0, residual: relative, damped_steps: 0, stable: None };
            return self.report(newton, 1);
        }
        let Assembled { mut residual, condensed: Some(c), values: Some(values), .. } = current else {
            unreachable!("assembled with the tangent")
        };
        let factor = self.factor(&c)?;
        let mut state = self.state.clone();
        let mut reached = f64::INFINITY;
        let mut iterations = 0;
        while iterations <= chords {
            let rhs: Vec<f64> = self.restrict(&residual).iter().map(|r| -r).collect();
            let step = self.solve_saddle(&c, &factor, &values, &rhs)?;
            let trial = self.stepped(&state, &step, 1.0);
            let after = match self.assemble(&trial, false) {
                Ok(after) => after,
                // The Newton step itself must evaluate; a chord step that inverts an element
                // is simply not taken.
                Err(e) if iterations == 0 => return Err(e),
                Err(_) => break,
            };
            let relative = self.relative_residual(&after);
            if iterations > 0 && !(relative < reached) {
                break;
            }
            (state, residual, reached) = (trial, after.residual, relative);
            iterations += 1;
            if reached <= target {
                break;
            }
        }
        self.state = state;
        self.previous = None;
        let newton =
            NewtonReport { iterations, residual: reached, damped_steps: 0, stable: Some(factor.definite) };
        self.report(newton, 1)
    }

    /// Solves at the current stretch from the current state (e.g. after [`Cylinder::perturb`]).
    pub fn relax(&mut self) -> Result<FemStep, FemError> {
        let (state, newton) = self.newton(self.state.clone(), self.stretch)?;
        self.state = state;
        self.previous = None;
        self.report(newton, 1)
    }

    /// Solves at mean stretch `stretch` from the paper's slowly-varying ansatz with the axial
    /// stretch field `lambda(Z)`: `z = s int_0^Z lambda`, `r = R / sqrt(s lambda(Z))` (exactly
    /// incompressible but for the neglected shear), the pressure homogeneous at the local stretch;
    /// `s` scales the field to the imposed mean. This is how a phase-separated state is reached
    /// while stability detection is missing: Newton converges to the stationary point near the
    /// start, whichever it is. On error the state is unchanged.
    pub fn solve_from_ansatz(
        &mut self,
        stretch: f64,
        lambda: impl Fn(f64) -> f64,
    ) -> Result<FemStep, FemError> {
        self.solve_from_ansatz_with(stretch, lambda, true)
    }

    /// [`Self::solve_from_ansatz`] by Newton alone, without the pseudo-transient fallback (which
    /// costs seconds to minutes where it fails): for a caller with a cheaper way on.
    pub fn newton_from_ansatz(
        &mut self,
        stretch: f64,
        lambda: impl Fn(f64) -> f64,
    ) -> Result<FemStep, FemError> {
        self.solve_from_ansatz_with(stretch, lambda, false)
    }

    fn solve_from_ansatz_with(
        &mut self,
        stretch: f64,
        lambda: impl Fn(f64) -> f64,
        pseudo_transient: bool,
    ) -> Result<FemStep, FemError> {
        let stretch = self.check_stretch(stretch)?;
        let rows = 2 * self.mesh.nz + 1;
        let cols = self.mesh.cols();
        let row_z: Vec<f64> = (0..rows).map(|j| self.mesh.node_z[j * cols]).collect();
        // Cumulative int_0^Z lambda by composite Simpson on 16 panels per node interval.
        let mut cumulative = vec![0.0; rows];
        for j in 1..rows {
            let (z0, z1) = (row_z[j - 1], row_z[j]);
            let panels = 16;
            let h = (z1 - z0) / panels as f64;
            let mut sum = lambda(z0) + lambda(z1);
            for k in 1..panels {
                sum += lambda(z0 + k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
            }
            cumulative[j] = cumulative[j - 1] + sum * h / 3.0;
        }
        let scale = stretch * self.mesh.half_length() / cumulative[rows - 1];
        if !(scale.is_finite() && scale > 0.0)
            || row_z.iter().map(|&z| lambda(z)).any(|l| !l.is_finite() || l <= 0.0)
        {
            return Err(FemError::Invalid(TheoryError::InvalidStretch { value: scale }));
        }
        let mut state = self.state.clone();
        for j in 0..rows {
            let local = scale * lambda(row_z[j]);
            for i in 0..cols {
                let k = j * cols + i;
                state[2 * k] = self.mesh.node_r[k] / local.sqrt();
                state[2 * k + 1] = scale * cumulative[j];
            }
        }
        for k in self.mesh.grip_nodes() {
            state[2 * k + 1] = stretch * self.mesh.half_length();
        }
        for e in 0..self.mesh.elements() {
            let ez = e / self.mesh.nr;
            let zc = 0.5 * (self.mesh.z_bounds[ez] + self.mesh.z_bounds[ez + 1]);
            let base = 2 * self.mesh.nodes() + 3 * e;
            state[base] = self.homogeneous_pressure(scale * lambda(zc));
            state[base + 1] = 0.0;
            state[base + 2] = 0.0;
        }
        let (state, newton) = match self.newton(state.clone(), stretch) {
            Ok(solved) => solved,
            Err(direct) if !pseudo_transient => return Err(direct),
            Err(direct) => self.pseudo_transient(state, stretch).map_err(|e| match e {
                FemError::Stagnated { .. } => direct,
                other => other,
            })?,
        };
        self.state = state;
        self.stretch = stretch;
        self.previous = None;
        self.report(newton, 1)
    }

    /// Pseudo-transient continuation from a start Newton does not converge from: steps of the
    /// saddle-point system with the displacement diagonal scaled by `1 + sigma` (a damped,
    /// constraint-respecting gradient flow for large `sigma`, Newton for small), `sigma` updated
    /// by the residual ratio (switched evolution relaxation) and raised tenfold on an inverted
    /// trial; Newton finishes once the residual is small. The flow runs downhill into the basin
    /// the start lies in, not wherever a long Newton step from it lands.
    fn pseudo_transient(
        &self,
        mut state: Vec<f64>,
        stretch: f64,
    ) -> Result<(Vec<f64>, NewtonReport), FemError> {
        let mut sigma = 1.0;
        let mut current = self.assemble(&state, true)?;
        let mut norm = self.free_norm(&current.residual);
        let mut iterations = 0;
        let mut last_error = None;
        while iterations < PSEUDO_TRANSIENT_ITERATIONS {
            iterations += 1;
            let relative = self.relative_residual(&current);
            if (relative < 1e-6 || (sigma < 1e-6 && relative < 1e-3))
                && let Ok((solved, mut report)) = self.newton(state.clone(), stretch)
            {
                report.iterations += iterations;
                return Ok((solved, report));
            }
            let rhs: Vec<f64> = self.restrict(&current.residual).iter().map(|r| -r).collect();
            let step = linear::lu_solve(
                &self.factor_lu(current.values.as_ref().expect("tangent assembled"), sigma)?,
                &rhs,
            )?;
            let trial = self.stepped(&state, &step, 1.0);
            match self.assemble(&trial, true) {
                Ok(a) => {
                    let next = self.free_norm(&a.residual);
                    sigma = (sigma * next / norm).clamp(1e-12, MAX_SHIFT);
                    state = trial;
                    current = a;
                    norm = next;
                }
                // Even the most damped step inverts an element: the start is outside any basin
                // this flow reaches.
                Err(e) if sigma >= MAX_SHIFT => {
                    last_error = Some(e);
                    break;
                }
                Err(e) => {
                    sigma = (10.0 * sigma).min(MAX_SHIFT);
                    last_error = Some(e);
                }
            }
        }
        Err(match last_error {
            Some(e @ FemError::InvertedElement { .. }) => e,
            _ => FemError::Stagnated {
                stretch,
                iterations,
                residual: self.relative_residual(&current),
                tolerance: TOLERANCE,
            },
        })
    }

    /// Pressure on the axis at the heights of the surface nodes (one per node row, ordered
    /// along the axis), in `mu`: the linear element pressure of the axis elements at `R = 0`,
    /// averaged over the two elements that share a row (it is discontinuous between them).
    pub fn axis_pressure(&self) -> Vec<f64> {
        let np = 2 * self.mesh.nodes();
        let at = |ez: usize, eta: f64| {
            let base = np + 3 * ez * self.mesh.nr;
            let r0 = self.mesh.r_bounds[0];
            // xi at R = 0 in the axis element [r0, r0 + hr].
            let xi = -1.0 - 2.0 * r0 / (self.mesh.r_bounds[1] - r0);
            self.state[base] + self.state[base + 1] * xi + self.state[base + 2] * eta
        };
        (0..2 * self.mesh.nz + 1)
            .map(|j| {
                let (ez, b) = (j / 2, j % 2);
                match (b, ez) {
                    (1, _) => at(ez, 0.0),
                    (_, 0) => at(0, -1.0),
                    (_, ez) if ez == self.mesh.nz => at(ez - 1, 1.0),
                    _ => 0.5 * (at(ez - 1, 1.0) + at(ez, -1.0)),
                }
            })
            .collect()
    }

    /// On-axis stretch `dz/dZ` at the axis nodes, with their reference `Z` (in `a`): the
    /// difference quotient of the nodal `z` between neighbouring axis nodes, at the midpoints.
    pub fn axis_stretch(&self) -> Vec<(f64, f64)> {
        let cols = self.mesh.cols();
        (1..2 * self.mesh.nz + 1)
            .map(|j| {
                let (a, b) = ((j - 1) * cols, j * cols);
                let dz = self.mesh.node_z[b] - self.mesh.node_z[a];
                (
                    0.5 * (self.mesh.node_z[a] + self.mesh.node_z[b]),
                    (self.state[2 * b + 1] - self.state[2 * a + 1]) / dz,
                )
            })
            .collect()
    }

    /// Length of the wall, in `a` of the reference, measured as the 1-D model measures its own
    /// (`wall1d::WallMeasurement::l_wall`): the reference length over which the on-axis stretch
    /// covers the central `tanh(1)` of its variation from the mirror plane (bead) to the grip
    /// (string), on the piecewise-linear [`Cylinder::axis_stretch`]. `None` when the state has no
    /// wall: a variation below `1e-3` of the stretch, or a profile that is not monotone enough
    /// to cross both levels.
    pub fn wall_length(&self) -> Option<f64> {
        let axis = self.axis_stretch();
        let (bead, string) = (axis.first()?.1, axis.last()?.1);
        if (string - bead).abs() < 1e-3 * bead.abs().max(string.abs()) {
            return None;
        }
        let mid = 0.5 * (bead + string);
        let half_span = 0.5 * 1f64.tanh() * (string - bead);
        let crossing = |level: f64| {
            axis.windows(2)
                .find(|w| (w[0].1 - level) * (w[1].1 - level) <= 0.0 && w[0].1 != w[1].1)
                .map(|w| w[0].0 + (level - w[0].1) / (w[1].1 - w[0].1) * (w[1].0 - w[0].0))
        };
        Some((crossing(mid + half_span)? - crossing(mid - half_span)?).abs())
    }

    /// A quasi-static step to `stretch`, carrying the state; the increment is halved (in
    /// `ln lambda`) up to 6 times when Newton fails. On error the state is unchanged.
    pub fn step_to(&mut self, stretch: f64) -> Result<FemStep, FemError> {
        self.step_to_with(stretch, MAX_HALVINGS)
    }

    /// [`Cylinder::step_to`] with a given number of halvings of the increment.
    pub fn step_to_with(&mut self, stretch: f64, max_halvings: usize) -> Result<FemStep, FemError> {
        let target = self.check_stretch(stretch)?;
        let from = self.stretch;
        let mut state = self.state.clone();
        let mut at = from;
        let mut increment = (target / from).ln();
        let mut halvings = 0;
        let mut substeps = 0;
        let mut total = NewtonReport { iterations: 0, residual: 0.0, damped_steps: 0, stable: None };
        let mut previous = self.previous.clone();
        while at != target {
            let remaining = (target / at).ln();
            let next = if remaining.abs() <= increment.abs() * (1.0 + 1e-12) {
                target
            } else {
                at * increment.exp()
            };
            // Secant predictor through the last two converged states of the branch (exact in the
            // grip, zero on the axis and the mirror plane, so the constraints hold), when the
            // extrapolation is at most twice the last interval; the affine predictor otherwise
            // or when Newton fails from it.
            let secant = previous.as_ref().filter(|(_, s0)| (next - at).abs() <= 2.0 * (at - s0).abs()).map(
                |(x0, s0)| {
                    let t = (next - at) / (at - s0);
                    let mut x: Vec<f64> = state.iter().zip(x0).map(|(x1, x0)| x1 + t * (x1 - x0)).collect();
                    for k in self.mesh.grip_nodes() {
                        x[2 * k + 1] = next * self.mesh.half_length();
                    }
                    x
                },
            );
            // A phase-separated state first from its wall translated by the lever rule (the
            // secant of two states with the wall in different places smears it), then the
            // secant; not from the affine map, which leaves the wall where it was: over the
            // cycles of `bench accuracy` and `bench stiff` (Gamma 10 to 100, L 40 and 400 a) it
            // converged after a failed translated wall in 3 of 153 attempts (Gamma 10 and 20),
            // none of them at Gamma 50 and 100, where its failures cost 150 ms each on 2 x 576.
            // Where it would have converged the increment is halved instead.
            let wall = self.translated_wall(&state, at, next);
            let separated = wall.is_some();
            let mut attempt = wall.map(|x| self.newton(x, next));
            if !matches!(attempt, Some(Ok(_)))
                && let Some(x) = secant
            {
                attempt = Some(self.newton(x, next));
            }
            let attempt = match attempt {
                Some(Ok(solved)) => Ok(solved),
                Some(Err(e)) if separated => Err(e),
                _ => self.newton(self.predict(&state, at, next), next),
            };
            match attempt {
                Ok((solved, newton)) => {
                    previous = Some((std::mem::replace(&mut state, solved), at));
                    at = next;
                    substeps += 1;
                    total.iterations += newton.iterations;
                    total.residual = newton.residual;
                    total.damped_steps += newton.damped_steps;
                    total.stable = newton.stable;
                }
                Err(e) => {
                    halvings += 1;
                    if halvings > max_halvings {
                        return Err(FemError::StepFailed {
                            from,
                            to: target,
                            halvings: max_halvings,
                            last: Box::new(e),
                        });
                    }
                    increment *= 0.5;
                }
            }
        }
        self.state = state;
        self.stretch = target;
        self.previous = previous;
        self.report(total, substeps)
    }

    fn report(&self, newton: NewtonReport, substeps: usize) -> Result<FemStep, FemError> {
        let a = self.assemble(&self.state, false)?;
        let surface = self.surface();
        let (radius_min, radius_max) = surface
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &(_, r)| (lo.min(r), hi.max(r)));
        Ok(FemStep {
            stretch: self.stretch,
            tension: self.reaction(&a.residual),
            energy_per_length: a.lagrangian / self.mesh.half_length(),
            radius_max,
            radius_min,
            newton,
            substeps,
            volume: a.volume,
        })
    }
}
