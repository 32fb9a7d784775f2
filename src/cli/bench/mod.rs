//! `stretch-rig bench`: speed measurements that print numbers (targets are checked by reading
//! them, never by a timed test that could flake on a busy machine).

mod accuracy;
mod case_process;
mod load;
mod stiff;

use std::hint::black_box;
use std::time::Instant;

use stretch_rig::physics::theory::Theory;

use super::CliError;

#[derive(Debug, clap::Subcommand)]
pub enum BenchCommand {
    /// The full theory solve (spinodals, binodals, plateau, amplitude) over a Gamma sweep;
    /// target < 5 us per Gamma.
    Theory {
        /// Number of Gamma values in the sweep (log-spaced over each band).
        #[arg(long, default_value_t = 20_000)]
        count: usize,
        /// Timed repetitions of the sweep; the best and the median are reported.
        #[arg(long, default_value_t = 7)]
        repeats: usize,
    },
    /// The 1-D wall model at its default (adapted) mesh: time to a converged wall and its l_wall
    /// error against the exact continuum wall; target at Gamma = 6: < 20 ms to 1e-8 in l_wall.
    Wall {
        /// Gamma values to time.
        #[arg(long, value_delimiter = ',', default_values_t = [6.0, 5.7, 8.0, 10.0, 20.0, 50.0])]
        gamma: Vec<f64>,
        /// Timed repetitions per Gamma; the best and the median are reported.
        #[arg(long, default_value_t = 7)]
        repeats: usize,
    },
    /// The ROS 2 graph in this process (loopback only): command -> RigState round trip with the
    /// theory model, one command in flight (targets p50 < 200 us, p99 < 1 ms), then the RigState
    /// throughput with a window of commands in flight.
    Ros {
        /// Commands in the round-trip measurement.
        #[arg(long, default_value_t = 10_000)]
        count: usize,
        /// Commands in flight for the throughput measurement.
        #[arg(long, default_value_t = 100)]
        window: usize,
    },
    /// The bag writer (no DDS): messages/s and MB/s of the rig's message mix (command, state,
    /// tension, amplitude per step; with --profile-points > 0 a CylinderProfile too) against a
    /// plain buffered write of the same bytes to the same disk.
    Record {
        /// Steps (each 4 or 5 messages).
        #[arg(long, default_value_t = 50_000)]
        steps: usize,
        /// Nodes of the CylinderProfile per step (0: none, as the theory model).
        #[arg(long, default_value_t = 0)]
        profile_points: usize,
        /// Folder for the scratch files (removed afterwards).
        #[arg(long, value_name = "DIR", default_value = "target/bench-record")]
        dir: std::path::PathBuf,
    },
    /// The axisymmetric FEM on a ladder of meshes: one phase-separated state at mid-plateau
    /// and a full loading-unloading cycle, with errors against the theory and against the
    /// Richardson-extrapolated FEM value, run times, max |J - 1|, volume change and memory;
    /// targets for the Gamma = 10, L = 40 a cycle: < 20 ms per step, < 5 s per cycle with the
    /// amplitude within 1% of the converged FEM value.
    Fem {
        #[arg(long, default_value_t = 10.0)]
        gamma: f64,
        /// Cylinder length L, in a.
        #[arg(long, default_value_t = 40.0)]
        length: f64,
        /// Meshes RADIALxAXIAL, each refining the previous by 2 (the finest is the reference).
        #[arg(long, value_delimiter = ',', default_values_t = ["1x20".to_string(), "2x40".into(), "4x80".into(), "8x160".into()])]
        meshes: Vec<String>,
        /// How many of the coarsest meshes also run the full cycle.
        #[arg(long, default_value_t = 3)]
        cycle_meshes: usize,
        /// Command spacing of the cycle 0.3 -> 5 -> 0.3 (0.1: 95 commands).
        #[arg(long, default_value_t = 0.1)]
        step: f64,
        /// Also solve the mid-plateau state on a cylinder of this length (0: skip), on
        /// RADIALxAXIAL `--long-mesh`.
        #[arg(long, default_value_t = 100.0)]
        long: f64,
        #[arg(long, default_value = "2x100")]
        long_mesh: String,
    },
    /// The FEM under an imposed tension: the loading and unloading snap-throughs against the
    /// theory's tension maximum and minimum at each length (issue 17), landings, times.
    FemLoad {
        #[arg(long, value_delimiter = ',', default_values_t = [8.0, 10.0])]
        gammas: Vec<f64>,
        /// Cylinder lengths L, in a.
        #[arg(long, value_delimiter = ',', default_values_t = [40.0, 100.0, 200.0])]
        lengths: Vec<f64>,
        /// Axial elements per a of the half-cylinder (2 radial): 4 keeps the string's elements
        /// below the aspect at which the coarse mesh's homogeneous string turns spuriously
        /// unstable (docs/fem.md, "Load control").
        #[arg(long, default_value_t = 4.0)]
        axial_density: f64,
        /// Commands of the ramp from rest to 0.99 T_max.
        #[arg(long, default_value_t = 9)]
        ramp: usize,
    },
    /// Error against run time: the cycle lambda_min -> ... on fixed meshes and on the adaptive
    /// mesh at each accuracy, every answer's true error (against a reference cycle at a much
    /// finer accuracy) beside its estimate, and the theory and the 1-D model as points; prints a
    /// table and writes a log-log PNG.
    Accuracy {
        #[arg(long, default_value_t = 10.0)]
        gamma: f64,
        /// Cylinder length L, in a.
        #[arg(long, default_value_t = 40.0)]
        length: f64,
        /// Accuracies of the adaptive runs (relative error of tension and amplitude).
        #[arg(long, value_delimiter = ',', default_values_t = [1e-2, 1e-3, 1e-4, 1e-5, 1e-6])]
        accuracies: Vec<f64>,
        /// Fixed meshes RADIALxAXIAL (uniform), or `none`.
        #[arg(long, value_delimiter = ',', default_values_t = ["2x40".to_string(), "3x60".into(), "4x80".into()])]
        meshes: Vec<String>,
        /// Accuracy of the reference cycle the true errors are measured against.
        #[arg(long, default_value_t = 1e-7)]
        reference: f64,
        /// Lowest stretch of the cycle (0: the theory's zero-tension stretch lambda_min).
        #[arg(long, default_value_t = 0.3)]
        from: f64,
        /// Highest stretch of the cycle (0: 1.2 lambda2).
        #[arg(long, default_value_t = 5.0)]
        to: f64,
        /// Command spacing of the cycle.
        #[arg(long, default_value_t = 0.1)]
        step: f64,
        /// Seconds each cycle may run (checked between commands): the commands left after it are
        /// failures that say so, and the cycle is left out of the figure.
        #[arg(long, default_value_t = 1800.0)]
        budget: f64,
        /// The figure (log-log: worst true error per cycle against cycle time).
        #[arg(long, value_name = "PNG", default_value = "target/bench-accuracy.png")]
        plot: std::path::PathBuf,
        /// Also write every command of every model, with its estimate and true error, as CSV.
        #[arg(long, value_name = "CSV")]
        csv: Option<std::path::PathBuf>,
    },
    /// The adaptive FEM on stiff and extreme cases (the acceptance matrix): cycles lambda_min ->
    /// 1.2 lambda2 -> lambda_min at each Gamma, one-command jumps, stretches to 50 and 0.05, long
    /// and short cylinders; failures with their messages, estimates against the accuracy, jumps
    /// and plateau against the theory, times, largest mesh and each case's peak RSS (every case
    /// runs in a child process of its own, stopped by --budget even within a command).
    Stiff {
        #[arg(long, value_delimiter = ',', default_values_t = [5.8, 6.0, 7.0, 8.0, 10.0, 15.0, 20.0, 30.0, 50.0, 100.0])]
        gammas: Vec<f64>,
        /// Relative error target of every answer.
        #[arg(long, default_value_t = 1e-3)]
        accuracy: f64,
        /// Commands each way of a cycle.
        #[arg(long, default_value_t = 40)]
        commands: usize,
        /// Seconds a case may run before it stops (and says so), even within a command: each
        /// case runs in a child process, killed when its budget is spent.
        #[arg(long, default_value_t = 600.0)]
        budget: f64,
        /// Groups of cases: cycles, jumps, extremes, lengths, all.
        #[arg(long, value_delimiter = ',', default_values_t = ["all".to_string()])]
        groups: Vec<String>,
        /// Only these cases of the groups, by the key in the table's first column: gamma<G> (the
        /// cycle at each --gammas value, e.g. gamma100), jump-up, jump-down, jump-far, extremes,
        /// length10, length100, length400 (default: every case of the groups).
        #[arg(long, value_delimiter = ',')]
        cases: Vec<String>,
        // Internal (`--resolved JSON`, hidden, as for `launch`'s nodes): runs one resolved case,
        // as the bench hands it to its child process, and writes one JSON line per command on
        // stdout; the other flags are then ignored.
        #[command(flatten)]
        resolved: super::ros::ResolvedArg,
    },
}

