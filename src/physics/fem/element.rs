//! The Q2 / P1-discontinuous element of the axisymmetric incompressible hyperelastic cylinder:
//! pointwise kinematics, the Lagrangian density and its first and second derivatives, and the
//! element residual and tangent (bulk and the lateral-surface edge).
//!
//! # Variables at a quadrature point
//!
//! With current position `(r, z)` of the material point `(R, Z)`, the axisymmetric deformation
//! gradient is `F = [[a, b, 0], [c, d, 0], [0, 0, h]]` with
//!
//! ```text
//! a = dr/dR,  b = dr/dZ,  c = dz/dR,  d = dz/dZ,  h = r/R       (the hoop stretch)
//! ```
//!
//! so `I1 = tr(F F^T) = a^2 + b^2 + c^2 + d^2 + h^2` and `J = det F = (a d - b c) h`. The five
//! numbers `v = (a, b, c, d, h)` are *linear* in the nodal positions (`v = G U` with a constant
//! `5 x 18` matrix `G` per quadrature point), so all the nonlinearity sits in the density
//!
//! ```text
//! f(v, p) = I1 - 3 - 2 p (J - 1)           [pi mu a^2 per unit reference area R dR dZ]
//! ```
//!
//! (the neo-Hookean `mu/2 (I1 - 3) - p (J - 1)` times `2 pi R`, divided by `pi mu`; `p` is in
//! `mu`). Its derivatives are closed-form: `f_v = 2 v - 2 p J_v`, `f_vv = 2 I - 2 p J_vv`,
//! `f_p = -2 (J - 1)`, `f_vp = -2 J_v`, and the element residual and tangent are
//! `G^T f_v`, `G^T f_vv G`, `G^T f_vp q^T` and `f_p q` weighted by `w R` at each Gauss point.
//!
//! # Any law `W(I1, I2)`
//!
//! For a [`Material`] other than neo-Hookean the density is `f = 2 W(I1, I2) - 2 p (J - 1)`,
//! with `I2 = (a d - b c)^2 + h^2 (a^2 + b^2 + c^2 + d^2)` (`det C2 + h^2 tr C2`, which is
//! `tr C^-1` at `J = 1`), one [`Hyperelastic::invariants`] call per Gauss point, and
//!
//! ```text
//! f_v  = 2 (W_1 I1_v + W_2 I2_v) - 2 p J_v
//! f_vv = 2 (W_11 I1_v I1_v^T + W_12 (I1_v I2_v^T + I2_v I1_v^T) + W_22 I2_v I2_v^T
//!           + 2 W_1 Id + W_2 I2_vv) - 2 p J_vv
//! I2_v  = 2 det det_v + 2 h^2 (a, b, c, d, 0) + (0, 0, 0, 0, 2 h s),  s = a^2 + b^2 + c^2 + d^2
//! I2_vv = 2 det_v det_v^T + 2 det det_vv + 2 h^2 Id_4 + 4 h (v_k e_h^T + e_h v_k^T) + 2 s e_h e_h^T
//! ```
//!
//! Neo-Hookean keeps its own path (`W_1 = 1/2`, the rest zero: the same numbers, without the
//! `I2` algebra). A Gauss point where the law's `W` or a derivative is not finite (Gent at or
//! beyond locking, `I1 - 3 >= Jm`) is reported as [`Inverted`], so the line search backs off.
//!
//! # The surface edge
//!
//! On `R = 1` the meridian is `(r(Z), z(Z))` with `r, z` quadratic per element; the surface energy
//! per unit `Z`, in the same units, is `g = 2 Gamma r S` with `S = sqrt(r'^2 + z'^2)` (the current
//! arc length per unit `Z`). Its variables `s = (r, r', z')` are again linear in the nodal values.

use super::super::material::{Hyperelastic, Material};
use super::super::quadrature::{gauss_legendre, lagrange_values};

/// Displacement nodes per element (biquadratic, 3 x 3).
pub const NODES: usize = 9;
/// Local unknowns: `(r, z)` at the 9 nodes, then the 3 pressure coefficients.
pub const LOCAL: usize = 2 * NODES + 3;

