//! Acceptance tests of the phase-separation theory engine: against a 60-digit reference,
//! exact values, an independent common-tangent solve, the near-critical expansions (with their
//! observed order) and the hysteresis predictor's loop. Errors are printed with their units
//! (`cargo test --release -- --nocapture` shows the tables).

use stretch_rig::physics::hysteresis::{Branch, HysteresisPredictor, Phase, cycle_protocol};
use stretch_rig::physics::theory::{
    self, GAMMA_CRITICAL, GradientCoefficient, LAMBDA_CRITICAL, Theory, TheoryError, common_tangent_newton,
    near_critical,
};

/// One row of `tests/data/theory_reference.csv` (mpmath, 60 digits).
struct Reference {
    kind: String,
    input: f64,
    values: [f64; 7],
}

const NAMES: [&str; 7] =
    ["lambda_min", "lambda_minus", "lambda_plus", "lambda1", "lambda2", "tension", "amplitude"];

fn references() -> Vec<Reference> {
    let text = include_str!("data/theory_reference.csv");
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("input_kind"))
        .map(|line| {
            let fields: Vec<&str> = line.split(',').collect();
            assert_eq!(fields.len(), 9, "bad reference row {line}");
            let mut values = [0.0; 7];
            for (v, f) in values.iter_mut().zip(&fields[2..]) {
                *v = f.parse().unwrap();
            }
            Reference { kind: fields[0].to_string(), input: fields[1].parse().unwrap(), values }
        })
        .collect()
}

fn computed(theory: &Theory) -> [f64; 7] {
    let sp = theory.spinodals().expect("reference rows phase-separate");
    let co = theory.coexistence().expect("reference rows phase-separate");
    [theory.lambda_min(), sp.lambda_minus, sp.lambda_plus, co.lambda1, co.lambda2, co.tension, co.amplitude]
}

fn relative_error(value: f64, reference: f64) -> f64 {
    ((value - reference) / reference).abs()
}

#[test]
fn matches_the_60_digit_reference_to_1e_12_for_eps_at_least_1e_4_and_gamma_up_to_1e4() {
    let rows = references();
    assert!(rows.len() >= 25);
    println!("{:>6} {:>22} {:>10}  relative error per quantity (dimensionless)", "kind", "input", "eps");
    let mut worst = 0.0f64;
    let mut worst_near = 0.0f64;
    for row in &rows {
        let theory = match row.kind.as_str() {
            "eps" => Theory::from_eps(row.input).unwrap(),
            _ => Theory::new(row.input).unwrap(),
        };
        let errors: Vec<f64> =
            computed(&theory).iter().zip(&row.values).map(|(&v, &r)| relative_error(v, r)).collect();
        let max = errors.iter().copied().fold(0.0, f64::max);
        println!(
            "{:>6} {:>22e} {:>10.2e}  {}",
            row.kind,
            row.input,
            theory.eps(),
            errors.iter().zip(NAMES).map(|(e, n)| format!("{n} {e:.1e}")).collect::<Vec<_>>().join("  ")
        );
        if theory.eps() >= 1e-4 {
            worst = worst.max(max);
            assert!(max <= 1e-12, "{} {}: relative error {max:e} > 1e-12: {errors:?}", row.kind, row.input);
        } else {
            // Closer to the critical point the rescaled solve keeps full accuracy too; the
            // documented bound is 1e-10 relative for eps >= 1e-10 (amplitude included).
            worst_near = worst_near.max(max);
            assert!(
                max <= 1e-10,
                "{} {} (eps {:e}): relative error {max:e}",
                row.kind,
                row.input,
                theory.eps()
            );
        }
    }
    println!("worst relative error: {worst:.2e} (eps >= 1e-4), {worst_near:.2e} (eps < 1e-4)");
}

#[test]
fn gamma_six_has_the_exact_spinodals_one_and_two_to_the_two_thirds() {
    let sp = Theory::new(6.0).unwrap().spinodals().unwrap();
    assert!((sp.lambda_minus - 1.0).abs() <= 2.0 * f64::EPSILON, "lambda_- = {}", sp.lambda_minus);
    assert!(
        relative_error(sp.lambda_plus, 2f64.powf(2.0 / 3.0)) <= 2.0 * f64::EPSILON,
        "lambda_+ = {}",
        sp.lambda_plus
    );
    // lambda_- = 1 is the linear-stability threshold of the unstretched cylinder at Gamma = 6.
    assert!(theory::stiffness(6.0, 1.0).abs() < 1e-15);
}

