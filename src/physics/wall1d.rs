//! The 1-D effective theory of the paper: a stretch field `lambda(z)` that varies slowly along
//! the cylinder, with the domain walls between bead and string it predicts.
//!
//! The paper's ansatz maps a material point `(r, z)` to `(r / sqrt(lambda(z)), int lambda dz)`.
//! Per unit reference length, in `pi mu a^2` with lengths in `a`, that costs
//!
//! ```text
//! f(lambda, lambda') = 2 Gamma lambda^(-1/2) sqrt(lambda^2 + lambda'^2 / (4 lambda^3))     surface
//!                    + (2/lambda + lambda^2 + lambda'^2 / (c lambda^3)) / 2                 bulk
//! ```
//!
//! with `c = 8` from the neo-Hookean energy of the ansatz or `c = 16` as the paper prints it
//! ([`GradientCoefficient`]). The solver minimises `E = int_0^(L/2) f dz` subject to
//! `int_0^(L/2) lambda dz = <lambda> L/2`; the tension `T` is the Lagrange multiplier.
//!
//! # Boundary conditions
//!
//! The domain is half of a cylinder of reference length `L`: `z = 0` is the mirror plane through
//! the bead centre, `z = L/2` the end grip, which imposes the axial displacement and lets the end
//! slide radially, i.e. is a mirror plane too. Both ends therefore have the natural condition
//! `lambda' = 0`, and a phase-separated half holds one wall (two in the whole cylinder).
//!
//! # Discretisation and solver
//!
//! Continuous Lagrange elements of degree `p` (default 4) on Gauss-Lobatto nodes, Gauss-Legendre
//! quadrature with `p + 3` points. Newton on the bordered (KKT) system
//! `[K b; b^T 0] [dlambda; -T] = [-g; -c]` with faer's sparse LU, whose symbolic factorisation is
//! computed once per mesh. The bordered matrix stays well conditioned when `K` is singular along
//! the wall-translation mode (the constraint pins the wall), which a Schur complement on `K` would
//! not be. Iterates stay feasible (the constraint is linear), so a backtracking line search on
//! `E` makes every step a descent step; where the Newton direction is not one (`K` not positive
//! on the constraint's tangent space, e.g. near a saddle) the diagonal is shifted until it is.
//! A converged state is checked to be a constrained *minimum*: by Haynsworth's inertia formula,
//! the KKT matrix has exactly one negative eigenvalue iff `K` is positive definite on
//! `b^T dlambda = 0`, which is read off a banded `LDL^T` of `K` and the sign of `b^T K^-1 b`.
//!
//! Two candidates are solved at each mean stretch: the homogeneous state (an exact equilibrium,
//! stable iff `e'' + f_ss (pi / (L/2))^2 > 0` for its first admissible mode) and a
//! phase-separated state started from a tanh wall placed by the lever rule. The lower-energy
//! stable one is the answer; near the ends of the plateau the wall costs more than it saves and
//! the homogeneous state wins (the finite-cylinder effect).

use std::time::Instant;

use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{Pair, SparseColMat, SymbolicSparseColMat};
use faer::{Mat, linalg::solvers::SolveCore};
use serde::Serialize;

use super::hysteresis::Phase;
use super::model::{AxialProfile, Checkpoint, ModelError, RigModel, StepAnswer};
use super::quadrature::{LagrangeBasis, lagrange_values};
use super::theory::{
    Coexistence, GradientCoefficient, Theory, TheoryError, check_stretch, homogeneous_bead_fraction,
    near_critical,
};

/// Newton iterations before a solve is reported as stagnated.
const MAX_NEWTON_ITERATIONS: usize = 1000;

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
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WallError {
    #[error(transparent)]
    Theory(#[from] TheoryError),
    #[error(
        "Gamma = {gamma} <= sqrt(32): the energy is convex, there is no phase separation and no \
         domain wall to resolve"
    )]
    NoPhaseSeparation { gamma: f64 },
    #[error("cylinder length L must be finite and > 0 (in a), got {value}")]
    InvalidLength { value: f64 },
    #[error("element count must be between 1 and 10000000, got {value}")]
    InvalidElements { value: usize },
    #[error("element degree must be between 1 and 8, got {value}")]
    InvalidDegree { value: usize },
    #[error("the KKT matrix is singular at Newton iteration {iteration}: {reason}")]
    Singular { iteration: usize, reason: String },
    #[error(
        "Newton stagnated after {iterations} iterations with residual {residual:e} \
         (tolerance {tolerance:e})"
    )]
    Stagnated { iterations: usize, residual: f64, tolerance: f64 },
}