/// The reference element `[-1, 1]^2`, tabulated at the 3 x 3 Gauss points, and the edge rule.
#[derive(Debug, Clone)]
pub struct Reference {
    /// Gauss points `(xi, eta)` and weights of the bulk rule.
    pub points: Vec<(f64, f64)>,
    pub weights: Vec<f64>,
    /// `shape[q][n]`, `d_xi[q][n]`, `d_eta[q][n]` for the 9 nodes, node `n = 3 b + a`
    /// (`a` along `R`, `b` along `Z`).
    pub shape: Vec<[f64; NODES]>,
    pub d_xi: Vec<[f64; NODES]>,
    pub d_eta: Vec<[f64; NODES]>,
    /// Edge rule on `[-1, 1]` (4 Gauss points: the surface density is not polynomial) with the
    /// 1-D quadratic Lagrange values and derivatives of the 3 edge nodes.
    pub edge_points: Vec<f64>,
    pub edge_weights: Vec<f64>,
    pub edge_shape: Vec<[f64; 3]>,
    pub edge_derivative: Vec<[f64; 3]>,
}

impl Reference {
    pub fn new() -> Self {
        let nodes = [-1.0, 0.0, 1.0];
        let (x, w) = gauss_legendre(3);
        let mut points = Vec::new();
        let mut weights = Vec::new();
        let mut shape = Vec::new();
        let mut d_xi = Vec::new();
        let mut d_eta = Vec::new();
        for (j, &eta) in x.iter().enumerate() {
            for (i, &xi) in x.iter().enumerate() {
                let (lx, dlx) = lagrange_values(&nodes, xi);
                let (ly, dly) = lagrange_values(&nodes, eta);
                let mut s = [0.0; NODES];
                let mut sx = [0.0; NODES];
                let mut sy = [0.0; NODES];
                for b in 0..3 {
                    for a in 0..3 {
                        s[3 * b + a] = lx[a] * ly[b];
                        sx[3 * b + a] = dlx[a] * ly[b];
                        sy[3 * b + a] = lx[a] * dly[b];
                    }
                }
                points.push((xi, eta));
                weights.push(w[i] * w[j]);
                shape.push(s);
                d_xi.push(sx);
                d_eta.push(sy);
            }
        }
        let (edge_points, edge_weights) = gauss_legendre(4);
        let mut edge_shape = Vec::new();
        let mut edge_derivative = Vec::new();
        for &t in &edge_points {
            let (l, dl) = lagrange_values(&nodes, t);
            edge_shape.push([l[0], l[1], l[2]]);
            edge_derivative.push([dl[0], dl[1], dl[2]]);
        }
        Self { points, weights, shape, d_xi, d_eta, edge_points, edge_weights, edge_shape, edge_derivative }
    }
}

impl Default for Reference {
    fn default() -> Self {
        Self::new()
    }
}

/// A rectangle `[r0, r0 + hr] x [z0, z0 + hz]` of the reference configuration.
#[derive(Debug, Clone, Copy)]
pub struct Geometry {
    pub r0: f64,
    pub hr: f64,
    pub z0: f64,
    pub hz: f64,
    /// Whether the element's `R = r0 + hr` side is the lateral surface `R = 1`.
    pub on_surface: bool,
    /// Coefficient `kappa` of the volume stabilisation `kappa (J - 1)^2` added to the density
    /// (in `mu`; 0 on most elements): it vanishes with `J = 1`, so exact and homogeneous states
    /// are unchanged, and it stiffens the modes with `J != 1` that the element's linear pressure
    /// does not see (see [`super::adapt::stabilisation`]).
    pub stabilisation: f64,
}

/// Why an element cannot be evaluated: a quadrature point with `J <= 0`, `dr/dR <= 0` or a
/// non-positive hoop stretch (or a non-finite value, or a state the law does not admit: Gent at
/// or beyond locking). Carries the reference point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inverted {
    pub r: f64,
    pub z: f64,
    pub jacobian: f64,
    pub dr_dr: f64,
    pub hoop: f64,
}