pub fn run(command: &BenchCommand) -> Result<(), CliError> {
    match *command {
        BenchCommand::Theory { count, repeats } => bench_theory(count.max(2), repeats.max(1)),
        BenchCommand::Wall { ref gamma, repeats } => return bench_wall(gamma, repeats.max(1)),
        BenchCommand::Ros { count, window } => return super::ros::bench_ros(count.max(1), window.max(1)),
        BenchCommand::Record { steps, profile_points, ref dir } => {
            return super::bag::bench_record(steps.max(1), profile_points, dir);
        }
        BenchCommand::Fem { gamma, length, ref meshes, cycle_meshes, step, long, ref long_mesh } => {
            return bench_fem(gamma, length, meshes, cycle_meshes, step, long, long_mesh);
        }
        BenchCommand::FemLoad { ref gammas, ref lengths, axial_density, ramp } => {
            if !(axial_density.is_finite() && axial_density > 0.0) {
                return Err(CliError::Usage(format!(
                    "--axial-density must be finite and > 0, got {axial_density}"
                )));
            }
            return load::run(&load::Settings {
                gammas: gammas.clone(),
                lengths: lengths.clone(),
                axial_density,
                ramp: ramp.max(1),
            });
        }
        BenchCommand::Stiff {
            ref gammas,
            accuracy,
            commands,
            budget,
            ref groups,
            ref cases,
            ref resolved,
        } => {
            if let Some(case) = &resolved.resolved {
                return stiff::run_child(case);
            }
            return stiff::run(&stiff::Settings {
                gammas: gammas.clone(),
                accuracy,
                commands,
                budget,
                groups: groups.clone(),
                cases: cases.clone(),
            });
        }
        BenchCommand::Accuracy {
            gamma,
            length,
            ref accuracies,
            ref meshes,
            reference,
            from,
            to,
            step,
            budget,
            ref plot,
            ref csv,
        } => {
            return accuracy::run(&accuracy::Settings {
                gamma,
                length,
                accuracies: accuracies.clone(),
                meshes: if meshes.len() == 1 && meshes[0] == "none" {
                    Vec::new()
                } else {
                    meshes.iter().map(|m| parse_mesh(m)).collect::<Result<_, _>>()?
                },
                reference,
                from,
                to,
                step,
                budget,
                plot: plot.clone(),
                csv: csv.clone(),
            });
        }
    }
    Ok(())
}

