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
}

pub fn run(command: &BenchCommand) -> Result<(), CliError> {
    match *command {
        BenchCommand::Theory { count, repeats } => bench_theory(count.max(2), repeats.max(1)),
        BenchCommand::Ros { count, window } => return super::ros::bench_ros(count.max(1), window.max(1)),
    }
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
