//! The FEM's error estimate and its adaptive mesh: the estimate's effectivity (estimate over the
//! true error, the true error from a much finer solution) and answers that meet the accuracy.
//! Release build: `cargo test --release --test fem_accuracy -- --nocapture`.

use stretch_rig::physics::fem::estimate::Estimator;
use stretch_rig::physics::fem::rig::FemModel;
use stretch_rig::physics::fem::{Cylinder, FemConfig};
use stretch_rig::physics::hysteresis::Phase;
use stretch_rig::physics::model::{RigModel, StepAnswer};
use stretch_rig::physics::theory::{GradientCoefficient, Theory};
use stretch_rig::physics::wall1d::ContinuumWall;

/// A phase-separated state at `mean` solved on `nr` x `nz` from the continuum wall ansatz.
fn separated(gamma: f64, length: f64, nr: usize, nz: usize, mean: f64) -> Cylinder {
    let co = Theory::new(gamma).unwrap().coexistence().unwrap();
    let wall = ContinuumWall::new(gamma, GradientCoefficient::NeoHookean).unwrap();
    let bead = (co.lambda2 - mean) / (co.lambda2 - co.lambda1) * 0.5 * length;
    let mut cylinder = Cylinder::new(FemConfig::new(gamma, length, nr, nz)).unwrap();
    cylinder.solve_from_ansatz(mean, |z| wall.stretch_at(z - bead)).unwrap();
    assert!(cylinder.is_stable().unwrap(), "{nr}x{nz} at {mean}: unstable");
    cylinder
}

fn spread(c: &Cylinder) -> f64 {
    stretch_rig::physics::fem::estimate::radius_spread(c)
}

#[test]
fn the_estimate_tracks_the_true_error_on_a_uniform_mesh_ladder() {
    let (gamma, length, mean) = (10.0, 40.0, 2.4);
    let reference = separated(gamma, length, 6, 120, mean);
    let (t_ref, a_ref) = (reference.tension().unwrap(), spread(&reference));
    println!("reference 6x120: T {t_ref:.10} pi mu a^2, A {a_ref:.10} a");
    println!(
        " mesh    T error      est       eff    |  A error      est       eff   (radial/axial shares of T)"
    );
    for (nr, nz) in [(2, 30), (2, 40), (3, 40), (3, 60)] {
        let coarse = separated(gamma, length, nr, nz, mean);
        let estimate = Estimator::default().estimate(&coarse).unwrap();
        let (dt, da) = ((coarse.tension().unwrap() - t_ref).abs(), (spread(&coarse) - a_ref).abs());
        let (eff_t, eff_a) = (estimate.tension / dt, estimate.amplitude / da);
        println!(
            "{nr}x{nz:<4} {dt:>10.3e} {:>10.3e} {eff_t:>6.2}    | {da:>10.3e} {:>10.3e} {eff_a:>6.2}   ({:+.2e} / {:+.2e})",
            estimate.tension, estimate.amplitude, estimate.radial.tension, estimate.axial.tension
        );
        assert!((0.5..=5.0).contains(&eff_t), "{nr}x{nz}: tension effectivity {eff_t}");
        assert!((0.5..=5.0).contains(&eff_a), "{nr}x{nz}: amplitude effectivity {eff_a}");
    }
}

#[test]
fn homogeneous_states_estimate_no_error() {
    let mut model = FemModel::new(FemConfig::new(10.0, 40.0, 2, 10)).unwrap();
    let answer = model.step(0.5).unwrap();
    assert_eq!(answer.phase, Phase::Homogeneous);
    let e = answer.error_estimate.unwrap();
    assert!(e.tension < 1e-11 && e.amplitude == 0.0, "{e:?}");
}

fn cycle(model: &mut FemModel, commands: &[f64]) -> Vec<StepAnswer> {
    commands.iter().map(|&s| model.step(s).unwrap_or_else(|e| panic!("stretch {s}: {e}"))).collect()
}

