//! Figures of the 1-D wall model, after the paper's Fig. 4b-c: wall profiles collapsing onto the
//! tanh law as Gamma -> sqrt(32), and the wall length against Gamma.

use std::path::{Path, PathBuf};

use super::{
    Legend, PALETTE, Panel, PlotError, Series, Stroke, ensure_folder, linspace, logspace, render_png,
};
use crate::physics::continuum_wall::ContinuumWall;
use crate::physics::theory::{GAMMA_CRITICAL, GradientCoefficient, near_critical};
use crate::physics::wall1d::{WallConfig, WallError, solve};

/// Writes `fig4_walls.png` into `dir`; returns its path.
pub fn write_figures(dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    ensure_folder(dir)?;
    let path = dir.join("fig4_walls.png");
    let failed = |e: WallError| PlotError::Draw { path: path.clone(), message: e.to_string() };
    let panels = vec![profiles_panel().map_err(failed)?, wall_length_panel().map_err(failed)?];
    render_png(&path, &panels, 2, (1500, 650))?;
    Ok(vec![path])
}

/// `h = (lambda - mid) / (jump / 2)` against `z / w_asym`: the near-critical law is `tanh`.
fn profiles_panel() -> Result<Panel, WallError> {
    let mut series = Vec::new();
    for (i, gamma) in [10.0, 8.0, 7.0, 6.0, 5.7].into_iter().enumerate() {
        let r = solve(&WallConfig::new(gamma))?;
        let Some(w) = r.separated.wall else { continue };
        let half_width = 0.5 * r.l_wall_asymptotic;
        let mid = 0.5 * (w.lambda_bead + w.lambda_string);
        let half_jump = 0.5 * (w.lambda_string - w.lambda_bead);
        let p = &r.separated.profile;
        let points =
            p.z.iter()
                .zip(&p.stretch)
                .map(|(&z, &l)| ((z - w.position) / half_width, (l - mid) / half_jump))
                .collect();
        series.push(Series::new(format!("Γ = {gamma}"), points, PALETTE[i], Stroke::Solid));
    }
    let tanh = linspace(-4.0, 4.0, 200).map(|x| (x, x.tanh())).collect();
    series.push(Series::new(
        "tanh (near-critical law)",
        tanh,
        plotters::style::RGBColor(0, 0, 0),
        Stroke::Dashed,
    ));
    Ok(Panel {
        title: "(b) wall profiles, scaled by the tanh law".into(),
        x_label: "(z − z_wall) 2^(3/4) √ε / (√17 a)".into(),
        y_label: "(λ − λ_mid) / (Δλ/2)".into(),
        x_range: (-4.0, 4.0),
        y_range: (-1.1, 1.1),
        log_x: false,
        log_y: false,
        series,
        legend: Legend::UpperLeft,
    })
}

fn wall_length_panel() -> Result<Panel, WallError> {
    let eps_fe: Vec<f64> = logspace(1e-3, 9.0, 9).collect();
    let mut fe = Vec::new();
    for &eps in &eps_fe {
        let r = solve(&WallConfig::new(GAMMA_CRITICAL + eps))?;
        if let Some(w) = r.separated.wall {
            fe.push((r.eps, w.l_wall));
        }
    }
    let eps_line: Vec<f64> = logspace(1e-3, 10.0, 60).collect();
    let continuum = |gradient| -> Result<Vec<(f64, f64)>, WallError> {
        eps_line.iter().map(|&e| Ok((e, ContinuumWall::new(GAMMA_CRITICAL + e, gradient)?.l_wall))).collect()
    };
    let asymptote =
        |gradient| eps_line.iter().map(|&e| (e, near_critical::wall_length(e, gradient))).collect();
    Ok(Panel {
        title: "(c) wall length l_wall against Γ".into(),
        x_label: "ε = Γ − √32".into(),
        y_label: "l_wall  [a]".into(),
        x_range: (1e-3, 10.0),
        y_range: (0.5, 300.0),
        log_x: true,
        log_y: true,
        series: vec![
            Series::new(
                "printed 1/16 term, exact (√(33/34) shorter)",
                continuum(GradientCoefficient::PaperPrinted)?,
                PALETTE[2],
                Stroke::Solid,
            ),
            Series::new(
                "1-D model, exact (first integral)",
                continuum(GradientCoefficient::NeoHookean)?,
                PALETTE[0],
                Stroke::Solid,
            ),
            Series::new(
                "2√17 a / (2^(3/4) √ε)",
                asymptote(GradientCoefficient::NeoHookean),
                PALETTE[0],
                Stroke::Dashed,
            ),
            Series::new("1-D model, finite elements", fe, PALETTE[1], Stroke::Markers),
        ],
        legend: Legend::UpperMiddle,
    })
}
