//! The linear algebra of the saddle-point tangent.
//!
//! # What is solved
//!
//! Every Newton, arc-length and estimate step solves `[K B; B^T 0] [dx; dp] = [f; g]`: `K` the
//! displacement stiffness (indefinite at unstable states), `B` the element-wise coupling of the
//! displacements with the discontinuous P1 pressures. The pressures are local to an element, so
//! the penalty-condensed stiffness `H = K + k B M^-1 B^T` (`M` the element pressure mass
//! matrices, `k` the penalty of [`Cylinder::penalty`]) has the sparsity of the displacements alone,
//! and augmented-Lagrangian (Uzawa) iterations on `H`
//!
//! ```text
//! H dx = f + k B M^-1 g - B dp,        dp += k M^-1 (B^T dx - g)
//! ```
//!
//! reach the exact saddle-point solution at their fixed point, contracting by about `1/k` per
//! iteration (the error in `p` is multiplied by `I - k M^-1 B^T H^-1 B`, which is `O(1/k)` on the
//! range of `B^T` whenever `K` is nonsingular on the kernel of `B^T`, definite or not).
//!
//! # Why these factorisations
//!
//! * `H` is symmetric: where it is positive definite (a stable state, by Finsler's lemma; see
//!   [`Cylinder::is_stable`]) its sparse Cholesky is both the solver and the stability verdict.
//! * Where it is not (the unstable branches the arc-length continuation walks), `H` is factorised
//!   as `L D L^T` without pivoting on the same symbolic structure. This is the classical choice
//!   of finite-element codes for buckling paths: the few negative eigenvalues are of the order of
//!   the stiffness, far from the pivots' rounding, and no zero pivot appears off a singular
//!   point (where any factorisation is singular). It is 5-10x cheaper than the sparse LU of the
//!   whole indefinite saddle-point matrix, which the first version used (42% of the adaptive
//!   cycle's time, docs/fem.md).
//! * The LU stays as the fallback where Uzawa does not converge (a tangent singular on the
//!   constraints' kernel), and for the pseudo-transient continuation's shifted system. Its
//!   symbolic analysis is made on first use only.
//!
//! One symbolic Cholesky (AMD ordering) per element count serves both numeric factorisations and
//! every mesh with the same counts (moved nodes keep the pattern).

use std::sync::{Arc, Mutex, OnceLock};

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LdltRef, LltRef, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{Pair, SparseColMat, SymbolicSparseColMat};
use faer::{Conj, Mat, Side, linalg::solvers::SolveCore};

use super::element::NODES;
use super::{Cylinder, FemError, Mesh};

/// Uzawa iterations before the LU fallback (each contracts the pressure error ~`1e-4`-fold).
const UZAWA_ITERATIONS: usize = 12;
/// Uzawa has converged when the constraint defect is below this share of the step's scale.
const UZAWA_TOLERANCE: f64 = 1e-14;

/// The sparsity structures of the free-free saddle-point matrix and of the penalty-condensed
/// stiffness, with their symbolic factorisations: built once per element count.
pub(super) struct System {
    /// The element counts the patterns were built for.
    pub(super) nr: usize,
    pub(super) nz: usize,
    pub(super) symbolic: SymbolicSparseColMat<usize>,
    pub(super) argsort: faer::sparse::Argsort<usize>,
    /// The saddle-point LU's symbolic analysis, on first use.
    lu_symbolic: OnceLock<SymbolicLu<usize>>,
    stiffness_symbolic: SymbolicSparseColMat<usize>,
    stiffness_argsort: faer::sparse::Argsort<usize>,
    cholesky: Arc<SymbolicCholesky<usize>>,
    /// Positions of the free displacements' diagonal entries in the saddle-point matrix's
    /// values (the shifts of the pseudo-transient continuation).
    kkt_diagonal: Vec<usize>,
    /// Entries (with duplicates) of the two patterns: the capacity of their value vectors.
    pub(super) pairs: usize,
    pub(super) stiffness_pairs: usize,
}

fn singular(reason: impl std::fmt::Debug) -> FemError {
    FemError::Singular { reason: format!("{reason:?}") }
}

