//! Verification of the axisymmetric finite-element cylinder (`src/physics/fem`): the analytic
//! tangent, homogeneous states against the theory, volume conservation, and bad input. Errors are
//! printed with their units (`cargo test --release --test fem -- --nocapture`).

mod fem_support;

use fem_support::{distortion, rel};

use stretch_rig::physics::fem::{Cylinder, FemConfig, FemError, FemStep};
use stretch_rig::physics::theory;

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
    let n = x.len();
    let (worst, asymmetry, scale) = fem_support::tangent_errors(&mut cylinder);
    println!(
        "{n} free unknowns: max |K - K_fd| = {worst:.2e}, max |K - K^T| = {asymmetry:.2e} \
         (entries up to {scale:.2e}; in pi mu a)"
    );
    assert!(worst < 1e-7 * scale, "tangent vs central differences: {worst:e} (scale {scale:e})");
    assert!(asymmetry < 1e-12 * scale, "tangent not symmetric: {asymmetry:e}");
    // The volume stabilisation `kappa (J - 1)^2` of long string elements, on every element of
    // this distorted state (where `J != 1`, so its gradient and Hessian terms all count).
    let elements = cylinder.config().radial_elements * cylinder.config().axial_elements;
    cylinder.set_stabilisation((0..elements).map(|e| 50.0 + e as f64).collect()).unwrap();
    let (worst, asymmetry, scale) = fem_support::tangent_errors(&mut cylinder);
    println!(
        "stabilised (kappa 50-55 mu): max |K - K_fd| = {worst:.2e}, max |K - K^T| = {asymmetry:.2e} (scale {scale:.2e})"
    );
    assert!(worst < 1e-7 * scale, "stabilised tangent vs central differences: {worst:e} (scale {scale:e})");
    assert!(asymmetry < 1e-12 * scale, "stabilised tangent not symmetric: {asymmetry:e}");
    assert!(cylinder.set_stabilisation(vec![1.0; elements + 1]).is_err(), "one value per element");
    assert!(cylinder.set_stabilisation(vec![f64::NAN; elements]).is_err(), "finite values");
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

/// What a loading-unloading cycle of the FEM rig showed.
struct Cycle {
    /// First separated command on loading, first separated command on unloading.
    jump_up: f64,
    jump_down: f64,
    /// First homogeneous command on loading after the separation (the finite wall's early drop).
    drop_up: f64,
    /// Mid-plateau tension on loading and unloading, in pi mu a^2.
    plateau_up: f64,
    plateau_down: f64,
    commands: usize,
    seconds: f64,
    /// Jumps over the cycle, and those the arc-length continuation could not make.
    jumps: usize,
    ansatz_jumps: usize,
}

/// A cycle from `from` to `to` and back in commands of `step`, on the 2 x 40 mesh of a 40 a
/// cylinder (the solver node's fidelity); prints every command.
fn fem_cycle(gamma: f64, from: f64, to: f64, step: f64, plateau_at: f64) -> Cycle {
    use stretch_rig::physics::fem::rig::FemModel;
    use stretch_rig::physics::hysteresis::Phase;
    use stretch_rig::physics::model::RigModel;
    let mut model = FemModel::new(FemConfig::new(gamma, 40.0, 2, 40)).unwrap();
    let count = ((to - from) / step).round() as usize;
    let up: Vec<f64> = (0..=count).map(|i| from + step * i as f64).collect();
    let down: Vec<f64> = up.iter().rev().skip(1).copied().collect();
    let (mut jump_up, mut jump_down, mut drop_up) = (None, None, None);
    let (mut plateau_up, mut plateau_down) = (None, None);
    let (mut jumps, mut ansatz_jumps) = (0, 0);
    println!("Gamma {gamma}: stretch  phase         tension [pi mu a^2]  amplitude [a]  jumps  Newton");
    let t0 = std::time::Instant::now();
    for (i, &stretch) in up.iter().chain(&down).enumerate() {
        let loading = i < up.len();
        let a = model.step(stretch).unwrap_or_else(|e| panic!("Gamma {gamma}, {stretch}: {e}"));
        let report = model.last_report().unwrap();
        jumps += report.jumps;
        ansatz_jumps += report.ansatz_jumps;
        println!(
            "          {stretch:<8.3} {:<13} {:<20.6} {:<14.5} {:<6} {}",
            a.phase.as_str(),
            a.tension,
            a.amplitude,
            report.jumps,
            report.newton_iterations
        );
        let separated = a.phase == Phase::Separated;
        if loading && separated && jump_up.is_none() {
            jump_up = Some(stretch);
        }
        if loading && jump_up.is_some() && !separated && drop_up.is_none() {
            drop_up = Some(stretch);
        }
        if !loading && separated && jump_down.is_none() {
            jump_down = Some(stretch);
        }
        if (stretch - plateau_at).abs() < 1e-9 && separated {
            if loading {
                plateau_up = Some(a.tension);
            } else {
                plateau_down = Some(a.tension);
            }
        }
    }
    // The state is kept across a bad command.
    let before = model.stretch();
    assert!(model.step(f64::NAN).is_err());
    assert_eq!(model.stretch(), before);
    Cycle {
        jump_up: jump_up.expect("separates on loading"),
        jump_down: jump_down.expect("separates on unloading"),
        drop_up: drop_up.expect("the string takes over on loading"),
        plateau_up: plateau_up.expect("separated mid-plateau on loading"),
        plateau_down: plateau_down.expect("separated mid-plateau on unloading"),
        commands: up.len() + down.len(),
        seconds: t0.elapsed().as_secs_f64(),
        jumps,
        ansatz_jumps,
    }
}

