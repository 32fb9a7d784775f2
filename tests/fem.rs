//! Verification of the axisymmetric finite-element cylinder (`src/physics/fem`): the analytic
//! tangent, homogeneous states against the theory, volume conservation, and bad input. Errors are
//! printed with their units (`cargo test --release --test fem -- --nocapture`).

use stretch_rig::physics::fem::{Cylinder, FemConfig, FemError, FemStep};
use stretch_rig::physics::theory;

fn rel(value: f64, reference: f64) -> f64 {
    ((value - reference) / reference).abs()
}

/// A smooth distortion that respects no symmetry of the homogeneous state (the constrained
/// boundary values are left alone by `perturb`).
fn distortion(size: f64, half_length: f64) -> impl Fn(f64, f64) -> (f64, f64) {
    move |r: f64, z: f64| {
        let t = std::f64::consts::PI * z / half_length;
        (size * r * (1.0 + 0.5 * t.cos() + 0.3 * (3.0 * t).sin()), size * (1.0 + r * r) * (2.0 * t).sin())
    }
}

#[test]
fn tangent_matches_central_differences_of_the_residual_on_a_distorted_state() {
    let config = FemConfig { axial_grading: 1.2, ..FemConfig::new(10.0, 5.0, 2, 3) };
    let mut cylinder = Cylinder::new(config).unwrap();
    cylinder.step_to(1.7).unwrap();
    cylinder.perturb(distortion(0.05, 2.5));
    // Distort the pressures too: every free unknown gets a deterministic offset.
    let mut x = cylinder.free_values();
    for (i, v) in x.iter_mut().enumerate() {
        *v += 0.01 * ((i as f64) * 0.7).sin();
    }
    cylinder.set_free_values(&x);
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
    println!(
        "{n} free unknowns: max |K - K_fd| = {worst:.2e}, max |K - K^T| = {asymmetry:.2e} \
         (entries up to {scale:.2e}; in pi mu a)"
    );
    assert!(worst < 1e-7 * scale, "tangent vs central differences: {worst:e} (scale {scale:e})");
    assert!(asymmetry < 1e-12 * scale, "tangent not symmetric: {asymmetry:e}");
}

/// Steps to `stretch`, distorts the state and relaxes it: Newton must come back to the
/// homogeneous state from a genuinely wrong start.
fn homogeneous(cylinder: &mut Cylinder, stretch: f64) -> FemStep {
    cylinder.step_to(stretch).unwrap_or_else(|e| panic!("step to {stretch}: {e}"));
    let half = 0.5 * cylinder.config().length;
    cylinder.perturb(distortion(0.02 / stretch.sqrt(), half));
    cylinder.relax().unwrap_or_else(|e| panic!("relax at {stretch}: {e}"))
}

#[test]
fn homogeneous_states_match_the_theory_in_the_convex_region() {
    println!(
        "Gamma  lambda  e''      |dT|/T     max|dr| [a]  dV/V       max|J-1|   Newton  energy err [pi mu a^2]"
    );
    // Gamma = 10 has its concave region (lambda_-, lambda_+) = (0.577, 2.75): 1.5 is inside it,
    // so the convex checks use 0.25, 0.5 (bead side) and 3.5, 6 (string side).
    for (gamma, stretches) in [(3.0, vec![0.25, 1.5, 6.0]), (10.0, vec![0.25, 0.5, 3.5, 6.0])] {
        let config = FemConfig { axial_grading: 1.1, ..FemConfig::new(gamma, 8.0, 3, 6) };
        let mut cylinder = Cylinder::new(config).unwrap();
        for &stretch in &stretches {
            let stiffness = theory::stiffness(gamma, stretch);
            assert!(stiffness > 0.0, "Gamma {gamma}, lambda {stretch} is not in the convex region");
            let step = homogeneous(&mut cylinder, stretch);
            let tension_error = rel(step.tension, theory::tension(gamma, stretch));
            let radius = 1.0 / stretch.sqrt();
            let radius_error =
                cylinder.surface().iter().map(|&(_, r)| (r - radius).abs()).fold(0.0, f64::max);
            let energy_error = (step.energy_per_length - (theory::energy(gamma, stretch) - 1.5)).abs();
            println!(
                "{gamma:<6} {stretch:<7} {stiffness:<8.3} {tension_error:<10.2e} {radius_error:<12.2e} \
                 {:<10.2e} {:<10.2e} {:<7} {energy_error:.2e}",
                step.volume.total_change, step.volume.max_j_error, step.newton.iterations
            );
            assert!(step.newton.iterations >= 2, "the distorted start must need real Newton work");
            assert!(tension_error < 1e-8, "tension {} vs {}", step.tension, theory::tension(gamma, stretch));
            assert!(radius_error < 1e-10, "surface radius off by {radius_error:e} a");
            assert!(energy_error < 1e-9 * theory::energy(gamma, stretch));
            assert!(step.volume.total_change.abs() < 1e-10 && step.volume.max_element_change < 1e-10);
        }
    }
}

