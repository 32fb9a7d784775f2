//! Continuous Lagrange elements of degree `p` on Gauss-Lobatto nodes over the half-cylinder, with
//! Gauss-Legendre quadrature of `p + 3` points: the energy `E = int f dz`, its gradient and the
//! element blocks of its Hessian `K`, the constraint row `b_i = int phi_i dz`, and the sparsity
//! pattern of `K` with its symbolic LU (computed once per mesh). Also the graded meshes and the
//! interpolant's evaluations (the current positions, the profile) that the solver, the
//! measurement and the rig adapter share.

use faer::sparse::linalg::solvers::SymbolicLu;
use faer::sparse::{Pair, SymbolicSparseColMat};

use super::Profile;
use crate::physics::effective_energy::density_for;
use crate::physics::material::Material;
use crate::physics::quadrature::{LagrangeBasis, lagrange_values};
use crate::physics::theory::GradientCoefficient;

/// The mesh, basis and sparsity structure of one discretisation.
pub(super) struct Discretisation {
    pub(super) gamma: f64,
    pub(super) material: Material,
    pub(super) gradient: GradientCoefficient,
    /// `gradient.denominator()`, the `c` of the density.
    pub(super) c: f64,
    pub(super) half_length: f64,
    pub(super) elements: usize,
    pub(super) basis: LagrangeBasis,
    /// Element boundaries `0 = z_0 < ... < z_E = L/2`.
    pub(super) bounds: Vec<f64>,
    /// `b_i = int phi_i dz`.
    pub(super) b: Vec<f64>,
    /// Nodal reference positions.
    pub(super) z: Vec<f64>,
    pub(super) symbolic: SymbolicSparseColMat<usize>,
    pub(super) argsort: faer::sparse::Argsort<usize>,
    pub(super) lu_symbolic: SymbolicLu<usize>,
}

pub(super) struct Assembled {
    pub(super) energy: f64,
    pub(super) gradient: Vec<f64>,
    /// Sum of the magnitudes of the terms of each gradient entry: the scale of its rounding.
    pub(super) gradient_scale: Vec<f64>,
    /// Element Hessian blocks, `(p+1)^2` per element, row-major.
    pub(super) hessian: Vec<f64>,
}

impl Discretisation {
    pub(super) fn new(
        gamma: f64,
        material: Material,
        gradient: GradientCoefficient,
        bounds: Vec<f64>,
        degree: usize,
    ) -> Self {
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
            material,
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

    pub(super) fn degree(&self) -> usize {
        self.basis.degree()
    }

    pub(super) fn h(&self, e: usize) -> f64 {
        self.bounds[e + 1] - self.bounds[e]
    }

    /// The element holding `z` and the reference coordinate of `z` in it.
    pub(super) fn locate(&self, z: f64) -> (usize, f64) {
        let e = self.bounds.partition_point(|&b| b <= z).saturating_sub(1).min(self.elements - 1);
        (e, 2.0 * (z - self.bounds[e]) / self.h(e) - 1.0)
    }

    /// The smallest element size within `distance` of `z`.
    pub(super) fn h_near(&self, z: f64, distance: f64) -> f64 {
        (0..self.elements)
            .filter(|&e| self.bounds[e + 1] >= z - distance && self.bounds[e] <= z + distance)
            .map(|e| self.h(e))
            .fold(f64::INFINITY, f64::min)
    }

    pub(super) fn dofs(&self) -> usize {
        self.b.len()
    }

    /// Energy only (for the line search); `None` if a stretch is not positive.
    pub(super) fn energy(&self, lambda: &[f64]) -> Option<f64> {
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
                energy +=
                    self.basis.weights[q] * jac * density_for(&self.material, self.gamma, self.c, l, s).f;
            }
        }
        energy.is_finite().then_some(energy)
    }

    pub(super) fn field(&self, e: usize, local: &[f64], q: usize) -> (f64, f64) {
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

    pub(super) fn assemble(&self, lambda: &[f64]) -> Assembled {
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
                let d = density_for(&self.material, self.gamma, self.c, l, s);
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

    pub(super) fn constraint(&self, lambda: &[f64], target: f64) -> f64 {
        self.b.iter().zip(lambda).map(|(b, l)| b * l).sum::<f64>() - target
    }

    /// Shifts `lambda` uniformly onto `b^T lambda = target` (a uniform shift moves the constraint
    /// by `sum b` per unit).
    pub(super) fn make_feasible(&self, lambda: &mut [f64], target: f64) {
        let total_b: f64 = self.b.iter().sum();
        let c = self.constraint(lambda, target) / total_b;
        lambda.iter_mut().for_each(|l| *l -= c);
    }

    /// `K v` from the element blocks.
    pub(super) fn hessian_times(&self, hessian: &[f64], v: &[f64]) -> Vec<f64> {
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
}

/// Element boundaries on `[0, half_length]`: size `fine` at `centre`, growing geometrically by
/// `ratio` away from it up to `coarse`, the runs on each side stretched to end exactly at the
/// domain ends.
pub(super) fn graded_bounds(half_length: f64, centre: f64, fine: f64, coarse: f64, ratio: f64) -> Vec<f64> {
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

pub(super) fn profile(disc: &Discretisation, lambda: &[f64]) -> Profile {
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
pub(super) fn integrate_local(basis: &LagrangeBasis, local: &[f64], xi0: f64, xi1: f64) -> f64 {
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
pub(super) fn interpolate(disc: &Discretisation, lambda: &[f64], z: f64) -> f64 {
    let p = disc.degree();
    let (e, xi) = disc.locate(z);
    let (values, _) = lagrange_values(&disc.basis.nodes, xi);
    values.iter().zip(&lambda[e * p..=e * p + p]).map(|(v, l)| v * l).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tangent_matches_finite_differences_of_the_gradient() {
        let bounds = graded_bounds(10.0, 4.0, 0.5, 3.0, 1.5);
        let disc =
            Discretisation::new(8.0, Material::NEO_HOOKEAN, GradientCoefficient::NeoHookean, bounds, 3);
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