/// Acceptance (b), (c): the subcritical hysteresis loop at Gamma = 10 and 8.
fn check_cycle(gamma: f64, step: f64) {
    use stretch_rig::physics::theory::Theory;
    let theory = Theory::new(gamma).unwrap();
    let co = theory.coexistence().unwrap();
    let sp = theory.spinodals().unwrap();
    // The command nearest the middle of the plateau.
    let mid = 0.3 + step * ((0.5 * (co.lambda1 + co.lambda2) - 0.3) / step).round();
    let c = fem_cycle(gamma, 0.3, 5.0, step, mid);
    let plateau_error = (c.plateau_up - co.tension) / co.tension;
    println!(
        "Gamma {gamma}: {} commands in {:.2} s ({:.0} ms per command); loading jump at {} (lambda_- {:.4}), \
         early drop at {} (lambda2 {:.4}), unloading jump at {} (lambda_+ {:.4}); T({mid}) {:.6} \
         pi mu a^2, vs T* {:+.2e}, loading vs unloading {:.1e}",
        c.commands,
        c.seconds,
        1e3 * c.seconds / c.commands as f64,
        c.jump_up,
        sp.lambda_minus,
        c.drop_up,
        co.lambda2,
        c.jump_down,
        sp.lambda_plus,
        c.plateau_up,
        plateau_error,
        rel(c.plateau_down, c.plateau_up)
    );
    // Loading stays homogeneous (metastable) up to the spinodal and separates at the first
    // command past it; unloading likewise at lambda_+.
    assert!(
        c.jump_up > sp.lambda_minus && c.jump_up <= sp.lambda_minus + step + 1e-9,
        "loading jump at {}",
        c.jump_up
    );
    assert!(
        c.jump_down < sp.lambda_plus && c.jump_down >= sp.lambda_plus - step - 1e-9,
        "unloading jump at {}",
        c.jump_down
    );
    // The finite cylinder's early drop: homogeneous again before lambda2 on loading.
    assert!(c.drop_up < co.lambda2 && c.drop_up > sp.lambda_plus, "drop at {}", c.drop_up);
    assert!(plateau_error.abs() < 1e-3, "plateau tension {} vs T* {}", c.plateau_up, co.tension);
    // The separated branch is the same state whichever way it is reached.
    assert!(rel(c.plateau_down, c.plateau_up) < 1e-8);
    // Every jump (the loading and unloading separations, the early drop, the bead vanishing on
    // unloading) was made by following the equilibrium curve, none from the ansatz.
    println!("Gamma {gamma}: {} jumps, {} from the ansatz", c.jumps, c.ansatz_jumps);
    assert!(c.jumps >= 4 && c.ansatz_jumps == 0, "{} jumps, {} from the ansatz", c.jumps, c.ansatz_jumps);
}

#[test]
fn fem_model_cycle_at_gamma_10_shows_the_hysteresis_loop() {
    check_cycle(10.0, 0.2);
}

#[test]
fn fem_model_cycle_at_gamma_8_shows_the_hysteresis_loop() {
    check_cycle(8.0, 0.2);
}