fn bench_wall(gammas: &[f64], repeats: usize) -> Result<(), CliError> {
    use stretch_rig::physics::theory::GradientCoefficient;
    use stretch_rig::physics::wall1d::{ContinuumWall, WallConfig, solve};
    println!(
        "wall1d at the default mesh, best and median of {repeats} solves (continuum reference included)"
    );
    println!(
        "{:>7} {:>6} {:>11} {:>11} {:>10} {:>16} {:>12}",
        "Gamma", "dofs", "best [ms]", "median [ms]", "Newton it", "l_wall rel err", "|dT|/T*"
    );
    for &gamma in gammas {
        let config = WallConfig::new(gamma);
        let mut times = Vec::with_capacity(repeats);
        let mut last = None;
        for _ in 0..repeats {
            let start = Instant::now();
            let report = solve(&config).map_err(|e| CliError::solve_in(format!("Gamma {gamma}"), e))?;
            times.push(start.elapsed().as_secs_f64() * 1e3);
            last = Some(report);
        }
        times.sort_by(f64::total_cmp);
        let r = last.unwrap_or_else(|| unreachable!("repeats >= 1"));
        let exact = ContinuumWall::new(gamma, GradientCoefficient::NeoHookean).map_err(CliError::solve)?;
        let l_err = r.separated.wall.map_or(f64::NAN, |w| ((w.l_wall - exact.l_wall) / exact.l_wall).abs());
        println!(
            "{:>7} {:>6} {:>11.3} {:>11.3} {:>10} {:>16.2e} {:>12.2e}",
            gamma,
            r.dofs,
            times[0],
            times[repeats / 2],
            r.separated.newton.iterations,
            l_err,
            ((r.tension - r.theory.tension) / r.theory.tension).abs()
        );
    }
    println!("target: Gamma = 6 converged to 1e-8 in l_wall in < 20 ms");
    Ok(())
}

