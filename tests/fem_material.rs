//! The axisymmetric FEM cylinder of any hyperelastic law (issue 18, `src/physics/fem` with
//! `FemConfig::with_material`): the exact tangent per law, the patch test per law against the
//! law's theory, the neo-Hookean limits of Gent and Mooney-Rivlin, and bad input. Errors are
//! printed with their units (`cargo test --release --features rerun --test fem_material --
//! --nocapture`).

mod fem_support;

use fem_support::{distortion, rel};

use stretch_rig::physics::continuum_wall::ContinuumWall;
use stretch_rig::physics::fem::element::{self, Geometry, LOCAL, Reference};
use stretch_rig::physics::fem::{
    Cylinder, FemConfig, FemError, homogeneous_pressure, homogeneous_pressure_for,
};
use stretch_rig::physics::material::{Hyperelastic, Material};
use stretch_rig::physics::theory::{GradientCoefficient, Theory};

/// The laws every test runs: neo-Hookean as the reference, a Mooney-Rivlin with a large I2 share,
/// a mildly and a strongly locking Gent.
fn laws() -> Vec<Material> {
    vec![
        Material::NEO_HOOKEAN,
        Material::mooney_rivlin(0.3).unwrap(),
        Material::gent(20.0).unwrap(),
        Material::gent(5.0).unwrap(),
    ]
}

/// The cylinder of `law` at stretch 1.7, distorted in positions and pressures.
fn distorted(law: Material) -> Cylinder {
    let config = FemConfig { axial_grading: 1.2, ..FemConfig::new(10.0, 5.0, 2, 3) }.with_material(law);
    let mut cylinder = Cylinder::new(config).unwrap();
    cylinder.step_to(1.7).unwrap();
    cylinder.perturb(distortion(0.05, 2.5));
    let mut x = cylinder.free_values();
    for (i, v) in x.iter_mut().enumerate() {
        *v += 0.01 * ((i as f64) * 0.7).sin();
    }
    cylinder.set_free_values(&x);
    cylinder
}

#[test]
fn tangent_matches_central_differences_of_the_residual_per_law() {
    println!("law                      max|K - K_fd|  max|K - K^T|  max|K|    [pi mu a]");
    for law in laws() {
        let mut cylinder = distorted(law);
        let (worst, asymmetry, scale) = fem_support::tangent_errors(&mut cylinder);
        println!("{:<24} {worst:<14.2e} {asymmetry:<13.2e} {scale:.2e}", law.to_string());
        assert!(worst < 1e-7 * scale, "{law}: tangent vs central differences: {worst:e} (scale {scale:e})");
        assert!(asymmetry < 1e-12 * scale, "{law}: tangent not symmetric: {asymmetry:e}");
    }
}

/// `e'(lambda)` of `law` from its theory (or from `W_uni'` where the law has no critical point
/// and so no theory).
fn law_tension(law: Material, gamma: f64, stretch: f64) -> f64 {
    match Theory::with_material(gamma, law) {
        Ok(theory) => theory.tension(stretch),
        Err(_) => law.uniaxial(stretch)[1] + gamma / stretch.sqrt(),
    }
}