/// A cycle on the adaptive mesh at accuracies 1e-2 and 1e-3 against the same cycle at
/// `reference`: every estimate within its accuracy, the true errors within 5x of it, and every
/// effectivity (where the true error is well above the reference's own estimate) in [0.5, 5].
fn check_cycle(gamma: f64, (from, to, step): (f64, f64, f64), reference: f64) {
    let length = 40.0;
    let n = ((to - from) / step).round() as usize;
    let up: Vec<f64> = (0..=n).map(|i| from + step * i as f64).collect();
    let commands: Vec<f64> = up.iter().chain(up.iter().rev().skip(1)).copied().collect();
    let t0 = std::time::Instant::now();
    let reference_answers = cycle(&mut FemModel::adaptive(gamma, length, reference).unwrap(), &commands);
    println!(
        "Gamma {gamma}: {} commands, reference (accuracy {reference:e}): {:.2} s",
        commands.len(),
        t0.elapsed().as_secs_f64()
    );
    for accuracy in [1e-2, 1e-3] {
        let mut model = FemModel::adaptive(gamma, length, accuracy).unwrap();
        let t0 = std::time::Instant::now();
        let answers = cycle(&mut model, &commands);
        let seconds = t0.elapsed().as_secs_f64();
        let (mut worst_t, mut worst_a, mut effectivities, mut mismatched) = (0.0f64, 0.0f64, Vec::new(), 0);
        for ((a, r), s) in answers.iter().zip(&reference_answers).zip(&commands) {
            let e = a.error_estimate.expect("every FEM answer carries its estimate");
            let (t_scale, a_scale) = (a.tension.abs().max(1.0), a.amplitude.abs().max(1e-2));
            assert!(
                e.tension <= accuracy * t_scale && e.amplitude <= accuracy * a_scale,
                "accuracy {accuracy}, stretch {s}: estimate {e:?} for T {} A {}",
                a.tension,
                a.amplitude
            );
            if a.phase != r.phase {
                mismatched += 1;
                continue;
            }
            let (dt, da) = ((a.tension - r.tension).abs(), (a.amplitude - r.amplitude).abs());
            worst_t = worst_t.max(dt / t_scale);
            worst_a = worst_a.max(da / a_scale);
            let floor = |rest: f64, scale: f64| 10.0 * rest + 1e-11 * scale;
            let rest = r.error_estimate.unwrap();
            let outlier = |name: &str, estimate: f64, error: f64| {
                let eff = estimate / error;
                if !(0.5..=5.0).contains(&eff) {
                    println!(
                        "  accuracy {accuracy:e}, stretch {s}, {:?}: {name} effectivity {eff:.2} (estimate \
                         {estimate:.2e}, true {error:.2e})",
                        a.phase
                    );
                }
            };
            if dt > floor(rest.tension, t_scale) {
                outlier("tension", e.tension, dt);
                effectivities.push(e.tension / dt);
            }
            if da > floor(rest.amplitude, a_scale) {
                outlier("amplitude", e.amplitude, da);
                effectivities.push(e.amplitude / da);
            }
        }
        effectivities.sort_by(f64::total_cmp);
        println!(
            "accuracy {accuracy:e}: {seconds:.2} s, worst true error T {worst_t:.2e} A {worst_a:.2e}, effectivity \
             {:?} .. {:?} over {} values, {mismatched} commands in another phase than the reference, largest mesh {:?}",
            effectivities.first(),
            effectivities.last(),
            effectivities.len(),
            model.adaptive_mesh().unwrap().largest
        );
        assert!(
            worst_t <= 5.0 * accuracy && worst_a <= 5.0 * accuracy,
            "true errors {worst_t:e}, {worst_a:e}"
        );
        assert!(mismatched <= 2, "{mismatched} commands answered in another phase");
        assert!(effectivities.len() >= 10, "too few effectivities to check: {}", effectivities.len());
        let (lo, hi) = (effectivities[0], effectivities[effectivities.len() - 1]);
        assert!(lo >= 0.5 && hi <= 5.0, "effectivity {lo} .. {hi}");
    }
}

/// Measured: 0.91 .. 1.18 at both accuracies (before the estimate's chord steps, up to 8.1 at
/// 1e-3, next to the fold of the separated branch).
#[test]
fn adaptive_answers_meet_their_accuracy_and_estimate_their_error() {
    check_cycle(10.0, (0.3, 5.1, 0.2), 1e-6);
}

/// The stiff case: at Gamma 20 the refined solves' Newton step alone left overestimates of about
/// 10 at accuracies 1e-2 and 1e-3 (up to 23.5 in `bench accuracy`).
#[test]
fn on_a_stiff_cylinder_the_estimate_tracks_the_true_error_at_coarse_accuracies() {
    check_cycle(20.0, (0.3, 10.7, 0.4), 1e-7);
}

