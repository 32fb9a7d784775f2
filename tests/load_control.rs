//! The load-controlled (imposed-tension) theory: the snap-through loop against a 60-digit
//! reference (`tests/data/load_control_reference.csv`, `tests/reference/load_control_reference.py`),
//! its identities and near-critical limit, the predictor's path and its refusals
//! (`cargo test --release --test load_control -- --nocapture` prints the error table).

use stretch_rig::physics::hysteresis::{Branch, Phase};
use stretch_rig::physics::load_control::{HomogeneousBranch, LoadHysteresisPredictor, TensionError};
use stretch_rig::physics::material::{Hyperelastic, Material};
use stretch_rig::physics::theory::{GAMMA_CRITICAL, LAMBDA_CRITICAL, Theory};

fn law(name: &str, parameter: f64) -> Material {
    match name {
        "neo-hookean" => Material::NEO_HOOKEAN,
        "mooney-rivlin" => Material::mooney_rivlin(parameter).unwrap(),
        "gent" => Material::gent(parameter).unwrap(),
        _ => panic!("unknown law {name}"),
    }
}

fn relative_error(value: f64, reference: f64) -> f64 {
    ((value - reference) / reference).abs()
}

#[test]
fn the_snap_through_loop_matches_the_60_digit_reference_to_1e_12() {
    let text = include_str!("data/load_control_reference.csv");
    let rows: Vec<Vec<&str>> =
        text.lines().filter(|l| !l.starts_with('#')).skip(1).map(|l| l.split(',').collect()).collect();
    assert!(rows.len() >= 50, "{} rows", rows.len());
    let names =
        ["lambda_-", "lambda_+", "T_max", "T_min", "load_to", "unload_to", "T*", "lambda1", "lambda2"];
    println!("law            param  kind   input    worst relative error (dimensionless)");
    let mut worst = 0.0f64;
    for row in &rows {
        let material = law(row[0], row[1].parse().unwrap());
        let input: f64 = row[3].parse().unwrap();
        let theory = match row[2] {
            "eps" => Theory::with_material_from_eps(input, material).unwrap(),
            _ => Theory::with_material(input, material).unwrap(),
        };
        let lc = theory.load_control().expect("every reference row phase-separates");
        let computed = [
            lc.loading.from,
            lc.unloading.from,
            lc.loading.tension,
            lc.unloading.tension,
            lc.loading.to,
            lc.unloading.to,
            lc.maxwell.tension,
            lc.maxwell.from,
            lc.maxwell.to,
        ];
        let reference: Vec<f64> = row[5..].iter().map(|v| v.parse().unwrap()).collect();
        let errors: Vec<f64> = computed.iter().zip(&reference).map(|(&v, &r)| relative_error(v, r)).collect();
        let max = errors.iter().copied().fold(0.0, f64::max);
        let at = names[errors.iter().position(|&e| e == max).unwrap()];
        println!("{:<14} {:<6} {:<6} {:<8} {max:.1e} ({at})", row[0], row[1], row[2], row[3]);
        worst = worst.max(max);
        assert!(max <= 1e-12, "{material} {} {}: {errors:?}", row[2], row[3]);
    }
    println!("worst relative error: {worst:.2e}");
}

#[test]
fn the_spinodal_tension_is_three_times_lambda_plus_its_inverse_square() {
    // Gamma = 6: lambda_- = 1 exactly, so T_max = 6 = Gamma (T(1) = Gamma for every law).
    let lc = Theory::new(6.0).unwrap().load_control().unwrap();
    assert!((lc.loading.from - 1.0).abs() <= 4.0 * f64::EPSILON);
    assert!((lc.loading.tension - 6.0).abs() <= 8.0 * f64::EPSILON);
    for gamma in [5.7, 8.0, 10.0, 100.0, 1e4] {
        let theory = Theory::new(gamma).unwrap();
        let lc = theory.load_control().unwrap();
        for snap in [lc.loading, lc.unloading] {
            // Same tension at both ends of the jump, and it is e' at the spinodal.
            assert!(relative_error(theory.tension(snap.from), snap.tension) < 1e-13, "{gamma}");
            assert!(relative_error(theory.tension(snap.to), snap.tension) < 1e-13, "{gamma}");
            // e'' = 0 there, to the rounding of its terms 1 + 2/lambda^3 (the largest).
            let scale = 1.0 + 2.0 / snap.from.powi(3);
            assert!(theory.stiffness(snap.from).abs() < 1e-14 * scale, "{gamma}");
            assert!(theory.stiffness(snap.to) > 0.0, "the landing state is stable");
        }
        let co = theory.coexistence().unwrap();
        assert!(lc.unloading.to < co.lambda1 && co.lambda2 < lc.loading.to);
        assert!(lc.unloading.tension < co.tension && co.tension < lc.loading.tension);
    }
}

