//! The energy density of the paper's 1-D effective theory: a stretch field `lambda(z)` that varies
//! slowly along the cylinder.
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
//! ([`GradientCoefficient::denominator`](super::theory::GradientCoefficient::denominator)).
//! Both the finite-element wall model ([`super::wall1d`]) and the exact infinite-cylinder wall
//! ([`super::continuum_wall`]) are built on it.
//!
//! # Other laws
//!
//! The ansatz's deformation gradient has the shear `beta = F_rz = -R lambda' / (2 lambda^(3/2))`
//! besides the uniaxial diagonal, and `det F = 1`; so `I1 = I1_uni(lambda) + beta^2` and
//! `I2 = tr C^-1 = I2_uni(lambda) + beta^2 / lambda`. To the slowly-varying order (`lambda'^2`)
//! the bulk energy per reference length is `int_0^1 W 2R dR = W_uni + M(lambda) lambda'^2 /
//! (8 lambda^3)` with `M = W_1 + W_2 / lambda` at the uniaxial invariants
//! ([`Hyperelastic::gradient_modulus`]); with the coefficient convention `c` (8 derived, 16 as the
//! paper prints) the bulk density of [`density_for`] is
//!
//! ```text
//! W_uni(lambda) + 3/2 + M(lambda) lambda'^2 / (c lambda^3)
//! ```
//!
//! which is neo-Hookean's `(2/lambda + lambda^2 + lambda'^2/(c lambda^3))/2` for `M = 1/2`. For
//! the laws linear in the invariants (neo-Hookean, Mooney-Rivlin) this is the ansatz's energy
//! exactly; for Gent it is the leading gradient order (the ansatz's own energy is not quadratic in
//! `lambda'`, and locks where `I1_uni - 3 + lambda'^2/(4 lambda^3) = Jm` at the surface). For an
//! I2-dependent law the coefficient is not a constant times the neo-Hookean one: `M` carries the
//! extra `1 / lambda` of the I2 term.

use super::law_theory::homogeneous;
use super::material::{Hyperelastic, Material};

/// Energy density `f(lambda, s = lambda')` and its first and second derivatives.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Density {
    pub(crate) f: f64,
    pub(crate) f_l: f64,
    pub(crate) f_s: f64,
    pub(crate) f_ll: f64,
    pub(crate) f_ls: f64,
    pub(crate) f_ss: f64,
}

/// The surface term `2 Gamma sqrt(p)`, `p = lambda + s^2 / (4 lambda^4)`, and its derivatives.
fn surface(gamma: f64, l: f64, s: f64) -> Density {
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
    let g1 = gamma / root; // d(2 Gamma sqrt p)/dp
    let g2 = -0.5 * gamma / (p * root); // d2/dp2
    Density {
        f: 2.0 * gamma * root,
        f_l: g1 * p_l,
        f_s: g1 * p_s,
        f_ll: g1 * p_ll + g2 * p_l * p_l,
        f_ls: g1 * p_ls + g2 * p_l * p_s,
        f_ss: g1 * p_ss + g2 * p_s * p_s,
    }
}

pub(crate) fn density(gamma: f64, c: f64, l: f64, s: f64) -> Density {
    let g = surface(gamma, l, s);
    // Bulk: 1/lambda + lambda^2/2 + s^2 / (2 c lambda^3).
    let (l2, s2) = (l * l, s * s);
    let (l3, l4) = (l2 * l, l2 * l2);
    Density {
        f: g.f + 1.0 / l + 0.5 * l2 + s2 / (2.0 * c * l3),
        f_l: g.f_l - 1.0 / l2 + l - 1.5 * s2 / (c * l4),
        f_s: g.f_s + s / (c * l3),
        f_ll: g.f_ll + 2.0 / l3 + 1.0 + 6.0 * s2 / (c * l4 * l),
        f_ls: g.f_ls - 3.0 * s / (c * l4),
        f_ss: g.f_ss + 1.0 / (c * l3),
    }
}

