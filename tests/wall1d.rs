//! Verification of the 1-D wall model: against the theory's plateaus, under refinement, against
//! the near-critical tanh law, and on the finite-cylinder and stiff cases. Errors are printed with
//! their units (`cargo test --release --test wall1d -- --nocapture`).

use stretch_rig::physics::hysteresis::Phase;
use stretch_rig::physics::theory::{GAMMA_CRITICAL, GradientCoefficient, Theory, TheoryError, near_critical};
use stretch_rig::physics::wall1d::{WallConfig, WallError, WallReport, solve};

fn rel(value: f64, reference: f64) -> f64 {
    ((value - reference) / reference).abs()
}

fn sci(values: &[f64]) -> String {
    values.iter().map(|v| format!("{v:.2e}")).collect::<Vec<_>>().join(" ")
}

fn solved(config: WallConfig) -> WallReport {
    solve(&config).unwrap_or_else(|e| panic!("{config:?}: {e}"))
}

#[test]
fn plateaus_and_tension_match_the_theory_to_1e_9_on_a_long_cylinder() {
    println!("Gamma   L [a]     dofs  |d lambda1|/l1  |d lambda2|/l2  |d T|/T*   iterations  ms");
    for gamma in [5.7, 6.0, 7.0, 8.0, 10.0] {
        let r = solved(WallConfig::new(gamma));
        let w = r.separated.wall.expect("a wall at mid-plateau");
        let errors = [
            rel(w.lambda_bead, r.theory.lambda1),
            rel(w.lambda_string, r.theory.lambda2),
            rel(r.tension, r.theory.tension),
        ];
        println!(
            "{gamma:<7} {:<9.1} {:<5} {:<15.1e} {:<15.1e} {:<10.1e} {:<11} {:.2}",
            r.length,
            r.dofs,
            errors[0],
            errors[1],
            errors[2],
            r.separated.newton.iterations,
            1e3 * r.seconds
        );
        assert_eq!(r.phase, Phase::Separated);
        assert!(r.separated.newton.minimum, "Gamma {gamma}: not a constrained minimum");
        assert!(r.notes.is_empty(), "Gamma {gamma}: {:?}", r.notes);
        for e in errors {
            assert!(e < 1e-9, "Gamma {gamma}: {errors:?}");
        }
    }
}

#[test]
fn wall_length_and_energy_converge_under_uniform_refinement() {
    // Fixed cylinder, uniform meshes doubling; the finest is the reference.
    let base = WallConfig { length: Some(120.0), ..WallConfig::new(6.0) };
    for (degree, meshes) in [(2, [30, 60, 120, 240, 480]), (4, [6, 12, 24, 48, 96])] {
        let runs: Vec<WallReport> =
            meshes.iter().map(|&n| solved(WallConfig { elements: Some(n), degree, ..base })).collect();
        let finest = runs.last().unwrap().separated.wall.unwrap();
        let mut lwall_err = Vec::new();
        let mut energy_err = Vec::new();
        for r in &runs[..runs.len() - 1] {
            let w = r.separated.wall.unwrap();
            lwall_err.push((w.l_wall - finest.l_wall).abs());
            energy_err.push((w.energy - finest.energy).abs());
        }
        let order = |e: &[f64]| e.windows(2).map(|w| (w[0] / w[1]).log2()).collect::<Vec<_>>();
        println!(
            "degree {degree}: |d l_wall| [a] {} order {:.2?}; |d E_wall| [pi mu a^3] {} order {:.2?}",
            sci(&lwall_err),
            order(&lwall_err),
            sci(&energy_err),
            order(&energy_err)
        );
        // The energy converges at 2p (a minimum is a variational quantity; the coarsest degree-4
        // meshes are pre-asymptotic), l_wall at >= p (read off the interpolant).
        let e_order = order(&energy_err);
        let l_order = order(&lwall_err);
        let last = e_order[e_order.len() - 1];
        assert!(last > 2.0 * degree as f64 - 1.0, "energy order {e_order:?}");
        assert!(l_order.iter().copied().fold(0.0, f64::max) > degree as f64, "l_wall order {l_order:?}");
        assert!(lwall_err.windows(2).all(|w| w[1] < w[0]), "l_wall error must fall: {lwall_err:?}");
    }
}

