//! `stretch-rig theory`: the closed-form theory at one Gamma, as text, JSON or a cycle CSV.

use std::io::Write;

use serde::Serialize;

use stretch_rig::physics::hysteresis::{HysteresisPredictor, cycle_protocol};
use stretch_rig::physics::theory::{GradientCoefficient, Theory};
use stretch_rig::rig::material::{MaterialData, law_words};

use super::ros::MaterialArgs;
use super::{CliError, parse_gamma};

#[derive(Debug, clap::Args)]
pub struct TheoryArgs {
    /// Elastocapillary number Gamma = gamma/(mu a); phase separation needs Gamma > sqrt(32).
    #[arg(long, short = 'g', value_name = "G", default_value = "10", value_parser = parse_gamma, allow_negative_numbers = true)]
    pub gamma: f64,
    /// Print exactly one JSON object (null where there is no phase separation).
    #[arg(long, conflicts_with = "cycle")]
    pub json: bool,
    /// Print the predicted hysteresis loop FROM -> TO -> FROM in steps of STEP as CSV.
    #[arg(long, value_name = "FROM:TO:STEP", value_parser = parse_cycle, allow_hyphen_values = true)]
    pub cycle: Option<(f64, f64, f64)>,
    /// Gradient coefficient of the 1-D wall theory used for l_wall_asymptotic.
    #[arg(long, value_enum, default_value_t)]
    pub gradient: GradientCoefficient,
    #[command(flatten)]
    pub material: MaterialArgs,
}

/// The summary printed by `theory` (text and JSON share it, so the keys are the same).
#[derive(Debug, Serialize)]
pub struct TheorySummary {
    pub gamma: f64,
    /// The law and its parameter (absent for neo-Hookean: the output is as before the laws).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub material: Option<MaterialData>,
    /// The law's critical Gamma (absent for neo-Hookean, whose is sqrt(32)).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gamma_critical: Option<f64>,
    /// `Gamma - Gamma_c`.
    pub eps: f64,
    pub phase_separates: bool,
    pub lambda_min: f64,
    pub lambda_minus: Option<f64>,
    pub lambda_plus: Option<f64>,
    pub lambda1: Option<f64>,
    pub lambda2: Option<f64>,
    pub tension_plateau: Option<f64>,
    pub amplitude: Option<f64>,
    pub l_wall_asymptotic: Option<f64>,
    pub gradient: GradientCoefficient,
}

impl TheorySummary {
    pub fn new(theory: &Theory, gradient: GradientCoefficient) -> Self {
        let sp = theory.spinodals();
        let co = theory.coexistence();
        let neo_hookean = theory.material().is_neo_hookean();
        Self {
            gamma: theory.gamma(),
            material: (!neo_hookean).then(|| theory.material().into()),
            gamma_critical: (!neo_hookean).then(|| theory.critical().gamma),
            eps: theory.eps(),
            phase_separates: theory.phase_separates(),
            lambda_min: theory.lambda_min(),
            lambda_minus: sp.map(|s| s.lambda_minus),
            lambda_plus: sp.map(|s| s.lambda_plus),
            lambda1: co.map(|c| c.lambda1),
            lambda2: co.map(|c| c.lambda2),
            tension_plateau: co.map(|c| c.tension),
            amplitude: co.map(|c| c.amplitude),
            l_wall_asymptotic: theory.wall_length_asymptotic(gradient),
            gradient,
        }
    }
}

pub fn run(args: &TheoryArgs) -> Result<(), CliError> {
    let material = args.material.material()?;
    let theory = Theory::with_material(args.gamma, material).map_err(|e| CliError::Usage(e.to_string()))?;
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    if let Some((from, to, step)) = args.cycle {
        let stretches = cycle_protocol(from, to, step).map_err(|e| CliError::Usage(e.to_string()))?;
        // Every stretch inside the law's range before any line is printed (Gent's locking).
        for &stretch in &stretches {
            theory.check_stretch(stretch).map_err(|e| CliError::Usage(format!("--cycle: {e}")))?;
        }
        let mut predictor = HysteresisPredictor::new(theory);
        writeln!(out, "stretch,branch,tension,amplitude,phase,bead_fraction")?;
        for stretch in stretches {
            let p = predictor.step(stretch).map_err(|e| CliError::Usage(e.to_string()))?;
            writeln!(
                out,
                "{},{},{},{},{},{}",
                p.stretch,
                p.branch.as_str(),
                p.tension,
                p.amplitude,
                p.phase.as_str(),
                p.bead_fraction
            )?;
        }
        return Ok(());
    }
    let summary = TheorySummary::new(&theory, args.gradient);
    if args.json {
        let text = serde_json::to_string_pretty(&summary).map_err(std::io::Error::other)?;
        writeln!(out, "{text}")?;
        return Ok(());
    }
    let show = |value: Option<f64>| value.map_or_else(|| "none".to_string(), |v| format!("{v}"));
    writeln!(out, "gamma              {}    (Gamma = gamma/(mu a))", summary.gamma)?;
    match summary.gamma_critical {
        None => writeln!(out, "eps                {}    (Gamma - sqrt(32))", summary.eps)?,
        Some(critical) => {
            writeln!(out, "law                {}", law_words(&material))?;
            writeln!(out, "gamma_critical     {critical}    (the law's critical point)")?;
            writeln!(out, "eps                {}    (Gamma - gamma_critical)", summary.eps)?;
        }
    }
    writeln!(out, "lambda_min         {}    (zero tension)", summary.lambda_min)?;
    if !summary.phase_separates {
        match summary.gamma_critical {
            None => {
                writeln!(out, "no phase separation: Gamma <= sqrt(32) = 5.656854..., the energy is convex")?
            }
            Some(c) => {
                writeln!(out, "no phase separation: Gamma <= gamma_critical = {c}, the energy is convex")?
            }
        }
        return Ok(());
    }
    writeln!(out, "lambda_minus       {}    (spinodal, loading jump)", show(summary.lambda_minus))?;
    writeln!(out, "lambda_plus        {}    (spinodal, unloading jump)", show(summary.lambda_plus))?;
    writeln!(out, "lambda1            {}    (bead binodal)", show(summary.lambda1))?;
    writeln!(out, "lambda2            {}    (string binodal)", show(summary.lambda2))?;
    writeln!(out, "tension_plateau    {}    [pi mu a^2]", show(summary.tension_plateau))?;
    writeln!(out, "amplitude          {}    [a]", show(summary.amplitude))?;
    writeln!(
        out,
        "l_wall_asymptotic  {}    [a] (near-critical tanh law, {} gradient term)",
        show(summary.l_wall_asymptotic),
        match summary.gradient {
            GradientCoefficient::NeoHookean => "neo-Hookean 1/8",
            GradientCoefficient::PaperPrinted => "paper-printed 1/16",
        }
    )?;
    Ok(())
}

/// Parses `FROM:TO:STEP` (three numbers); the values themselves are checked by the protocol.
fn parse_cycle(text: &str) -> Result<(f64, f64, f64), String> {
    let parts: Vec<&str> = text.split(':').collect();
    let [from, to, step] = parts.as_slice() else {
        return Err(format!("expected FROM:TO:STEP (three numbers), got '{text}'"));
    };
    let number =
        |name: &str, s: &str| s.trim().parse::<f64>().map_err(|_| format!("{name} '{s}' is not a number"));
    let cycle = (number("FROM", from)?, number("TO", to)?, number("STEP", step)?);
    cycle_protocol(cycle.0, cycle.1, cycle.2).map_err(|e| e.to_string())?;
    Ok(cycle)
}
