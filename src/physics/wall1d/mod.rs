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
//! ([`GradientCoefficient`], [`super::effective_energy`]). The solver minimises `E = int_0^(L/2) f dz` subject to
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
//!
//! # Where the pieces are
//!
//! - [`discretisation`]: the mesh, the Lagrange basis, the assembly of `E`, its gradient and the
//!   element Hessian blocks, and the graded meshes;
//! - [`newton`]: the constrained Newton solver, its settings ([`NewtonSettings`]) and the inertia
//!   test, on the banded `LDL^T` of [`banded`];
//! - [`measure`]: the wall's position, width and energy read off a converged profile;
//! - [`solve`](mod@solve): the two candidates at one mean stretch, with the adaptive mesh
//!   ([`solve()`], [`WallReport`]);
//! - [`rig`]: the model as a rig fidelity ([`Wall1dModel`]);
//! - the exact infinite-cylinder wall lives in [`super::continuum_wall`] (re-exported here).

pub mod banded;
pub mod discretisation;
pub mod load;
pub mod measure;
pub mod newton;
pub mod rig;
pub mod solve;

use serde::Serialize;

pub use super::continuum_wall::{ContinuumWall, ContinuumWallError};
use super::material::Material;
use super::theory::{Theory, TheoryError};
pub use measure::WallMeasurement;
pub use newton::{LineSearch, NegativeCurvatureSearch, NewtonReport, NewtonSettings, ShiftSchedule};
pub use rig::Wall1dModel;
pub use solve::{HomogeneousState, SeparatedState, WallConfig, WallReport, solve};

/// Why the wall model did not solve: bad input (the first five) or a solver failure.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WallError {
    #[error(transparent)]
    Theory(#[from] TheoryError),
    #[error("{}", ContinuumWallError::NoPhaseSeparation { gamma: *.gamma })]
    NoPhaseSeparation { gamma: f64 },
    #[error("{}", ContinuumWallError::NoPhaseSeparationFor { gamma: *.gamma, material: *.material, gamma_critical: *.gamma_critical })]
    NoPhaseSeparationFor { gamma: f64, material: Material, gamma_critical: f64 },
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

impl WallError {
    /// The no-phase-separation error of `theory` (the neo-Hookean wording for neo-Hookean).
    pub fn no_phase_separation(theory: &Theory) -> Self {
        ContinuumWallError::no_phase_separation(theory).into()
    }
}

impl From<ContinuumWallError> for WallError {
    fn from(e: ContinuumWallError) -> Self {
        match e {
            ContinuumWallError::Theory(e) => Self::Theory(e),
            ContinuumWallError::NoPhaseSeparation { gamma } => Self::NoPhaseSeparation { gamma },
            ContinuumWallError::NoPhaseSeparationFor { gamma, material, gamma_critical } => {
                Self::NoPhaseSeparationFor { gamma, material, gamma_critical }
            }
        }
    }
}