#[test]
fn near_critical_walls_approach_the_tanh_law_with_the_right_coefficient() {
    println!("gradient        eps      l_wall/l_asym  E_wall/E_asym  tanh deviation");
    for gradient in [GradientCoefficient::NeoHookean, GradientCoefficient::PaperPrinted] {
        let mut ratios = Vec::new();
        for eps in [1e-1, 1e-2, 1e-3] {
            let gamma = GAMMA_CRITICAL + eps;
            let r = solved(WallConfig { gradient, ..WallConfig::new(gamma) });
            let w = r.separated.wall.unwrap();
            let ratio = w.l_wall / near_critical::wall_length(r.eps, gradient);
            let energy_ratio = w.energy / near_critical::wall_energy(r.eps, gradient);
            println!(
                "{gradient:<15?} {eps:<8.0e} {ratio:<14.6} {energy_ratio:<14.6} {:.2e}",
                w.tanh_deviation
            );
            ratios.push((ratio, energy_ratio, w.tanh_deviation));
        }
        // Each ratio -> 1 roughly linearly in eps (tenfold closer per decade).
        for pair in ratios.windows(2) {
            assert!((pair[1].0 - 1.0).abs() < 0.2 * (pair[0].0 - 1.0).abs(), "{ratios:?}");
            assert!((pair[1].1 - 1.0).abs() < 0.2 * (pair[0].1 - 1.0).abs(), "{ratios:?}");
        }
        let last = ratios.last().unwrap();
        // The tanh profile itself is approached more slowly (its asymmetry is O(sqrt(eps))).
        assert!((last.0 - 1.0).abs() < 1e-3 && (last.1 - 1.0).abs() < 2e-3 && last.2 < 4e-3, "{last:?}");
        assert!(ratios[2].2 < 0.5 * ratios[1].2 && ratios[1].2 < 0.5 * ratios[0].2, "{ratios:?}");
    }
    // The two coefficients differ by sqrt(33/34) near the critical point.
    let eps = 1e-3;
    let wall = |gradient| {
        solved(WallConfig { gradient, ..WallConfig::new(GAMMA_CRITICAL + eps) }).separated.wall.unwrap()
    };
    let ratio = wall(GradientCoefficient::PaperPrinted).l_wall / wall(GradientCoefficient::NeoHookean).l_wall;
    println!(
        "l_wall printed / neo-Hookean at eps 1e-3: {ratio:.6} (sqrt(33/34) = {:.6})",
        (33.0f64 / 34.0).sqrt()
    );
    assert!(rel(ratio, (33.0f64 / 34.0).sqrt()) < 1e-3);
}

#[test]
fn finite_cylinder_walls_follow_the_lever_rule_and_lose_to_homogeneous_near_lambda2() {
    let gamma = 10.0;
    let theory = Theory::new(gamma).unwrap();
    let co = theory.coexistence().unwrap();
    let sp = theory.spinodals().unwrap();
    let length = 40.0;
    let at = |mean: f64| {
        solved(WallConfig { mean_stretch: Some(mean), length: Some(length), ..WallConfig::new(gamma) })
    };
    // Walls move with the mean stretch as the lever rule says, up to the wall's own width.
    println!("mean     wall z [a]  lever z [a]  E_sep - E_hom [pi mu a^3]  phase");
    let mut crossing = None;
    let mut previous: Option<(f64, f64)> = None;
    for i in 0..=40 {
        let mean = sp.lambda_plus + (co.lambda2 - sp.lambda_plus) * i as f64 / 40.0;
        let r = at(mean);
        let lever = (co.lambda2 - mean) / (co.lambda2 - co.lambda1) * 0.5 * length;
        let difference = r.separated.energy - r.homogeneous.energy;
        let z = r.separated.wall.map_or(f64::NAN, |w| w.position);
        if i % 5 == 0 {
            println!("{mean:<8.4} {z:<11.4} {lever:<12.4} {difference:<26.4e} {:?}", r.phase);
        }
        if r.separated.wall.is_some() && i <= 20 {
            assert!((z - lever).abs() < 3.0, "wall at {z} vs lever rule {lever}");
        }
        if let Some((m0, d0)) = previous
            && crossing.is_none()
            && d0 < 0.0
            && (difference >= 0.0 || r.phase == Phase::Homogeneous)
        {
            crossing = Some(0.5 * (m0 + mean));
        }
        previous = Some((mean, difference));
    }
    let crossing = crossing.expect("the homogeneous state wins before lambda2");
    let bead_length = (co.lambda2 - crossing) / (co.lambda2 - co.lambda1) * length;
    println!(
        "L = {length} a: phase separation loses to homogeneous at <lambda> = {crossing:.4} \
         (lambda2 = {:.4}); the bead is then {bead_length:.2} a long",
        co.lambda2
    );
    assert!(crossing > sp.lambda_plus && crossing < co.lambda2);
    // The early drop is a finite-size effect: a bead a few radii long, not a vanishing one.
    assert!(bead_length > 0.5 && bead_length < 20.0, "bead {bead_length}");
    // On the low side the wall survives down to the spinodal region easily (extensive fractions).
    assert_eq!(at(0.5 * (co.lambda1 + sp.lambda_minus) + 0.2).phase, Phase::Separated);
}