/// [`density`] for any law (see the module documentation); neo-Hookean is [`density`] exactly.
pub(crate) fn density_for(material: &Material, gamma: f64, c: f64, l: f64, s: f64) -> Density {
    if material.is_neo_hookean() {
        return density(gamma, c, l, s);
    }
    let g = surface(gamma, l, s);
    let (l2, s2) = (l * l, s * s);
    let l4 = l2 * l2;
    // Bulk: W_uni + 3/2 + k(lambda) s^2 with k = M / (c lambda^3).
    let h = homogeneous(material, 0.0, l);
    let [m, m1, m2] = material.gradient_modulus(l);
    let l3 = l2 * l;
    let k = m / (c * l3);
    let k1 = m1 / (c * l3) - 3.0 * m / (c * l4);
    let k2 = m2 / (c * l3) - 6.0 * m1 / (c * l4) + 12.0 * m / (c * l4 * l);
    Density {
        f: g.f + h[0] + k * s2,
        f_l: g.f_l + h[1] + k1 * s2,
        f_s: g.f_s + 2.0 * k * s,
        f_ll: g.f_ll + h[2] + k2 * s2,
        f_ls: g.f_ls + 2.0 * k1 * s,
        f_ss: g.f_ss + 2.0 * k,
    }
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
        // Every law: the same checks, and the homogeneous limit is the law's theory.
        for material in [
            Material::mooney_rivlin(0.4).unwrap(),
            Material::gent(3.0).unwrap(),
            Material::gent(50.0).unwrap(),
        ] {
            for (gamma, c) in [(6.0, 8.0), (10.0, 16.0)] {
                for (l, s) in [(0.7, 0.3), (1.3, -0.7), (1.8, 0.4)] {
                    let fl = |l: f64, s: f64| density_for(&material, gamma, c, l, s);
                    let d = fl(l, s);
                    let h = 1e-6;
                    let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * (1.0 + a.abs().max(b.abs()));
                    let num_l = (fl(l + h * l, s).f - fl(l - h * l, s).f) / (2.0 * h * l);
                    let num_s = (fl(l, s + h).f - fl(l, s - h).f) / (2.0 * h);
                    let num_ll = (fl(l + h * l, s).f_l - fl(l - h * l, s).f_l) / (2.0 * h * l);
                    let num_ls = (fl(l, s + h).f_l - fl(l, s - h).f_l) / (2.0 * h);
                    let num_ss = (fl(l, s + h).f_s - fl(l, s - h).f_s) / (2.0 * h);
                    assert!(close(d.f_l, num_l), "{material} f_l {l} {s}: {} vs {num_l}", d.f_l);
                    assert!(close(d.f_s, num_s), "{material} f_s {l} {s}");
                    assert!(close(d.f_ll, num_ll), "{material} f_ll {l} {s}: {} vs {num_ll}", d.f_ll);
                    assert!(close(d.f_ls, num_ls), "{material} f_ls {l} {s}");
                    assert!(close(d.f_ss, num_ss), "{material} f_ss {l} {s}");
                }
                let th = crate::physics::theory::Theory::with_material(gamma, material).unwrap();
                let d = density_for(&material, gamma, c, 1.7, 0.0);
                assert!((d.f - th.energy(1.7)).abs() < 1e-14 && (d.f_l - th.tension(1.7)).abs() < 1e-14);
            }
        }
        // Mooney-Rivlin at f = 0 is neo-Hookean.
        let mr = density_for(&Material::mooney_rivlin(0.0).unwrap(), 7.0, 8.0, 1.3, 0.4);
        let nh = density(7.0, 8.0, 1.3, 0.4);
        for (a, b) in
            [(mr.f, nh.f), (mr.f_l, nh.f_l), (mr.f_s, nh.f_s), (mr.f_ll, nh.f_ll), (mr.f_ss, nh.f_ss)]
        {
            assert!((a - b).abs() <= 1e-14 * (1.0 + b.abs()), "{a} vs {b}");
        }
        // Homogeneous limit: the density is the theory's energy.
        let d = density(7.0, 8.0, 1.7, 0.0);
        assert!((d.f - crate::physics::theory::energy(7.0, 1.7)).abs() < 1e-14);
        assert!((d.f_l - crate::physics::theory::tension(7.0, 1.7)).abs() < 1e-14);
    }
}