/// The direct separation from the continuum wall lands on the state the arc-length continuation
/// reaches: the same answers, command by command, over the cycle (the loading and unloading
/// separations, the early drop, the bead vanishing).
#[test]
fn direct_separation_lands_where_the_continuation_does() {
    use stretch_rig::physics::fem::rig::FemModel;
    use stretch_rig::physics::model::RigModel;
    for gamma in [8.0, 10.0] {
        let up: Vec<f64> = (0..=23).map(|i| 0.3 + 0.2 * i as f64).collect();
        let commands: Vec<f64> = up.iter().chain(up.iter().rev().skip(1)).copied().collect();
        let run = |direct: bool| {
            let mut model =
                FemModel::new(FemConfig::new(gamma, 40.0, 2, 40)).unwrap().with_direct_jumps(direct);
            let mut direct_jumps = 0;
            let answers: Vec<_> = commands
                .iter()
                .map(|&s| {
                    let a = model.step(s).unwrap_or_else(|e| panic!("Gamma {gamma}, {s}: {e}"));
                    direct_jumps += model.last_report().unwrap().direct_jumps;
                    a
                })
                .collect();
            (answers, direct_jumps)
        };
        let t0 = std::time::Instant::now();
        let (direct, count) = run(true);
        let t_direct = t0.elapsed().as_secs_f64();
        let t0 = std::time::Instant::now();
        let (followed, none) = run(false);
        let t_followed = t0.elapsed().as_secs_f64();
        let (mut worst_t, mut worst_a): (f64, f64) = (0.0, 0.0);
        for ((a, b), s) in direct.iter().zip(&followed).zip(&commands) {
            assert_eq!(a.phase, b.phase, "Gamma {gamma}, stretch {s}");
            worst_t = worst_t.max(rel(a.tension, b.tension));
            worst_a = worst_a.max((a.amplitude - b.amplitude).abs());
        }
        println!(
            "Gamma {gamma}: {count} direct separations ({t_direct:.2} s) vs the continuation ({t_followed:.2} s): \
             largest difference T {worst_t:.1e} (relative), A {worst_a:.1e} a"
        );
        assert!(count >= 2 && none == 0, "{count} direct separations");
        assert!(worst_t < 1e-9 && worst_a < 1e-8, "T {worst_t:e}, A {worst_a:e}");
    }
}

/// The unloading separation of a long cylinder (Gamma 10, L = 400 a, accuracy 1e-3, the bench's
/// `length400` case): the homogeneous string past its spinodal (2.75) separates directly, from
/// the continuum wall whose dividing surface the lever rule places. With its centre placed there
/// instead (0.46 a off), Newton did not converge on this cylinder (the wall's place is its
/// softest mode), and the command ran for minutes through the continuation, retries and the
/// ansatz fallback (over 150 s; docs/fem.md, "bench stiff").
/// Prints a separated answer and checks that the direct separation made it (no arc-length
/// continuation, no ansatz jump) within the accuracy by its estimate.
fn separated_directly(
    label: &str,
    a: &stretch_rig::physics::model::StepAnswer,
    model: &stretch_rig::physics::fem::rig::FemModel,
    accuracy: f64,
    co: &theory::Coexistence,
    seconds: f64,
) {
    let report = model.last_report().unwrap();
    let e = a.error_estimate.unwrap();
    println!(
        "{label}: {:?}, T {:.8} (T* {:.8}, {:+.1e}), A {:.6} (A* {:.6}), bead {:.4}, estimate {e:?}; direct {} \
         arcs {} ansatz {}; {seconds:.2} s",
        a.phase,
        a.tension,
        co.tension,
        a.tension / co.tension - 1.0,
        a.amplitude,
        co.amplitude,
        a.bead_fraction,
        report.direct_jumps,
        report.arcs.len(),
        report.ansatz_jumps,
    );
    assert_eq!(a.phase, stretch_rig::physics::hysteresis::Phase::Separated);
    assert!(report.direct_jumps == 1 && report.arcs.is_empty() && report.ansatz_jumps == 0, "{report:?}");
    assert!(e.tension <= accuracy * a.tension.abs() && e.amplitude <= accuracy * a.amplitude, "{e:?}");
}