#[test]
fn near_the_critical_point_the_jumps_span_twice_the_spinodal_half_gap() {
    // T - T_s ~ (x + d)^2 (x - 2d): the target sits 2d beyond lambda_c, d the spinodal half-gap.
    let mut previous = f64::INFINITY;
    for eps in [1e-3, 1e-4, 1e-5, 1e-6] {
        let theory = Theory::from_eps(eps).unwrap();
        let lc = theory.load_control().unwrap();
        let d = 0.5 * (lc.unloading.from - lc.loading.from);
        let error = ((lc.loading.to - LAMBDA_CRITICAL) / (2.0 * d) - 1.0)
            .abs()
            .max(((LAMBDA_CRITICAL - lc.unloading.to) / (2.0 * d) - 1.0).abs());
        println!("eps {eps:.0e}: relative deviation from lambda_c +- 2d {error:.2e}");
        // O(sqrt(eps)): ten times closer per two decades.
        assert!(error < 2.0 * eps.sqrt() && error < 0.5 * previous, "eps {eps}: {error}");
        previous = error;
    }
}

#[test]
fn the_predictor_traces_the_z_loop_and_keeps_its_state_on_bad_input() {
    let theory = Theory::new(10.0).unwrap();
    let lc = theory.load_control().unwrap();
    let mut p = LoadHysteresisPredictor::new(theory);
    let mut up = Vec::new();
    let n = 200;
    let top = 12.0;
    for i in 0..=n {
        up.push(p.step(top * i as f64 / n as f64).unwrap());
    }
    let jump = up.iter().position(|s| s.snapped).expect("loading snaps");
    assert!(up[jump - 1].tension <= lc.loading.tension && up[jump].tension > lc.loading.tension);
    assert_eq!(up[jump].homogeneous_branch, HomogeneousBranch::String);
    assert!(up[jump].stretch > lc.loading.to && up.iter().filter(|s| s.snapped).count() == 1);
    assert!(up.iter().all(|s| s.phase == Phase::Homogeneous && theory.stiffness(s.stretch) > 0.0));
    assert_eq!(up[n].branch, Branch::Loading);
    // Unloading on the string to T_min, then back to the bead.
    let mut down = Vec::new();
    for i in (0..n).rev() {
        down.push(p.step(top * i as f64 / n as f64).unwrap());
    }
    let back = down.iter().position(|s| s.snapped).expect("unloading snaps");
    assert!(down[back - 1].tension >= lc.unloading.tension && down[back].tension < lc.unloading.tension);
    assert!(down[back].stretch < lc.unloading.to && down[back].homogeneous_branch == HomogeneousBranch::Bead);
    assert!(relative_error(down.last().unwrap().stretch, theory.lambda_min()) < 1e-15);
    // Bad tensions are named errors and keep the state.
    let before = p.clone().step(3.0).unwrap();
    for (bad, needle) in
        [(f64::NAN, "finite"), (f64::INFINITY, "finite"), (-1e250, "beyond"), (1e150, "beyond")]
    {
        let e = p.step(bad).unwrap_err();
        assert!(e.to_string().contains(needle), "{bad}: {e}");
        assert!(matches!(e, TensionError::NotFinite { .. } | TensionError::OutOfRange { .. }));
    }
    assert_eq!(p.step(3.0).unwrap(), before);
}

#[test]
fn a_separated_state_under_load_goes_all_string_above_the_plateau_and_all_bead_below() {
    let theory = Theory::new(10.0).unwrap();
    let co = theory.coexistence().unwrap();
    let up = LoadHysteresisPredictor::from_state(theory, 2.0, co.tension, Phase::Separated)
        .step(co.tension + 0.01)
        .unwrap();
    assert_eq!(up.homogeneous_branch, HomogeneousBranch::String);
    assert!(up.stretch > co.lambda2);
    let down = LoadHysteresisPredictor::from_state(theory, 2.0, co.tension, Phase::Separated)
        .step(co.tension - 0.01)
        .unwrap();
    assert!(down.homogeneous_branch == HomogeneousBranch::Bead && down.stretch < co.lambda1);
}

#[test]
fn without_phase_separation_the_tension_is_monotone_and_every_tension_has_one_state() {
    let theory = Theory::new(GAMMA_CRITICAL - 0.5).unwrap();
    assert!(theory.load_control().is_none());
    let mut p = LoadHysteresisPredictor::new(theory);
    for t in [0.0, 1.0, 5.0, 20.0, 1e3, 0.5] {
        let s = p.step(t).unwrap();
        assert!(!s.snapped && relative_error(theory.tension(s.stretch), t.max(1e-300)) < 1e-13 || t == 0.0);
    }
    // A Gent cylinder carries any finite tension (T -> +-oo at its locks).
    let gent = Theory::with_material(10.0, Material::gent(3.0).unwrap()).unwrap();
    assert_eq!(gent.tension_range(), (f64::NEG_INFINITY, f64::INFINITY));
    let s = LoadHysteresisPredictor::new(gent).step(1e6).unwrap();
    assert!(s.stretch < Material::gent(3.0).unwrap().uniaxial_range().upper);
}