/// Systems kept for reuse: the adaptive mesh and its error estimate move among a few element
/// counts, and a symbolic analysis costs about as much as five Newton iterations. At most this
/// many, holding at most `SYSTEM_CACHE_PAIRS` pattern entries together (~1 GB).
const SYSTEM_CACHE: usize = 48;
const SYSTEM_CACHE_PAIRS: usize = 16_000_000;
static SYSTEMS: Mutex<Vec<Arc<System>>> = Mutex::new(Vec::new());

impl System {
    /// The system of a mesh with `mesh`'s element counts (they alone decide the patterns, the
    /// boundary conditions being fixed): from the cache of recently used ones, or new.
    pub(super) fn shared(mesh: &Mesh, free: &[Option<usize>], count: usize) -> Result<Arc<Self>, FemError> {
        let found = {
            let mut cache = SYSTEMS.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
            let hit = cache.iter().position(|s| s.nr == mesh.nr && s.nz == mesh.nz);
            // Most recently used last.
            hit.map(|i| {
                let system = cache.remove(i);
                cache.push(system.clone());
                system
            })
        };
        if let Some(system) = found {
            return Ok(system);
        }
        let system = Arc::new(Self::new(mesh, free, count)?);
        let mut cache = SYSTEMS.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        cache.push(system.clone());
        while cache.len() > SYSTEM_CACHE
            || (cache.len() > 1 && cache.iter().map(|s| s.pairs).sum::<usize>() > SYSTEM_CACHE_PAIRS)
        {
            cache.remove(0);
        }
        Ok(system)
    }

    /// The patterns and symbolic factorisations of a mesh with the given free unknowns.
    fn new(mesh: &Mesh, free: &[Option<usize>], count: usize) -> Result<Self, FemError> {
        let pairs_of = |local: usize| {
            let mut pairs = Vec::new();
            for e in 0..mesh.elements() {
                let dofs = mesh.element_dofs(e);
                for &i in &dofs[..local] {
                    for &j in &dofs[..local] {
                        if let (Some(fi), Some(fj)) = (free[i], free[j]) {
                            pairs.push(Pair::new(fi, fj));
                        }
                    }
                }
            }
            pairs
        };
        let pairs = pairs_of(super::element::LOCAL);
        let (symbolic, argsort) =
            SymbolicSparseColMat::try_new_from_indices(count, count, &pairs).map_err(singular)?;
        // The free displacement unknowns come first in solver order: `0..displacements`.
        let displacements = free[..2 * mesh.nodes()].iter().flatten().count();
        let stiffness_pairs = pairs_of(2 * NODES);
        let (stiffness_symbolic, stiffness_argsort) =
            SymbolicSparseColMat::try_new_from_indices(displacements, displacements, &stiffness_pairs)
                .map_err(singular)?;
        let cholesky = factorize_symbolic_cholesky(
            stiffness_symbolic.as_ref(),
            Side::Lower,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
        .map_err(singular)?;
        let kkt_diagonal: Vec<usize> = (0..displacements)
            .map(|j| {
                let start = symbolic.col_ptr()[j];
                let rows = &symbolic.row_idx()[start..symbolic.col_ptr()[j + 1]];
                start + rows.iter().position(|&i| i == j).expect("the pattern has its diagonal")
            })
            .collect();
        Ok(Self {
            nr: mesh.nr,
            nz: mesh.nz,
            symbolic,
            argsort,
            lu_symbolic: OnceLock::new(),
            stiffness_symbolic,
            stiffness_argsort,
            cholesky: Arc::new(cholesky),
            kkt_diagonal,
            pairs: pairs.len(),
            stiffness_pairs: stiffness_pairs.len(),
        })
    }

    fn lu_symbolic(&self) -> Result<SymbolicLu<usize>, FemError> {
        if let Some(s) = self.lu_symbolic.get() {
            return Ok(s.clone());
        }
        let s = SymbolicLu::try_new(self.symbolic.as_ref()).map_err(singular)?;
        Ok(self.lu_symbolic.get_or_init(|| s).clone())
    }
}

/// The penalty-condensed stiffness of one assembly and what Uzawa needs besides it.
pub(super) struct Condensed {
    pub(super) penalty: f64,
    /// `H`'s entries in the order of the stiffness pattern's pairs.
    pub(super) values: Vec<f64>,
    /// Per element: `B` (18 x 3) and `M^-1`.
    pub(super) coupling: Vec<[[f64; 3]; 2 * NODES]>,
    pub(super) m_inv: Vec<[[f64; 3]; 3]>,
}

/// A numeric factorisation of `H`: Cholesky where it is positive definite, `L D L^T` otherwise.
pub(super) struct Factor {
    values: Vec<f64>,
    /// Whether `H` is positive definite (the Cholesky succeeded): the stability verdict.
    pub(super) definite: bool,
    /// The saddle-point LU, made when Uzawa does not converge.
    lu: OnceLock<Lu<usize, f64>>,
}

impl Cylinder {
    fn condensed_matrix(&self, c: &Condensed) -> Result<SparseColMat<usize, f64>, FemError> {
        SparseColMat::new_from_argsort(
            self.system.stiffness_symbolic.clone(),
            &self.system.stiffness_argsort,
            &c.values,
        )
        .map_err(singular)
    }