/// A converged stretch profile on the half-cylinder.
#[derive(Debug, Clone, Serialize)]
pub struct Profile {
    /// Reference positions of the nodes, `0..L/2`, in `a`.
    pub z: Vec<f64>,
    /// Stretch `lambda` at the nodes.
    pub stretch: Vec<f64>,
    /// Current positions `int_0^z lambda`, in `a`.
    pub current_z: Vec<f64>,
    /// Current surface radius `a / sqrt(lambda)`, in `a`.
    pub radius: Vec<f64>,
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

/// Energy density `f(lambda, s = lambda')` and its first and second derivatives.
#[derive(Debug, Clone, Copy)]
struct Density {
    f: f64,
    f_l: f64,
    f_s: f64,
    f_ll: f64,
    f_ls: f64,
    f_ss: f64,
}

fn density(gamma: f64, c: f64, l: f64, s: f64) -> Density {
    // Surface: 2 Gamma sqrt(p) with p = lambda + s^2 / (4 lambda^4).
    let l2 = l * l;
    let l4 = l2 * l2;
    let s2 = s * s;
    let p = l + s2 / (4.0 * l4);
    let p_l = 1.0 - s2 / (l4 * l);
    let p_s = s / (2.0 * l4);
    let p_ll = 5.0 * s2 / (l4 * l2);
    let p_ls = -2.0 * s / (l4 * l);
    let p_ss = 0.5 / l4;
    let root = p.sqrt();
    let g = 2.0 * gamma * root;
    let g1 = gamma / root; // d(2 Gamma sqrt p)/dp
    let g2 = -0.5 * gamma / (p * root); // d2/dp2
    // Bulk: 1/lambda + lambda^2/2 + s^2 / (2 c lambda^3).
    let l3 = l2 * l;
    Density {
        f: g + 1.0 / l + 0.5 * l2 + s2 / (2.0 * c * l3),
        f_l: g1 * p_l - 1.0 / l2 + l - 1.5 * s2 / (c * l4),
        f_s: g1 * p_s + s / (c * l3),
        f_ll: g1 * p_ll + g2 * p_l * p_l + 2.0 / l3 + 1.0 + 6.0 * s2 / (c * l4 * l),
        f_ls: g1 * p_ls + g2 * p_l * p_s - 3.0 * s / (c * l4),
        f_ss: g1 * p_ss + g2 * p_s * p_s + 1.0 / (c * l3),
    }
}

/// The mesh, basis and sparsity structure of one discretisation.
struct Discretisation {
    gamma: f64,
    gradient: GradientCoefficient,
    /// `gradient.denominator()`, the `c` of the density.
    c: f64,
    half_length: f64,
    elements: usize,
    basis: LagrangeBasis,
    /// Element boundaries `0 = z_0 < ... < z_E = L/2`.
    bounds: Vec<f64>,
    /// `b_i = int phi_i dz`.
    b: Vec<f64>,
    /// Nodal reference positions.
    z: Vec<f64>,
    symbolic: SymbolicSparseColMat<usize>,
    argsort: faer::sparse::Argsort<usize>,
    lu_symbolic: SymbolicLu<usize>,
}

struct Assembled {
    energy: f64,
    gradient: Vec<f64>,
    /// Sum of the magnitudes of the terms of each gradient entry: the scale of its rounding.
    gradient_scale: Vec<f64>,
    /// Element Hessian blocks, `(p+1)^2` per element, row-major.
    hessian: Vec<f64>,
}

impl Discretisation {
    fn new(gamma: f64, gradient: GradientCoefficient, bounds: Vec<f64>, degree: usize) -> Self {
        let basis = LagrangeBasis::gauss_lobatto(degree, degree + 3);
        let p = degree;
        let elements = bounds.len() - 1;
        let half_length = bounds[elements];
        let n = elements * p + 1;
        let mut b = vec![0.0; n];
        let mut z = vec![0.0; n];
        for e in 0..elements {
            let z0 = bounds[e];
            let jac = 0.5 * (bounds[e + 1] - z0);
            for (i, xi) in basis.nodes.iter().enumerate() {
                z[e * p + i] = z0 + jac * (xi + 1.0);
            }
            for (q, w) in basis.weights.iter().enumerate() {
                for i in 0..=p {
                    b[e * p + i] += w * jac * basis.values[q][i];
                }
            }
        }
        z[n - 1] = half_length;
        // Pattern of K: the element blocks (the constraint is bordered on in `solve_kkt`).
        let mut pairs = Vec::with_capacity(elements * (p + 1) * (p + 1));
        for e in 0..elements {
            for i in 0..=p {
                for j in 0..=p {
                    pairs.push(Pair::new(e * p + i, e * p + j));
                }
            }
        }
        let (symbolic, argsort) = SymbolicSparseColMat::try_new_from_indices(n, n, &pairs)
            .unwrap_or_else(|e| unreachable!("the stiffness pattern is well formed: {e:?}"));
        let lu_symbolic = SymbolicLu::try_new(symbolic.as_ref())
            .unwrap_or_else(|e| unreachable!("symbolic LU of a valid pattern: {e:?}"));
        Self {
            gamma,
            gradient,
            c: gradient.denominator(),
            half_length,
            elements,
            basis,
            bounds,
            b,
            z,
            symbolic,
            argsort,
            lu_symbolic,
        }
    }

    fn degree(&self) -> usize {
        self.basis.degree()
    }

    fn h(&self, e: usize) -> f64 {
        self.bounds[e + 1] - self.bounds[e]
    }

    /// The element holding `z` and the reference coordinate of `z` in it.
    fn locate(&self, z: f64) -> (usize, f64) {
        let e = self.bounds.partition_point(|&b| b <= z).saturating_sub(1).min(self.elements - 1);
        (e, 2.0 * (z - self.bounds[e]) / self.h(e) - 1.0)
    }

    /// The smallest element size within `distance` of `z`.
    fn h_near(&self, z: f64, distance: f64) -> f64 {
        (0..self.elements)
            .filter(|&e| self.bounds[e + 1] >= z - distance && self.bounds[e] <= z + distance)
            .map(|e| self.h(e))
            .fold(f64::INFINITY, f64::min)
    }

    fn dofs(&self) -> usize {
        self.b.len()
    }

    /// Energy only (for the line search); `None` if a stretch is not positive.
    fn energy(&self, lambda: &[f64]) -> Option<f64> {
        let p = self.degree();
        let mut energy = 0.0;
        for e in 0..self.elements {
            let jac = 0.5 * self.h(e);
            let local = &lambda[e * p..=e * p + p];
            for q in 0..self.basis.points.len() {
                let (l, s) = self.field(e, local, q);
                if l.is_nan() || l <= 0.0 {
                    return None;
                }
                energy += self.basis.weights[q] * jac * density(self.gamma, self.c, l, s).f;
            }
        }
        energy.is_finite().then_some(energy)
    }

    fn field(&self, e: usize, local: &[f64], q: usize) -> (f64, f64) {
        let values = &self.basis.values[q];
        let derivatives = &self.basis.derivatives[q];
        let mut l = 0.0;
        let mut s = 0.0;
        for i in 0..local.len() {
            l += values[i] * local[i];
            s += derivatives[i] * local[i];
        }
        (l, s * 2.0 / self.h(e))
    }

