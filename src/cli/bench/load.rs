//! `stretch-rig bench fem-load`: the FEM cylinder under an imposed tension (issue 17) at several
//! lengths: where the loading and unloading snap-throughs happen against the infinite
//! cylinder's tension maximum and minimum, where they land, how many separated states the
//! stretch-controlled march passes on the way, and the command times.

use std::time::Instant;

use stretch_rig::physics::fem::FemConfig;
use stretch_rig::physics::fem::rig::FemModel;
use stretch_rig::physics::model::RigModel;
use stretch_rig::physics::theory::Theory;

use crate::cli::CliError;

pub struct Settings {
    pub gammas: Vec<f64>,
    pub lengths: Vec<f64>,
    /// Axial elements per unit reference length of the half-cylinder (2 radial elements).
    pub axial_density: f64,
    /// Commands of the ramp from rest to 0.99 T_max.
    pub ramp: usize,
}

pub fn run(settings: &Settings) -> Result<(), CliError> {
    println!(
        "FEM under imposed tension: ramp 0 -> 0.99 T_max in {} commands, then 1.01 T_max (loading snap), \
         1.02 T_max, (T_max + T_min)/2, 0.99 T_min (unloading snap); 2 radial elements, {} axial per a of L/2",
        settings.ramp, settings.axial_density
    );
    println!(
        "{:>5} {:>6} {:>7} {:>24} {:>10} {:>9} {:>7} {:>24} {:>10} {:>9} {:>7} {:>8}",
        "Gamma",
        "L [a]",
        "mesh",
        "loading snap [held, at]",
        "/T_max-1",
        "lands",
        "load s",
        "unloading snap [at, held]",
        "/T_min-1",
        "lands",
        "unl. s",
        "total s"
    );
    for &gamma in &settings.gammas {
        let theory = Theory::new(gamma).map_err(CliError::solve)?;
        let Some(lc) = theory.load_control() else {
            println!("{gamma:>5}: no phase separation, no snap-through");
            continue;
        };
        let (t_max, t_min) = (lc.loading.tension, lc.unloading.tension);
        for &length in &settings.lengths {
            let nz = ((0.5 * length * settings.axial_density).ceil() as usize).max(1);
            let name = format!("Gamma {gamma}, L {length}");
            let fail = |e: &dyn std::fmt::Display| CliError::solve_in(name.clone(), e.to_string());
            let mut model = FemModel::new(FemConfig::new(gamma, length, 2, nz)).map_err(|e| fail(&e))?;
            let started = Instant::now();
            for i in 1..=settings.ramp {
                model.step_tension(0.99 * t_max * i as f64 / settings.ramp as f64).map_err(|e| fail(&e))?;
            }
            let snap_at = |model: &mut FemModel, tension: f64| -> Result<(f64, f64, f64, f64), CliError> {
                let t0 = Instant::now();
                let answer = model.step_tension(tension).map_err(|e| fail(&e))?;
                let seconds = t0.elapsed().as_secs_f64();
                let report = model.last_load_report().expect("answered");
                let snap =
                    report.snaps.first().ok_or_else(|| fail(&format!("no snap-through at T = {tension}")))?;
                Ok((snap.held, snap.at, answer.stretch, seconds))
            };
            let (held, at, landed, load_s) = snap_at(&mut model, 1.01 * t_max)?;
            model.step_tension(1.02 * t_max).map_err(|e| fail(&e))?;
            model.step_tension(0.5 * (t_max + t_min)).map_err(|e| fail(&e))?;
            let (held2, at2, landed2, unload_s) = snap_at(&mut model, 0.99 * t_min)?;
            println!(
                "{gamma:>5} {length:>6} {:>7} {:>24} {:>+10.1e} {:>9.5} {load_s:>7.2} {:>24} {:>+10.1e} {:>9.5} \
                 {unload_s:>7.2} {:>8.1}",
                format!("2x{nz}"),
                format!("[{held:.7}, {at:.7}]"),
                held / t_max - 1.0,
                landed,
                format!("[{at2:.7}, {held2:.7}]"),
                held2 / t_min - 1.0,
                landed2,
                started.elapsed().as_secs_f64()
            );
        }
        println!(
            "{gamma:>5} theory: T_max {t_max:.7} (lambda_- {:.5}) -> lambda {:.5} at 1.01 T_max; T_min {t_min:.7} \
             (lambda_+ {:.5}) -> lambda {:.5} at 0.99 T_min",
            lc.loading.from,
            theory
                .stretch_at_tension(
                    1.01 * t_max,
                    stretch_rig::physics::load_control::HomogeneousBranch::String
                )
                .map_err(CliError::solve)?
                .unwrap_or(f64::NAN),
            lc.unloading.from,
            theory
                .stretch_at_tension(0.99 * t_min, stretch_rig::physics::load_control::HomogeneousBranch::Bead)
                .map_err(CliError::solve)?
                .unwrap_or(f64::NAN),
        );
    }
    Ok(())
}
