//! Shared by the FEM test binaries (tests/fem.rs, tests/fem_material.rs).

use stretch_rig::physics::fem::Cylinder;

/// `|value / reference - 1|`.
pub fn rel(value: f64, reference: f64) -> f64 {
    ((value - reference) / reference).abs()
}

/// A smooth distortion that respects no symmetry of the homogeneous state (the constrained
/// boundary values are left alone by `perturb`).
pub fn distortion(size: f64, half_length: f64) -> impl Fn(f64, f64) -> (f64, f64) {
    move |r: f64, z: f64| {
        let t = std::f64::consts::PI * z / half_length;
        (size * r * (1.0 + 0.5 * t.cos() + 0.3 * (3.0 * t).sin()), size * (1.0 + r * r) * (2.0 * t).sin())
    }
}

/// The analytic tangent of `cylinder`'s free unknowns against central differences of its residual
/// (step `1e-6`): the largest difference, the largest asymmetry `|K - K^T|` and the largest entry,
/// all in `pi mu a`. The state is left as it was.
pub fn tangent_errors(cylinder: &mut Cylinder) -> (f64, f64, f64) {
    let x = cylinder.free_values();
    let tangent = cylinder.tangent_dense().unwrap();
    let n = x.len();
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    let mut asymmetry: f64 = 0.0;
    let scale = tangent.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    for j in 0..n {
        let mut plus = x.clone();
        plus[j] += h;
        cylinder.set_free_values(&plus);
        let rp = cylinder.residual().unwrap();
        let mut minus = x.clone();
        minus[j] -= h;
        cylinder.set_free_values(&minus);
        let rm = cylinder.residual().unwrap();
        for i in 0..n {
            let fd = (rp[i] - rm[i]) / (2.0 * h);
            worst = worst.max((tangent[i][j] - fd).abs());
            asymmetry = asymmetry.max((tangent[i][j] - tangent[j][i]).abs());
        }
    }
    cylinder.set_free_values(&x);
    (worst, asymmetry, scale)
}