#[test]
fn a_long_string_separates_directly_on_unloading() {
    use stretch_rig::physics::continuum_wall::ContinuumWall;
    use stretch_rig::physics::fem::rig::FemModel;
    use stretch_rig::physics::hysteresis::Phase;
    use stretch_rig::physics::model::RigModel;
    use stretch_rig::physics::theory::{GradientCoefficient, Theory};
    let (gamma, length, accuracy) = (10.0, 400.0, 1e-3);
    let co = Theory::new(gamma).unwrap().coexistence().unwrap();
    // The start the direct separation solves from has the mean it is placed for, with both
    // phases at their binodals: the dividing surface holds the lever rule (to the table's and
    // the quadrature's accuracy).
    let wall = ContinuumWall::new(gamma, GradientCoefficient::NeoHookean).unwrap();
    let (half, mean) = (0.5 * length, 2.67456);
    let centre = wall.centre_for(mean, half);
    let n = 200_000;
    let profile_mean =
        (0..n).map(|i| wall.stretch_at((i as f64 + 0.5) * half / n as f64 - centre)).sum::<f64>() / n as f64;
    println!(
        "dividing surface {:.4} a from the centre; profile mean {profile_mean:.8} for {mean}",
        wall.dividing_surface()
    );
    assert!((profile_mean - mean).abs() < 1e-6, "profile mean {profile_mean} for {mean}");
    assert!(wall.dividing_surface() < -0.1 * wall.l_wall, "the profile reaches the string slowly");
    let mut model = FemModel::adaptive(gamma, length, accuracy).unwrap();
    let t0 = std::time::Instant::now();
    // Through the plateau to the homogeneous string, then down to its metastable end.
    for s in [0.6, 1.2, 2.4, 3.6, 4.8, 5.394] {
        model.step(s).unwrap_or_else(|e| panic!("stretch {s}: {e}"));
    }
    let string = model.step(2.804).unwrap();
    assert_eq!(string.phase, Phase::Homogeneous, "the string is metastable above its spinodal");
    let t1 = std::time::Instant::now();
    let a = model.step(mean).unwrap_or_else(|e| panic!("stretch {mean}: {e}"));
    let seconds = t1.elapsed().as_secs_f64();
    let lever = (co.lambda2 - mean) / (co.lambda2 - co.lambda1);
    println!("lever rule {lever:.4}; {:.2} s in all", t0.elapsed().as_secs_f64());
    separated_directly(&format!("L {length} a, stretch {mean}"), &a, &model, accuracy, &co, seconds);
    assert!(rel(a.tension, co.tension) < 1e-5, "T {} vs T* {}", a.tension, co.tension);
    assert!((a.amplitude / co.amplitude - 1.0).abs() < 1e-3, "A {} vs A* {}", a.amplitude, co.amplitude);
    assert!((a.bead_fraction - lever).abs() < 0.01, "bead {} vs the lever rule {lever}", a.bead_fraction);
}

/// Gamma 50: the loading separation the 1-D wall cannot start (every Newton step from it folds
/// the surface) is reached along the continuation in `Gamma` from Gamma 20, directly (no
/// arc-length continuation, no ansatz jump), where the stability test says, stable and within
/// the accuracy, with the plateau tension at its finite-`L` offset below `T*` (6.0e-3 in the
/// bench stiff cycle) and the string at the grip.
#[test]
fn a_stiff_cylinder_separates_along_gamma() {
    use stretch_rig::physics::fem::rig::FemModel;
    use stretch_rig::physics::model::RigModel;
    use stretch_rig::physics::theory::Theory;
    let (gamma, length, accuracy) = (50.0, 40.0, 1e-3);
    let theory = Theory::new(gamma).unwrap();
    let co = theory.coexistence().unwrap();
    let mut model = FemModel::adaptive(gamma, length, accuracy).unwrap();
    let t0 = std::time::Instant::now();
    let a = model.step(0.64).unwrap_or_else(|e| panic!("stretch 0.64: {e}"));
    let seconds = t0.elapsed().as_secs_f64();
    separated_directly(&format!("Gamma {gamma}, stretch 0.64"), &a, &model, accuracy, &co, seconds);
    let offset = a.tension / co.tension - 1.0;
    assert!((-1e-2..0.0).contains(&offset), "T {} vs T* {}", a.tension, co.tension);
    assert!(a.amplitude > 0.5 * co.amplitude && a.amplitude < co.amplitude, "A {}", a.amplitude);
    assert!(a.bead_fraction > 0.9, "the string is short on loading: bead {}", a.bead_fraction);
}

