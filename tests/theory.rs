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

// ---------------------------------------------------------------------------------------------
// Beyond neo-Hookean: Mooney-Rivlin and Gent (issue 18), against tests/data/material_*.csv
// (mpmath, 60 digits, tests/reference/material_reference.py).

use stretch_rig::physics::material::{Hyperelastic, Material};
use stretch_rig::physics::theory::CriticalPoint;

fn law(name: &str, parameter: f64) -> Material {
    match name {
        "mooney-rivlin" => Material::mooney_rivlin(parameter).unwrap(),
        "gent" => Material::gent(parameter).unwrap(),
        _ => panic!("unknown law {name}"),
    }
}

fn data_rows(text: &str) -> Vec<Vec<&str>> {
    text.lines().filter(|l| !l.starts_with('#')).skip(1).map(|l| l.split(',').collect()).collect()
}

#[test]
fn every_law_matches_its_60_digit_reference_to_1e_12() {
    let rows = data_rows(include_str!("data/material_reference.csv"));
    assert!(rows.len() >= 80, "{} rows", rows.len());
    println!(
        "law            param  kind   input     eps       worst relative error per quantity (dimensionless)"
    );
    let (mut worst, mut worst_closest) = (0.0f64, 0.0f64);
    for row in &rows {
        let material = law(row[0], row[1].parse().unwrap());
        let gamma: f64 = row[4].parse().unwrap();
        let reference: Vec<f64> = row[5..].iter().map(|v| v.parse().unwrap()).collect();
        let th = match row[2] {
            "eps" => Theory::with_material_from_eps(row[3].parse().unwrap(), material).unwrap(),
            _ => Theory::with_material(gamma, material).unwrap(),
        };
        let sp = th.spinodals().expect("every reference row phase-separates");
        let co = th.coexistence().unwrap();
        let computed = [
            th.critical().gamma,
            th.lambda_min(),
            sp.lambda_minus,
            sp.lambda_plus,
            co.lambda1,
            co.lambda2,
            co.tension,
            co.amplitude,
        ];
        let names = ["Gamma_c", "lambda_min", "lambda_-", "lambda_+", "lambda1", "lambda2", "T*", "A"];
        let errors: Vec<f64> = computed.iter().zip(&reference).map(|(&v, &r)| relative_error(v, r)).collect();
        let max = errors.iter().copied().fold(0.0, f64::max);
        println!(
            "{:<14} {:<6} {:<6} {:<9} {:<9.1e} {}",
            row[0],
            row[1],
            row[2],
            row[3],
            th.eps(),
            errors.iter().zip(names).map(|(e, n)| format!("{n} {e:.1e}")).collect::<Vec<_>>().join(" ")
        );
        // 1e-12 down to eps = 1e-6; at 1e-8 the rounding of G'(lambda_c) (~1e-15, in the exact
        // Taylor form of G - Gamma_c) times x ~ sqrt(eps) against eps leaves ~1e-12 in the gap.
        let (bound, band) = if th.eps() >= 1e-6 { (1e-12, &mut worst) } else { (1e-11, &mut worst_closest) };
        *band = band.max(max);
        assert!(
            max <= bound,
            "{material} Gamma {gamma}: relative errors {errors:?} (worst {max:e} > {bound:e})"
        );
    }
    println!(
        "worst relative error over all laws: {worst:.2e} (eps >= 1e-6), {worst_closest:.2e} (eps = 1e-8)"
    );
}