fn bench_theory(count: usize, repeats: usize) {
    let bands: [(&str, f64, f64); 4] = [
        ("near-critical eps 1e-10..1e-2", 1e-10, 1e-2),
        ("moderate eps 1e-2..1", 1e-2, 1.0),
        ("Gamma 6.66..100", 1.0 + 32f64.sqrt(), 100.0),
        ("Gamma 100..1e4", 100.0, 1e4),
    ];
    println!("theory solve: {count} values per band, best and median of {repeats} sweeps");
    println!("{:<32} {:>12} {:>12}", "band", "best [us]", "median [us]");
    for (name, lo, hi) in bands {
        let near = name.starts_with("near") || name.starts_with("moderate");
        let inputs: Vec<f64> = stretch_rig::plot::logspace(lo, hi, count).collect();
        let mut per_solve = Vec::with_capacity(repeats);
        for _ in 0..repeats {
            let start = Instant::now();
            for &x in &inputs {
                let theory = if near { Theory::from_eps(x) } else { Theory::new(x) };
                black_box(theory.ok());
            }
            per_solve.push(start.elapsed().as_secs_f64() * 1e6 / count as f64);
        }
        per_solve.sort_by(f64::total_cmp);
        println!("{:<32} {:>12.3} {:>12.3}", name, per_solve[0], per_solve[repeats / 2]);
    }
    println!("target: < 5 us per Gamma");
}

/// An adaptive accuracy given as `flag`: finite and within the FEM's accepted range, or a usage
/// error naming the flag and the range.
/// `--budget` of the benches that take one: seconds, finite and > 0.
pub(super) fn check_budget(budget: f64) -> Result<(), CliError> {
    if budget.is_finite() && budget > 0.0 {
        Ok(())
    } else {
        Err(CliError::Usage(format!("--budget must be a finite number of seconds > 0, got {budget}")))
    }
}

pub(super) fn check_accuracy(flag: &str, accuracy: f64) -> Result<(), CliError> {
    let (lo, hi) = stretch_rig::physics::fem::adapt::ACCURACY_RANGE;
    if accuracy.is_finite() && (lo..=hi).contains(&accuracy) {
        Ok(())
    } else {
        Err(CliError::Usage(format!("{flag} must be finite and in [{lo:e}, {hi:e}], got {accuracy}")))
    }
}

/// `RADIALxAXIAL` as element counts.
pub(super) fn parse_mesh(text: &str) -> Result<(usize, usize), CliError> {
    let bad = || CliError::Usage(format!("mesh must be RADIALxAXIAL (e.g. 2x40), got {text:?}"));
    let (r, z) = text.split_once('x').ok_or_else(bad)?;
    let (r, z): (usize, usize) = (r.trim().parse().map_err(|_| bad())?, z.trim().parse().map_err(|_| bad())?);
    let max = stretch_rig::rig::model::MAX_FEM_ELEMENTS;
    if !(1..=max).contains(&r) || !(1..=max).contains(&z) {
        return Err(CliError::Usage(format!("element counts must be between 1 and {max}, got {text:?}")));
    }
    Ok((r, z))
}

/// Peak resident memory of this process (`VmHWM`), in bytes; 0 where /proc is missing.
pub(super) fn peak_rss() -> u64 {
    peak_rss_of("/proc/self/status")
}

/// `VmHWM` of the process whose `/proc/<pid>/status` is `status`, in bytes; 0 where it is
/// missing (no /proc, or the process has ended).
fn peak_rss_of(status: &str) -> u64 {
    std::fs::read_to_string(status)
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
        })
        .map_or(0, |kb| kb * 1024)
}

/// The mid-plateau state on one mesh, started from the exact continuum wall placed where the
/// 1-D model puts it (the start the FEM converges from robustly).
struct SeparatedRun {
    stable: bool,
    dofs: usize,
    newton: usize,
    millis: f64,
    tension: f64,
    amplitude: f64,
    max_j_error: f64,
    volume_change: f64,
}