#[test]
fn equal_area_solve_agrees_with_an_independent_common_tangent_newton() {
    println!("{:>10} {:>12} {:>12}  (relative, dimensionless)", "Gamma", "d lambda1", "d lambda2");
    for gamma in [5.7, 5.8, 6.0, 7.0, 8.0, 10.0, 20.0, 50.0, 100.0, 1000.0, 1e4] {
        let theory = Theory::new(gamma).unwrap();
        let co = theory.coexistence().unwrap();
        // Start the independent solve away from the answer: 5% off in each stretch.
        let guess = (co.lambda1 * 0.95, co.lambda2 * 1.05);
        let (l1, l2) = common_tangent_newton(gamma, guess).expect("common-tangent Newton converges");
        let (e1, e2) = (relative_error(l1, co.lambda1), relative_error(l2, co.lambda2));
        println!("{gamma:>10} {e1:>12.2e} {e2:>12.2e}");
        // The common-tangent Jacobian degenerates like eps: it loses digits near critical.
        let allowed = 1e-12 / theory.eps().min(1.0);
        assert!(e1 <= allowed && e2 <= allowed, "Gamma {gamma}: {e1:e} {e2:e} > {allowed:e}");
        // And the answer is a common tangent: equal slopes, chord slope equal to them.
        let chord = (theory.energy(co.lambda2) - theory.energy(co.lambda1)) / (co.lambda2 - co.lambda1);
        assert!(relative_error(theory.tension(co.lambda1), co.tension) < 1e-12);
        assert!(relative_error(theory.tension(co.lambda2), co.tension) < 1e-12);
        assert!(relative_error(chord, co.tension) < 1e-11, "chord {chord} vs T* {}", co.tension);
    }
}

#[test]
fn ordering_and_identities_hold_across_the_whole_range() {
    for gamma in stretch_rig::plot::logspace(5.66, 1e4, 400) {
        let th = Theory::new(gamma).unwrap();
        let sp = th.spinodals().unwrap();
        let co = th.coexistence().unwrap();
        assert!(th.lambda_min() < co.lambda1, "Gamma {gamma}");
        assert!(
            co.lambda1 < sp.lambda_minus && sp.lambda_minus < sp.lambda_plus && sp.lambda_plus < co.lambda2
        );
        assert!(th.tension(th.lambda_min()).abs() < 1e-12 * gamma);
        assert!(th.stiffness(sp.lambda_minus).abs() < 1e-12 * (1.0 + gamma));
        assert!(th.stiffness(sp.lambda_plus).abs() < 1e-12 * (1.0 + gamma));
        assert!(co.tension > 0.0 && co.amplitude > 0.0);
        let amplitude = 1.0 / co.lambda1.sqrt() - 1.0 / co.lambda2.sqrt();
        assert!(relative_error(co.amplitude, amplitude) < 1e-13);
        // The convexified energy is below the homogeneous one on the plateau.
        let mid = 0.5 * (co.lambda1 + co.lambda2);
        assert!(th.energy_convexified(mid) < th.energy(mid));
    }
}

#[test]
fn tension_and_stiffness_are_the_derivatives_of_the_energy() {
    for gamma in [0.5, 6.0, 10.0, 300.0] {
        for stretch in [0.05, 0.3, 1.0, 2.5, 40.0] {
            let h = 1e-5 * stretch;
            let de = (theory::energy(gamma, stretch + h) - theory::energy(gamma, stretch - h)) / (2.0 * h);
            let dt = (theory::tension(gamma, stretch + h) - theory::tension(gamma, stretch - h)) / (2.0 * h);
            let t = theory::tension(gamma, stretch);
            let k = theory::stiffness(gamma, stretch);
            assert!((de - t).abs() <= 1e-7 * (1.0 + t.abs() + gamma / stretch.sqrt()), "{gamma} {stretch}");
            assert!(
                (dt - k).abs() <= 1e-6 * (1.0 + k.abs() + gamma / stretch.powf(1.5)),
                "{gamma} {stretch}"
            );
        }
    }
}

/// Observed order `log(err1/err2)/log(eps1/eps2)` of an expansion's error.
fn observed_order(eps: &[f64], err: &[f64]) -> Vec<f64> {
    eps.windows(2).zip(err.windows(2)).map(|(e, r)| (r[0] / r[1]).ln() / (e[0] / e[1]).ln()).collect()
}