#[test]
fn critical_points_match_the_reference_and_never_exceed_six() {
    let rows = data_rows(include_str!("data/material_critical.csv"));
    println!(
        "law            parameter  Gamma_c            lambda_c           rel errors (Gamma_c lambda_c e'''' M)"
    );
    for row in &rows {
        let material = law(row[0], row[1].parse().unwrap());
        let reference: Vec<f64> = row[2..].iter().map(|v| v.parse().unwrap()).collect();
        let c: CriticalPoint = Theory::with_material(6.5, material).unwrap().critical();
        let errors = [
            relative_error(c.gamma, reference[0]),
            relative_error(c.stretch, reference[1]),
            relative_error(c.quartic, reference[2]),
            relative_error(c.gradient_modulus, reference[3]),
        ];
        let shown: Vec<String> = errors.iter().map(|e| format!("{e:.1e}")).collect();
        println!("{:<14} {:<10} {:<18.15} {:<18.15} {}", row[0], row[1], c.gamma, c.stretch, shown.join(" "));
        assert!(errors[0] <= 1e-13 && errors[1] <= 1e-10, "{material}: {errors:?}");
        assert!(errors[2] <= 1e-10 && errors[3] <= 1e-12, "{material}: {errors:?}");
        // Every law with shear modulus 1 has W_uni''(1) = 3, so G(1) = 6 >= min G = Gamma_c.
        assert!(c.gamma < 6.0 && c.stretch > 1.0, "{material}: Gamma_c {}", c.gamma);
        // e'' = e''' = 0 there (in pi mu a^2, relative to the terms).
        let th = Theory::with_material(c.gamma, material).unwrap();
        assert!(
            th.stiffness(c.stretch).abs() < 1e-13 * c.gamma,
            "{material}: e'' {}",
            th.stiffness(c.stretch)
        );
        // e''' vanishes to the rounding of lambda_c times e'''' (e'''' ~ 1/Jm for a stiff Gent).
        let third = th.higher_derivatives(c.stretch).0;
        assert!(third.abs() < 1e-12 * (c.gamma + c.quartic), "{material}: e''' = {third} [pi mu a^2]");
    }
}

#[test]
fn gent_critical_gamma_rises_to_six_as_jm_falls_and_mooney_rivlin_falls_to_zero_as_f_rises() {
    // Gent: Gamma_c(Jm) increases monotonically as Jm falls, with 6 - Gamma_c = Jm/24 + O(Jm^2)
    // (docs/theory.md): no finite Jm stops the separation.
    let mut previous = GAMMA_CRITICAL;
    println!(
        "Jm        Gamma_c             (6 - Gamma_c) / (Jm / 24)   lambda_c - 1     (lambda_c - 1) / (Jm / 36)"
    );
    for jm in [1e6, 1e4, 1e3, 100.0, 30.0, 10.0, 3.0, 1.0, 0.3, 0.1, 1e-2, 1e-3, 1e-4] {
        let c = Theory::with_material(6.5, Material::gent(jm).unwrap()).unwrap().critical();
        let ratio = (6.0 - c.gamma) / (jm / 24.0);
        println!(
            "{jm:<9.0e} {:<19.15} {ratio:<27.6} {:<16.6e} {:.6}",
            c.gamma,
            c.stretch - 1.0,
            (c.stretch - 1.0) / (jm / 36.0)
        );
        assert!(c.gamma > previous && c.gamma < 6.0, "Jm {jm}: Gamma_c {} after {previous}", c.gamma);
        previous = c.gamma;
        if jm <= 1e-2 {
            assert!((ratio - 1.0).abs() < 3.0 * jm, "Jm {jm}: (6 - Gamma_c)/(Jm/24) = {ratio}");
        }
    }
    // Jm -> oo: neo-Hookean.
    let c = Theory::with_material(6.5, Material::gent(1e12).unwrap()).unwrap().critical();
    assert!(
        relative_error(c.gamma, GAMMA_CRITICAL) < 1e-10 && relative_error(c.stretch, LAMBDA_CRITICAL) < 1e-6
    );
    // Mooney-Rivlin: Gamma_c falls with f, to 0 like (16/5) 5^(3/8) f^(3/8) (1-f)^(5/8) as f -> 1.
    let mut previous = GAMMA_CRITICAL;
    println!("f          Gamma_c            Gamma_c / asymptote");
    for f in [1e-12, 0.1, 0.5, 0.9, 0.99, 0.999, 0.9999, 0.99999] {
        let c = Theory::with_material(6.5, Material::mooney_rivlin(f).unwrap()).unwrap().critical();
        let asymptote = 3.2 * 5f64.powf(0.375) * f.powf(0.375) * (1.0 - f).powf(0.625);
        println!("{f:<10} {:<18.15} {:.6}", c.gamma, c.gamma / asymptote);
        assert!(c.gamma <= previous, "f {f}");
        previous = c.gamma;
        if f >= 0.9999 {
            assert!((c.gamma / asymptote - 1.0).abs() < 0.02, "f {f}: {}", c.gamma / asymptote);
        }
    }
}