/// The result of one element evaluation.
pub struct ElementOutput {
    /// The element's share of the Lagrangian (bulk and surface), in `pi mu a^3`.
    pub lagrangian: f64,
    /// `dL/dx` for the 21 local unknowns.
    pub residual: [f64; LOCAL],
    /// The magnitude of the terms that make up each residual entry (its rounding scale).
    pub scale: [f64; LOCAL],
    /// `d2L/dx2`, row-major `LOCAL x LOCAL` (only when asked for).
    pub tangent: Option<Vec<f64>>,
    /// `max |J - 1|` over the element's quadrature points.
    pub max_j_error: f64,
    /// `int (J - 1) R dR dZ` and `int R dR dZ` (per-element volume change, over `2 pi`).
    pub volume_change: f64,
    pub volume: f64,
    /// `int q q^T R dR dZ` for the pressure basis `q = (1, xi, eta)`: the pressure mass matrix.
    pub pressure_mass: [[f64; 3]; 3],
}

/// `J` and `dJ/dv`, `d2J/dv2` for `v = (a, b, c, d, h)`.
fn jacobian(v: &[f64; 5]) -> (f64, [f64; 5], [[f64; 5]; 5]) {
    let [a, b, c, d, h] = *v;
    let det = a * d - b * c;
    let dj = [d * h, -c * h, -b * h, a * h, det];
    let mut d2 = [[0.0; 5]; 5];
    d2[0][3] = h;
    d2[3][0] = h;
    d2[1][2] = -h;
    d2[2][1] = -h;
    d2[0][4] = d;
    d2[4][0] = d;
    d2[3][4] = a;
    d2[4][3] = a;
    d2[1][4] = -c;
    d2[4][1] = -c;
    d2[2][4] = -b;
    d2[4][2] = -b;
    (det * h, dj, d2)
}

/// A general law's share of the density at one Gauss point (see the module docs): `2 W`,
/// `2 (W_1 I1_v + W_2 I2_v)`, the magnitude of its terms, and its Hessian in `v`.
struct LawTerms {
    two_w: f64,
    fv: [f64; 5],
    fv_scale: [f64; 5],
    fvv: [[f64; 5]; 5],
}

/// [`LawTerms`] of `material` at `v` with `I1 = i1`; `None` where the law's `W` or a derivative is
/// not finite (beyond Gent's locking). Not inlined: the neo-Hookean loop stays as compact as it
/// was without the general laws.
#[inline(never)]
fn general_law(material: &Material, v: &[f64; 5], i1: f64, with_tangent: bool) -> Option<LawTerms> {
    let [a, b, c, d, h] = *v;
    let det = a * d - b * c;
    let s = a * a + b * b + c * c + d * d;
    let h2 = h * h;
    let i2 = det * det + h2 * s;
    let m = material.invariants(i1, i2);
    if ![m.w, m.w1, m.w2, m.w11, m.w12, m.w22].iter().all(|x| x.is_finite()) {
        return None;
    }
    let ddet = [d, -c, -b, a, 0.0];
    let i1v = [2.0 * a, 2.0 * b, 2.0 * c, 2.0 * d, 2.0 * h];
    let i2v = [
        2.0 * det * d + 2.0 * h2 * a,
        -2.0 * det * c + 2.0 * h2 * b,
        -2.0 * det * b + 2.0 * h2 * c,
        2.0 * det * a + 2.0 * h2 * d,
        2.0 * h * s,
    ];
    let mut fv = [0.0; 5];
    let mut fv_scale = [0.0; 5];
    for k in 0..5 {
        fv[k] = 2.0 * (m.w1 * i1v[k] + m.w2 * i2v[k]);
        fv_scale[k] = 2.0 * ((m.w1 * i1v[k]).abs() + (m.w2 * i2v[k]).abs());
    }
    let mut fvv = [[0.0; 5]; 5];
    if with_tangent {
        // I2_vv: 2 det_v det_v^T + 2 det det_vv + 2 h^2 Id_4, the h row/column 4 h v_k, 2 s.
        let mut i2vv = [[0.0; 5]; 5];
        for k in 0..4 {
            for l in 0..4 {
                i2vv[k][l] = 2.0 * ddet[k] * ddet[l] + if k == l { 2.0 * h2 } else { 0.0 };
            }
            i2vv[k][4] = 4.0 * h * v[k];
            i2vv[4][k] = 4.0 * h * v[k];
        }
        i2vv[4][4] = 2.0 * s;
        // det_vv: d2(ad - bc)/da dd = 1, d2/db dc = -1.
        i2vv[0][3] += 2.0 * det;
        i2vv[3][0] += 2.0 * det;
        i2vv[1][2] -= 2.0 * det;
        i2vv[2][1] -= 2.0 * det;
        for k in 0..5 {
            for l in 0..5 {
                let second = m.w11 * i1v[k] * i1v[l]
                    + m.w12 * (i1v[k] * i2v[l] + i2v[k] * i1v[l])
                    + m.w22 * i2v[k] * i2v[l]
                    + m.w2 * i2vv[k][l]
                    + if k == l { 2.0 * m.w1 } else { 0.0 };
                fvv[k][l] = 2.0 * second;
            }
        }
    }
    Some(LawTerms { two_w: 2.0 * m.w, fv, fv_scale, fvv })
}