    /// The Cholesky of `H`, `None` if it is not positive definite.
    pub(super) fn cholesky(&self, c: &Condensed) -> Result<Option<Factor>, FemError> {
        self.factor_h(c, true)
    }

    /// The factorisation of `H` whatever its inertia: Cholesky first (it is also the verdict),
    /// `L D L^T` where that fails.
    pub(super) fn factor(&self, c: &Condensed) -> Result<Factor, FemError> {
        match self.cholesky(c)? {
            Some(factor) => Ok(factor),
            None => Ok(self.factor_h(c, false)?.expect("L D L^T has no definiteness to fail")),
        }
    }

    /// `L L^T` of `H` (`definite`: `None` on a non-positive pivot) or `L D L^T` (an error only on
    /// a zero pivot), on the one symbolic structure.
    fn factor_h(&self, c: &Condensed, definite: bool) -> Result<Option<Factor>, FemError> {
        let matrix = self.condensed_matrix(c)?;
        let symbolic = &self.system.cholesky;
        let par = faer::get_global_parallelism();
        let mut values = vec![0.0; symbolic.len_val()];
        let scratch = if definite {
            symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default())
        } else {
            symbolic.factorize_numeric_ldlt_scratch::<f64>(par, Default::default())
        };
        let mut buffer = MemBuffer::try_new(scratch).map_err(singular)?;
        let stack = MemStack::new(&mut buffer);
        if definite {
            // The only numeric failure is a non-positive pivot: `H` is not positive definite.
            let regularization =
                LltRegularization { dynamic_regularization_delta: 0.0, dynamic_regularization_epsilon: 0.0 };
            let ok = symbolic
                .factorize_numeric_llt(
                    &mut values,
                    matrix.as_ref(),
                    Side::Lower,
                    regularization,
                    par,
                    stack,
                    Default::default(),
                )
                .is_ok();
            if !ok {
                return Ok(None);
            }
        } else {
            symbolic
                .factorize_numeric_ldlt(
                    &mut values,
                    matrix.as_ref(),
                    Side::Lower,
                    LdltRegularization::default(),
                    par,
                    stack,
                    Default::default(),
                )
                .map_err(|e| FemError::Singular { reason: format!("condensed stiffness: {e}") })?;
        }
        Ok(Some(Factor { values, definite, lu: OnceLock::new() }))
    }

    /// `H x = rhs` in place.
    fn solve_h(&self, factor: &Factor, x: &mut Mat<f64>) -> Result<(), FemError> {
        let symbolic = &*self.system.cholesky;
        let par = faer::get_global_parallelism();
        let mut buffer =
            MemBuffer::try_new(symbolic.solve_in_place_scratch::<f64>(x.ncols(), par)).map_err(singular)?;
        let stack = MemStack::new(&mut buffer);
        if factor.definite {
            LltRef::new(symbolic, &factor.values).solve_in_place_with_conj(Conj::No, x.as_mut(), par, stack);
        } else {
            LdltRef::new(symbolic, &factor.values).solve_in_place_with_conj(Conj::No, x.as_mut(), par, stack);
        }
        Ok(())
    }

    /// The saddle-point solve `[K B; B^T 0] x = rhs` by Uzawa on the factorised `H` (see the
    /// module docs); where Uzawa does not converge, by the LU of `values` (the saddle-point
    /// matrix's entries, in the order of its pattern's pairs).
    pub(super) fn solve_saddle(
        &self,
        c: &Condensed,
        factor: &Factor,
        values: &[f64],
        rhs: &[f64],
    ) -> Result<Vec<f64>, FemError> {
        if let Some(x) = self.uzawa(c, factor, rhs)? {
            return Ok(x);
        }
        let lu = match factor.lu.get() {
            Some(lu) => lu,
            None => {
                let lu = self.factor_lu(values, 0.0)?;
                factor.lu.get_or_init(|| lu)
            }
        };
        lu_solve(lu, rhs)
    }