#[test]
fn stiff_and_extreme_cases_converge_or_say_why() {
    // Just above critical: walls ~160 a wide; the default domain adapts to them.
    let r = solved(WallConfig::new(GAMMA_CRITICAL + 1e-3));
    let w = r.separated.wall.unwrap();
    println!("eps 1e-3: L = {:.0} a, l_wall = {:.2} a, notes {:?}", r.length, w.l_wall, r.notes);
    assert!(w.l_wall > 150.0 && r.length > 20.0 * w.l_wall && r.notes.is_empty());
    // The same with a cylinder far too short: converged, and the report says it is too short.
    let short = solved(WallConfig { length: Some(100.0), ..WallConfig::new(GAMMA_CRITICAL + 1e-3) });
    assert!(short.notes.iter().any(|n| n.contains("too short")), "{:?}", short.notes);
    assert_eq!(short.phase, Phase::Homogeneous);
    // Far from critical: walls shorter than a diameter, outside the slowly-varying regime.
    let r = solved(WallConfig::new(30.0));
    let w = r.separated.wall.unwrap();
    println!(
        "Gamma 30: l_wall current {:.3} a, tension error {:.1e}, notes {:?}",
        w.l_wall_current,
        rel(r.tension, r.theory.tension),
        r.notes
    );
    assert!(r.notes.iter().any(|n| n.contains("validity")));
    assert!(rel(r.tension, r.theory.tension) < 1e-8);
    // Gamma = 100: walls ~0.06 a (reference), a bead decay length of ~56 a, stiffness contrast
    // ~1e11 across the wall; Newton crawls along a soft mode but reaches a verified minimum.
    let r = solved(WallConfig::new(100.0));
    let w = r.separated.wall.unwrap();
    println!(
        "Gamma 100: l_wall {:.4} a (current {:.3} a), T error {:.1e}, bead error {:.1e}, {} iterations",
        w.l_wall,
        w.l_wall_current,
        rel(r.tension, r.theory.tension),
        rel(w.lambda_bead, r.theory.lambda1),
        r.separated.newton.iterations
    );
    assert!(r.separated.newton.minimum && r.notes.iter().any(|n| n.contains("validity")));
    assert!(rel(r.tension, r.theory.tension) < 1e-7 && rel(w.lambda_bead, r.theory.lambda1) < 1e-8);
    // A very fine uniform mesh agrees with the adapted one.
    let fine = solved(WallConfig { elements: Some(4000), ..WallConfig::new(6.0) });
    let adapted = solved(WallConfig::new(6.0));
    let (wf, wa) = (fine.separated.wall.unwrap(), adapted.separated.wall.unwrap());
    println!("Gamma 6: 4000 uniform elements l_wall {} vs adapted {}", wf.l_wall, wa.l_wall);
    assert!(rel(wf.l_wall, wa.l_wall) < 1e-7 && rel(fine.tension, adapted.tension) < 1e-12);
    // Mean stretches off the plateau are homogeneous states, not errors.
    for mean in [0.3, 6.0] {
        let r = solved(WallConfig { mean_stretch: Some(mean), ..WallConfig::new(10.0) });
        assert_eq!(r.phase, Phase::Homogeneous, "mean {mean}");
        assert_eq!(r.tension, Theory::new(10.0).unwrap().tension(mean));
    }
}

#[test]
fn bad_inputs_are_named_errors() {
    let err = |config: WallConfig| solve(&config).unwrap_err();
    assert!(matches!(err(WallConfig::new(5.0)), WallError::NoPhaseSeparation { .. }));
    assert!(matches!(err(WallConfig::new(f64::NAN)), WallError::Theory(_)));
    assert!(matches!(
        err(WallConfig { mean_stretch: Some(-1.0), ..WallConfig::new(6.0) }),
        WallError::Theory(_)
    ));
    assert!(matches!(
        err(WallConfig { mean_stretch: Some(f64::NAN), ..WallConfig::new(6.0) }),
        WallError::Theory(_)
    ));
    assert!(matches!(
        err(WallConfig { length: Some(0.0), ..WallConfig::new(6.0) }),
        WallError::InvalidLength { .. }
    ));
    assert!(matches!(
        err(WallConfig { length: Some(f64::INFINITY), ..WallConfig::new(6.0) }),
        WallError::InvalidLength { .. }
    ));
    assert!(matches!(
        err(WallConfig { elements: Some(0), ..WallConfig::new(6.0) }),
        WallError::InvalidElements { .. }
    ));
    assert!(matches!(err(WallConfig { degree: 0, ..WallConfig::new(6.0) }), WallError::InvalidDegree { .. }));
    assert!(err(WallConfig::new(5.0)).to_string().contains("sqrt(32)"));
}

#[test]
fn finite_elements_converge_to_the_exact_continuum_wall() {
    // The first integral turns the infinite-cylinder wall into quadratures (no mesh): the
    // finite-element wall on a long cylinder must reproduce it.
    println!(
        "Gamma  l_wall FE [a]       l_wall exact [a]     rel     E_wall FE   E_wall exact [pi mu a^3]  rel"
    );
    for gamma in [5.7, 6.0, 8.0, 10.0, 20.0, 50.0] {
        let r = solved(WallConfig::new(gamma));
        let w = r.separated.wall.unwrap();
        let exact =
            stretch_rig::physics::wall1d::ContinuumWall::new(gamma, GradientCoefficient::NeoHookean).unwrap();
        let (dl, de) = (rel(w.l_wall, exact.l_wall), rel(w.energy, exact.energy));
        println!(
            "{gamma:<6} {:<20.14} {:<20.14} {dl:<7.1e} {:<11.8} {:<25.8} {de:.1e}",
            w.l_wall, exact.l_wall, w.energy, exact.energy
        );
        assert!(dl < 1e-6 && de < 1e-8, "Gamma {gamma}: l_wall {dl:e}, energy {de:e}");
        // The exact profile and the FE one agree pointwise too (centred on the measured wall).
        let gap = r.theory.lambda2 - r.theory.lambda1;
        let worst = r
            .separated
            .profile
            .z
            .iter()
            .zip(&r.separated.profile.stretch)
            .map(|(&z, &l)| (l - exact.stretch_at(z - w.position)).abs() / gap)
            .fold(0.0, f64::max);
        assert!(worst < 1e-4, "Gamma {gamma}: profile differs by {worst:e} of the gap");
    }
}