#[test]
fn homogeneous_states_reproduce_the_law_tension_per_law() {
    println!(
        "law                      Gamma lambda  |dT|/T     residual   defect     Newton after distortion"
    );
    let mut worst_tension: f64 = 0.0;
    for law in laws() {
        let range = law.uniaxial_range();
        for gamma in [3.0, 10.0] {
            let config =
                FemConfig { axial_grading: 1.1, ..FemConfig::new(gamma, 8.0, 2, 5) }.with_material(law);
            let cylinder = Cylinder::new(config).unwrap();
            // At rest (stretch 1) the state is already the homogeneous equilibrium.
            assert!(cylinder.homogeneity_defect() == 0.0);
            let at_rest = cylinder.residual().unwrap().iter().fold(0.0f64, |m, r| m.max(r.abs()));
            assert!(at_rest < 1e-12 * (1.0 + gamma), "{law}: residual at rest {at_rest:e}");
            for stretch in [0.4, 0.8, 1.5, 2.5, 4.0].into_iter().filter(|&s| range.contains(s)) {
                // From rest the affine predictor lands on the homogeneous state (a secant through
                // two of them would not: Newton would then stop at its tolerance): its residual
                // must already be zero to rounding, with the law's pressure.
                let mut cylinder = Cylinder::new(config).unwrap();
                cylinder
                    .step_to(stretch)
                    .unwrap_or_else(|e| panic!("{law} Gamma {gamma} lambda {stretch}: {e}"));
                assert_eq!(cylinder.stretch(), stretch);
                let residual = cylinder.residual().unwrap().iter().fold(0.0f64, |m, r| m.max(r.abs()));
                let defect = cylinder.homogeneity_defect();
                let tension = cylinder.tension().unwrap();
                let expected = law_tension(law, gamma, stretch);
                let dt = rel(tension, expected);
                // A distorted start must come back to the same homogeneous state (in the convex
                // region; in the concave one the homogeneous state is a saddle Newton still finds).
                let mut relaxed = cylinder.clone();
                relaxed.perturb(distortion(0.02 / stretch.sqrt(), 4.0));
                let newton = relaxed.relax().map(|s| s.newton.iterations);
                let back = relaxed.tension().map(|t| rel(t, expected)).unwrap_or(f64::NAN);
                println!(
                    "{:<24} {gamma:<5} {stretch:<7} {dt:<10.2e} {residual:<10.2e} {defect:<10.2e} {newton:?} (|dT|/T {back:.1e})",
                    law.to_string()
                );
                assert!(
                    dt < 1e-12,
                    "{law} Gamma {gamma} lambda {stretch}: T {tension} vs e' {expected} [pi mu a^2]"
                );
                assert!(residual < 1e-12 * (1.0 + gamma), "{law}: residual {residual:e} [pi mu a^2]");
                assert!(defect < 1e-13, "{law}: homogeneity defect {defect:e}");
                assert!(
                    newton.is_ok() && back < 1e-9,
                    "{law} Gamma {gamma} lambda {stretch}: relaxed {newton:?}, |dT|/T {back:e}"
                );
                worst_tension = worst_tension.max(dt);
            }
        }
    }
    println!("worst |dT|/T over all laws and stretches: {worst_tension:.2e}");
}

#[test]
fn homogeneous_pressure_is_the_radial_balance_of_each_law() {
    // Independent of the element: p from the Cauchy stress of the law at the uniaxial state, and
    // the closed forms of Mooney-Rivlin (W_1 = (1 - f)/2, W_2 = f/2) and Gent (W_1 = Jm/(2 u)).
    let gamma = 7.0;
    for l in [0.3f64, 0.9, 1.0, 2.2, 3.7] {
        let sq = l.sqrt();
        let f = 0.3;
        let mr = homogeneous_pressure_for(&Material::mooney_rivlin(f).unwrap(), gamma, l);
        let mr_closed = (1.0 - f) / l + f * (l + 1.0 / (l * l)) + gamma * sq;
        assert!(rel(mr, mr_closed) < 1e-15, "MR lambda {l}: p {mr} vs {mr_closed} [mu]");
        let jm = 20.0;
        let gent = homogeneous_pressure_for(&Material::gent(jm).unwrap(), gamma, l);
        let u = jm - (l * l + 2.0 / l - 3.0);
        let gent_closed = jm / (u * l) + gamma * sq;
        assert!(rel(gent, gent_closed) < 1e-14, "Gent lambda {l}: p {gent} vs {gent_closed} [mu]");
        let nh = homogeneous_pressure_for(&Material::NEO_HOOKEAN, gamma, l);
        assert_eq!(nh, homogeneous_pressure(gamma, l));
    }
    // Beyond locking there is no homogeneous state: NaN, never a finite pressure.
    assert!(homogeneous_pressure_for(&Material::gent(20.0).unwrap(), gamma, 6.0).is_nan());
}