#[test]
fn volume_is_conserved_through_a_large_distorted_solve() {
    // A strongly distorted start: Newton's iterates are far from homogeneous, and the converged
    // state conserves the volume of every element.
    let config = FemConfig::new(3.0, 6.0, 2, 8);
    let mut cylinder = Cylinder::new(config).unwrap();
    let v0 = cylinder.volume();
    cylinder.step_to(2.0).unwrap();
    cylinder.perturb(distortion(0.1, 3.0));
    let step = cylinder.relax().unwrap();
    let change = (cylinder.volume() - v0) / v0;
    println!(
        "dV/V0 = {change:.2e} (surface integral pi int r^2 dz, in pi a^3), per element {:.2e}, \
         max |J - 1| = {:.2e} (dimensionless), {} Newton iterations ({} damped)",
        step.volume.max_element_change,
        step.volume.max_j_error,
        step.newton.iterations,
        step.newton.damped_steps
    );
    assert!((v0 - 3.0).abs() < 1e-14, "reference volume pi a^2 L/2 = 3 pi a^3, got {v0}");
    assert!(change.abs() < 1e-10);
    assert!(step.volume.max_element_change < 1e-10);
    assert!(step.volume.max_j_error < 1e-10);
}

#[test]
fn bad_input_is_a_clear_error_and_keeps_the_state() {
    let mut cylinder = Cylinder::new(FemConfig::new(10.0, 6.0, 2, 4)).unwrap();
    let good = cylinder.step_to(3.5).unwrap();
    let state = cylinder.free_values();
    for bad in [f64::NAN, -2.0, 0.0, f64::INFINITY] {
        let error = cylinder.step_to(bad).expect_err("bad stretch must fail");
        println!("step_to({bad}): {error}");
        assert!(matches!(error, FemError::Invalid(_)), "{error:?}");
        assert!(error.to_string().contains("stretch"));
        assert_eq!(cylinder.stretch(), 3.5);
        assert_eq!(cylinder.free_values(), state);
    }
    // An inverted element is named with its position, and the state survives it.
    let mut inverted = state.clone();
    inverted.iter_mut().take(6).for_each(|v| *v = -5.0);
    cylinder.set_free_values(&inverted);
    let error = cylinder.relax().expect_err("inverted start");
    println!("inverted: {error}");
    assert!(matches!(error, FemError::InvertedElement { .. }), "{error:?}");
    assert!(error.to_string().contains("inverted element at (R, Z)"));
    cylinder.set_free_values(&state);
    let again = cylinder.step_to(3.5).unwrap();
    assert!(rel(again.tension, good.tension) < 1e-12);
    for config in [
        FemConfig::new(f64::NAN, 6.0, 2, 4),
        FemConfig::new(10.0, -1.0, 2, 4),
        FemConfig::new(10.0, 6.0, 0, 4),
        FemConfig { axial_grading: f64::NAN, ..FemConfig::new(10.0, 6.0, 2, 4) },
    ] {
        let error = Cylinder::new(config).err().expect("bad config must fail");
        println!("{config:?}: {error}");
    }
}