#[test]
fn the_spinodal_gamma_has_one_minimum_on_each_laws_range() {
    // G(lambda) = 2 lambda^(3/2) W_uni'' is sampled on the admissible range: it falls, then rises
    // (the solve's assumption: the spinodals are the two roots of G = Gamma).
    for material in [
        Material::mooney_rivlin(0.3).unwrap(),
        Material::mooney_rivlin(0.95).unwrap(),
        Material::gent(0.1).unwrap(),
        Material::gent(5.0).unwrap(),
        Material::gent(500.0).unwrap(),
    ] {
        let range = material.uniaxial_range();
        let (lo, hi) = (range.lower.max(1e-3), range.upper.min(1e4));
        let g: Vec<f64> = (1..4000)
            .map(|k| {
                let l = lo * (hi / lo).powf(k as f64 / 4000.0);
                2.0 * l.powf(1.5) * material.uniaxial(l)[2]
            })
            .collect();
        let turns = g.windows(3).filter(|w| (w[1] - w[0]) * (w[2] - w[1]) < 0.0).count();
        assert_eq!(turns, 1, "{material}: G turns {turns} times");
    }
}

#[test]
fn the_numerical_solve_reproduces_the_closed_form_neo_hookean_theory() {
    // The law-generic engine, run on the neo-Hookean law, against the closed-form rescaled solve
    // (itself within 1e-15 of the 60-digit reference).
    println!("Gamma     worst relative difference (lambda_min lambda_+- lambda1,2 T* A)");
    for gamma in [5.6572, 5.66, 5.7, 6.0, 7.0, 10.0, 20.0, 100.0, 1000.0, 1e4] {
        let exact = Theory::new(gamma).unwrap();
        let numeric = Theory::with_material_numerical(gamma, Material::NEO_HOOKEAN).unwrap();
        let worst = computed(&exact)
            .iter()
            .zip(computed(&numeric))
            .map(|(&a, b)| relative_error(b, a))
            .fold(0.0, f64::max);
        println!("{gamma:<9} {worst:.2e}");
        // The numerical engine's Gamma_c is sqrt(32) to rounding (1 ulp = 9e-16), not the
        // closed form's double-double: its eps, and so the binodal gap, carry that rounding.
        let allowed = 1e-12f64.max(2e-15 / exact.eps());
        assert!(worst <= allowed, "Gamma {gamma}: {worst:e} > {allowed:e}");
        assert!(relative_error(numeric.critical().gamma, GAMMA_CRITICAL) < 1e-15);
        assert_eq!(numeric.bead_string_divide() > 0.0, true);
        assert!(relative_error(numeric.bead_string_divide(), theory::bead_string_divide(gamma)) < 1e-13);
    }
}

