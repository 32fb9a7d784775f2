//! Gauss quadrature and Lagrange bases on the reference interval `[-1, 1]`, for the
//! finite-element models.

/// Legendre polynomial `P_n(x)` and its derivative, by the three-term recurrence.
fn legendre(n: usize, x: f64) -> (f64, f64) {
    let (mut p0, mut p1) = (1.0, x);
    if n == 0 {
        return (1.0, 0.0);
    }
    for k in 2..=n {
        let k = k as f64;
        let p2 = ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k;
        p0 = p1;
        p1 = p2;
    }
    // P_n' = n (x P_n - P_{n-1}) / (x^2 - 1), never evaluated at the ends here.
    let dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
    (p1, dp)
}

/// `n`-point Gauss-Legendre rule (exact for polynomials of degree `2n - 1`): (nodes, weights),
/// nodes ascending.
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    assert!(n >= 1);
    let mut nodes = vec![0.0; n];
    let mut weights = vec![0.0; n];
    for i in 0..n {
        // Chebyshev-like first guess, then Newton on P_n.
        let mut x = -(std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        for _ in 0..100 {
            let (p, dp) = legendre(n, x);
            let dx = p / dp;
            x -= dx;
            if dx.abs() < 1e-16 {
                break;
            }
        }
        let (_, dp) = legendre(n, x);
        nodes[i] = x;
        weights[i] = 2.0 / ((1.0 - x * x) * dp * dp);
    }
    (nodes, weights)
}

/// The `degree + 1` Gauss-Lobatto-Legendre points (the ends and the roots of `P_degree'`),
/// ascending: well-conditioned interpolation nodes with positive integration weights.
pub fn gauss_lobatto_points(degree: usize) -> Vec<f64> {
    assert!(degree >= 1);
    let n = degree;
    let mut points = vec![-1.0; n + 1];
    points[n] = 1.0;
    for (i, point) in points.iter_mut().enumerate().take(n).skip(1) {
        // Roots of P_n' interlace the Gauss points; Newton on P_n' with P_n'' from the ODE
        // (1 - x^2) P'' = 2x P' - n(n+1) P.
        let mut x = -(std::f64::consts::PI * i as f64 / n as f64).cos();
        for _ in 0..100 {
            let (p, dp) = legendre(n, x);
            let d2p = (2.0 * x * dp - (n * (n + 1)) as f64 * p) / (1.0 - x * x);
            let dx = dp / d2p;
            x -= dx;
            if dx.abs() < 1e-16 {
                break;
            }
        }
        *point = x;
    }
    points
}

/// A Lagrange basis on given nodes of `[-1, 1]`, tabulated at quadrature points.
#[derive(Debug, Clone)]
pub struct LagrangeBasis {
    pub nodes: Vec<f64>,
    /// Quadrature points and weights on `[-1, 1]`.
    pub points: Vec<f64>,
    pub weights: Vec<f64>,
    /// `values[q][i] = phi_i(points[q])`.
    pub values: Vec<Vec<f64>>,
    /// `derivatives[q][i] = phi_i'(points[q])` (with respect to the reference coordinate).
    pub derivatives: Vec<Vec<f64>>,
}

impl LagrangeBasis {
    /// Degree-`degree` Lagrange basis on Gauss-Lobatto nodes with an `quadrature_points`-point
    /// Gauss-Legendre rule.
    pub fn gauss_lobatto(degree: usize, quadrature_points: usize) -> Self {
        let nodes = gauss_lobatto_points(degree);
        let (points, weights) = gauss_legendre(quadrature_points);
        let values = points.iter().map(|&x| lagrange_values(&nodes, x).0).collect();
        let derivatives = points.iter().map(|&x| lagrange_values(&nodes, x).1).collect();
        Self { nodes, points, weights, values, derivatives }
    }

    pub fn degree(&self) -> usize {
        self.nodes.len() - 1
    }
}

/// Values and derivatives of every Lagrange polynomial on `nodes` at `x`.
pub fn lagrange_values(nodes: &[f64], x: f64) -> (Vec<f64>, Vec<f64>) {
    let n = nodes.len();
    let mut values = vec![0.0; n];
    let mut derivatives = vec![0.0; n];
    for i in 0..n {
        let mut value = 1.0;
        let mut derivative = 0.0;
        for j in 0..n {
            if j == i {
                continue;
            }
            let scale = nodes[i] - nodes[j];
            // Product rule: d/dx prod (x - x_j)/(x_i - x_j).
            derivative = derivative * (x - nodes[j]) / scale + value / scale;
            value *= (x - nodes[j]) / scale;
        }
        values[i] = value;
        derivatives[i] = derivative;
    }
    (values, derivatives)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_legendre_integrates_its_degree_exactly() {
        for n in 1..=8 {
            let (x, w) = gauss_legendre(n);
            for k in 0..2 * n {
                let exact = if k % 2 == 0 { 2.0 / (k as f64 + 1.0) } else { 0.0 };
                let sum: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(k as i32)).sum();
                assert!((sum - exact).abs() < 1e-14, "n {n} k {k}: {sum} vs {exact}");
            }
        }
    }

    #[test]
    fn lobatto_points_are_the_known_ones() {
        let p = gauss_lobatto_points(4);
        let inner = (3.0f64 / 7.0).sqrt();
        for (got, want) in p.iter().zip([-1.0, -inner, 0.0, inner, 1.0]) {
            assert!((got - want).abs() < 1e-15, "{got} vs {want}");
        }
    }

    #[test]
    fn lagrange_basis_is_a_partition_of_unity_and_reproduces_its_degree() {
        let basis = LagrangeBasis::gauss_lobatto(4, 7);
        for q in 0..basis.points.len() {
            let sum: f64 = basis.values[q].iter().sum();
            let dsum: f64 = basis.derivatives[q].iter().sum();
            assert!((sum - 1.0).abs() < 1e-14 && dsum.abs() < 1e-12);
            let x = basis.points[q];
            let cubic: f64 = basis.nodes.iter().zip(&basis.values[q]).map(|(n, v)| n.powi(3) * v).sum();
            let dcubic: f64 = basis.nodes.iter().zip(&basis.derivatives[q]).map(|(n, d)| n.powi(3) * d).sum();
            assert!((cubic - x.powi(3)).abs() < 1e-14 && (dcubic - 3.0 * x * x).abs() < 1e-12);
        }
    }
}