fn separated_run(gamma: f64, length: f64, mesh: (usize, usize), mid: f64) -> Result<SeparatedRun, CliError> {
    use stretch_rig::physics::fem::{Cylinder, FemConfig};
    use stretch_rig::physics::theory::GradientCoefficient;
    use stretch_rig::physics::wall1d::{ContinuumWall, WallConfig, solve};
    let solver = |e: Box<dyn std::error::Error + Send + Sync>| {
        CliError::solve_in(format!("Gamma {gamma}, L {length}, mesh {mesh:?}"), e)
    };
    let co = Theory::new(gamma).map_err(|e| solver(e.into()))?.coexistence().ok_or_else(|| {
        CliError::Usage(format!("Gamma {gamma} <= sqrt(32) has no phase-separated state to benchmark"))
    })?;
    let continuum =
        ContinuumWall::new(gamma, GradientCoefficient::NeoHookean).map_err(|e| solver(e.into()))?;
    let mut wall = WallConfig::new(gamma);
    wall.length = Some(length);
    wall.mean_stretch = Some(mid);
    let position = solve(&wall)
        .map_err(|e| solver(e.into()))?
        .separated
        .wall
        .map_or((co.lambda2 - mid) / (co.lambda2 - co.lambda1) * 0.5 * length, |w| w.position);
    let mut cylinder =
        Cylinder::new(FemConfig::new(gamma, length, mesh.0, mesh.1)).map_err(|e| solver(e.into()))?;
    let start = Instant::now();
    let step = cylinder
        .solve_from_ansatz(mid, |z| continuum.stretch_at(z - position))
        .map_err(|e| solver(e.into()))?;
    let millis = start.elapsed().as_secs_f64() * 1e3;
    let stable = cylinder.is_stable().map_err(|e| solver(e.into()))?;
    Ok(SeparatedRun {
        stable,
        dofs: cylinder.free_unknowns(),
        newton: step.newton.iterations,
        millis,
        tension: step.tension,
        amplitude: step.radius_max - step.radius_min,
        max_j_error: step.volume.max_j_error,
        volume_change: step.volume.total_change,
    })
}