#[test]
fn neo_hookean_limits_of_gent_and_mooney_rivlin_equal_the_neo_hookean_fem() {
    let limits = [Material::gent(1e12).unwrap(), Material::mooney_rivlin(1e-12).unwrap()];
    // 1. Residual and tangent on the same distorted state.
    let reference = distorted(Material::NEO_HOOKEAN);
    let (r0, k0) = (reference.residual().unwrap(), reference.tangent_dense().unwrap());
    let r_scale = r0.iter().fold(0.0f64, |m, r| m.max(r.abs()));
    let k_scale = k0.iter().flatten().fold(0.0f64, |m, r| m.max(r.abs()));
    for law in limits {
        let c = distorted(law);
        let (r, k) = (c.residual().unwrap(), c.tangent_dense().unwrap());
        let dr = r.iter().zip(&r0).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        let dk = k.iter().flatten().zip(k0.iter().flatten()).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        println!(
            "{law}: distorted state: max |dR| {dr:.2e} (of {r_scale:.2e}) pi mu a^2, max |dK| {dk:.2e} (of {k_scale:.2e}) pi mu a"
        );
        assert!(dr <= 1e-9 * r_scale && dk <= 1e-9 * k_scale);
    }
    // 2. A phase-separated solve at Gamma 10 mid-plateau (L = 40 a, 2 x 40), from the same start.
    let co = Theory::new(10.0).unwrap().coexistence().unwrap();
    let mid = 0.5 * (co.lambda1 + co.lambda2);
    let bead = (co.lambda2 - mid) / (co.lambda2 - co.lambda1) * 20.0;
    let profile = |z: f64| co.lambda1 + (co.lambda2 - co.lambda1) * 0.5 * (1.0 + ((z - bead) / 1.0).tanh());
    let solve = |law: Material| {
        let mut c = Cylinder::new(FemConfig::new(10.0, 40.0, 2, 40).with_material(law)).unwrap();
        let step = c.solve_from_ansatz(mid, profile).unwrap_or_else(|e| panic!("{law}: {e}"));
        (step.tension, step.radius_max - step.radius_min, step.energy_per_length)
    };
    let (t0, a0, e0) = solve(Material::NEO_HOOKEAN);
    assert!(a0 > 0.5 * co.amplitude, "the neo-Hookean state must be separated: A {a0} a");
    for law in limits {
        let (t, a, e) = solve(law);
        println!(
            "{law}: separated, Gamma 10, L 40 a: T {t:.12} vs {t0:.12} pi mu a^2 ({:.1e}), A {a:.12} vs {a0:.12} a ({:.1e}), e ({:.1e})",
            rel(t, t0),
            rel(a, a0),
            rel(e, e0)
        );
        assert!(rel(t, t0) < 1e-9 && rel(a, a0) < 1e-9 && rel(e, e0) < 1e-9, "{law}");
    }
}

#[test]
fn bad_input_is_a_clear_error_and_keeps_the_state() {
    for jm in [0.0, -1.0, f64::NAN] {
        let e = Material::gent(jm).unwrap_err().to_string();
        println!("Gent Jm {jm}: {e}");
        assert!(e.contains("Jm") && e.contains("> 0"), "{e}");
    }
    for f in [-0.1, 1.0, 1.5] {
        let e = Material::mooney_rivlin(f).unwrap_err().to_string();
        println!("Mooney-Rivlin f {f}: {e}");
        assert!(e.contains("[0, 1)"), "{e}");
    }
    let gent = Material::gent(20.0).unwrap();
    let range = gent.uniaxial_range();
    let mut cylinder = Cylinder::new(FemConfig::new(10.0, 8.0, 2, 4).with_material(gent)).unwrap();
    cylinder.step_to(2.0).unwrap();
    let kept = cylinder.free_values();
    for beyond in [range.upper * 1.01, range.upper, 0.5 * range.lower, 10.0] {
        for attempt in [
            cylinder.clone().step_to(beyond).map(|_| ()),
            cylinder.clone().solve_from_ansatz(beyond, |_| 1.0).map(|_| ()),
        ] {
            let e = attempt.unwrap_err();
            let text = e.to_string();
            println!("lambda {beyond}: {text}");
            assert!(matches!(e, FemError::Invalid(_)), "{e:?}");
            assert!(
                text.contains("locking")
                    && text.contains(&format!("{}", stretch_rig::numfmt::Short(range.upper))),
                "{text}"
            );
        }
        assert!(cylinder.step_to(beyond).is_err());
        assert_eq!(cylinder.stretch(), 2.0);
        assert_eq!(cylinder.free_values(), kept, "the state must be kept");
    }
    // The same through the rig fidelity: refused with the state kept.
    use stretch_rig::physics::fem::rig::FemModel;
    use stretch_rig::physics::model::RigModel;
    let mut model =
        FemModel::new(FemConfig::new(3.0, 8.0, 2, 4).with_material(gent)).unwrap().with_estimates(false);
    model.step(2.0).unwrap();
    let e = model.step(6.0).unwrap_err().to_string();
    println!("rig: {e}");
    assert!(e.contains("locking"), "{e}");
    assert_eq!(model.stretch(), 2.0);
}