#[test]
fn wall_model_as_a_rig_fidelity_traces_the_hysteresis_loop_independently_of_its_imperfection() {
    use stretch_rig::physics::model::RigModel;
    use stretch_rig::physics::wall1d::Wall1dModel;
    let gamma = 10.0;
    let theory = Theory::new(gamma).unwrap();
    let (co, sp) = (theory.coexistence().unwrap(), theory.spinodals().unwrap());
    let mut protocol: Vec<f64> = (0..=96).map(|i| 0.22 + (5.0 - 0.22) * i as f64 / 96.0).collect();
    let back: Vec<f64> = protocol.iter().rev().skip(1).copied().collect();
    protocol.extend(back);
    let run = |imperfection: f64| {
        let mut model =
            Wall1dModel::with_imperfection(gamma, 40.0, GradientCoefficient::NeoHookean, imperfection)
                .unwrap();
        protocol.iter().map(|&s| model.step(s).unwrap()).collect::<Vec<_>>()
    };
    let (small, large) = (run(1e-7), run(1e-3));
    for (a, b) in small.iter().zip(&large) {
        assert_eq!(a.phase, b.phase, "at stretch {}", a.stretch);
        assert!((a.tension - b.tension).abs() < 1e-8 * a.tension, "{} vs {}", a.tension, b.tension);
    }
    let turn = protocol.len() / 2;
    let first =
        |range: std::ops::Range<usize>| range.clone().find(|&i| small[i].phase == Phase::Separated).unwrap();
    let load_jump = small[first(0..turn)].stretch;
    let unload_jump = small[first(turn..protocol.len())].stretch;
    let load_end = small[(0..turn).rev().find(|&i| small[i].phase == Phase::Separated).unwrap()].stretch;
    println!(
        "L = 40 a: separates at {load_jump:.3} on loading (lambda_- = {:.3}), back to homogeneous at {load_end:.3} \
         (lambda2 = {:.3}); separates at {unload_jump:.3} on unloading (lambda_+ = {:.3})",
        sp.lambda_minus, co.lambda2, sp.lambda_plus
    );
    // Jumps at the spinodals (within one step of 0.05 and the finite-length stabilisation).
    assert!(load_jump > sp.lambda_minus && load_jump < sp.lambda_minus + 0.1);
    assert!(unload_jump < sp.lambda_plus && unload_jump > sp.lambda_plus - 0.1);
    // The early drop before lambda2 that the finite wall causes.
    assert!(load_end < co.lambda2 - 0.3);
    // On the plateau: tension within 0.1% of theory, amplitude within a few % (L = 40 a).
    let mid = small.iter().find(|a| (a.stretch - 2.0).abs() < 0.03 && a.phase == Phase::Separated).unwrap();
    assert!(rel(mid.tension, co.tension) < 1e-3, "{}", mid.tension);
    assert!(rel(mid.amplitude, co.amplitude) < 0.08, "{} vs {}", mid.amplitude, co.amplitude);
    assert!(mid.profile.as_ref().is_some_and(|p| p.z.len() == p.radius.len() && !p.z.is_empty()));
    // The bead fraction follows the lever rule on both branches, wherever the bead sits.
    for a in small.iter().filter(|a| a.phase == Phase::Separated) {
        let lever = (co.lambda2 - a.stretch) / (co.lambda2 - co.lambda1);
        assert!(
            (a.bead_fraction - lever).abs() < 0.06,
            "stretch {}: {} vs {lever}",
            a.stretch,
            a.bead_fraction
        );
    }
}

/// The stiff cycle `from -> to -> from` of the rig's 1-D model on `L = 40 a`, `n` steps each way:
/// every answer (or the first error) with its wall-clock time in seconds.
fn wall1d_cycle(
    gamma: f64,
    from: f64,
    to: f64,
    n: usize,
) -> (Vec<Result<stretch_rig::physics::model::StepAnswer, String>>, f64) {
    use stretch_rig::physics::model::RigModel;
    use stretch_rig::physics::wall1d::Wall1dModel;
    let up: Vec<f64> = (0..=n).map(|i| from + (to - from) * i as f64 / n as f64).collect();
    let commands: Vec<f64> = up.iter().chain(up.iter().rev().skip(1)).copied().collect();
    let mut model = Wall1dModel::new(gamma, 40.0, GradientCoefficient::NeoHookean).unwrap();
    let start = std::time::Instant::now();
    let answers = commands.iter().map(|&s| model.step(s).map_err(|e| e.to_string())).collect();
    (answers, start.elapsed().as_secs_f64())
}