#[test]
fn a_phase_separated_state_at_gamma_10_first_look() {
    use stretch_rig::physics::theory::Theory;
    let gamma = 10.0;
    let theory = Theory::new(gamma).unwrap();
    let co = theory.coexistence().unwrap();
    println!(
        "theory: lambda1 {:.6} lambda2 {:.6} T* {:.6} pi mu a^2, A {:.6} a",
        co.lambda1, co.lambda2, co.tension, co.amplitude
    );
    let mean = 0.5 * (co.lambda1 + co.lambda2);
    let length = 40.0;
    let half = 0.5 * length;
    // The 1-D wall model on the same cylinder: the slowly-varying approximation of this state.
    let mut wall = stretch_rig::physics::wall1d::WallConfig::new(gamma);
    wall.length = Some(length);
    wall.mean_stretch = Some(mean);
    let wall = stretch_rig::physics::wall1d::solve(&wall).unwrap();
    let wall_state = wall.separated.wall.expect("the 1-D model separates at mid-plateau");
    let wall_amplitude = 1.0 / wall_state.lambda_bead.sqrt() - 1.0 / wall_state.lambda_string.sqrt();
    println!(
        "1-D wall model, L = {length} a: T {:.6} pi mu a^2, A {wall_amplitude:.6} a, lambda(0) {:.5}, lambda(L/2) {:.5}",
        wall.tension, wall_state.lambda_bead, wall_state.lambda_string
    );
    let homogeneous_energy = theory::energy(gamma, mean) - 1.5;
    for (nr, nz) in [(2, 40), (3, 80), (4, 160)] {
        let mut cylinder = Cylinder::new(FemConfig::new(gamma, length, nr, nz)).unwrap();
        let bead = (co.lambda2 - mean) / (co.lambda2 - co.lambda1) * half;
        let width = 1.0;
        let profile =
            |z: f64| co.lambda1 + (co.lambda2 - co.lambda1) * 0.5 * (1.0 + ((z - bead) / width).tanh());
        let t0 = std::time::Instant::now();
        let step = cylinder.solve_from_ansatz(mean, profile).unwrap_or_else(|e| panic!("{nr}x{nz}: {e}"));
        let amplitude = step.radius_max - step.radius_min;
        let axis = cylinder.axis_stretch();
        println!(
            "{nr}x{nz} ({} unknowns): T {:.6} (rel {:+.2e}), A {:.6} a (rel {:+.2e}), lambda(0) {:.5}, \
             lambda(L/2) {:.5}, max|J-1| {:.1e}, dV/V {:.1e}, {} Newton ({} damped), {:.0} ms",
            cylinder.free_unknowns(),
            step.tension,
            (step.tension - co.tension) / co.tension,
            amplitude,
            (amplitude - co.amplitude) / co.amplitude,
            axis[0].1,
            axis[axis.len() - 1].1,
            step.volume.max_j_error,
            step.volume.total_change,
            step.newton.iterations,
            step.newton.damped_steps,
            1e3 * t0.elapsed().as_secs_f64()
        );
        println!(
            "   energy {:.6} pi mu a^2 per length vs homogeneous {homogeneous_energy:.6}; A vs 1-D model {:+.2e}",
            step.energy_per_length,
            (amplitude - wall_amplitude) / wall_amplitude
        );
        assert!(amplitude > 0.5 * co.amplitude, "the state relaxed away from phase separation");
        assert!(step.energy_per_length < homogeneous_energy, "separated must be below the homogeneous state");
        assert!(rel(step.tension, co.tension) < 2e-3 && rel(amplitude, co.amplitude) < 0.15);
        assert!(step.volume.total_change.abs() < 1e-10);
        let stable = cylinder.is_stable().unwrap();
        println!("   stable: {stable}");
        assert!(stable, "the separated state at mid-plateau must be a stable equilibrium");
    }
}

#[test]
fn stability_test_agrees_with_the_theory_on_homogeneous_states() {
    // Gamma = 10: concave for 0.577 < lambda < 2.75. On a long cylinder the longest admissible
    // modulation (wavelength L) makes the homogeneous state unstable essentially wherever e'' < 0.
    let gamma = 10.0;
    let mut cylinder = Cylinder::new(FemConfig::new(gamma, 40.0, 2, 40)).unwrap();
    println!("lambda  e'' [pi mu a^2]  stable (FEM, Cholesky of the penalty-condensed stiffness)");
    for stretch in [0.3, 0.5, 0.7, 1.0, 1.5, 2.5, 3.0, 4.0, 6.0] {
        cylinder.step_to(stretch).unwrap();
        let stable = cylinder.is_stable().unwrap();
        let stiffness = theory::stiffness(gamma, stretch);
        println!("{stretch:<7} {stiffness:<15.4} {stable}");
        assert_eq!(stable, stiffness > 0.0, "lambda {stretch}: e'' = {stiffness}, FEM stable = {stable}");
    }
    // Gamma = 3 has no concave region: stable everywhere.
    let mut convex = Cylinder::new(FemConfig::new(3.0, 40.0, 2, 40)).unwrap();
    for stretch in [0.3, 1.0, 1.5, 3.0, 6.0] {
        convex.step_to(stretch).unwrap();
        assert!(convex.is_stable().unwrap(), "Gamma 3, lambda {stretch}");
    }
}