/// Evaluates one element at local unknowns `x` (`[r_0, z_0, ..., r_8, z_8, p_0, p_1, p_2]`).
pub fn evaluate(
    reference: &Reference,
    geometry: &Geometry,
    gamma: f64,
    material: &Material,
    x: &[f64; LOCAL],
    with_tangent: bool,
) -> Result<ElementOutput, Inverted> {
    let mut out = ElementOutput {
        lagrangian: 0.0,
        residual: [0.0; LOCAL],
        scale: [0.0; LOCAL],
        tangent: with_tangent.then(|| vec![0.0; LOCAL * LOCAL]),
        max_j_error: 0.0,
        volume_change: 0.0,
        volume: 0.0,
        pressure_mass: [[0.0; 3]; 3],
    };
    let (dxi, deta) = (2.0 / geometry.hr, 2.0 / geometry.hz);
    let area = 0.25 * geometry.hr * geometry.hz;
    for q in 0..reference.points.len() {
        let (xi, eta) = reference.points[q];
        let radius = geometry.r0 + 0.5 * geometry.hr * (xi + 1.0);
        let height = geometry.z0 + 0.5 * geometry.hz * (eta + 1.0);
        let w = reference.weights[q] * area * radius;
        // G: rows a, b, c, d, h; columns the 18 displacement unknowns (r_n at 2n, z_n at 2n+1).
        let mut g = [[0.0; 2 * NODES]; 5];
        for n in 0..NODES {
            let (dn_r, dn_z) = (reference.d_xi[q][n] * dxi, reference.d_eta[q][n] * deta);
            g[0][2 * n] = dn_r;
            g[1][2 * n] = dn_z;
            g[2][2 * n + 1] = dn_r;
            g[3][2 * n + 1] = dn_z;
            g[4][2 * n] = reference.shape[q][n] / radius;
        }
        let mut v = [0.0; 5];
        for (k, row) in g.iter().enumerate() {
            v[k] = row.iter().zip(&x[..2 * NODES]).map(|(g, x)| g * x).sum();
        }
        let pq = [1.0, xi, eta];
        let p: f64 = pq.iter().zip(&x[2 * NODES..]).map(|(q, p)| q * p).sum();
        let (j, dj, d2j) = jacobian(&v);
        if !(j > 0.0 && v[0] > 0.0 && v[4] > 0.0 && j.is_finite() && p.is_finite()) {
            return Err(Inverted { r: radius, z: height, jacobian: j, dr_dr: v[0], hoop: v[4] });
        }
        let i1: f64 = v.iter().map(|v| v * v).sum();
        // The law's part of the density: `2 W`, `2 (W_1 I1_v + W_2 I2_v)` and its scale, and
        // (with the tangent) its Hessian; `None` for neo-Hookean (`I1 - 3`, `2 v`, `2 Id`).
        let law = match material {
            Material::NeoHookean(_) => None,
            law => {
                let law = general_law(law, &v, i1, with_tangent);
                match law {
                    Some(law) => Some(law),
                    None => {
                        return Err(Inverted { r: radius, z: height, jacobian: j, dr_dr: v[0], hoop: v[4] });
                    }
                }
            }
        };
        let two_w = law.as_ref().map_or(i1 - 3.0, |l| l.two_w);
        let kappa = geometry.stabilisation;
        out.lagrangian += w * (two_w - 2.0 * p * (j - 1.0) + kappa * (j - 1.0) * (j - 1.0));
        out.max_j_error = out.max_j_error.max((j - 1.0).abs());
        out.volume_change += w * (j - 1.0);
        out.volume += w;
        for m in 0..3 {
            for l in 0..3 {
                out.pressure_mass[m][l] += w * pq[m] * pq[l];
            }
        }
        let mut fv = [0.0; 5];
        let mut fv_scale = [0.0; 5];
        match &law {
            None => {
                for k in 0..5 {
                    fv[k] = 2.0 * v[k] - 2.0 * p * dj[k] + 2.0 * kappa * (j - 1.0) * dj[k];
                    fv_scale[k] = 2.0 * v[k].abs() + 2.0 * (p * dj[k]).abs();
                }
            }
            Some(l) => {
                for k in 0..5 {
                    fv[k] = l.fv[k] - 2.0 * p * dj[k] + 2.0 * kappa * (j - 1.0) * dj[k];
                    fv_scale[k] = l.fv_scale[k] + 2.0 * (p * dj[k]).abs();
                }
            }
        }
        for i in 0..2 * NODES {
            for k in 0..5 {
                out.residual[i] += w * g[k][i] * fv[k];
                out.scale[i] += w * (g[k][i] * fv_scale[k]).abs();
            }
        }
        for (m, qm) in pq.iter().enumerate() {
            out.residual[2 * NODES + m] += -2.0 * w * (j - 1.0) * qm;
            out.scale[2 * NODES + m] += 2.0 * w * (j + 1.0) * qm.abs();
        }
        if let Some(t) = out.tangent.as_mut() {
            // G^T f_vv G by nodes: an r unknown feeds (a, b, h) = rows (0, 1, 4) of G, a z
            // unknown (c, d) = rows (2, 3), so each 2 x 2 node block is a few short dot
            // products of f_vv G's columns (no sparse 5 x 18 products).
            let mut fvv = [[0.0; 5]; 5];
            for k in 0..5 {
                for l in 0..5 {
                    fvv[k][l] = 2.0 * kappa * (dj[k] * dj[l] + (j - 1.0) * d2j[k][l]);
                }
            }
            match &law {
                None => {
                    for k in 0..5 {
                        for l in 0..5 {
                            fvv[k][l] += -2.0 * p * d2j[k][l] + if k == l { 2.0 } else { 0.0 };
                        }
                    }
                }
                Some(law) => {
                    for k in 0..5 {
                        for l in 0..5 {
                            fvv[k][l] += -2.0 * p * d2j[k][l] + law.fvv[k][l];
                        }
                    }
                }
            }
            let mut gr = [[0.0; 3]; NODES];
            let mut gz = [[0.0; 2]; NODES];
            let mut hr = [[0.0; 5]; NODES];
            let mut hz = [[0.0; 5]; NODES];
            for n in 0..NODES {
                gr[n] = [g[0][2 * n], g[1][2 * n], g[4][2 * n]];
                gz[n] = [g[2][2 * n + 1], g[3][2 * n + 1]];
                for k in 0..5 {
                    hr[n][k] = fvv[k][0] * gr[n][0] + fvv[k][1] * gr[n][1] + fvv[k][4] * gr[n][2];
                    hz[n][k] = fvv[k][2] * gz[n][0] + fvv[k][3] * gz[n][1];
                }
            }
            for m in 0..NODES {
                let (rm, zm) = (2 * m, 2 * m + 1);
                let wr = [w * gr[m][0], w * gr[m][1], w * gr[m][2]];
                let wz = [w * gz[m][0], w * gz[m][1]];
                // The upper node blocks only (`n >= m`): the rest by symmetry after the loop.
                for n in m..NODES {
                    let (rn, zn) = (2 * n, 2 * n + 1);
                    t[rm * LOCAL + rn] += wr[0] * hr[n][0] + wr[1] * hr[n][1] + wr[2] * hr[n][4];
                    t[rm * LOCAL + zn] += wr[0] * hz[n][0] + wr[1] * hz[n][1] + wr[2] * hz[n][4];
                    t[zm * LOCAL + rn] += wz[0] * hr[n][2] + wz[1] * hr[n][3];
                    t[zm * LOCAL + zn] += wz[0] * hz[n][2] + wz[1] * hz[n][3];
                }
                // Pressure coupling f_vp = -2 J_v.
                let gj_r = gr[m][0] * dj[0] + gr[m][1] * dj[1] + gr[m][2] * dj[4];
                let gj_z = gz[m][0] * dj[2] + gz[m][1] * dj[3];
                for (l, ql) in pq.iter().enumerate() {
                    for (i, gj) in [(rm, gj_r), (zm, gj_z)] {
                        let value = -2.0 * w * gj * ql;
                        t[i * LOCAL + 2 * NODES + l] += value;
                        t[(2 * NODES + l) * LOCAL + i] += value;
                    }
                }
            }
        }
    }
    if let Some(t) = out.tangent.as_mut() {
        // The lower node blocks of the (symmetric) displacement tangent.
        for i in 0..2 * NODES {
            for j in 0..2 * NODES {
                if i / 2 > j / 2 {
                    t[i * LOCAL + j] = t[j * LOCAL + i];
                }
            }
        }
    }
    if geometry.on_surface {
        surface(reference, geometry, gamma, x, &mut out);
    }
    Ok(out)
}