#[test]
fn the_rig_model_answers_every_command_of_the_gamma_20_cycle() {
    // Issue 13: `bench accuracy --gamma 20`'s cycle (lambda_min -> 10.8 -> lambda_min, there in
    // steps of ~0.1, here of ~0.2: 107 commands) on L = 40 a. Past the finite cylinder's
    // homogeneous stability (~0.53) Newton used to crawl (its shift 6000x the negative curvature)
    // and stagnate, on 41 of the bench's 215 commands.
    let gamma = 20.0;
    let theory = Theory::new(gamma).unwrap();
    let (co, sp) = (theory.coexistence().unwrap(), theory.spinodals().unwrap());
    let (answers, seconds) = wall1d_cycle(gamma, theory.lambda_min(), 10.8, 53);
    let failed: Vec<&String> = answers.iter().filter_map(|a| a.as_ref().err()).collect();
    println!("Gamma 20, L = 40 a: {} commands in {seconds:.1} s, {} failed", answers.len(), failed.len());
    assert!(failed.is_empty(), "{} failed, first: {}", failed.len(), failed[0]);
    let answers: Vec<_> = answers.into_iter().map(Result::unwrap).collect();
    let turn = answers.len() / 2;
    let first_separated = |range: std::ops::Range<usize>| {
        range.clone().find(|&i| answers[i].phase == Phase::Separated).unwrap()
    };
    let (load_jump, unload_jump) =
        (answers[first_separated(0..turn)].stretch, answers[first_separated(turn..answers.len())].stretch);
    println!("separates at {load_jump:.4} on loading, at {unload_jump:.4} on unloading");
    // The finite cylinder's homogeneous state outlives the infinite one's spinodal (0.347) up to
    // ~0.5 (its first admissible modulation costs gradient energy), and the unloading jump is
    // within a step below lambda_+.
    assert!(load_jump > sp.lambda_minus + 0.1 && load_jump < 0.6, "{load_jump}");
    assert!(unload_jump < sp.lambda_plus && unload_jump > sp.lambda_plus - 0.2, "{unload_jump}");
    // Every answer is a constrained minimum (the rig rejects saddles); the separated ones are the
    // standalone solver's minimum at the same length and mean stretch (its own graded mesh and
    // lever-rule start), and their tension is the Maxwell tension to within L = 40 a's offset
    // (the bead shorter than a few of its decay lengths: 6e-4 at 0.53, 1.6e-3 at 2.7).
    for a in answers.iter().filter(|a| a.phase == Phase::Separated && a.stretch < 3.0) {
        assert!(
            rel(a.tension, co.tension) < 2e-3,
            "stretch {}: T {} vs {}",
            a.stretch,
            a.tension,
            co.tension
        );
    }
    for i in [first_separated(0..turn), turn / 4, first_separated(turn..answers.len()) + 5] {
        assert_is_the_standalone_minimum(gamma, &answers[i]);
    }
}

/// A separated answer of the rig model on `L = 40 a` is the standalone solver's minimum at the
/// same length and mean stretch (its own graded mesh and lever-rule start) to 1e-7 in tension.
fn assert_is_the_standalone_minimum(gamma: f64, a: &stretch_rig::physics::model::StepAnswer) {
    assert_eq!(a.phase, Phase::Separated, "stretch {}", a.stretch);
    let r =
        solved(WallConfig { mean_stretch: Some(a.stretch), length: Some(40.0), ..WallConfig::new(gamma) });
    assert!(r.separated.newton.minimum && r.phase == Phase::Separated, "stretch {}", a.stretch);
    assert!(
        rel(a.tension, r.tension) < 1e-7,
        "stretch {}: {} vs standalone {}",
        a.stretch,
        a.tension,
        r.tension
    );
}

/// The finite cylinder's homogeneous stability against its first admissible modulation
/// (wavelength `L`, `L = 40 a`), in closed form for the neo-Hookean density with `c = 8`:
/// `e'' + f_ss (pi / (L/2))^2 > 0`, `f_ss = Gamma / (2 lambda^4.5) + 1 / (8 lambda^3)` at
/// `lambda' = 0`.
fn homogeneous_stable_at_40a(theory: &Theory, stretch: f64) -> bool {
    let f_ss = theory.gamma() / (2.0 * stretch.powf(4.5)) + 1.0 / (8.0 * stretch.powi(3));
    theory.stiffness(stretch) + f_ss * (std::f64::consts::PI / 20.0).powi(2) > 0.0
}

