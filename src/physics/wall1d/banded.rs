//! A symmetric band matrix's `LDL^T` without pivoting, for the inertia test of the Newton solver
//! ([`super::newton`]): the count of negative pivots is the count of negative eigenvalues
//! (Sylvester's law of inertia), and the factors give `b^T A^-1 b` for the bordered matrix's
//! extra eigenvalue. The sparse LU the solver uses pivots, so it cannot tell the inertia.

/// `LDL^T` without pivoting of a symmetric band matrix (`band[i][k] = A[i][i-k]`). Returns the
/// number of negative pivots (= negative eigenvalues, by Sylvester's law) and the factors
/// (`L` below the diagonal, `D` on it); `None` on a zero pivot.
pub(super) fn banded_ldlt(mut band: Vec<Vec<f64>>, p: usize) -> Option<(usize, Vec<Vec<f64>>)> {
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
pub(super) fn banded_ldlt_quadratic_inverse(ldl: &[Vec<f64>], p: usize, b: &[f64]) -> f64 {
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

/// `A^-1 r` from the banded `LDL^T` factors (forward, diagonal, backward substitution).
pub(super) fn banded_ldlt_solve(ldl: &[Vec<f64>], p: usize, r: &[f64]) -> Vec<f64> {
    let n = r.len();
    let mut y = r.to_vec();
    for i in 0..n {
        for k in 1..=p.min(i) {
            y[i] -= ldl[i][k] * y[i - k];
        }
    }
    for (yi, row) in y.iter_mut().zip(ldl) {
        *yi /= row[0];
    }
    for i in (0..n).rev() {
        for k in 1..=p.min(n - 1 - i) {
            y[i] -= ldl[i + k][k] * y[i + k];
        }
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn banded_ldlt_counts_negative_eigenvalues() {
        // tridiag(-1, d, -1) of size 5 has eigenvalues d - 2 cos(k pi / 6).
        for (d, expected) in [(3.0, 0), (1.5, 1), (0.5, 2)] {
            let band: Vec<Vec<f64>> = (0..5).map(|i| vec![d, if i > 0 { -1.0 } else { 0.0 }]).collect();
            let (negatives, _) = banded_ldlt(band, 1).unwrap();
            assert_eq!(negatives, expected, "d = {d}");
        }
        // Solve: tridiag(-1, 3, -1) x = r.
        let band: Vec<Vec<f64>> = (0..5).map(|i| vec![3.0, if i > 0 { -1.0 } else { 0.0 }]).collect();
        let (_, ldl) = banded_ldlt(band, 1).unwrap();
        let x = banded_ldlt_solve(&ldl, 1, &[1.0, 2.0, 3.0, 4.0, 5.0]);
        for i in 0..5 {
            let ax = 3.0 * x[i] - if i > 0 { x[i - 1] } else { 0.0 } - if i < 4 { x[i + 1] } else { 0.0 };
            assert!((ax - (i + 1) as f64).abs() < 1e-14, "row {i}: {ax}");
        }
    }
}