/// Adds the surface energy `2 Gamma int r S dZ` of the element's `R = 1` edge.
fn surface(
    reference: &Reference,
    geometry: &Geometry,
    gamma: f64,
    x: &[f64; LOCAL],
    out: &mut ElementOutput,
) {
    let deta = 2.0 / geometry.hz;
    // Edge nodes: a = 2, b = 0, 1, 2 -> local node 3 b + 2.
    let node = |b: usize| 3 * b + 2;
    for q in 0..reference.edge_points.len() {
        let w = reference.edge_weights[q] * 0.5 * geometry.hz * 2.0 * gamma;
        let (l, dl) = (&reference.edge_shape[q], &reference.edge_derivative[q]);
        let mut r = 0.0;
        let mut rp = 0.0;
        let mut zp = 0.0;
        for b in 0..3 {
            r += l[b] * x[2 * node(b)];
            rp += dl[b] * deta * x[2 * node(b)];
            zp += dl[b] * deta * x[2 * node(b) + 1];
        }
        let s = rp.hypot(zp);
        out.lagrangian += w * r * s;
        // Variables s = (r, r', z') and their dependence on the 6 edge unknowns.
        let ds = [rp / s, zp / s];
        for b in 0..3 {
            let (ir, iz) = (2 * node(b), 2 * node(b) + 1);
            let (lb, dlb) = (l[b], dl[b] * deta);
            out.residual[ir] += w * (s * lb + r * ds[0] * dlb);
            out.residual[iz] += w * r * ds[1] * dlb;
            out.scale[ir] += w * (s * lb.abs() + (r * ds[0] * dlb).abs());
            out.scale[iz] += w * (r * ds[1] * dlb).abs();
        }
        if let Some(t) = out.tangent.as_mut() {
            // Second derivatives of r S in (r, r', z').
            let s3 = s * s * s;
            let h = [
                [0.0, rp / s, zp / s],
                [rp / s, r * zp * zp / s3, -r * rp * zp / s3],
                [zp / s, -r * rp * zp / s3, r * rp * rp / s3],
            ];
            // dvariables/dunknown for each edge unknown: r_b -> (l_b, dl_b, 0), z_b -> (0, 0, dl_b).
            let mut cols = Vec::with_capacity(6);
            for b in 0..3 {
                let (lb, dlb) = (l[b], dl[b] * deta);
                cols.push((2 * node(b), [lb, dlb, 0.0]));
                cols.push((2 * node(b) + 1, [0.0, 0.0, dlb]));
            }
            for (i, gi) in &cols {
                for (j, gj) in &cols {
                    let mut value = 0.0;
                    for k in 0..3 {
                        for m in 0..3 {
                            value += gi[k] * h[k][m] * gj[m];
                        }
                    }
                    t[i * LOCAL + j] += w * value;
                }
            }
        }
    }
}