/// The checks every stiff cycle must pass (see the Gamma 50 test); returns the jumps.
fn check_stiff_cycle(gamma: f64, answers: &[stretch_rig::physics::model::StepAnswer]) -> (f64, f64) {
    let theory = Theory::new(gamma).unwrap();
    let (co, sp) = (theory.coexistence().unwrap(), theory.spinodals().unwrap());
    let turn = answers.len() / 2;
    let first_separated = |range: std::ops::Range<usize>| {
        range.clone().find(|&i| answers[i].phase == Phase::Separated).unwrap()
    };
    let (load, unload) = (first_separated(0..turn), first_separated(turn..answers.len()));
    // The homogeneous state is abandoned at the first command where it is unstable, on either
    // branch: the stability test fixes the jump, not the start the solver jumps from.
    for (i, branch) in [(load, "loading"), (unload, "unloading")] {
        let (before, at) = (answers[i - 1].stretch, answers[i].stretch);
        assert!(
            homogeneous_stable_at_40a(&theory, before) && !homogeneous_stable_at_40a(&theory, at),
            "Gamma {gamma}, {branch}: jumped at {at}, previous command {before}"
        );
        assert_eq!(answers[i - 1].phase, Phase::Homogeneous, "Gamma {gamma}, {branch}");
    }
    assert!(answers[unload].stretch < sp.lambda_plus, "Gamma {gamma}: {}", answers[unload].stretch);
    // One branch of separated states both ways: the same tension at the same stretch.
    for i in 0..turn {
        let (up, down) = (&answers[i], &answers[answers.len() - 1 - i]);
        if up.phase == Phase::Separated && down.phase == Phase::Separated {
            assert!(
                rel(up.tension, down.tension) < 1e-9,
                "Gamma {gamma}, stretch {}: {} vs {}",
                up.stretch,
                up.tension,
                down.tension
            );
        }
    }
    // On the plateau the tension is the Maxwell tension less L = 40 a's offset (the bead shorter
    // than a few of its decay lengths, which grow with Gamma), below 1% while the bead fills more
    // than 3/4 (at Gamma = 100: 0.93% at 0.76, 1.01% at 0.70).
    for a in answers.iter().filter(|a| a.phase == Phase::Separated && a.bead_fraction > 0.75) {
        assert!(
            a.tension < co.tension && rel(a.tension, co.tension) < 1e-2,
            "stretch {}: {}",
            a.stretch,
            a.tension
        );
    }
    (answers[load].stretch, answers[unload].stretch)
}

#[test]
fn the_rig_model_answers_every_command_of_the_gamma_50_cycle_by_jumping_off_the_saddle() {
    // Issue 13: L = 40 a, lambda_min -> 1.2 lambda2 -> lambda_min in 40 commands each way. Two
    // unloading commands (8.00, 7.44) used to fail: the slide from the homogeneous string, a
    // saddle past the finite cylinder's lambda_+, took over 1000 Newton iterations of
    // negative-curvature moves (681 s for the cycle). The jump from one continuum wall placed on
    // the constraint takes a few tens, and the carried wall moves by the lever rule.
    let gamma = 50.0;
    let theory = Theory::new(gamma).unwrap();
    let co = theory.coexistence().unwrap();
    let (answers, seconds) = wall1d_cycle(gamma, theory.lambda_min(), 1.2 * co.lambda2, 40);
    let failed: Vec<&String> = answers.iter().filter_map(|a| a.as_ref().err()).collect();
    assert!(failed.is_empty(), "{} failed, first: {}", failed.len(), failed[0]);
    let answers: Vec<_> = answers.into_iter().map(Result::unwrap).collect();
    let (load_jump, unload_jump) = check_stiff_cycle(gamma, &answers);
    let iterations: Vec<u32> = answers.iter().map(|a| a.newton_iterations).collect();
    let jumps: Vec<u32> = answers
        .windows(2)
        .filter(|w| w[0].phase == Phase::Homogeneous && w[1].phase == Phase::Separated)
        .map(|w| w[1].newton_iterations)
        .collect();
    println!(
        "Gamma 50, L = 40 a: {} commands in {seconds:.1} s; separates at {load_jump:.4} / {unload_jump:.4} \
         in {jumps:?} Newton iterations, at most {} a command",
        answers.len(),
        iterations.iter().max().unwrap()
    );
    // No command slides: the jumps are Newton from a near start, and so is every other command
    // (the early drop before lambda2, where the separated branch ends, is the longest: ~125).
    assert!(jumps.len() == 2 && jumps.iter().all(|&n| n < 60), "{jumps:?}");
    assert!(iterations.iter().all(|&n| n < 200), "{iterations:?}");
    // The separated answers are the standalone solver's minimum at the same length and mean
    // stretch (its own graded mesh and lever-rule start), on either branch.
    let unloading_jump = answers.iter().rposition(|a| a.stretch == unload_jump).unwrap();
    for i in [8, unloading_jump] {
        assert_is_the_standalone_minimum(gamma, &answers[i]);
    }
}