    fn uzawa(&self, c: &Condensed, factor: &Factor, rhs: &[f64]) -> Result<Option<Vec<f64>>, FemError> {
        let nd = self.system.stiffness_symbolic.nrows();
        let (f, g) = rhs.split_at(nd);
        let elements = self.mesh.elements();
        let local = |e: usize| self.mesh.element_dofs(e);
        // f + k B M^-1 g.
        let mut base = f.to_vec();
        for e in 0..elements {
            let dofs = local(e);
            let mut mg = [0.0; 3];
            for l in 0..3 {
                mg[l] = (0..3).map(|m| c.m_inv[e][l][m] * g[3 * e + m]).sum();
            }
            for i in 0..2 * NODES {
                if let Some(fi) = self.free[dofs[i]] {
                    base[fi] += c.penalty * (0..3).map(|l| c.coupling[e][i][l] * mg[l]).sum::<f64>();
                }
            }
        }
        let g_scale = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let mut dp = vec![0.0; 3 * elements];
        let mut dx = vec![0.0; nd];
        let mut x = Mat::<f64>::zeros(nd, 1);
        for _ in 0..UZAWA_ITERATIONS {
            for i in 0..nd {
                x[(i, 0)] = base[i];
            }
            for e in 0..elements {
                let dofs = local(e);
                for i in 0..2 * NODES {
                    if let Some(fi) = self.free[dofs[i]] {
                        x[(fi, 0)] -= (0..3).map(|l| c.coupling[e][i][l] * dp[3 * e + l]).sum::<f64>();
                    }
                }
            }
            self.solve_h(factor, &mut x)?;
            dx.iter_mut().enumerate().for_each(|(i, v)| *v = x[(i, 0)]);
            // Constraint defect B^T dx - g, and the multiplier update.
            let mut defect: f64 = 0.0;
            for e in 0..elements {
                let dofs = local(e);
                let mut r = [0.0; 3];
                for l in 0..3 {
                    r[l] = -g[3 * e + l];
                    for i in 0..2 * NODES {
                        if let Some(fi) = self.free[dofs[i]] {
                            r[l] += c.coupling[e][i][l] * dx[fi];
                        }
                    }
                    defect = defect.max(r[l].abs());
                }
                for l in 0..3 {
                    dp[3 * e + l] += c.penalty * (0..3).map(|m| c.m_inv[e][l][m] * r[m]).sum::<f64>();
                }
            }
            let dx_scale = dx.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            if defect <= UZAWA_TOLERANCE * (g_scale + dx_scale) {
                if dx.iter().chain(&dp).any(|v| !v.is_finite()) {
                    return Ok(None);
                }
                dx.extend_from_slice(&dp);
                return Ok(Some(dx));
            }
        }
        Ok(None)
    }

    /// The LU of the saddle-point matrix with entries `values`, its displacement diagonal scaled
    /// by `1 + shift` (Marquardt; 0 for the plain matrix).
    pub(super) fn factor_lu(&self, values: &[f64], shift: f64) -> Result<Lu<usize, f64>, FemError> {
        let mut matrix =
            SparseColMat::new_from_argsort(self.system.symbolic.clone(), &self.system.argsort, values)
                .map_err(singular)?;
        if shift > 0.0 {
            let v = matrix.val_mut();
            for &d in &self.system.kkt_diagonal {
                v[d] += shift * v[d].abs();
            }
        }
        Lu::try_new_with_symbolic(self.system.lu_symbolic()?, matrix.as_ref()).map_err(singular)
    }
}

pub(super) fn lu_solve(lu: &Lu<usize, f64>, rhs: &[f64]) -> Result<Vec<f64>, FemError> {
    let mut x = Mat::<f64>::from_fn(rhs.len(), 1, |i, _| rhs[i]);
    lu.solve_in_place_with_conj(Conj::No, x.as_mut());
    let x: Vec<f64> = (0..rhs.len()).map(|i| x[(i, 0)]).collect();
    if x.iter().any(|v| !v.is_finite()) {
        return Err(FemError::Singular { reason: "non-finite step (singular tangent)".into() });
    }
    Ok(x)
}