#[test]
fn locking_inside_an_element_is_reported_like_an_inverted_element() {
    // A Gauss point with I1 - 3 >= Jm: the element refuses it (the line search backs off),
    // never a NaN residual.
    let reference = Reference::new();
    let geometry = Geometry { r0: 0.5, hr: 0.5, z0: 0.0, hz: 1.0, on_surface: true, stabilisation: 0.0 };
    let gent = Material::gent(2.0).unwrap();
    let mut x = [0.0; LOCAL];
    let at = |x: &mut [f64; LOCAL], lambda: f64| {
        for b in 0..3 {
            for a in 0..3 {
                let n = 3 * b + a;
                let (r, z) = (0.5 + 0.25 * a as f64, 0.5 * b as f64);
                x[2 * n] = r / lambda.sqrt();
                x[2 * n + 1] = lambda * z;
            }
        }
        x[2 * 9] = homogeneous_pressure_for(&gent, 1.0, lambda);
    };
    at(&mut x, 1.9);
    let inside = element::evaluate(&reference, &geometry, 1.0, &gent, &x, true).unwrap();
    assert!(inside.residual.iter().all(|r| r.is_finite()) && inside.lagrangian.is_finite());
    at(&mut x, 2.1);
    assert!(element::evaluate(&reference, &geometry, 1.0, &gent, &x, true).is_err());
    x[2 * 9] = homogeneous_pressure(1.0, 2.1);
    let nh = element::evaluate(&reference, &geometry, 1.0, &Material::NEO_HOOKEAN, &x, true);
    assert!(nh.is_ok(), "{:?}", nh.err());
}

/// Cost of one element evaluation per law, the minimum over 9 trials of 20000 evaluations (the
/// machine is shared), and the neo-Hookean residual and tangent of a distorted state written to
/// (or, when present, compared bit for bit with) `$FEM_BITS` (`-- --ignored --nocapture`).
#[test]
#[ignore]
fn element_cost_per_law() {
    let reference = Reference::new();
    let geometry = Geometry { r0: 0.5, hr: 0.5, z0: 0.0, hz: 1.0, on_surface: true, stabilisation: 0.0 };
    let mut x = [0.0; LOCAL];
    for b in 0..3 {
        for a in 0..3 {
            let n = 3 * b + a;
            let (r, z) = (0.5 + 0.25 * a as f64, 0.5 * b as f64);
            x[2 * n] = r / 1.5f64.sqrt() * (1.0 + 0.01 * (n as f64).sin());
            x[2 * n + 1] = 1.5 * z + 0.01 * (n as f64).cos();
        }
    }
    x[18] = 2.0;
    for law in laws() {
        for with_tangent in [false, true] {
            let runs = 20_000;
            let mut best = f64::INFINITY;
            let mut sum = 0.0;
            for _ in 0..9 {
                let t0 = std::time::Instant::now();
                for _ in 0..runs {
                    let out = element::evaluate(
                        &reference,
                        &geometry,
                        10.0,
                        &law,
                        std::hint::black_box(&x),
                        with_tangent,
                    )
                    .unwrap();
                    sum += out.lagrangian;
                }
                best = best.min(t0.elapsed().as_secs_f64() * 1e6 / runs as f64);
            }
            println!("{law}: tangent {with_tangent}: {best:.3} us per element ({sum:.3})");
        }
    }
    if let Ok(path) = std::env::var("FEM_BITS") {
        let c = distorted(Material::NEO_HOOKEAN);
        let bits: Vec<String> = c
            .residual()
            .unwrap()
            .iter()
            .chain(c.tangent_dense().unwrap().iter().flatten())
            .map(|v| format!("{:016x}", v.to_bits()))
            .collect();
        match std::fs::read_to_string(&path) {
            Ok(before) => {
                let before: Vec<&str> = before.lines().collect();
                let differing = before.iter().zip(&bits).filter(|(a, b)| **a != b.as_str()).count();
                println!(
                    "neo-Hookean residual and tangent vs {path}: {differing} of {} values differ",
                    bits.len()
                );
                assert_eq!(before.len(), bits.len());
                assert_eq!(differing, 0);
            }
            Err(_) => std::fs::write(&path, bits.join("\n")).unwrap(),
        }
    }
}