    fn assemble(&self, lambda: &[f64]) -> Assembled {
        let p = self.degree();
        let m = p + 1;
        let mut energy = 0.0;
        let mut gradient = vec![0.0; lambda.len()];
        let mut gradient_scale = vec![0.0; lambda.len()];
        let mut hessian = vec![0.0; self.elements * m * m];
        for e in 0..self.elements {
            let jac = 0.5 * self.h(e);
            let dxi = 2.0 / self.h(e);
            let local = &lambda[e * p..=e * p + p];
            let block = &mut hessian[e * m * m..(e + 1) * m * m];
            for q in 0..self.basis.points.len() {
                let (l, s) = self.field(e, local, q);
                let d = density(self.gamma, self.c, l, s);
                let w = self.basis.weights[q] * jac;
                energy += w * d.f;
                let phi = &self.basis.values[q];
                let dphi = &self.basis.derivatives[q];
                for i in 0..m {
                    let (pi, di) = (phi[i], dphi[i] * dxi);
                    gradient[e * p + i] += w * (d.f_l * pi + d.f_s * di);
                    // f_l is a sum of terms of size ~ f / lambda that cancel (exactly, at zero
                    // tension), so its rounding scale is f / lambda, not |f_l|.
                    gradient_scale[e * p + i] +=
                        w * ((d.f / l + d.f_l.abs()) * pi.abs() + (d.f_s * di).abs());
                    for j in 0..m {
                        let (pj, dj) = (phi[j], dphi[j] * dxi);
                        block[i * m + j] +=
                            w * (d.f_ll * pi * pj + d.f_ls * (pi * dj + di * pj) + d.f_ss * di * dj);
                    }
                }
            }
        }
        Assembled { energy, gradient, gradient_scale, hessian }
    }

    /// Solves `[K + shift diag(b), b; b^T, 0] [x; y] = [rhs; rhs_c]`: sparse LU of the banded
    /// `K` (pivoting, so an indefinite `K` is fine), the border by its Schur complement, then two
    /// rounds of iterative refinement on the whole bordered system. The refinement is what keeps
    /// the answer accurate when `K` is nearly singular along the wall-translation mode (the
    /// bordered matrix is not: the constraint pins the wall), and a banded factorisation keeps the
    /// cost linear in the mesh, which a sparse LU of the bordered matrix (a dense row and column)
    /// does not.
    fn solve_kkt(
        &self,
        hessian: &[f64],
        shift: f64,
        rhs: &[f64],
        rhs_constraint: f64,
    ) -> Result<(Vec<f64>, f64), String> {
        let n = self.dofs();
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
        let solve = |r: &[f64]| -> Vec<f64> {
            let mut x = Mat::<f64>::from_fn(n, 1, |i, _| r[i]);
            lu.solve_in_place_with_conj(faer::Conj::No, x.as_mut());
            (0..n).map(|i| x[(i, 0)]).collect()
        };
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(a, b)| a * b).sum::<f64>();
        let v = solve(&self.b);
        let schur = dot(&self.b, &v);
        if !(schur.is_finite() && schur != 0.0) {
            return Err(format!("zero or non-finite Schur complement b^T K^-1 b = {schur}"));
        }
        // One bordered solve: x = K^-1 (r - b y), b^T x = r_c.
        let bordered = |r: &[f64], r_c: f64| -> (Vec<f64>, f64) {
            let u = solve(r);
            let y = (dot(&self.b, &u) - r_c) / schur;
            (u.iter().zip(&v).map(|(u, v)| u - v * y).collect(), y)
        };
        let (mut x, mut y) = bordered(rhs, rhs_constraint);
        let diag_shift: Vec<f64> = {
            let mut d = vec![0.0; n];
            for (k, b) in self.b.iter().enumerate() {
                d[k] = shift * b;
            }
            d
        };
        for _ in 0..2 {
            let kx = self.hessian_times(hessian, &x);
            let r: Vec<f64> = (0..n).map(|i| rhs[i] - kx[i] - diag_shift[i] * x[i] - self.b[i] * y).collect();
            let r_c = rhs_constraint - dot(&self.b, &x);
            let (dx, dy) = bordered(&r, r_c);
            x.iter_mut().zip(&dx).for_each(|(x, d)| *x += d);
            y += dy;
        }
        if x.iter().any(|v| !v.is_finite()) || !y.is_finite() {
            return Err("non-finite solution (singular matrix)".into());
        }
        Ok((x, y))
    }

    fn constraint(&self, lambda: &[f64], target: f64) -> f64 {
        self.b.iter().zip(lambda).map(|(b, l)| b * l).sum::<f64>() - target
    }

