//! `stretch-rig wall`: the 1-D wall model at one Gamma and mean stretch.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;

use stretch_rig::physics::hysteresis::Phase;
use stretch_rig::physics::theory::GradientCoefficient;
use stretch_rig::physics::wall1d::{self, WallConfig, WallError, WallReport};

use super::{CliError, parse_gamma};

#[derive(Debug, clap::Args)]
pub struct WallArgs {
    /// Elastocapillary number Gamma = gamma/(mu a); must exceed sqrt(32).
    #[arg(long, short = 'g', value_name = "G", default_value = "6", value_parser = parse_gamma, allow_negative_numbers = true)]
    pub gamma: f64,
    /// Imposed mean stretch (default: the middle of the plateau).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub mean_stretch: Option<f64>,
    /// Reference length L of the whole cylinder, in a (default: long enough for both plateaus
    /// to converge to ~1e-11).
    #[arg(long, value_name = "L", allow_negative_numbers = true)]
    pub length: Option<f64>,
    /// Uniform mesh of N elements on the half-cylinder (default: a graded mesh adapted to the
    /// wall).
    #[arg(long, value_name = "N")]
    pub elements: Option<usize>,
    /// Polynomial degree of the elements.
    #[arg(long, value_name = "P", default_value_t = 4)]
    pub degree: usize,
    /// Gradient coefficient: neo-Hookean 1/8 (the sqrt(17) law) or the paper's printed 1/16.
    #[arg(long, value_enum, default_value_t)]
    pub gradient: GradientCoefficient,
    /// Print exactly one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Write the profile (z, current z, stretch, radius at the nodes) as CSV.
    #[arg(long, value_name = "FILE")]
    pub profile: Option<PathBuf>,
}

/// What `wall` prints (text and JSON share it).
#[derive(Debug, Serialize)]
pub struct WallSummary {
    pub gamma: f64,
    pub eps: f64,
    pub mean_stretch: f64,
    pub length: f64,
    pub elements: usize,
    pub degree: usize,
    pub dofs: usize,
    pub gradient: GradientCoefficient,
    pub phase: Phase,
    pub tension: f64,
    pub tension_theory: f64,
    pub lambda1_theory: f64,
    pub lambda2_theory: f64,
    pub lambda_bead: Option<f64>,
    pub lambda_string: Option<f64>,
    pub wall_position: Option<f64>,
    pub wall_position_current: Option<f64>,
    pub l_wall: Option<f64>,
    pub l_wall_current: Option<f64>,
    pub l_wall_asymptotic: f64,
    pub wall_energy: Option<f64>,
    pub energy_separated: f64,
    pub energy_homogeneous: f64,
    pub homogeneous_stable: bool,
    pub newton_iterations: usize,
    pub residual: f64,
    pub constrained_minimum: bool,
    pub seconds: f64,
    pub notes: Vec<String>,
}

impl WallSummary {
    fn new(r: &WallReport) -> Self {
        let w = r.separated.wall;
        Self {
            gamma: r.gamma,
            eps: r.eps,
            mean_stretch: r.mean_stretch,
            length: r.length,
            elements: r.elements,
            degree: r.degree,
            dofs: r.dofs,
            gradient: r.gradient,
            phase: r.phase,
            tension: r.tension,
            tension_theory: r.theory.tension,
            lambda1_theory: r.theory.lambda1,
            lambda2_theory: r.theory.lambda2,
            lambda_bead: w.map(|w| w.lambda_bead),
            lambda_string: w.map(|w| w.lambda_string),
            wall_position: w.map(|w| w.position),
            wall_position_current: w.map(|w| w.position_current),
            l_wall: w.map(|w| w.l_wall),
            l_wall_current: w.map(|w| w.l_wall_current),
            l_wall_asymptotic: r.l_wall_asymptotic,
            wall_energy: w.map(|w| w.energy),
            energy_separated: r.separated.energy,
            energy_homogeneous: r.homogeneous.energy,
            homogeneous_stable: r.homogeneous.stable,
            newton_iterations: r.separated.newton.iterations,
            residual: r.separated.newton.residual,
            constrained_minimum: r.separated.newton.minimum,
            seconds: r.seconds,
            notes: r.notes.clone(),
        }
    }
}