/// The plateau of a long cylinder of each law (L = 100 a, Gamma 10: Gent Jm = 20 and
/// Mooney-Rivlin with a 0.3 I2 fraction, mid-plateau from the law's continuum wall) against the law's theory
/// (about 0.3 s a law).
#[test]
fn plateau_on_a_long_cylinder_matches_the_law_theory_per_law() {
    let gamma = 10.0;
    let nh = Theory::new(gamma).unwrap().coexistence().unwrap();
    // Mooney-Rivlin's string is stretched 6-fold: twice the axial elements keep them within the
    // aspect ratio at which the start does not invert one (on 3 radial elements Newton from the
    // 1-D ansatz, which neglects the shear, stagnates: the radial count stays 2).
    for (law, meshes) in [
        (Material::gent(20.0).unwrap(), [(2, 100), (3, 200)]),
        (Material::mooney_rivlin(0.3).unwrap(), [(2, 200), (2, 400)]),
    ] {
        let co = Theory::with_material(gamma, law).unwrap().coexistence().unwrap();
        println!(
            "{law:?} theory: lambda1 {:.6} lambda2 {:.6} T* {:.6} pi mu a^2, A {:.6} a (neo-Hookean: T* {:.6}, A {:.6})",
            co.lambda1, co.lambda2, co.tension, co.amplitude, nh.tension, nh.amplitude
        );
        let length = 100.0;
        let mid = 0.5 * (co.lambda1 + co.lambda2);
        let bead = (co.lambda2 - mid) / (co.lambda2 - co.lambda1) * 0.5 * length;
        let wall = ContinuumWall::with_material(gamma, GradientCoefficient::NeoHookean, law).unwrap();
        for (nr, nz) in meshes {
            let mut cylinder =
                Cylinder::new(FemConfig::new(gamma, length, nr, nz).with_material(law)).unwrap();
            let t0 = std::time::Instant::now();
            // From the law's continuum wall of the 1-D model, placed by the lever rule.
            let step = cylinder
                .solve_from_ansatz(mid, |z: f64| wall.stretch_at(z - bead))
                .unwrap_or_else(|e| panic!("{law:?} {nr}x{nz}: {e}"));
            let amplitude = step.radius_max - step.radius_min;
            let stable = cylinder.is_stable().unwrap();
            println!(
                "{nr}x{nz}: T {:.8} (T/T* - 1 = {:+.2e}), A {amplitude:.6} a (A/A_th - 1 = {:+.2e}), stable {stable}, \
                 dV/V {:.1e}, {} Newton, {:.0} ms",
                step.tension,
                (step.tension - co.tension) / co.tension,
                (amplitude - co.amplitude) / co.amplitude,
                step.volume.total_change,
                step.newton.iterations,
                1e3 * t0.elapsed().as_secs_f64()
            );
            assert!(stable, "{law:?} {nr}x{nz}");
            assert!(rel(step.tension, co.tension) < 1e-3, "{law:?}: T {} vs T* {}", step.tension, co.tension);
            assert!(rel(amplitude, co.amplitude) < 1e-2, "{law:?}: A {amplitude} vs {}", co.amplitude);
        }
    }
}