#[test]
fn near_critical_expansions_converge_at_their_predicted_order() {
    let eps = [1e-1, 1e-2, 1e-3, 1e-4, 1e-5];
    let mut lambda_err = Vec::new();
    let mut amp_err = Vec::new();
    let mut tension_err = Vec::new();
    for &e in &eps {
        let co = Theory::from_eps(e).unwrap().coexistence().unwrap();
        let (l1, l2) = near_critical::binodals(e);
        lambda_err.push((co.lambda1 - l1).abs().max((co.lambda2 - l2).abs()));
        amp_err.push(relative_error(near_critical::amplitude(e), co.amplitude));
        tension_err.push((near_critical::tension(e) - co.tension).abs());
    }
    println!("eps        |d lambda|   rel d A    |d T*| [pi mu a^2]");
    for i in 0..eps.len() {
        println!("{:<10.0e} {:<12.3e} {:<10.3e} {:.3e}", eps[i], lambda_err[i], amp_err[i], tension_err[i]);
    }
    let orders = [
        observed_order(&eps, &lambda_err),
        observed_order(&eps, &amp_err),
        observed_order(&eps, &tension_err),
    ];
    println!(
        "observed orders in eps: lambda {:.3?}, amplitude (relative) {:.3?}, tension {:.3?}",
        orders[0], orders[1], orders[2]
    );
    // lambda_{1,2} = lambda_c -+ c sqrt(eps) + O(eps); A/A_asym = 1 + O(eps); T* = T_asym + O(eps^2).
    for (order, expected) in orders.iter().zip([1.0, 1.0, 2.0]) {
        let last = order[order.len() - 1];
        assert!((last - expected).abs() < 0.02, "observed order {last} vs {expected}: {order:?}");
    }
}

#[test]
fn wall_length_formulas_differ_by_sqrt_33_over_34() {
    let eps = 0.01;
    let consistent = near_critical::wall_length(eps, GradientCoefficient::NeoHookean);
    let printed = near_critical::wall_length(eps, GradientCoefficient::PaperPrinted);
    assert!(relative_error(printed / consistent, (33.0f64 / 34.0).sqrt()) < 1e-15);
    assert!(relative_error(consistent, 2.0 * 17f64.sqrt() / (2f64.powf(0.75) * eps.sqrt())) < 1e-15);
    // The tanh profile spans the binodals and covers tanh(1) of the jump over l_wall.
    let (l1, l2) = near_critical::binodals(eps);
    let half = 0.5 * consistent;
    let span = near_critical::wall_stretch(half, eps, GradientCoefficient::NeoHookean)
        - near_critical::wall_stretch(-half, eps, GradientCoefficient::NeoHookean);
    assert!(relative_error(span, 1f64.tanh() * (l2 - l1)) < 1e-14);
    assert!(
        relative_error(near_critical::wall_stretch(1e6, eps, GradientCoefficient::NeoHookean), l2) < 1e-15
    );
    assert_eq!(near_critical::wall_stretch(0.0, eps, GradientCoefficient::NeoHookean), LAMBDA_CRITICAL);
}

#[test]
fn below_the_critical_point_there_is_no_phase_separation() {
    for gamma in [1e-6, 1.0, 5.0, 5.65685424949238] {
        let th = Theory::new(gamma).unwrap();
        assert!(!th.phase_separates() && th.spinodals().is_none() && th.coexistence().is_none());
        assert!(th.eps() <= 0.0);
        assert!(th.wall_length_asymptotic(GradientCoefficient::NeoHookean).is_none());
        let mut rig = HysteresisPredictor::new(th);
        for stretch in cycle_protocol(0.1, 8.0, 0.01).unwrap() {
            let p = rig.step(stretch).unwrap();
            assert_eq!(p.phase, Phase::Homogeneous);
            assert_eq!(p.amplitude, 0.0);
            assert_eq!(p.tension, theory::tension(gamma, stretch));
        }
    }
    // The largest f64 below sqrt(32) is subcritical, the smallest above it supercritical.
    assert!(!Theory::new(5.656854249492381f64.next_down()).unwrap().phase_separates());
    assert!(Theory::new(5.656854249492381).unwrap().phase_separates());
}

#[test]
fn invalid_inputs_are_named_errors() {
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -1.0, 0.0, -0.0] {
        assert!(matches!(Theory::new(bad), Err(TheoryError::InvalidGamma { .. })), "{bad}");
        assert!(matches!(Theory::from_eps(bad), Err(TheoryError::InvalidEps { .. })), "{bad}");
        let th = Theory::new(10.0).unwrap();
        assert!(matches!(th.phase_fractions(bad), Err(TheoryError::InvalidStretch { .. })));
        let mut rig = HysteresisPredictor::new(th);
        rig.step(1.0).unwrap();
        let before = rig.prediction();
        let error = rig.step(bad).unwrap_err();
        assert!(error.to_string().contains("stretch"), "{error}");
        // A bad command leaves the state as it was.
        assert_eq!(rig.prediction(), before);
    }
    let message = Theory::new(f64::NAN).unwrap_err().to_string();
    assert!(message.contains("Gamma") && message.contains("NaN"), "{message}");
    assert!(cycle_protocol(1.0, 2.0, 0.0).is_err());
    assert!(cycle_protocol(f64::NAN, 2.0, 0.1).is_err());
    assert!(cycle_protocol(1.0, -2.0, 0.1).is_err());
    assert!(cycle_protocol(1.0, 2.0, 1e-9).is_err());
}