fn bench_fem(
    gamma: f64,
    length: f64,
    meshes: &[String],
    cycle_meshes: usize,
    step: f64,
    long: f64,
    long_mesh: &str,
) -> Result<(), CliError> {
    use stretch_rig::physics::fem::FemConfig;
    use stretch_rig::physics::fem::rig::FemModel;
    use stretch_rig::physics::model::RigModel;
    let meshes: Vec<(usize, usize)> = meshes.iter().map(|m| parse_mesh(m)).collect::<Result<_, _>>()?;
    for (name, value) in [("length", length), ("long", long)] {
        if !(value.is_finite() && value >= 0.0) || (name == "length" && value == 0.0) {
            return Err(CliError::Usage(format!("--{name} must be a finite length > 0 (in a), got {value}")));
        }
    }
    if meshes.is_empty() || !(step.is_finite() && step > 0.0 && step < 4.7) {
        return Err(CliError::Usage(format!("need at least one mesh and a step in (0, 4.7), got {step}")));
    }
    let theory = Theory::new(gamma).map_err(|e| CliError::Usage(e.to_string()))?;
    let co = theory
        .coexistence()
        .ok_or_else(|| CliError::Usage(format!("Gamma {gamma} has no phase separation")))?;
    // The cycle's commands; the one nearest mid-plateau is where the amplitudes are compared.
    let count = ((4.7 / step).round() as usize).max(1);
    let up: Vec<f64> = (0..=count).map(|i| 0.3 + 4.7 * i as f64 / count as f64).collect();
    let commands: Vec<f64> = up.iter().chain(up.iter().rev().skip(1)).copied().collect();
    let mid = 0.5 * (co.lambda1 + co.lambda2);
    let probe = up.iter().copied().min_by(|a, b| (a - mid).abs().total_cmp(&(b - mid).abs())).unwrap_or(mid);
    let baseline = peak_rss();
    println!(
        "FEM bench: Gamma {gamma}, L = {length} a; theory T* {:.6} pi mu a^2, A {:.6} a (infinite cylinder)",
        co.tension, co.amplitude
    );
    println!("1. phase-separated state at lambda {probe:.4} (mid-plateau {mid:.4}), from the continuum wall");
    println!(
        "{:>7} {:>7} {:>7} {:>9} {:>12} {:>12} {:>10} {:>10} {:>10} {:>10} {:>9} {:>9} {:>11} {:>7}",
        "mesh",
        "DOFs",
        "Newton",
        "time[ms]",
        "T",
        "A [a]",
        "dT/T*",
        "dA/A_th",
        "dT/T_rich",
        "dA/A_rich",
        "max|J-1|",
        "dV/V",
        "peak RSS/DOF[B]",
        "stable"
    );
    let mut runs = Vec::new();
    for &mesh in &meshes {
        // A coarse mesh may fail (an inverted element on the steep wall): reported, skipped.
        match separated_run(gamma, length, mesh, probe) {
            Ok(run) => runs.push((mesh, run, peak_rss())),
            Err(e) => println!("{:>7} failed: {e}", format!("{}x{}", mesh.0, mesh.1)),
        }
    }
    // Richardson from the two finest meshes with the order observed on the three finest
    // (h halves from mesh to mesh); the order printed is that of each quantity.
    if runs.is_empty() {
        return Err(CliError::NoMeshSolved);
    }
    let order = |f: &dyn Fn(&SeparatedRun) -> f64| -> Option<f64> {
        let n = runs.len();
        (n >= 3).then(|| {
            let (a, b, c) = (f(&runs[n - 3].1), f(&runs[n - 2].1), f(&runs[n - 1].1));
            ((a - b) / (b - c)).abs().log2()
        })
    };
    let extrapolate = |f: &dyn Fn(&SeparatedRun) -> f64, p: Option<f64>| -> f64 {
        let n = runs.len();
        match (p, n) {
            (Some(p), _) if p.is_finite() && p > 0.5 => {
                let (b, c) = (f(&runs[n - 2].1), f(&runs[n - 1].1));
                c + (c - b) / (2f64.powf(p) - 1.0)
            }
            _ => f(&runs[n - 1].1),
        }
    };
    let tension_of = |r: &SeparatedRun| r.tension;
    let amplitude_of = |r: &SeparatedRun| r.amplitude;
    let j_of = |r: &SeparatedRun| r.max_j_error;
    let (p_t, p_a) = (order(&tension_of), order(&amplitude_of));
    let (t_rich, a_rich) = (extrapolate(&tension_of, p_t), extrapolate(&amplitude_of, p_a));
    for (mesh, r, rss) in &runs {
        println!(
            "{:>7} {:>7} {:>7} {:>9.1} {:>12.8} {:>12.8} {:>+10.2e} {:>+10.2e} {:>+10.2e} {:>+10.2e} {:>9.1e} {:>9.1e} {:>11.0} {:>7}",
            format!("{}x{}", mesh.0, mesh.1),
            r.dofs,
            r.newton,
            r.millis,
            r.tension,
            r.amplitude,
            (r.tension - co.tension) / co.tension,
            (r.amplitude - co.amplitude) / co.amplitude,
            (r.tension - t_rich) / t_rich,
            (r.amplitude - a_rich) / a_rich,
            r.max_j_error,
            r.volume_change,
            rss.saturating_sub(baseline) as f64 / r.dofs as f64,
            r.stable
        );
    }
    let show = |p: Option<f64>| p.map_or("n/a".to_string(), |p| format!("{p:.2}"));
    println!(
        "observed orders in h (three finest meshes): T {}, A {}, max|J-1| {}; Richardson T {t_rich:.9} pi mu a^2, \
         A {a_rich:.9} a (finite L: A/A_th - 1 = {:+.2e})",
        show(p_t),
        show(p_a),
        show(order(&j_of)),
        (a_rich - co.amplitude) / co.amplitude
    );

    println!(
        "2. cycle 0.3 -> 5 -> 0.3 in {} commands; amplitude at lambda {probe:.4} on loading vs the Richardson \
         FEM value of part 1",
        commands.len()
    );
    println!(
        "{:>7} {:>7} {:>9} {:>12} {:>12} {:>12} {:>10} {:>8} {:>12} {:>6} {:>7} {:>7} {:>12}",
        "mesh",
        "DOFs",
        "cycle[s]",
        "ms/command",
        "median ms",
        "max ms/cmd",
        "sub-steps",
        "Newton",
        "ms/sub-step",
        "jumps",
        "ansatz",
        "arc pts",
        "dA/A_rich"
    );
    // The jumps of the first mesh that completes the cycle, printed after the table.
    let mut arc_lines: Option<(String, Vec<String>)> = None;
    for &mesh in meshes.iter().take(cycle_meshes) {
        let name = format!("{}x{}", mesh.0, mesh.1);
        // The bare mesh (no per-command error estimate): `bench accuracy` measures the estimate.
        let mut model = FemModel::new(FemConfig::new(gamma, length, mesh.0, mesh.1))
            .map_err(|e| CliError::solve_in(format!("mesh {mesh:?}"), e))?
            .with_estimates(false);
        let mut failed = None;
        let (mut substeps, mut newton, mut jumps, mut worst, mut amplitude) = (0, 0, 0, 0.0f64, f64::NAN);
        let (mut ansatz, mut arc_points) = (0, 0);
        let mut jump_lines = Vec::new();
        let mut command_ms = Vec::with_capacity(commands.len());
        let start = Instant::now();
        for (i, &stretch) in commands.iter().enumerate() {
            let t0 = Instant::now();
            let answer = match model.step(stretch) {
                Ok(answer) => answer,
                Err(e) => {
                    failed = Some(e);
                    break;
                }
            };
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            worst = worst.max(ms);
            command_ms.push(ms);
            let report = model.last_report().unwrap_or_else(|| unreachable!("a command succeeded"));
            for arc in &report.arcs {
                jump_lines.push(format!(
                    "   {:>4} {:>7.4} {:>9.1} {:>7} {:>8} {:>11} {:>6} {:>8.4}..{:<8.4} {:>8}",
                    if i < up.len() { "up" } else { "down" },
                    stretch,
                    ms,
                    arc.steps,
                    arc.rejected,
                    arc.iterations,
                    arc.folds,
                    arc.stretch_min,
                    arc.stretch_max,
                    arc.switched
                ));
            }
            substeps += report.substeps;
            newton += report.newton_iterations;
            jumps += report.jumps;
            ansatz += report.ansatz_jumps;
            arc_points += report.arc_steps;
            if i < up.len() && stretch == probe {
                amplitude = answer.amplitude;
            }
        }
        let seconds = start.elapsed().as_secs_f64();
        if arc_lines.is_none() && failed.is_none() {
            arc_lines = Some((format!("{}x{}", mesh.0, mesh.1), jump_lines));
        }
        if let Some(e) = failed {
            println!("{name:>7} failed after {seconds:.2} s: {e}");
            continue;
        }
        println!(
            "{:>7} {:>7} {:>9.2} {:>12.1} {:>12.1} {:>12.1} {:>10} {:>8} {:>12.2} {:>6} {:>7} {:>7} {:>+12.2e}",
            format!("{}x{}", mesh.0, mesh.1),
            model.cylinder().free_unknowns(),
            seconds,
            seconds * 1e3 / commands.len() as f64,
            {
                command_ms.sort_by(f64::total_cmp);
                command_ms[command_ms.len() / 2]
            },
            worst,
            substeps,
            newton,
            seconds * 1e3 / substeps as f64,
            jumps,
            ansatz,
            arc_points,
            (amplitude - a_rich) / a_rich
        );
    }
    if let Some((mesh, lines)) = arc_lines {
        println!(
            "   jumps on {mesh} (pseudo-arclength continuation from the last stable state; natural = the last \
             stretch of the way by natural continuation on the stable branch)"
        );
        println!(
            "   {:>4} {:>7} {:>9} {:>7} {:>8} {:>11} {:>6} {:>18} {:>8}",
            "ramp", "stretch", "ms", "points", "rejected", "corrector", "folds", "stretch range", "natural"
        );
        for line in lines {
            println!("{line}");
        }
    }
    if long > 0.0 {
        let mesh = parse_mesh(long_mesh)?;
        let r = separated_run(gamma, long, mesh, probe)?;
        println!(
            "3. L = {long} a on {}x{}: {} DOFs, {} Newton, {:.0} ms, A {:.6} a (A/A_th - 1 = {:+.2e}), T/T* - 1 = {:+.2e}, \
             max|J-1| {:.1e}, peak RSS {:.1} MB",
            mesh.0,
            mesh.1,
            r.dofs,
            r.newton,
            r.millis,
            r.amplitude,
            (r.amplitude - co.amplitude) / co.amplitude,
            (r.tension - co.tension) / co.tension,
            r.max_j_error,
            peak_rss() as f64 / 1e6
        );
    }
    println!(
        "targets (Gamma 10, L 40 a): < 20 ms per sub-step, < 5 s per ~100-command cycle, |dA/A_rich| < 1%"
    );
    Ok(())
}