    /// Minimises `E` on `b^T lambda = target` from a feasible start.
    fn minimise(
        &self,
        mut lambda: Vec<f64>,
        target: f64,
    ) -> Result<(Vec<f64>, f64, NewtonReport), WallError> {
        let b_max = self.b.iter().copied().fold(0.0, f64::max);
        // Relative to the magnitude of the terms that make up the gradient (its rounding scale).
        let tolerance = 1e-12;
        let mut shifted_steps = 0;
        let mut previous_residual = f64::INFINITY;
        let mut escapes = 0;
        let mut residual = f64::INFINITY;
        // Far from the critical point (Gamma ~ 100) the last stage crawls along a very soft mode
        // of the bordered system (the bead's decay length is ~56 a) and needs ~220 iterations.
        for iteration in 0..MAX_NEWTON_ITERATIONS {
            let a = self.assemble(&lambda);
            let c = self.constraint(&lambda, target);
            let neg_g: Vec<f64> = a.gradient.iter().map(|g| -g).collect();
            let singular = |reason: String| WallError::Singular { iteration, reason };
            let (mut step, nu) = self.solve_kkt(&a.hessian, 0.0, &neg_g, -c).map_err(singular)?;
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
            // noise floor, where Newton's steps are themselves below 1e-9 of the stretch.
            let at_noise_floor =
                residual <= 1e-8 && residual >= 0.5 * previous_residual && step_size <= 1e-9 * scale;
            previous_residual = residual;
            if (residual <= tolerance || at_noise_floor) && step_size <= 1e-9 * scale {
                let minimum = self.is_constrained_minimum(&a.hessian, 0.0);
                // A saddle (e.g. a homogeneous state inside the spinodal region, which is an exact
                // equilibrium): find the shift that makes K positive on the tangent space, and
                // descend along the negative-curvature direction it exposes.
                if !minimum && escapes < 4 {
                    let curvature = a.hessian.iter().map(|v| v.abs()).fold(0.0, f64::max) / b_max;
                    let mut shift = 1e-8 * curvature.max(1.0);
                    while !self.is_constrained_minimum(&a.hessian, shift) && shift < 1e8 * curvature.max(1.0)
                    {
                        shift *= 4.0;
                    }
                    if let Some(lowered) = self.descend_negative_curvature(&a, &lambda, shift, target) {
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
            while slope >= 0.0 && residual > 1e-8 {
                let curvature = a.hessian.iter().map(|v| v.abs()).fold(0.0, f64::max) / b_max;
                shift = if shift == 0.0 { 1e-6 * curvature.max(1.0) } else { 10.0 * shift };
                if shift > 1e12 * curvature.max(1.0) {
                    return Err(WallError::Stagnated { iterations: iteration, residual, tolerance });
                }
                let (shifted, _) = self.solve_kkt(&a.hessian, shift, &neg_g, -c).map_err(singular)?;
                step = shifted;
                slope = descent(&step);
                shifted_steps += 1;
            }
            // Where the plain Newton step was not a descent step, K has negative curvature on the
            // tangent space and the iterate may sit near a saddle, where shifted steps crawl.
            // Descend along the most negative curvature direction instead, when it lowers E.
            if shift > 0.0
                && let Some(lowered) = self.descend_negative_curvature(&a, &lambda, shift, target)
            {
                lambda = lowered;
                continue;
            }
            // Backtracking line search on E (the iterates stay feasible). Close to the solution
            // the predicted decrease is below the rounding of E, so full steps are taken there.
            let mut alpha = 1.0;
            let accept_full = slope.abs() <= 1e-11 * a.energy.abs();
            loop {
                let trial: Vec<f64> = lambda.iter().zip(&step).map(|(l, s)| l + alpha * s).collect();
                match self.energy(&trial) {
                    Some(e) if accept_full || e <= a.energy + 1e-4 * alpha * slope => {
                        lambda = trial;
                        break;
                    }
                    _ => {
                        alpha *= 0.5;
                        if alpha < 1e-12 {
                            return Err(WallError::Stagnated { iterations: iteration, residual, tolerance });
                        }
                    }
                }
            }
        }
        Err(WallError::Stagnated { iterations: MAX_NEWTON_ITERATIONS, residual, tolerance })
    }

    /// `K v` from the element blocks.
    fn hessian_times(&self, hessian: &[f64], v: &[f64]) -> Vec<f64> {
        let p = self.degree();
        let m = p + 1;
        let mut out = vec![0.0; v.len()];
        for e in 0..self.elements {
            for i in 0..m {
                for j in 0..m {
                    out[e * p + i] += hessian[e * m * m + i * m + j] * v[e * p + j];
                }
            }
        }
        out
    }

    /// The direction of most negative curvature of `K` on the tangent space `b^T v = 0`, by
    /// inverse iteration with `K + shift diag(b)` (positive there: the shift made the Newton step a
    /// descent step), then a backtracking search along it. Returns the lowered iterate, or `None`
    /// if the curvature along the direction is not negative or no step lowers `E`.
    fn descend_negative_curvature(
        &self,
        a: &Assembled,
        lambda: &[f64],
        shift: f64,
        target: f64,
    ) -> Option<Vec<f64>> {
        let n = self.dofs();
        let mut v: Vec<f64> = (0..n).map(|i| ((i as f64 + 0.5) * 2.399_963).sin()).collect();
        for _ in 0..12 {
            let rhs: Vec<f64> = v.iter().zip(&self.b).map(|(v, b)| v * b).collect();
            let (next, _) = self.solve_kkt(&a.hessian, shift, &rhs, 0.0).ok()?;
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
        // Start with a move of a tenth of the stretch range, halve until E drops.
        let range = lambda.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - lambda.iter().copied().fold(f64::INFINITY, f64::min);
        let mut alpha = 0.1 * range.max(0.1 * target / self.half_length);
        for _ in 0..40 {
            let mut trial: Vec<f64> = lambda.iter().zip(&v).map(|(l, v)| l + sign * alpha * v).collect();
            // Re-impose the constraint exactly (the direction satisfies it to rounding).
            let total_b: f64 = self.b.iter().sum();
            let c = self.constraint(&trial, target) / total_b;
            trial.iter_mut().for_each(|l| *l -= c);
            if let Some(e) = self.energy(&trial)
                && e < a.energy - 1e-12 * a.energy.abs()
            {
                return Some(trial);
            }
            alpha *= 0.5;
        }
        None
    }

    /// KKT inertia test: `K` positive definite on `b^T x = 0`.
    fn is_constrained_minimum(&self, hessian: &[f64], shift: f64) -> bool {
        let n = self.dofs();
        let p = self.degree();
        let m = p + 1;
        // Banded storage: band[i][k] = K[i][i - k], k = 0..=p.
        let mut band = vec![vec![0.0; m]; n];
        for e in 0..self.elements {
            for i in 0..m {
                for j in 0..=i {
                    band[e * p + i][i - j] += hessian[e * m * m + i * m + j];
                }
            }
        }
        for (row, b) in band.iter_mut().zip(&self.b) {
            row[0] += shift * b;
        }
        let Some((negatives, ldl)) = banded_ldlt(band, p) else {
            return false;
        };
        match negatives {
            0 => true,
            1 => banded_ldlt_quadratic_inverse(&ldl, p, &self.b) < 0.0,
            _ => false,
        }
    }
}

/// `LDL^T` without pivoting of a symmetric band matrix (`band[i][k] = A[i][i-k]`). Returns the
/// number of negative pivots (= negative eigenvalues, by Sylvester's law) and the factors
/// (`L` below the diagonal, `D` on it); `None` on a zero pivot.
fn banded_ldlt(mut band: Vec<Vec<f64>>, p: usize) -> Option<(usize, Vec<Vec<f64>>)> {
    let n = band.len();
    let mut negatives = 0;
    for j in 0..n {
        // d_j = a_jj - sum_k l_jk^2 d_k
        let mut d = band[j][0];
        for k in 1..=p.min(j) {
            d -= band[j][k] * band[j][k] * band[j - k][0];
        }
        if d == 0.0 || !d.is_finite() {
            return None;
        }
        band[j][0] = d;
        if d < 0.0 {
            negatives += 1;
        }
        for i in j + 1..(j + p + 1).min(n) {
            // l_ij = (a_ij - sum_k l_ik l_jk d_k) / d_j
            let mut v = band[i][i - j];
            for k in 1..=p {
                let col = j as isize - k as isize;
                if col < 0 || i - col as usize > p {
                    continue;
                }
                let col = col as usize;
                v -= band[i][i - col] * band[j][j - col] * band[col][0];
            }
            band[i][i - j] = v / d;
        }
    }
    Some((negatives, band))
}

/// `b^T A^-1 b` from the banded `LDL^T` factors.
fn banded_ldlt_quadratic_inverse(ldl: &[Vec<f64>], p: usize, b: &[f64]) -> f64 {
    let n = b.len();
    // Forward: L y = b; then b^T A^-1 b = y^T D^-1 y.
    let mut y = b.to_vec();
    for i in 0..n {
        for k in 1..=p.min(i) {
            y[i] -= ldl[i][k] * y[i - k];
        }
    }
    (0..n).map(|i| y[i] * y[i] / ldl[i][0]).sum()
}

/// The wall of the continuum 1-D model on an infinite cylinder, exact to quadrature accuracy.
///
/// `f` does not depend on `z`, so along an equilibrium `F = f - lambda' f_s` is conserved
/// (Noether); with the multiplier, `F - T lambda` takes its plateau value, so through the wall
/// `F(lambda, s) = e(lambda1) + T* (lambda - lambda1)` at `T = T*`. Solving that for the slope
/// `s(lambda) > 0` at each stretch turns the wall into quadratures: `dz = dlambda / s`, and the
/// wall energy above the tangent is `int (f - F) dz = int f_s dlambda`. No mesh is involved, so
/// this is the reference the finite-element solution converges to on a long cylinder.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContinuumWall {
    pub gamma: f64,
    pub gradient: GradientCoefficient,
    pub coexistence: Coexistence,
    /// Reference length over which `lambda` covers the central `tanh(1)` of `lambda2 - lambda1`.
    pub l_wall: f64,
    /// Energy of one wall above the common tangent, in `pi mu a^3`.
    pub energy: f64,
    /// The profile as a table `(z, lambda)`, `z = 0` at the mid stretch, ascending, covering
    /// the wall until `lambda` is within `1e-6 (lambda2 - lambda1)` of each plateau.
    pub table: Vec<(f64, f64)>,
}

impl ContinuumWall {
    pub fn new(gamma: f64, gradient: GradientCoefficient) -> Result<Self, WallError> {
        let theory = Theory::new(gamma)?;
        let co = theory.coexistence().ok_or(WallError::NoPhaseSeparation { gamma })?;
        let c = gradient.denominator();
        let gap = co.lambda2 - co.lambda1;
        let tangent = |l: f64| theory.energy(co.lambda1) + co.tension * (l - co.lambda1);
        let slope = |l: f64| wall_slope(gamma, c, l, tangent(l));
        // Stretch as lambda1 + gap (1 - cos theta) / 2: the sqrt-like ends become smooth in theta.
        let at = |theta: f64| co.lambda1 + 0.5 * gap * (1.0 - theta.cos());
        let dl = |theta: f64| 0.5 * gap * theta.sin();
        let (gx, gw) = super::quadrature::gauss_legendre(12);
        let integrate = |f: &dyn Fn(f64) -> f64, a: f64, b: f64, panels: usize| -> f64 {
            let h = (b - a) / panels as f64;
            (0..panels)
                .map(|k| {
                    let a = a + k as f64 * h;
                    gx.iter().zip(&gw).map(|(x, w)| 0.5 * h * w * f(a + 0.5 * h * (x + 1.0))).sum::<f64>()
                })
                .sum()
        };
        // l_wall between the tanh(1) levels, where the slope is bounded away from zero.
        let half_span = 0.5 * 1f64.tanh() * gap;
        let mid = co.lambda1 + 0.5 * gap;
        let l_wall = integrate(&|l: f64| 1.0 / slope(l), mid - half_span, mid + half_span, 64);
        // Wall energy: f_s -> 0 at the plateaus like their sqrt distance, smooth in theta.
        let energy = integrate(
            &|theta: f64| {
                let l = at(theta);
                let s = slope(l);
                density(gamma, c, l, s).f_s * dl(theta)
            },
            0.0,
            std::f64::consts::PI,
            64,
        );
        // Profile table: z(theta) from the middle outwards, up to 1e-6 of the gap from each end
        // (z diverges logarithmically at the plateaus, and closer in the excess energy that sets
        // the slope drowns in the rounding of e).
        let theta_end = 2.0 * (1e-6f64).sqrt();
        let mut table = Vec::new();
        for (from, to) in [
            (0.5 * std::f64::consts::PI, theta_end),
            (0.5 * std::f64::consts::PI, std::f64::consts::PI - theta_end),
        ] {
            let steps = 400;
            let mut z = 0.0;
            let mut side = vec![(0.0, at(from))];
            for k in 0..steps {
                // Geometric spacing in theta towards the end, where z changes fastest.
                let t0 = from + (to - from) * (1.0 - (1.0 - k as f64 / steps as f64).powi(3));
                let t1 = from + (to - from) * (1.0 - (1.0 - (k + 1) as f64 / steps as f64).powi(3));
                let dz = integrate(&|theta: f64| dl(theta) / slope(at(theta)), t0, t1, 1);
                if !dz.is_finite() {
                    break;
                }
                z += dz;
                side.push((z, at(t1)));
            }
            if to < from {
                table.extend(side.into_iter().rev());
            } else {
                table.extend(side.into_iter().skip(1));
            }
        }
        Ok(Self { gamma, gradient, coexistence: co, l_wall, energy, table })
    }

    /// The stretch at `z` from the wall's centre (plateau values beyond the table).
    pub fn stretch_at(&self, z: f64) -> f64 {
        let t = &self.table;
        if z <= t[0].0 {
            return self.coexistence.lambda1;
        }
        if z >= t[t.len() - 1].0 {
            return self.coexistence.lambda2;
        }
        let k = t.partition_point(|&(zk, _)| zk <= z).min(t.len() - 1);
        let ((z0, l0), (z1, l1)) = (t[k - 1], t[k]);
        l0 + (l1 - l0) * (z - z0) / (z1 - z0)
    }
}

/// The slope `s > 0` at which `F(lambda, s) = f - s f_s` equals `level` (below `e(lambda)`):
/// `F` falls monotonically in `s` (`dF/ds = -s f_ss < 0`), so the root is bracketed by doubling.
fn wall_slope(gamma: f64, c: f64, l: f64, level: f64) -> f64 {
    let first_integral = |s: f64| {
        let d = density(gamma, c, l, s);
        (d.f - s * d.f_s, -s * d.f_ss)
    };
    let excess = (first_integral(0.0).0 - level).max(0.0);
    if excess == 0.0 {
        return 0.0;
    }
    let guess = (2.0 * excess / density(gamma, c, l, 0.0).f_ss).sqrt();
    let mut hi = guess.max(1e-300);
    while first_integral(hi).0 > level {
        hi *= 2.0;
    }
    super::roots::newton_bracketed(
        |s| {
            let (value, slope) = first_integral(s);
            (level - value, -slope)
        },
        0.0,
        hi,
        guess.min(0.5 * hi),
        1e-15,
        0.0,
    )
    .x
}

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
    disc: Discretisation,
    theory: Theory,
    coexistence: Coexistence,
    lambda: Vec<f64>,
    stretch: f64,
    imperfection: f64,
}

impl Wall1dModel {
    /// A cylinder of reference length `length` (in `a`) at rest (zero tension, homogeneous),
    /// meshed uniformly with degree-4 elements, 16 across the exact wall (at least 40 in all).
    pub fn new(gamma: f64, length: f64, gradient: GradientCoefficient) -> Result<Self, WallError> {
        Self::with_imperfection(gamma, length, gradient, 1e-7)
    }

    pub fn with_imperfection(
        gamma: f64,
        length: f64,
        gradient: GradientCoefficient,
        imperfection: f64,
    ) -> Result<Self, WallError> {
        let theory = Theory::new(gamma)?;
        let coexistence = theory.coexistence().ok_or(WallError::NoPhaseSeparation { gamma })?;
        if !(length.is_finite() && length > 0.0) {
            return Err(WallError::InvalidLength { value: length });
        }
        let half_length = 0.5 * length;
        let l_wall = ContinuumWall::new(gamma, gradient)?.l_wall;
        let elements = ((16.0 * half_length / l_wall).ceil() as usize).clamp(40, 200_000);
        let bounds = (0..=elements).map(|i| half_length * i as f64 / elements as f64).collect();
        let disc = Discretisation::new(gamma, gradient, bounds, 4);
        let stretch = theory.lambda_min();
        let lambda = vec![stretch; disc.dofs()];
        Ok(Self { disc, theory, coexistence, lambda, stretch, imperfection })
    }
}

impl RigModel for Wall1dModel {
    fn name(&self) -> &'static str {
        "wall1d"
    }

    fn gamma(&self) -> f64 {
        self.theory.gamma()
    }

    fn stretch(&self) -> f64 {
        self.stretch
    }

    fn step(&mut self, stretch: f64) -> Result<StepAnswer, ModelError> {
        let stretch = check_stretch(stretch)?;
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
        let total_b: f64 = self.disc.b.iter().sum();
        let c = self.disc.constraint(&start, target) / total_b;
        start.iter_mut().for_each(|l| *l -= c);
        let failed = |reason: String| ModelError::SolverFailed { model: "wall1d", stretch, reason };
        if start.iter().any(|l| *l <= 0.0) {
            return Err(failed("the scaled profile is not positive".into()));
        }
        let (lambda, tension, newton) =
            self.disc.minimise(start, target).map_err(|e| failed(e.to_string()))?;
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
            homogeneous_bead_fraction(self.theory.gamma(), stretch)
        };
        self.lambda = lambda;
        self.stretch = stretch;
        Ok(StepAnswer {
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
        })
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

/// Solves the wall model as configured.
pub fn solve(config: &WallConfig) -> Result<WallReport, WallError> {
    let start = Instant::now();
    let theory = Theory::new(config.gamma)?;
    let co = theory.coexistence().ok_or(WallError::NoPhaseSeparation { gamma: config.gamma })?;
    if !(1..=8).contains(&config.degree) {
        return Err(WallError::InvalidDegree { value: config.degree });
    }
    let mean = match config.mean_stretch {
        Some(s) => check_stretch(s)?,
        None => 0.5 * (co.lambda1 + co.lambda2),
    };
    let l_asym = near_critical::wall_length(theory.eps(), config.gradient);
    let half_length = match config.length {
        Some(l) if l.is_finite() && l > 0.0 => 0.5 * l,
        Some(l) => return Err(WallError::InvalidLength { value: l }),
        None => default_half_length(&theory, &co, config.gradient, l_asym),
    };
    if let Some(n @ (0 | 10_000_001..)) = config.elements {
        return Err(WallError::InvalidElements { value: n });
    }
    let gap = co.lambda2 - co.lambda1;
    // Graded mesh: 24 elements across the wall where it is expected (lever rule, continuum
    // width), growing by 4% per element away from it. The size then stays ~ 0.04 x the distance
    // d to the wall, which resolves the approach to each plateau, `~ exp(-d / xi)`, to ~1e-9 of
    // the jump with degree-4 elements wherever it is not already below that (d > 20 xi).
    // The exact infinite-cylinder wall gives the width to mesh for and the starting profile.
    let continuum = ContinuumWall::new(config.gamma, config.gradient).ok();
    let width = continuum.as_ref().map_or(l_asym, |w| w.l_wall);
    let mut wall_guess =
        (((co.lambda2 - mean) / gap).clamp(0.02, 0.98) * half_length, width.min(half_length));
    let mut notes = Vec::new();
    let mut previous: Option<(Discretisation, Vec<f64>)> = None;
    let mut pass = 0;
    loop {
        pass += 1;
        let bounds = match config.elements {
            Some(n) => (0..=n).map(|i| half_length * i as f64 / n as f64).collect(),
            None => graded_bounds(half_length, wall_guess.0, wall_guess.1 / 24.0, half_length / 8.0, 1.04),
        };
        let disc = Discretisation::new(config.gamma, config.gradient, bounds, config.degree);
        let initial = previous
            .as_ref()
            .map(|(old, lambda)| disc.z.iter().map(|&z| interpolate(old, lambda, z)).collect());
        let separated = solve_separated(&disc, &theory, &co, mean, l_asym, continuum.as_ref(), initial)?;
        // Adapt: if the measured wall is narrower than the mesh made room for, or sits where the
        // mesh is coarse, regrade around it and redo from this solution (a few passes at most).
        if config.elements.is_none()
            && pass <= 4
            && let Some(w) = separated.wall
            && w.l_wall < 8.0 * disc.h_near(w.position, w.l_wall)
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
            if w.l_wall < 8.0 * h_wall {
                notes.push(format!(
                    "mesh too coarse for the wall: l_wall {:.4} a spans {:.1} elements (want >= 8)",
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
    let d = density(theory.gamma(), disc.c, mean, 0.0);
    let k = std::f64::consts::PI / disc.half_length;
    HomogeneousState {
        energy: disc.half_length * theory.energy(mean),
        tension: theory.tension(mean),
        stable: d.f_ll + d.f_ss * k * k > 0.0,
    }
}

/// Element boundaries on `[0, half_length]`: size `fine` at `centre`, growing geometrically by
/// `ratio` away from it up to `coarse`, the runs on each side stretched to end exactly at the
/// domain ends.
fn graded_bounds(half_length: f64, centre: f64, fine: f64, coarse: f64, ratio: f64) -> Vec<f64> {
    let coarse = coarse.max(fine);
    let side = |length: f64| -> Vec<f64> {
        // Sizes outward from the centre until they cover `length`, then scaled to fit.
        let mut sizes = Vec::new();
        let (mut covered, mut h) = (0.0, fine);
        while covered < length {
            sizes.push(h);
            covered += h;
            h = (h * ratio).min(coarse);
        }
        let scale = length / covered;
        sizes.iter().map(|h| h * scale).collect()
    };
    let centre = centre.clamp(0.0, half_length);
    let left = side(centre);
    let right = side(half_length - centre);
    let mut bounds = vec![0.0];
    let mut z = 0.0;
    for h in left.iter().rev().chain(&right) {
        z += h;
        bounds.push(z);
    }
    let last = bounds.len() - 1;
    bounds[last] = half_length;
    bounds.dedup_by(|a, b| (*a - *b).abs() < 1e-12 * half_length);
    bounds
}

/// The decay length of a small disturbance of a uniform phase at stretch `l`:
/// `sqrt(f_ss / e'')`, the distance over which the profile relaxes to its plateau.
fn decay_length(theory: &Theory, gradient: GradientCoefficient, l: f64) -> f64 {
    let d = density(theory.gamma(), gradient.denominator(), l, 0.0);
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
    let gap = co.lambda2 - co.lambda1;
    // Lever rule for the wall position, clamped inside the domain; tanh of the asymptotic width.
    let bead_fraction = ((co.lambda2 - mean) / gap).clamp(0.02, 0.98);
    let z_wall = bead_fraction * lh;
    let mut lambda: Vec<f64> = match start {
        Some(start) => start,
        None => match continuum {
            Some(wall) => disc.z.iter().map(|&z| wall.stretch_at(z - z_wall)).collect(),
            None => {
                let w = (0.5 * l_asym).clamp(lh * 1e-4, lh / 8.0);
                let mid = 0.5 * (co.lambda1 + co.lambda2);
                disc.z.iter().map(|&z| mid + 0.5 * gap * ((z - z_wall) / w).tanh()).collect()
            }
        },
    };
    let target = mean * lh;
    let total_b: f64 = disc.b.iter().sum();
    let shift = -disc.constraint(&lambda, target) / total_b;
    for l in &mut lambda {
        *l += shift;
    }
    // Keep the start positive even for a mean stretch far below the plateau.
    if lambda.iter().any(|l| *l <= 0.0) {
        lambda.iter_mut().for_each(|l| *l = mean);
    }
    let (lambda, tension, newton) = disc.minimise(lambda, target)?;
    let energy = disc.energy(&lambda).unwrap_or(f64::NAN);
    let profile = profile(disc, &lambda);
    let wall = measure_wall(disc, theory, co, &lambda, &profile, mean, energy);
    Ok(SeparatedState { energy, tension, newton, wall, profile })
}

fn profile(disc: &Discretisation, lambda: &[f64]) -> Profile {
    let p = disc.degree();
    let mut current_z = vec![0.0; lambda.len()];
    // Integrate lambda exactly (to quadrature accuracy) from each element's left node.
    for e in 0..disc.elements {
        let jac = 0.5 * disc.h(e);
        let local = &lambda[e * p..=e * p + p];
        let x0 = current_z[e * p];
        for i in 1..=p {
            current_z[e * p + i] = x0 + integrate_local(&disc.basis, local, -1.0, disc.basis.nodes[i]) * jac;
        }
    }
    Profile {
        z: disc.z.clone(),
        stretch: lambda.to_vec(),
        current_z,
        radius: lambda.iter().map(|l| 1.0 / l.sqrt()).collect(),
    }
}

/// `int_{xi0}^{xi1} lambda_h dxi` on one element (reference coordinate).
fn integrate_local(basis: &LagrangeBasis, local: &[f64], xi0: f64, xi1: f64) -> f64 {
    let half = 0.5 * (xi1 - xi0);
    basis
        .points
        .iter()
        .zip(&basis.weights)
        .map(|(x, w)| {
            let xi = xi0 + half * (x + 1.0);
            let (values, _) = lagrange_values(&basis.nodes, xi);
            w * half * values.iter().zip(local).map(|(v, l)| v * l).sum::<f64>()
        })
        .sum()
}

/// The finite-element interpolant of `lambda` at reference `z`.
fn interpolate(disc: &Discretisation, lambda: &[f64], z: f64) -> f64 {
    let p = disc.degree();
    let (e, xi) = disc.locate(z);
    let (values, _) = lagrange_values(&disc.basis.nodes, xi);
    values.iter().zip(&lambda[e * p..=e * p + p]).map(|(v, l)| v * l).sum()
}

/// Reference `z` where the (monotone through the wall) interpolant crosses `level`.
fn crossing(disc: &Discretisation, lambda: &[f64], level: f64) -> Option<f64> {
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

fn measure_wall(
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
    let tanh_deviation = disc
        .z
        .iter()
        .zip(lambda)
        .map(|(&z, &l)| {
            let h = near_critical::wall_profile(z - position, theory.eps(), gradient);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn density_derivatives_match_finite_differences() {
        for (gamma, c) in [(6.0, 8.0), (10.0, 16.0), (100.0, 8.0)] {
            for (l, s) in [(0.5, 0.3), (1.3, -0.7), (3.0, 2.0), (0.08, 0.01)] {
                let d = density(gamma, c, l, s);
                let h = 1e-6;
                let fl = |l: f64, s: f64| density(gamma, c, l, s);
                let num_l = (fl(l + h * l, s).f - fl(l - h * l, s).f) / (2.0 * h * l);
                let num_s = (fl(l, s + h).f - fl(l, s - h).f) / (2.0 * h);
                let num_ll = (fl(l + h * l, s).f_l - fl(l - h * l, s).f_l) / (2.0 * h * l);
                let num_ls = (fl(l, s + h).f_l - fl(l, s - h).f_l) / (2.0 * h);
                let num_sl = (fl(l + h * l, s).f_s - fl(l - h * l, s).f_s) / (2.0 * h * l);
                let num_ss = (fl(l, s + h).f_s - fl(l, s - h).f_s) / (2.0 * h);
                let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * (1.0 + a.abs().max(b.abs()));
                assert!(close(d.f_l, num_l), "f_l {gamma} {l} {s}: {} vs {num_l}", d.f_l);
                assert!(close(d.f_s, num_s), "f_s {gamma} {l} {s}");
                assert!(close(d.f_ll, num_ll), "f_ll {gamma} {l} {s}: {} vs {num_ll}", d.f_ll);
                assert!(close(d.f_ls, num_ls) && close(d.f_ls, num_sl), "f_ls {gamma} {l} {s}");
                assert!(close(d.f_ss, num_ss), "f_ss {gamma} {l} {s}");
            }
        }
        // Homogeneous limit: the density is the theory's energy.
        let d = density(7.0, 8.0, 1.7, 0.0);
        assert!((d.f - crate::physics::theory::energy(7.0, 1.7)).abs() < 1e-14);
        assert!((d.f_l - crate::physics::theory::tension(7.0, 1.7)).abs() < 1e-14);
    }

    #[test]
    fn banded_ldlt_counts_negative_eigenvalues() {
        // tridiag(-1, d, -1) of size 5 has eigenvalues d - 2 cos(k pi / 6).
        for (d, expected) in [(3.0, 0), (1.5, 1), (0.5, 2)] {
            let band: Vec<Vec<f64>> = (0..5).map(|i| vec![d, if i > 0 { -1.0 } else { 0.0 }]).collect();
            let (negatives, _) = banded_ldlt(band, 1).unwrap();
            assert_eq!(negatives, expected, "d = {d}");
        }
    }

    #[test]
    fn tangent_matches_finite_differences_of_the_gradient() {
        let bounds = graded_bounds(10.0, 4.0, 0.5, 3.0, 1.5);
        let disc = Discretisation::new(8.0, GradientCoefficient::NeoHookean, bounds, 3);
        let lambda: Vec<f64> =
            disc.z.iter().map(|z| 1.0 + 0.8 * (z / 3.0).tanh() + 0.05 * (z * 2.0).sin()).collect();
        let a = disc.assemble(&lambda);
        let n = lambda.len();
        let p = disc.degree();
        let m = p + 1;
        // Dense K from element blocks.
        let mut k = vec![vec![0.0; n]; n];
        for e in 0..disc.elements {
            for i in 0..m {
                for j in 0..m {
                    k[e * p + i][e * p + j] += a.hessian[e * m * m + i * m + j];
                }
            }
        }
        for j in 0..n {
            let h = 1e-6;
            let mut plus = lambda.clone();
            let mut minus = lambda.clone();
            plus[j] += h;
            minus[j] -= h;
            let (gp, gm) = (disc.assemble(&plus).gradient, disc.assemble(&minus).gradient);
            for i in 0..n {
                let fd = (gp[i] - gm[i]) / (2.0 * h);
                assert!(
                    (fd - k[i][j]).abs() <= 1e-6 * (1.0 + k[i][j].abs()),
                    "K[{i}][{j}] {} vs {fd}",
                    k[i][j]
                );
            }
            let (ep, em) = (disc.energy(&plus).unwrap(), disc.energy(&minus).unwrap());
            let fd = (ep - em) / (2.0 * h);
            assert!((fd - a.gradient[j]).abs() <= 1e-6 * (1.0 + a.gradient[j].abs()), "g[{j}]");
        }
    }
}
