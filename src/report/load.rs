//! The load-control figure (`load_control.png`, issue 17): a run's load-controlled answers as
//! stretch against the imposed tension, beside its displacement-controlled answers as tension
//! against the imposed stretch, each with the theory's two loops of the infinite cylinder:
//!
//! * the **Z-loop** of load control (snap-through at the tension maximum `T_max = T(lambda_-)` on
//!   loading and at the minimum `T_min = T(lambda_+)` on unloading; vertical in (T, lambda));
//! * the **Maxwell plateau** at `T*` between the binodals `lambda1` and `lambda2` (the
//!   equilibrium alternative), which is also where displacement control separates.
//!
//! Each panel plots the imposed quantity on the horizontal axis, so the jumps of the run (a
//! command that leaves its branch) are vertical in both.

use std::path::{Path, PathBuf};

use crate::physics::load_control::HomogeneousBranch;
use crate::physics::theory::Theory;
use crate::plot::{Legend, PALETTE, Panel, Series, Stroke, render_png};
use crate::rig::protocol::Command;
use crate::viz::geometry::load_control_loop;

use super::{ReportError, RunRecord, law_title, range, theory_loop};

/// The homogeneous stretch at `tension` on `branch`, if the branch has one.
fn branch_stretch(theory: &Theory, tension: f64, branch: HomogeneousBranch) -> Option<f64> {
    theory.stretch_at_tension(tension, branch).ok().flatten()
}

/// Writes `load_control.png` into `dir` when the run has load-controlled answers; `None` when it
/// has none (or the theory does not separate at its Gamma: no loop to draw).
pub fn write_figure(record: &RunRecord, dir: &Path) -> Result<Option<PathBuf>, ReportError> {
    let theory = Theory::with_material(record.gamma, record.material)?;
    let (Some(snap), Some(co)) = (theory.load_control(), theory.coexistence()) else { return Ok(None) };
    let answered: Vec<_> = record.answered().filter(|(s, _)| !s.is_error()).collect();
    let loaded: Vec<(f64, f64)> = answered
        .iter()
        .filter(|(_, c)| matches!(c, Command::Tension(_)))
        .map(|(s, _)| (s.tension, s.stretch))
        .collect();
    if loaded.is_empty() {
        return Ok(None);
    }
    let held: Vec<(f64, f64)> = answered
        .iter()
        .filter(|(_, c)| matches!(c, Command::Stretch(_)))
        .map(|(s, _)| (s.stretch, s.tension))
        .collect();
    // The tensions shown: the run's and the theory's jumps; the branches are drawn between the
    // stretches where they carry the ends of that range.
    let (t_lo, t_hi) = range(
        loaded
            .iter()
            .map(|p| p.0)
            .chain(held.iter().map(|p| p.1))
            .chain([snap.unloading.tension, snap.loading.tension]),
    );
    let lo = branch_stretch(&theory, t_lo, HomogeneousBranch::Bead).unwrap_or(snap.unloading.to);
    let hi = branch_stretch(&theory, t_hi, HomogeneousBranch::String).unwrap_or(snap.loading.to);
    let Some((z, maxwell)) = load_control_loop(record.gamma, record.material, lo, hi) else {
        return Ok(None);
    };
    let maxwell = maxwell.to_vec();
    let swap = |points: &[(f64, f64)]| points.iter().map(|&(a, b)| (b, a)).collect::<Vec<_>>();
    let label = format!("{} (run)", record.model);
    let z_label = format!(
        "theory, load control: jumps at T_max = {:.4}, T_min = {:.4}",
        snap.loading.tension, snap.unloading.tension
    );
    let maxwell_label =
        format!("Maxwell plateau T* = {:.4} (λ {:.3} – {:.3})", co.tension, co.lambda1, co.lambda2);
    let mut panels = Vec::new();
    {
        let series = vec![
            Series::new(z_label.clone(), swap(&z), PALETTE[1], Stroke::Solid),
            Series::new(maxwell_label.clone(), swap(&maxwell), PALETTE[2], Stroke::Dashed),
            Series::new(format!("{label}, imposed tension"), loaded.clone(), PALETTE[0], Stroke::Markers),
        ];
        let (y_lo, y_hi) = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.1)));
        panels.push(Panel {
            title: format!(
                "Load control: stretch against imposed tension, Γ = {}{}",
                record.gamma,
                law_title(&record.material)
            ),
            x_label: "imposed tension T [π μ a²]".into(),
            y_label: "stretch λ".into(),
            x_range: (t_lo, t_hi),
            // Headroom above the curves for the legend.
            y_range: (y_lo, y_hi + 0.35 * (y_hi - y_lo)),
            log_x: false,
            log_y: false,
            series,
            legend: Legend::UpperLeft,
        });
    }
    if !held.is_empty() {
        let stretch_only = RunRecord {
            states: answered
                .iter()
                .filter(|(_, c)| matches!(c, Command::Stretch(_)))
                .map(|(s, _)| (*s).clone())
                .collect(),
            commands: answered
                .iter()
                .filter(|(_, c)| matches!(c, Command::Stretch(_)))
                .map(|(_, c)| *c)
                .collect(),
            ..record.clone()
        };
        let displacement: Vec<(f64, f64)> = theory_loop(&stretch_only).iter().map(|p| (p.0, p.1)).collect();
        let series = vec![
            Series::new(
                "theory, displacement control (same stretches)",
                displacement,
                PALETTE[3],
                Stroke::Solid,
            ),
            Series::new(z_label, z, PALETTE[1], Stroke::Dashed),
            Series::new(maxwell_label, maxwell, PALETTE[2], Stroke::Dashed),
            Series::new(format!("{label}, imposed stretch"), held, PALETTE[0], Stroke::Markers),
        ];
        let x_range = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
        panels.push(Panel {
            title: format!(
                "Displacement control: tension against imposed stretch, Γ = {}{}",
                record.gamma,
                law_title(&record.material)
            ),
            x_label: "imposed stretch λ".into(),
            y_label: "T [π μ a²]".into(),
            x_range,
            y_range: (t_lo, t_hi + 0.35 * (t_hi - t_lo)),
            log_x: false,
            log_y: false,
            series,
            legend: Legend::UpperLeft,
        });
    }
    let png = dir.join("load_control.png");
    let width = 760 * panels.len() as u32;
    render_png(&png, &panels, panels.len(), (width, 620))?;
    Ok(Some(png))
}