/// Gamma 50, L 40 a, loading in commands 0.5 apart (the spacing of `bench accuracy --gamma 50`):
/// the homogeneous string is metastable from 8.6 to the plateau's end at 18.9, so a separated
/// branch lost in a long sub-step could land on it. The finite cylinder's separated branch goes
/// on to its fold near 14.7 (steps of 0.1 follow it to 14.67); before the retry in finer steps a
/// sub-step of 0.5 lost it at 11.7 to 13.7, with the bead 40-30% of the cylinder long.
#[test]
fn a_stiff_separated_branch_is_followed_to_its_fold_in_long_commands() {
    use stretch_rig::physics::fem::rig::FemModel;
    use stretch_rig::physics::hysteresis::Phase;
    use stretch_rig::physics::model::RigModel;
    let mut model = FemModel::adaptive(50.0, 40.0, 1e-3).unwrap();
    let mut tension = f64::INFINITY;
    for stretch in [11.15, 11.65, 12.16, 12.66, 13.16, 13.67, 14.17] {
        let a = model.step(stretch).unwrap_or_else(|e| panic!("stretch {stretch}: {e}"));
        println!(
            "stretch {stretch}: {} T {:.6} A {:.4} bead {:.3}",
            a.phase.as_str(),
            a.tension,
            a.amplitude,
            a.bead_fraction
        );
        assert_eq!(a.phase, Phase::Separated, "stretch {stretch}: the bead is lost before the fold");
        // The finite cylinder's branch: the tension falls towards the fold.
        assert!(a.tension < tension, "stretch {stretch}: T {} after {tension}", a.tension);
        tension = a.tension;
    }
}