#[test]
fn every_laws_neo_hookean_limit_reproduces_todays_results_to_1e_10() {
    for gamma in [5.7, 6.0, 10.0, 20.0, 100.0] {
        let today = Theory::new(gamma).unwrap();
        for material in [Material::mooney_rivlin(1e-14).unwrap(), Material::gent(1e14).unwrap()] {
            let th = Theory::with_material(gamma, material).unwrap();
            let worst = computed(&today)
                .iter()
                .zip(computed(&th))
                .map(|(&a, b)| relative_error(b, a))
                .fold(0.0, f64::max);
            assert!(worst <= 1e-10, "{material} Gamma {gamma}: {worst:e}");
            for l in [0.3, 1.0, 2.0, 4.0] {
                let (e, t) = (th.energy(l), th.tension(l));
                assert!(relative_error(e, today.energy(l)) < 1e-10, "{material} e({l}) {e} [pi mu a^2]");
                assert!(relative_error(t, today.tension(l)) < 1e-10, "{material} T({l}) {t} [pi mu a^2]");
            }
        }
    }
}

#[test]
fn every_law_is_a_common_tangent_inside_its_range() {
    for material in [
        Material::mooney_rivlin(0.2).unwrap(),
        Material::mooney_rivlin(0.8).unwrap(),
        Material::gent(0.5).unwrap(),
        Material::gent(20.0).unwrap(),
    ] {
        let gc = Theory::with_material(6.5, material).unwrap().critical().gamma;
        for gamma in [gc + 1e-3, gc + 0.3, 8.0, 30.0, 300.0] {
            let th = Theory::with_material(gamma, material).unwrap();
            let (sp, co) = (th.spinodals().unwrap(), th.coexistence().unwrap());
            let range = material.uniaxial_range();
            assert!(
                range.contains(co.lambda1) && range.contains(co.lambda2),
                "{material} Gamma {gamma}: {co:?}"
            );
            assert!(th.lambda_min() < co.lambda1 && co.lambda1 < sp.lambda_minus);
            assert!(sp.lambda_minus < th.bead_string_divide() && th.bead_string_divide() < sp.lambda_plus);
            assert!(sp.lambda_plus < co.lambda2);
            let chord = (th.energy(co.lambda2) - th.energy(co.lambda1)) / (co.lambda2 - co.lambda1);
            for (what, t) in [
                ("T(lambda1)", th.tension(co.lambda1)),
                ("T(lambda2)", th.tension(co.lambda2)),
                ("chord", chord),
            ] {
                let allowed = if what == "chord" { 1e-11 / th.eps().min(1.0) } else { 1e-12 };
                assert!(
                    relative_error(t, co.tension) < allowed,
                    "{material} Gamma {gamma}: {what} = {t} vs T* = {} [pi mu a^2]",
                    co.tension
                );
            }
            assert!(th.tension(th.lambda_min()).abs() < 1e-12 * gamma);
        }
    }
}

#[test]
fn near_critical_laws_of_every_law_converge_at_their_predicted_order() {
    for material in [Material::mooney_rivlin(0.5).unwrap(), Material::gent(10.0).unwrap()] {
        let c = Theory::with_material(6.5, material).unwrap().critical();
        let eps = [1e-1, 1e-2, 1e-3, 1e-4];
        let (mut dl, mut da, mut dt) = (Vec::new(), Vec::new(), Vec::new());
        for &e in &eps {
            let th = Theory::with_material(c.gamma + e, material).unwrap();
            let co = th.coexistence().unwrap();
            let e = th.eps();
            let (l1, l2) = c.binodals(e);
            dl.push((co.lambda1 - l1).abs().max((co.lambda2 - l2).abs()));
            da.push(relative_error(c.amplitude(e), co.amplitude));
            dt.push((c.plateau_tension(e) - co.tension).abs());
        }
        let orders = [observed_order(&eps, &dl), observed_order(&eps, &da), observed_order(&eps, &dt)];
        println!(
            "{material}: orders in eps of |d lambda| {:.3?}, rel d A {:.3?}, |d T*| {:.3?}",
            orders[0], orders[1], orders[2]
        );
        for (order, expected) in orders.iter().zip([1.0, 1.0, 2.0]) {
            let last = order[order.len() - 1];
            assert!(
                (last - expected).abs() < 0.05,
                "{material}: observed order {last} vs {expected}: {order:?}"
            );
        }
    }
}