#[test]
fn fem_model_cycle_at_gamma_10_shows_the_hysteresis_loop() {
    use stretch_rig::physics::fem::rig::FemModel;
    use stretch_rig::physics::hysteresis::Phase;
    use stretch_rig::physics::model::RigModel;
    use stretch_rig::physics::theory::Theory;
    let gamma = 10.0;
    let theory = Theory::new(gamma).unwrap();
    let co = theory.coexistence().unwrap();
    let sp = theory.spinodals().unwrap();
    println!(
        "theory: lambda1 {:.4}, lambda_- {:.4}, lambda_+ {:.4}, lambda2 {:.4}, T* {:.5} pi mu a^2, A {:.5} a",
        co.lambda1, sp.lambda_minus, sp.lambda_plus, co.lambda2, co.tension, co.amplitude
    );
    let mut model = FemModel::new(FemConfig::new(gamma, 40.0, 2, 40)).unwrap();
    let t0 = std::time::Instant::now();
    let mut up: Vec<f64> = (0..=24).map(|i| 0.3 + 0.2 * i as f64).collect();
    up.retain(|&s| s <= 5.0);
    let down: Vec<f64> = up.iter().rev().skip(1).copied().collect();
    let mut first_separated_up = None;
    let mut first_homogeneous_down = None;
    let mut plateau_tension = None;
    let mut drop_up = None;
    let mut jump_down = None;
    let mut plateau_tension_down = None;
    let mut loading = true;
    println!("stretch  phase         tension [pi mu a^2]  amplitude [a]  jumps");
    for &stretch in up.iter().chain(&down) {
        if stretch == *up.last().unwrap() {
            loading = false;
        }
        let a = model.step(stretch).unwrap_or_else(|e| panic!("{e}"));
        let jumps = model.last_report().unwrap().jumps;
        println!("{stretch:<8.2} {:<13} {:<20.6} {:<14.5} {jumps}", a.phase.as_str(), a.tension, a.amplitude);
        if loading && a.phase == Phase::Separated && first_separated_up.is_none() {
            first_separated_up = Some(stretch);
        }
        if !loading && a.phase == Phase::Separated {
            first_homogeneous_down = None;
        }
        if !loading && a.phase == Phase::Homogeneous && first_homogeneous_down.is_none() && stretch < 2.0 {
            first_homogeneous_down = Some(stretch);
        }
        if (stretch - 2.5).abs() < 1e-9 && a.phase == Phase::Separated {
            if loading {
                plateau_tension = Some(a.tension);
            } else {
                plateau_tension_down = Some(a.tension);
            }
        }
        if loading && first_separated_up.is_some() && a.phase == Phase::Homogeneous && drop_up.is_none() {
            drop_up = Some(stretch);
        }
        if !loading && a.phase == Phase::Separated && jump_down.is_none() {
            jump_down = Some(stretch);
        }
    }
    println!(
        "cycle: {:.2} s; separated on loading from {first_separated_up:?}, homogeneous again on unloading at {first_homogeneous_down:?}",
        t0.elapsed().as_secs_f64()
    );
    let up_jump = first_separated_up.expect("separates on loading");
    assert!(
        up_jump > sp.lambda_minus - 1e-9 && up_jump < sp.lambda_minus + 0.25,
        "loading jump at {up_jump}"
    );
    let tension = plateau_tension.expect("separated at 2.5");
    assert!(rel(tension, co.tension) < 2e-3, "plateau tension {tension} vs {}", co.tension);
    // The finite cylinder's early drop: homogeneous again before lambda2 on loading.
    let drop = drop_up.expect("the string takes over on loading");
    assert!(drop < co.lambda2, "drop at {drop}, lambda2 {}", co.lambda2);
    // Unloading separates again just below lambda_+ (the first command past the spinodal).
    let down = jump_down.expect("separates on unloading");
    assert!(down <= sp.lambda_plus && down > sp.lambda_plus - 0.25, "unloading jump at {down}");
    // The separated branch is the same state whichever way it is reached.
    let tension_down = plateau_tension_down.expect("separated at 2.5 on unloading");
    println!(
        "early drop at {drop} (lambda2 {:.4}), unloading jump at {down} (lambda_+ {:.4}); T(2.5) loading \
         {tension:.9}, unloading {tension_down:.9} pi mu a^2 (theory T* {:.6})",
        co.lambda2, sp.lambda_plus, co.tension
    );
    assert!(rel(tension_down, tension) < 1e-8);
    // The state is kept across a bad command.
    let before = model.stretch();
    assert!(model.step(f64::NAN).is_err());
    assert_eq!(model.stretch(), before);
}