#[test]
#[ignore = "~40 s: the Gamma 30 and 100 cycles of docs/theory.md's 1-D model section (--ignored --nocapture)"]
fn stiff_cycles_of_the_rig_model() {
    for gamma in [30.0, 100.0] {
        let theory = Theory::new(gamma).unwrap();
        let co = theory.coexistence().unwrap();
        let (answers, seconds) = wall1d_cycle(gamma, theory.lambda_min(), 1.2 * co.lambda2, 40);
        let ok = answers.iter().filter(|a| a.is_ok()).count();
        println!("Gamma {gamma}: {ok} of {} commands answered in {seconds:.1} s", answers.len());
        for a in answers.iter().filter_map(|a| a.as_ref().err()) {
            println!("  {a}");
        }
        assert_eq!(ok, answers.len(), "Gamma {gamma}");
        let answers: Vec<_> = answers.into_iter().map(Result::unwrap).collect();
        let (load_jump, unload_jump) = check_stiff_cycle(gamma, &answers);
        let plateau: Vec<f64> = answers
            .iter()
            .filter(|a| a.phase == Phase::Separated)
            .map(|a| rel(a.tension, co.tension))
            .collect();
        println!(
            "  separates at {load_jump:.4} / {unload_jump:.4} (lambda_+ {:.4}), at most {} Newton iterations a \
             command; separated answers' |T / T_Maxwell - 1|: {}",
            theory.spinodals().unwrap().lambda_plus,
            answers.iter().map(|a| a.newton_iterations).max().unwrap(),
            sci(&plateau)
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Beyond neo-Hookean (issue 18): the 1-D model of every law against that law's theory.

use stretch_rig::physics::material::{Hyperelastic, Material};
use stretch_rig::physics::wall1d::ContinuumWall;

fn laws() -> Vec<Material> {
    vec![Material::gent(20.0).unwrap(), Material::gent(3.0).unwrap(), Material::mooney_rivlin(0.5).unwrap()]
}

fn critical_gamma(material: Material) -> f64 {
    Theory::with_material(6.5, material).unwrap().critical().gamma
}

#[test]
fn every_laws_plateaus_and_tension_match_its_theory_on_a_long_cylinder() {
    println!(
        "law                      Gamma    L [a]    dofs  |d lambda1|/l1  |d lambda2|/l2  |d T|/T*  l_wall FE vs exact"
    );
    for material in laws() {
        let gc = critical_gamma(material);
        for gamma in [gc + 0.3, 8.0, 10.0] {
            let r = solved(WallConfig { material, ..WallConfig::new(gamma) });
            let co = Theory::with_material(gamma, material).unwrap().coexistence().unwrap();
            assert_eq!(r.theory, co);
            let w = r.separated.wall.expect("a wall at mid-plateau");
            let errors = [
                rel(w.lambda_bead, co.lambda1),
                rel(w.lambda_string, co.lambda2),
                rel(r.tension, co.tension),
            ];
            let exact =
                ContinuumWall::with_material(gamma, GradientCoefficient::NeoHookean, material).unwrap();
            let dl = rel(w.l_wall, exact.l_wall);
            println!(
                "{:<24} {gamma:<8.4} {:<8.1} {:<5} {:<15.1e} {:<15.1e} {:<9.1e} {dl:.1e}",
                material.to_string(),
                r.length,
                r.dofs,
                errors[0],
                errors[1],
                errors[2]
            );
            assert_eq!(r.phase, Phase::Separated);
            assert!(r.separated.newton.minimum, "{material} Gamma {gamma}: not a constrained minimum");
            // (Only the physics warning that a wall shorter than the diameter is outside the
            // slowly-varying approximation may appear: Mooney-Rivlin's walls are short at Gamma 10.)
            assert!(
                r.notes.iter().all(|n| n.contains("slowly-varying approximation")),
                "{material} Gamma {gamma}: {:?}",
                r.notes
            );
            for e in errors {
                assert!(e < 1e-9, "{material} Gamma {gamma}: relative errors {errors:?}");
            }
            assert!(dl < 1e-6, "{material} Gamma {gamma}: l_wall {} vs exact {} [a]", w.l_wall, exact.l_wall);
            // Gent's string stays below its locking stretch.
            assert!(r.separated.profile.stretch.iter().all(|&l| material.uniaxial_range().contains(l)));
        }
    }
}

#[test]
fn every_laws_wall_converges_under_uniform_refinement() {
    let material = Material::gent(5.0).unwrap();
    let gamma = critical_gamma(material) + 0.5;
    let base = WallConfig { length: Some(120.0), material, ..WallConfig::new(gamma) };
    let runs: Vec<WallReport> =
        [6, 12, 24, 48, 96].iter().map(|&n| solved(WallConfig { elements: Some(n), ..base })).collect();
    let finest = runs.last().unwrap().separated.wall.unwrap();
    let (mut dl, mut de) = (Vec::new(), Vec::new());
    for r in &runs[..runs.len() - 1] {
        let w = r.separated.wall.unwrap();
        dl.push((w.l_wall - finest.l_wall).abs());
        de.push((w.energy - finest.energy).abs());
    }
    let order = |e: &[f64]| e.windows(2).map(|w| (w[0] / w[1]).log2()).collect::<Vec<_>>();
    println!(
        "{material}, Gamma {gamma:.4}, degree 4: |d l_wall| [a] {} order {:.2?}; |d E_wall| [pi mu a^3] {} order {:.2?}",
        sci(&dl),
        order(&dl),
        sci(&de),
        order(&de)
    );
    let e_order = order(&de);
    assert!(e_order[e_order.len() - 1] > 7.0, "energy order {e_order:?}");
    assert!(order(&dl).iter().copied().fold(0.0, f64::max) > 4.0, "l_wall order {:?}", order(&dl));
}

#[test]
fn every_laws_near_critical_wall_approaches_its_tanh_law() {
    // The tanh law per law (docs/theory.md): w = sqrt(24 K / A) / Delta with the law's gradient
    // stiffness K at lambda_c; both gradient conventions.
    println!("law                      gradient      eps      l_wall/l_asym  E_wall/E_asym");
    for material in [Material::gent(10.0).unwrap(), Material::mooney_rivlin(0.5).unwrap()] {
        let critical = Theory::with_material(6.5, material).unwrap().critical();
        for gradient in [GradientCoefficient::NeoHookean, GradientCoefficient::PaperPrinted] {
            let mut ratios = Vec::new();
            for eps in [1e-1, 1e-2, 1e-3] {
                let r = solved(WallConfig { gradient, material, ..WallConfig::new(critical.gamma + eps) });
                let w = r.separated.wall.unwrap();
                let ratio = w.l_wall / critical.wall_length(r.eps, gradient);
                let energy_ratio = w.energy / critical.wall_energy(r.eps, gradient);
                assert!(rel(r.l_wall_asymptotic, critical.wall_length(r.eps, gradient)) < 1e-15);
                println!(
                    "{:<24} {gradient:<13?} {eps:<8.0e} {ratio:<14.6} {energy_ratio:.6}",
                    material.to_string()
                );
                ratios.push((ratio, energy_ratio));
            }
            for pair in ratios.windows(2) {
                assert!((pair[1].0 - 1.0).abs() < 0.2 * (pair[0].0 - 1.0).abs(), "{material}: {ratios:?}");
                assert!((pair[1].1 - 1.0).abs() < 0.2 * (pair[0].1 - 1.0).abs(), "{material}: {ratios:?}");
            }
            let last = ratios.last().unwrap();
            assert!((last.0 - 1.0).abs() < 2e-3 && (last.1 - 1.0).abs() < 3e-3, "{material}: {last:?}");
        }
    }
}

#[test]
fn a_law_without_separation_at_this_gamma_says_so_with_its_critical_gamma() {
    let material = Material::gent(1.0).unwrap();
    let e = solve(&WallConfig { material, ..WallConfig::new(5.9) }).unwrap_err();
    let message = e.to_string();
    assert!(matches!(e, WallError::NoPhaseSeparationFor { .. }) && message.contains("5.96"), "{message}");
}

#[test]
fn a_gent_cylinder_as_a_rig_fidelity_traces_its_own_loop_below_locking() {
    use stretch_rig::physics::model::{ModelError, RigModel};
    use stretch_rig::physics::wall1d::Wall1dModel;
    let (gamma, material) = (10.0, Material::gent(20.0).unwrap());
    let theory = Theory::with_material(gamma, material).unwrap();
    let (co, sp) = (theory.coexistence().unwrap(), theory.spinodals().unwrap());
    let lock = material.uniaxial_range().upper;
    let top = 0.5 * (co.lambda2 + lock);
    let mut protocol: Vec<f64> =
        (0..=80).map(|i| theory.lambda_min() + (top - theory.lambda_min()) * i as f64 / 80.0).collect();
    let back: Vec<f64> = protocol.iter().rev().skip(1).copied().collect();
    protocol.extend(back);
    let mut model =
        Wall1dModel::with_material(gamma, 40.0, GradientCoefficient::NeoHookean, material, 1e-7).unwrap();
    let answers: Vec<_> = protocol.iter().map(|&s| model.step(s).unwrap()).collect();
    let turn = protocol.len() / 2;
    let first = |range: std::ops::Range<usize>| {
        range.clone().find(|&i| answers[i].phase == Phase::Separated).unwrap()
    };
    let load_jump = answers[first(0..turn)].stretch;
    let unload_jump = answers[first(turn..protocol.len())].stretch;
    println!(
        "{material}, Gamma 10, L = 40 a: separates at {load_jump:.3} on loading (lambda_- = {:.3}), at \
         {unload_jump:.3} on unloading (lambda_+ = {:.3}); lambda2 = {:.3}, locking at {lock:.3}",
        sp.lambda_minus, sp.lambda_plus, co.lambda2
    );
    assert!(load_jump > sp.lambda_minus && load_jump < sp.lambda_minus + 0.15);
    assert!(unload_jump < sp.lambda_plus && unload_jump > sp.lambda_plus - 0.15);
    let mid = answers
        .iter()
        .filter(|a| a.phase == Phase::Separated)
        .min_by(|a, b| {
            (a.stretch - 0.5 * (co.lambda1 + co.lambda2))
                .abs()
                .total_cmp(&(b.stretch - 0.5 * (co.lambda1 + co.lambda2)).abs())
        })
        .unwrap();
    println!(
        "mid-plateau: T = {} vs T* = {} [pi mu a^2], A = {} vs {} [a]",
        mid.tension, co.tension, mid.amplitude, co.amplitude
    );
    assert!(rel(mid.tension, co.tension) < 1e-3 && rel(mid.amplitude, co.amplitude) < 0.08);
    // Every profile stays below locking; a command at the locking stretch is refused, state kept.
    for a in &answers {
        assert!(a.profile.as_ref().unwrap().stretch.iter().all(|&l| material.uniaxial_range().contains(l)));
    }
    let before = model.stretch();
    let error = model.step(lock).unwrap_err();
    assert!(matches!(error, ModelError::Invalid(TheoryError::StretchBeyondLocking { .. })), "{error}");
    assert!(error.to_string().contains("locking"), "{error}");
    assert_eq!(model.stretch(), before);
}