#[test]
fn phase_fractions_reproduce_the_mean_stretch() {
    let th = Theory::new(10.0).unwrap();
    let co = th.coexistence().unwrap();
    for mean in [co.lambda1 * 1.001, 1.0, 2.0, 4.0, co.lambda2 * 0.999] {
        let f = th.phase_fractions(mean).unwrap();
        assert!((f.bead + f.string - 1.0).abs() < 1e-15);
        assert!(relative_error(f.bead * co.lambda1 + f.string * co.lambda2, mean) < 1e-14);
    }
    assert_eq!(th.phase_fractions(0.2).unwrap().bead, 1.0);
    assert_eq!(th.phase_fractions(6.0).unwrap().string, 1.0);
}

#[test]
fn gamma_ten_cycle_traces_the_subcritical_hysteresis_loop() {
    let th = Theory::new(10.0).unwrap();
    let (sp, co) = (th.spinodals().unwrap(), th.coexistence().unwrap());
    let protocol = cycle_protocol(th.lambda_min(), 5.0, 0.01).unwrap();
    let mut rig = HysteresisPredictor::new(th);
    let states: Vec<_> = protocol.iter().map(|&l| rig.step(l).unwrap()).collect();
    for p in &states {
        let on_plateau = p.phase == Phase::Separated;
        let expected_separated = match p.branch {
            Branch::Loading => p.stretch > sp.lambda_minus && p.stretch <= co.lambda2,
            Branch::Unloading => p.stretch >= co.lambda1 && p.stretch < sp.lambda_plus,
        };
        assert_eq!(on_plateau, expected_separated, "{p:?}");
        if on_plateau {
            assert_eq!((p.tension, p.amplitude), (co.tension, co.amplitude));
            assert!((0.0..=1.0).contains(&p.bead_fraction));
        } else {
            assert_eq!((p.tension, p.amplitude), (th.tension(p.stretch), 0.0));
        }
    }
    // The loading jump is a drop in tension from the homogeneous maximum to the plateau, and
    // the unloading jump a rise from the homogeneous minimum.
    let first_separated = states.iter().position(|p| p.phase == Phase::Separated).unwrap();
    assert!(states[first_separated - 1].tension > co.tension);
    let turn = states.len() / 2;
    let back = turn + states[turn..].iter().position(|p| p.phase == Phase::Separated).unwrap();
    assert!(states[back - 1].tension < co.tension);
}

#[test]
fn one_big_jump_through_the_unstable_region_separates_on_the_way() {
    let th = Theory::new(10.0).unwrap();
    let co = th.coexistence().unwrap();
    let mut rig = HysteresisPredictor::new(th);
    assert_eq!(rig.step(0.3).unwrap().phase, Phase::Homogeneous);
    // 0.3 -> 4 ends in the metastable homogeneous range above lambda_+ but crossed the spinodal.
    let p = rig.step(4.0).unwrap();
    assert_eq!(p.phase, Phase::Separated);
    assert_eq!(p.tension, co.tension);
    // Overshooting lambda2 ends homogeneous; coming back to 4 stays homogeneous (metastable).
    assert_eq!(rig.step(6.0).unwrap().phase, Phase::Homogeneous);
    assert_eq!(rig.step(4.0).unwrap().phase, Phase::Homogeneous);
    // Holding keeps the branch.
    assert_eq!(rig.step(4.0).unwrap().branch, Branch::Unloading);
}

#[test]
fn the_smallest_f64_above_critical_still_solves_to_full_precision() {
    // Gamma = 5.656854249492381 is sqrt(32) + 3.9e-16: the double-double eps keeps its digits.
    let th = Theory::new(5.656854249492381).unwrap();
    assert!(th.eps() > 3.8e-16 && th.eps() < 4.0e-16, "eps {}", th.eps());
    let co = th.coexistence().unwrap();
    assert!(co.lambda1 < LAMBDA_CRITICAL && co.lambda2 > LAMBDA_CRITICAL);
    assert!(relative_error(co.amplitude, near_critical::amplitude(th.eps())) < 1e-12);
    // The f64 nearest sqrt(32) = 5.65685424949238019520... lies above it.
    assert_eq!(GAMMA_CRITICAL, 5.656854249492381);
}