#[test]
fn gent_hysteresis_loop_and_its_locking_limit() {
    let material = Material::gent(20.0).unwrap();
    let th = Theory::with_material(10.0, material).unwrap();
    let (sp, co) = (th.spinodals().unwrap(), th.coexistence().unwrap());
    let nh = Theory::new(10.0).unwrap().coexistence().unwrap();
    println!(
        "Gamma 10: Gent Jm = 20 lambda1 {} lambda2 {} T* {} A {}; neo-Hookean lambda2 {}",
        co.lambda1, co.lambda2, co.tension, co.amplitude, nh.lambda2
    );
    // Stiffening shortens the string and raises the plateau.
    assert!(co.lambda2 < nh.lambda2 && co.tension > nh.tension);
    let lock = material.uniaxial_range().upper;
    let protocol = cycle_protocol(th.lambda_min(), 0.95 * lock, 0.01).unwrap();
    let mut rig = HysteresisPredictor::new(th);
    for &l in &protocol {
        let p = rig.step(l).unwrap();
        let separated = match p.branch {
            Branch::Loading => p.stretch > sp.lambda_minus && p.stretch <= co.lambda2,
            Branch::Unloading => p.stretch >= co.lambda1 && p.stretch < sp.lambda_plus,
        };
        assert_eq!(p.phase == Phase::Separated, separated, "{p:?}");
        if p.phase == Phase::Homogeneous {
            assert_eq!(p.tension, th.tension(p.stretch));
        }
    }
    // A stretch at or beyond locking is an error naming the limit, and the state is kept.
    let before = rig.prediction();
    for bad in [lock, 1.5 * lock, 0.5 * material.uniaxial_range().lower] {
        let error = rig.step(bad).unwrap_err();
        assert!(matches!(error, TheoryError::StretchBeyondLocking { .. }), "{error}");
        let message = error.to_string();
        assert!(message.contains("locking") && message.contains("gent (Jm = 20)"), "{message}");
        assert_eq!(rig.prediction(), before);
    }
    println!("{}", rig.step(lock).unwrap_err());
    // The same through the rig's model seam.
    use stretch_rig::physics::model::{RigModel, TheoryModel};
    let mut model = TheoryModel::with_material(10.0, material).unwrap();
    let answer = model.step(0.5 * (co.lambda1 + co.lambda2)).unwrap();
    assert_eq!(answer.phase, Phase::Separated);
    assert_eq!(answer.tension, co.tension);
    let before = model.stretch();
    assert!(model.step(lock).unwrap_err().to_string().contains("locking"));
    assert_eq!(model.stretch(), before);
}

#[test]
fn a_law_theory_is_built_in_microseconds_far_and_about_a_millisecond_near_critical() {
    // Timing, printed (not a bench: the machine is shared); the bound only catches a regression
    // by orders of magnitude.
    for material in [Material::mooney_rivlin(0.5).unwrap(), Material::gent(10.0).unwrap()] {
        let gc = Theory::with_material(6.5, material).unwrap().critical().gamma;
        for (band, gammas) in [
            (
                "near-critical",
                stretch_rig::plot::logspace(1e-6, 1e-2, 200).map(|e| gc + e).collect::<Vec<_>>(),
            ),
            ("far", stretch_rig::plot::logspace(gc + 0.5, 100.0, 200).collect()),
        ] {
            let start = std::time::Instant::now();
            for &g in &gammas {
                std::hint::black_box(Theory::with_material(g, material).unwrap());
            }
            let us = start.elapsed().as_secs_f64() * 1e6 / gammas.len() as f64;
            println!("{material}: {band}: {us:.1} us per Theory::with_material");
            assert!(us < 5000.0, "{material} {band}: {us} us");
        }
    }
}