#[test]
fn fem_model_below_the_critical_point_never_separates() {
    use stretch_rig::physics::fem::rig::FemModel;
    use stretch_rig::physics::hysteresis::Phase;
    use stretch_rig::physics::model::RigModel;
    let gamma = 3.0;
    let mut model = FemModel::new(FemConfig::new(gamma, 40.0, 2, 40)).unwrap();
    let mut worst: f64 = 0.0;
    for stretch in [0.3, 0.6, 1.0, 1.5, 2.5, 4.0, 5.0, 2.0, 0.4] {
        let a = model.step(stretch).unwrap();
        assert_eq!(a.phase, Phase::Homogeneous, "Gamma 3 at {stretch}");
        worst = worst.max(rel(a.tension, theory::tension(gamma, stretch)));
        assert!(a.newton_iterations >= 1 && a.profile.as_ref().is_some_and(|p| p.z.len() == p.radius.len()));
    }
    println!("Gamma 3 cycle: homogeneous throughout, worst |dT|/T = {worst:.2e} (T in pi mu a^2)");
    assert!(worst < 1e-8);
}

#[test]
fn plateau_amplitude_converges_to_the_theory_as_the_cylinder_grows() {
    // Mid-plateau at Gamma = 10; the bead's plateau decay length is ~5 a, so a 40 a cylinder has
    // a bead far from uniform, and 200 a is close to the infinite cylinder.
    use stretch_rig::physics::theory::Theory;
    let co = Theory::new(10.0).unwrap().coexistence().unwrap();
    let mid = 0.5 * (co.lambda1 + co.lambda2);
    let mut errors = Vec::new();
    println!("L [a]  mesh     A [a]      A/A_th - 1   T/T* - 1     stable  Newton  ms");
    for (length, nr, nz, width) in [(40.0, 3, 80, 1.0), (100.0, 3, 200, 0.8), (200.0, 3, 400, 0.8)] {
        let mut cylinder = Cylinder::new(FemConfig::new(10.0, length, nr, nz)).unwrap();
        let bead = (co.lambda2 - mid) / (co.lambda2 - co.lambda1) * 0.5 * length;
        let t0 = std::time::Instant::now();
        let step = cylinder
            .solve_from_ansatz(mid, |z: f64| {
                co.lambda1 + (co.lambda2 - co.lambda1) * 0.5 * (1.0 + ((z - bead) / width).tanh())
            })
            .unwrap_or_else(|e| panic!("L {length}: {e}"));
        let amplitude = step.radius_max - step.radius_min;
        let stable = cylinder.is_stable().unwrap();
        let error = (amplitude - co.amplitude) / co.amplitude;
        println!(
            "{length:<6} {nr}x{nz:<6} {amplitude:<10.6} {error:<+12.2e} {:<+12.2e} {stable:<7} {:<7} {:.0}",
            (step.tension - co.tension) / co.tension,
            step.newton.iterations,
            1e3 * t0.elapsed().as_secs_f64()
        );
        assert!(stable);
        assert!(step.volume.total_change.abs() < 1e-10);
        errors.push(error.abs());
    }
    assert!(errors[0] > errors[1] && errors[1] > errors[2], "amplitude error must fall with L: {errors:?}");
    assert!(errors[1] < 1e-2 && errors[2] < 1e-3, "{errors:?}");
}
