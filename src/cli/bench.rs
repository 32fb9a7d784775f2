//! `stretch-rig bench`: speed measurements that print numbers (targets are checked by reading
//! them, never by a timed test that could flake on a busy machine).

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
}

pub fn run(command: &BenchCommand) -> Result<(), CliError> {
    match *command {
        BenchCommand::Theory { count, repeats } => bench_theory(count.max(2), repeats.max(1)),
        BenchCommand::Wall { ref gamma, repeats } => return bench_wall(gamma, repeats.max(1)),
        BenchCommand::Ros { count, window } => return super::ros::bench_ros(count.max(1), window.max(1)),
        BenchCommand::Record { steps, profile_points, ref dir } => {
            return super::bag::bench_record(steps.max(1), profile_points, dir);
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
            let report = solve(&config).map_err(|e| CliError::Solver(format!("Gamma {gamma}: {e}")))?;
            times.push(start.elapsed().as_secs_f64() * 1e3);
            last = Some(report);
        }
        times.sort_by(f64::total_cmp);
        let r = last.unwrap_or_else(|| unreachable!("repeats >= 1"));
        let exact = ContinuumWall::new(gamma, GradientCoefficient::NeoHookean)
            .map_err(|e| CliError::Solver(e.to_string()))?;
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