/// A trace of the adaptive mesh along a cycle: `ADAPTIVE_TRACE=1e-4 cargo test --release --test
/// fem_accuracy trace -- --ignored --nocapture`.
#[test]
#[ignore]
fn trace() {
    let accuracy: f64 = std::env::var("ADAPTIVE_TRACE").ok().and_then(|s| s.parse().ok()).unwrap_or(1e-4);
    let gamma: f64 = std::env::var("TRACE_GAMMA").ok().and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let step: f64 = std::env::var("TRACE_STEP").ok().and_then(|s| s.parse().ok()).unwrap_or(0.2);
    let to: f64 = std::env::var("TRACE_TO").ok().and_then(|s| s.parse().ok()).unwrap_or(5.0);
    let length: f64 = std::env::var("TRACE_LENGTH").ok().and_then(|s| s.parse().ok()).unwrap_or(40.0);
    let from: f64 = std::env::var("TRACE_FROM").ok().and_then(|s| s.parse().ok()).unwrap_or(0.3);
    let slow_ms: f64 = std::env::var("TRACE_MS").ok().and_then(|s| s.parse().ok()).unwrap_or(100.0);
    let mut model = FemModel::adaptive(gamma, length, accuracy).unwrap();
    let n = ((to - from) / step).round() as usize;
    let up: Vec<f64> = (0..=n).map(|i| from + step * i as f64).collect();
    let t_all = std::time::Instant::now();
    for s in up.iter().chain(up.iter().rev().skip(1)) {
        let t0 = std::time::Instant::now();
        let a = model.step(*s);
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        let m = model.adaptive_mesh().unwrap();
        match a {
            Ok(a) => {
                let e = a.error_estimate.unwrap();
                let shares = model.last_estimate().map_or(String::new(), |e| {
                    format!(
                        " (R {:+.1e}/{:+.1e} Z {:+.1e}/{:+.1e})",
                        e.radial.tension, e.radial.amplitude, e.axial.tension, e.axial.amplitude
                    )
                });
                println!(
                    "{s:.3} {:<12} T {:.8} A {:.6} estT {:.2e} estA {:.2e}{shares} mesh {}x{} {ms:.0} ms",
                    a.phase.as_str(),
                    a.tension,
                    a.amplitude,
                    e.tension,
                    e.amplitude,
                    m.radial,
                    m.axial
                );
            }
            Err(e) => println!("{s:.3} ERROR {e} ({ms:.0} ms)"),
        }
        if ms > slow_ms
            && let Some(r) = model.last_report()
        {
            println!(
                "    substeps {} jumps {} ansatz {} newton {} arcs: {}",
                r.substeps,
                r.jumps,
                r.ansatz_jumps,
                r.newton_iterations,
                r.arcs.iter().map(|a| a.to_string()).collect::<Vec<_>>().join("; ")
            );
        }
    }
    println!("total {:.2} s", t_all.elapsed().as_secs_f64());
}

/// Costs of the FEM's primitives on a phase-separated state (`cargo test --release --test
/// fem_accuracy primitives -- --ignored --nocapture`).
#[test]
#[ignore]
fn primitives() {
    for (nr, nz) in [(2, 26), (2, 52), (4, 80), (2, 576)] {
        let cylinder = separated(10.0, 40.0, nr, nz, 1.5);
        let time = |f: &mut dyn FnMut()| {
            let runs = 50;
            let t0 = std::time::Instant::now();
            for _ in 0..runs {
                f();
            }
            t0.elapsed().as_secs_f64() * 1e3 / runs as f64
        };
        let residual = time(&mut || {
            cylinder.residual().unwrap();
        });
        let stable = time(&mut || {
            assert!(cylinder.is_stable().unwrap());
        });
        let step = time(&mut || {
            cylinder.clone().newton_step().unwrap();
        });
        let build = time(&mut || {
            Cylinder::new(FemConfig::new(10.0, 40.0, nr, nz)).unwrap();
        });
        println!(
            "{nr}x{nz} ({} unknowns): residual {residual:.3} ms, tangent+Cholesky {stable:.3} ms, Newton step \
             {step:.3} ms, new mesh {build:.3} ms",
            cylinder.free_unknowns()
        );
    }
}