pub fn run(args: &WallArgs) -> Result<(), CliError> {
    let config = WallConfig {
        gamma: args.gamma,
        mean_stretch: args.mean_stretch,
        length: args.length,
        elements: args.elements,
        degree: args.degree,
        gradient: args.gradient,
        ..WallConfig::new(args.gamma)
    };
    let report = wall1d::solve(&config).map_err(|e| match e {
        WallError::Singular { .. } | WallError::Stagnated { .. } => CliError::solve(e),
        _ => CliError::Usage(e.to_string()),
    })?;
    if let Some(path) = &args.profile {
        write_profile(path, &report)?;
    }
    let summary = WallSummary::new(&report);
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    if args.json {
        let text = serde_json::to_string_pretty(&summary).map_err(std::io::Error::other)?;
        writeln!(out, "{text}")?;
        return Ok(());
    }
    let show = |v: Option<f64>| v.map_or_else(|| "none (no wall)".to_string(), |v| format!("{v}"));
    let rel = |v: Option<f64>, reference: f64| {
        v.map_or_else(String::new, |v| {
            format!("  (rel. diff. from theory {:.1e})", (v - reference).abs() / reference)
        })
    };
    let s = &summary;
    writeln!(out, "gamma                {}    eps = {}", s.gamma, s.eps)?;
    writeln!(out, "mean_stretch         {}", s.mean_stretch)?;
    writeln!(
        out,
        "cylinder             L = {} a (half modelled), {} elements of degree {}, {} dofs",
        s.length, s.elements, s.degree, s.dofs
    )?;
    writeln!(out, "phase                {}", s.phase.as_str())?;
    writeln!(
        out,
        "tension              {}    [pi mu a^2]{}",
        s.tension,
        rel(Some(s.tension), s.tension_theory)
    )?;
    writeln!(out, "lambda_bead          {}{}", show(s.lambda_bead), rel(s.lambda_bead, s.lambda1_theory))?;
    writeln!(
        out,
        "lambda_string        {}{}",
        show(s.lambda_string),
        rel(s.lambda_string, s.lambda2_theory)
    )?;
    writeln!(out, "wall_position        {}    [a, reference]", show(s.wall_position))?;
    writeln!(out, "l_wall               {}    [a, reference]", show(s.l_wall))?;
    writeln!(out, "l_wall_current       {}    [a, current]", show(s.l_wall_current))?;
    writeln!(out, "l_wall_asymptotic    {}    [a] (near-critical tanh law)", s.l_wall_asymptotic)?;
    writeln!(out, "wall_energy          {}    [pi mu a^3]", show(s.wall_energy))?;
    writeln!(
        out,
        "energies             separated {}, homogeneous {} ({})    [pi mu a^3]",
        s.energy_separated,
        s.energy_homogeneous,
        if s.homogeneous_stable { "stable" } else { "unstable" }
    )?;
    writeln!(
        out,
        "newton               {} iterations, residual {:.1e}, constrained minimum: {}",
        s.newton_iterations, s.residual, s.constrained_minimum
    )?;
    writeln!(out, "time                 {:.3} ms", 1e3 * s.seconds)?;
    for note in &s.notes {
        writeln!(out, "note: {note}")?;
    }
    Ok(())
}

/// Writes the profile next to its destination, then renames it over: a failed run never leaves
/// a half-written file.
fn write_profile(path: &Path, report: &WallReport) -> Result<(), CliError> {
    let p = &report.separated.profile;
    let mut text = String::from("z,current_z,stretch,radius\n");
    for i in 0..p.z.len() {
        text.push_str(&format!("{},{},{},{}\n", p.z[i], p.current_z[i], p.stretch[i], p.radius[i]));
    }
    let partial = path.with_extension("csv.partial");
    std::fs::write(&partial, text)
        .and_then(|()| std::fs::rename(&partial, path))
        .map_err(|e| CliError::Usage(format!("cannot write profile {}: {e}", path.display())))
}