#[test]
fn fem_model_below_the_critical_point_never_separates() {
    // Acceptance (e): Gamma < sqrt(32) = 5.657 has a convex energy; 5.6 is just below the
    // critical point (the softest case), 3 far below.
    use stretch_rig::physics::fem::rig::FemModel;
    use stretch_rig::physics::hysteresis::Phase;
    use stretch_rig::physics::model::RigModel;
    for gamma in [3.0, 5.6] {
        let mut model = FemModel::new(FemConfig::new(gamma, 40.0, 2, 40)).unwrap();
        let mut worst: f64 = 0.0;
        let mut widest: f64 = 0.0;
        for stretch in [0.3, 0.6, 1.0, 1.2, 1.5, 2.5, 4.0, 5.0, 2.0, 1.3, 0.4] {
            let a = model.step(stretch).unwrap();
            assert_eq!(a.phase, Phase::Homogeneous, "Gamma {gamma} at {stretch}");
            worst = worst.max(rel(a.tension, theory::tension(gamma, stretch)));
            let profile = a.profile.as_ref().unwrap();
            let (lo, hi) =
                profile.radius.iter().fold((f64::INFINITY, 0.0f64), |(l, h), &r| (l.min(r), h.max(r)));
            widest = widest.max(hi - lo);
            let p0 = stretch_rig::physics::fem::homogeneous_pressure(gamma, stretch);
            let dp = profile.pressure.iter().map(|p| (p - p0).abs()).fold(0.0, f64::max);
            assert!(
                profile.pressure.len() == profile.z.len() && dp < 1e-9 * p0,
                "axis pressure off by {dp:e} mu"
            );
            assert!(a.newton_iterations >= 1 && profile.z.len() == profile.radius.len());
        }
        println!(
            "Gamma {gamma} cycle: homogeneous throughout, worst |dT|/T = {worst:.2e} (T in pi mu a^2), \
             largest radius variation {widest:.1e} a"
        );
        assert!(worst < 1e-8 && widest < 1e-8);
    }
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

#[test]
fn path_following_through_the_loading_jump_does_not_depend_on_the_imperfection() {
    // Issue part 2: the arc-length continuation follows the curve of the imperfect problem from
    // the last stable homogeneous state, through the folds, to the first stable state beyond the
    // target, and solves the perfect problem there: the same state for every imperfection size.
    use stretch_rig::physics::fem::arclength::IMPERFECTION;
    let gamma = 10.0;
    let mut answers = Vec::new();
    for epsilon in [0.3 * IMPERFECTION, IMPERFECTION, 3.0 * IMPERFECTION] {
        let mut cylinder = Cylinder::new(FemConfig::new(gamma, 40.0, 2, 40)).unwrap();
        cylinder.step_to(0.6).unwrap();
        assert!(cylinder.is_stable().unwrap(), "homogeneous at 0.6 is metastable");
        // The homogeneous state at 0.7 is a saddle (past the finite cylinder's spinodal).
        let mut saddle = Cylinder::new(FemConfig::new(gamma, 40.0, 2, 40)).unwrap();
        saddle.step_to(0.7).unwrap();
        assert!(!saddle.is_stable().unwrap());
        let (step, arc) = cylinder.continue_to_stable(0.7, epsilon).unwrap();
        let amplitude = step.radius_max - step.radius_min;
        println!(
            "epsilon {epsilon:.1e} mu: {arc}; T {:.12} pi mu a^2, A {amplitude:.12} a, stable {}",
            step.tension,
            cylinder.is_stable().unwrap()
        );
        assert!(cylinder.is_stable().unwrap() && amplitude > 0.5, "a stable separated state");
        assert!(arc.folds >= 2, "through the fold near c1 and the one near f1");
        assert_eq!(cylinder.stretch(), 0.7);
        answers.push((step.tension, amplitude, cylinder.surface()));
    }
    for (t, a, surface) in &answers[1..] {
        let (t0, a0, s0) = &answers[0];
        let surface_error = surface.iter().zip(s0).map(|(p, q)| (p.1 - q.1).abs()).fold(0.0f64, f64::max);
        println!(
            "vs the smallest epsilon: dT {:.1e} pi mu a^2, dA {:.1e} a, surface {surface_error:.1e} a",
            t - t0,
            a - a0
        );
        assert!((t - t0).abs() < 1e-10 && (a - a0).abs() < 1e-10 && surface_error < 1e-10);
    }
}

#[test]
fn separated_state_is_independent_of_the_ansatz_width() {
    // Tanh starts of different widths (0.8 a to 2 a; the 1-D model's l_wall / 2 is 0.79 a)
    // converge to the same stable state: Newton directly from the narrow ones, the
    // pseudo-transient continuation (then Newton) from the wide ones.
    use stretch_rig::physics::theory::Theory;
    let gamma = 10.0;
    let co = Theory::new(gamma).unwrap().coexistence().unwrap();
    let length = 40.0;
    let mid = 0.5 * (co.lambda1 + co.lambda2);
    let bead = (co.lambda2 - mid) / (co.lambda2 - co.lambda1) * 0.5 * length;
    let mut states = Vec::new();
    for width in [0.8, 1.0, 1.6, 2.0] {
        let mut cylinder = Cylinder::new(FemConfig::new(gamma, length, 2, 40)).unwrap();
        let step = cylinder
            .solve_from_ansatz(mid, |z: f64| {
                co.lambda1 + (co.lambda2 - co.lambda1) * 0.5 * (1.0 + ((z - bead) / width).tanh())
            })
            .unwrap_or_else(|e| panic!("width {width}: {e}"));
        assert!(cylinder.is_stable().unwrap());
        println!(
            "width {width} a: T {:.12} pi mu a^2, A {:.12} a, {} Newton ({} damped)",
            step.tension,
            step.radius_max - step.radius_min,
            step.newton.iterations,
            step.newton.damped_steps
        );
        states.push((cylinder.surface(), cylinder.axis_stretch(), step.tension));
    }
    let a = &states[0];
    for b in &states[1..] {
        let surface =
            a.0.iter().zip(&b.0).map(|(p, q)| (p.0 - q.0).abs().max((p.1 - q.1).abs())).fold(0.0, f64::max);
        let axis = a.1.iter().zip(&b.1).map(|(p, q)| (p.1 - q.1).abs()).fold(0.0, f64::max);
        println!(
            "vs width 0.8 a: max surface difference {surface:.1e} a, on-axis stretch {axis:.1e}, tension \
             {:.1e} pi mu a^2",
            (a.2 - b.2).abs()
        );
        assert!(surface < 1e-8 && axis < 1e-8 && (a.2 - b.2).abs() < 1e-8);
    }
}

#[test]
fn domain_wall_profiles_match_the_1d_model_and_the_tanh_law() {
    // Acceptance (d): the wall at mid-plateau, started from the exact continuum wall of the 1-D
    // model; the cylinder is long enough for bead and string to reach their plateaus
    // (L >= 12 l_wall) and the mesh puts about 8 elements across the wall.
    use stretch_rig::physics::theory::{GradientCoefficient, Theory, near_critical};
    use stretch_rig::physics::wall1d::{ContinuumWall, WallConfig, solve};
    println!(
        "Gamma  L [a]  mesh    l_wall FEM  1-D (same L)  continuum  tanh law  FEM/1-D - 1  FEM/cont - 1  \
         FEM/tanh - 1  max|dlambda| FEM vs 1-D"
    );
    for gamma in [5.8, 6.0, 7.0, 8.0, 10.0] {
        let theory = Theory::new(gamma).unwrap();
        let co = theory.coexistence().unwrap();
        let continuum = ContinuumWall::new(gamma, GradientCoefficient::NeoHookean).unwrap();
        let tanh = near_critical::wall_length(theory.eps(), GradientCoefficient::NeoHookean);
        let length = (12.0 * continuum.l_wall).max(40.0);
        let nz = ((0.5 * length / continuum.l_wall * 8.0).ceil() as usize).max(40);
        let mid = 0.5 * (co.lambda1 + co.lambda2);
        let mut config = WallConfig::new(gamma);
        config.length = Some(length);
        config.mean_stretch = Some(mid);
        let wall = solve(&config).unwrap();
        let wall_state = wall.separated.wall.as_ref().expect("the 1-D model separates at mid-plateau");
        let bead = wall_state.position;
        let mut cylinder = Cylinder::new(FemConfig::new(gamma, length, 2, nz)).unwrap();
        let step = cylinder
            .solve_from_ansatz(mid, |z: f64| continuum.stretch_at(z - bead))
            .unwrap_or_else(|e| panic!("Gamma {gamma}: {e}"));
        assert!(cylinder.is_stable().unwrap(), "Gamma {gamma}: the separated state must be stable");
        let axis = cylinder.axis_stretch();
        let fem = cylinder.wall_length().expect("a separated state has a wall");
        // The FEM on-axis stretch against the 1-D model's profile on the same cylinder.
        let profile = &wall.separated.profile;
        let deviation = axis
            .iter()
            .map(|&(z, l)| {
                let k = profile.z.partition_point(|&zk| zk <= z).clamp(1, profile.z.len() - 1);
                let t = (z - profile.z[k - 1]) / (profile.z[k] - profile.z[k - 1]);
                let l1 = profile.stretch[k - 1] + t * (profile.stretch[k] - profile.stretch[k - 1]);
                (l - l1).abs()
            })
            .fold(0.0, f64::max);
        println!(
            "{gamma:<6} {length:<6.0} 2x{nz:<5} {fem:<11.4} {:<13.4} {:<10.4} {tanh:<9.4} {:<+12.2e} {:<+13.2e} \
             {:<+13.2e} {deviation:.2e} (gap {:.3}; T {:+.1e} vs T*)",
            wall_state.l_wall,
            continuum.l_wall,
            fem / wall_state.l_wall - 1.0,
            fem / continuum.l_wall - 1.0,
            fem / tanh - 1.0,
            co.lambda2 - co.lambda1,
            (step.tension - co.tension) / co.tension
        );
        // The 1-D model is the slowly-varying limit: it must agree best near the critical
        // point, where the wall is long against the radius, and within 20% at Gamma = 10.
        assert!(
            (fem / wall_state.l_wall - 1.0).abs() < 0.2,
            "Gamma {gamma}: l_wall {fem} vs 1-D {}",
            wall_state.l_wall
        );
    }
}

/// Every number of an answer is finite (no NaN reaches the rig).
fn finite(a: &stretch_rig::physics::model::StepAnswer) -> bool {
    let p = a.profile.as_ref().expect("the FEM answers with a profile");
    [a.stretch, a.tension, a.amplitude, a.bead_fraction, a.residual].iter().all(|v| v.is_finite())
        && p.pressure.len() == p.z.len()
        && p.z.iter().chain(&p.radius).chain(&p.stretch).chain(&p.pressure).all(|v| v.is_finite())
}

#[test]
fn extreme_cases_converge_or_fail_precisely_and_keep_the_state() {
    // Issue part 5. Each case either converges to the right answer or returns an error that
    // names the cause, and the model continues from the previous state.
    use stretch_rig::physics::fem::rig::FemModel;
    use stretch_rig::physics::hysteresis::Phase;
    use stretch_rig::physics::model::RigModel;
    let precise = |e: &str| {
        e.contains("inverted element at (R, Z)") || e.contains("stagnated") || e.contains("no stable state")
    };
    // Gamma 10 on the rig's 2 x 40 mesh of a 40 a cylinder.
    let gamma = 10.0;
    let mut model = FemModel::new(FemConfig::new(gamma, 40.0, 2, 40)).unwrap();
    model.step(0.3).unwrap();
    // Far beyond lambda2 = 4.5: at lambda ~6.6 the stretched elements (aspect ratio ~17)
    // make the discrete homogeneous state a saddle, so the 2 x 40 mesh cannot answer 40.
    match model.step(40.0) {
        Ok(a) => {
            assert!(finite(&a) && rel(a.tension, theory::tension(gamma, 40.0)) < 1e-8);
            println!("lambda 40: T {} (theory {})", a.tension, theory::tension(gamma, 40.0));
            model.step(0.3).unwrap();
        }
        Err(e) => {
            println!("lambda 40: {e}");
            assert!(precise(&e.to_string()), "{e}");
            assert_eq!(model.stretch(), 0.3, "the state is kept");
        }
    }
    // Far below lambda1 = 0.35 (a short fat cylinder, elements of aspect ratio ~90).
    let a = model.step(0.05).unwrap();
    println!(
        "lambda 0.05: T {} (theory {}), {} Newton",
        a.tension,
        theory::tension(gamma, 0.05),
        a.newton_iterations
    );
    assert!(
        finite(&a) && a.phase == Phase::Homogeneous && rel(a.tension, theory::tension(gamma, 0.05)) < 1e-8
    );
    // One command 0.3 -> 4 is sub-stepped: homogeneous until lambda_-, separated, then the
    // early drop before lambda2 leaves the string alone at 4.
    model.step(0.3).unwrap();
    let a = model.step(4.0).unwrap();
    let report = model.last_report().unwrap();
    println!(
        "0.3 -> 4 in one command: {} sub-steps, {} jumps ({} from the ansatz), {} Newton; {} T {} (theory {})",
        report.substeps,
        report.jumps,
        report.ansatz_jumps,
        report.newton_iterations,
        a.phase.as_str(),
        a.tension,
        theory::tension(gamma, 4.0)
    );
    assert!(report.substeps >= 50 && report.jumps >= 2, "the jump must be sub-stepped through the loop");
    assert_eq!(report.ansatz_jumps, 0, "both jumps by following the equilibrium curve");
    assert!(
        finite(&a) && a.phase == Phase::Homogeneous && rel(a.tension, theory::tension(gamma, 4.0)) < 1e-8
    );

    // A very fine mesh (8 x 160, 14,399 unknowns): the separated state from the continuum wall.
    {
        use stretch_rig::physics::theory::{GradientCoefficient, Theory};
        use stretch_rig::physics::wall1d::ContinuumWall;
        let co = Theory::new(gamma).unwrap().coexistence().unwrap();
        let wall = ContinuumWall::new(gamma, GradientCoefficient::NeoHookean).unwrap();
        let mid = 0.5 * (co.lambda1 + co.lambda2);
        let bead = (co.lambda2 - mid) / (co.lambda2 - co.lambda1) * 20.0;
        let mut fine = Cylinder::new(FemConfig::new(gamma, 40.0, 8, 160)).unwrap();
        let step = fine.solve_from_ansatz(mid, |z| wall.stretch_at(z - bead)).unwrap();
        println!(
            "8 x 160 ({} unknowns): T/T* - 1 = {:+.2e}, A {:.6} a, max|J-1| {:.1e}, dV/V {:.1e}, {} Newton",
            fine.free_unknowns(),
            (step.tension - co.tension) / co.tension,
            step.radius_max - step.radius_min,
            step.volume.max_j_error,
            step.volume.total_change,
            step.newton.iterations
        );
        assert!(fine.is_stable().unwrap() && rel(step.tension, co.tension) < 1e-3);
        assert!(step.volume.total_change.abs() < 1e-12 && step.volume.max_element_change < 1e-10);
    }

    // Gamma just above sqrt(32): the wall (l_wall > 23 a at 5.7) is longer than the 40 a
    // cylinder can host, so it stays homogeneous, on the theory's T(lambda).
    let gamma = 5.66;
    let mut model = FemModel::new(FemConfig::new(gamma, 40.0, 2, 40)).unwrap();
    for stretch in [1.0, 1.26, 1.5, 1.26] {
        let a = model.step(stretch).unwrap();
        assert!(
            finite(&a)
                && a.phase == Phase::Homogeneous
                && rel(a.tension, theory::tension(gamma, stretch)) < 1e-8
        );
    }

    // Gamma 50 and 100 (lambda1 ~ 0.05-0.08, lambda2 ~ 19-32): the homogeneous states are
    // right; the separated state needs a far finer mesh than 2 x 40 (the ansatz inverts
    // elements), which is reported, and the model goes on from its last state.
    for (gamma, low, high) in [(50.0, 0.1, 0.5), (100.0, 0.06, 0.5)] {
        let mut model = FemModel::new(FemConfig::new(gamma, 40.0, 2, 40)).unwrap();
        let first = model.step(low).unwrap();
        assert!(finite(&first) && rel(first.tension, theory::tension(gamma, low)) < 1e-8);
        match model.step(high) {
            Ok(a) => {
                println!("Gamma {gamma}, lambda {high}: {} T {}", a.phase.as_str(), a.tension);
                assert!(finite(&a));
            }
            Err(e) => {
                println!("Gamma {gamma}, lambda {high}: {e}");
                assert!(precise(&e.to_string()), "{e}");
                assert_eq!(model.stretch(), low);
                let again = model.step(low).unwrap();
                assert!(rel(again.tension, first.tension) < 1e-10);
            }
        }
    }
}
