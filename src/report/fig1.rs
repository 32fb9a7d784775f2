//! Paper Fig. 1: FEM equilibrium shapes of one cylinder (L = 40 a, 2 x 40 mesh) across Gamma,
//! each ramped from rest into the middle of its plateau, coloured by the pressure on the axis:
//! `fig1_shapes.png` (meridians, stacked) and, in a build with the feature `rerun`,
//! `fig1_shapes.rrd` (the surfaces side by side).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use plotters::prelude::*;

use super::ReportError;
use crate::physics::fem::FemConfig;
use crate::physics::fem::rig::FemModel;
use crate::physics::hysteresis::Phase;
use crate::physics::model::{AxialProfile, RigModel};
use crate::physics::theory::Theory;
use crate::plot::PlotError;
use crate::viz::geometry::colormap;
use crate::viz::{GalleryShape, RERUN_BUILT, write_gallery_rrd};

/// The Gammas of the figure: one homogeneous (below sqrt 32 = 5.66), four phase-separated.
pub const FIG1_GAMMAS: [f64; 5] = [5.0, 6.0, 7.0, 8.0, 10.0];
/// Reference length and mesh of the cylinders (the default scene's FEM).
pub const FIG1_LENGTH: f64 = 40.0;
pub const FIG1_MESH: (usize, usize) = (2, 40);
/// Where a homogeneous cylinder (no plateau) is drawn.
pub const HOMOGENEOUS_STRETCH: f64 = 2.0;
/// Stretch increment of the ramps (the model sub-steps further where it needs to).
const RAMP_STEP: f64 = 0.05;

/// One cylinder of the figure.
#[derive(Debug, Clone)]
pub struct Fig1Shape {
    pub gamma: f64,
    /// The imposed stretch it was drawn at.
    pub stretch: f64,
    /// Bead minus string radius, in `a`.
    pub amplitude: f64,
    /// The infinite-cylinder theory's amplitude (0 when homogeneous).
    pub theory_amplitude: f64,
    /// In `pi mu a^2`.
    pub tension: f64,
    pub phase: Phase,
    /// Commands of its ramp.
    pub commands: usize,
    /// Wall-clock time of its ramp, in s.
    pub time_s: f64,
    /// The whole cylinder (the FEM's half mirrored at the bead centre `z = 0`).
    pub z: Vec<f64>,
    pub radius: Vec<f64>,
    /// Axis pressure at the nodes, in `mu`.
    pub pressure: Vec<f64>,
}

/// The stretches a cylinder at `gamma` is ramped through: from rest up to the middle of the
/// plateau, `(lambda1 + lambda2) / 2`. When that lies below the homogeneous branch's end (the
/// spinodal `lambda_-`, where the loading branch stays metastable), the ramp goes on a little
/// past `lambda_-`, so the cylinder separates, and comes back.
pub fn ramp(gamma: f64) -> Result<(f64, Vec<f64>), ReportError> {
    let theory = Theory::new(gamma)?;
    let start = theory.lambda_min();
    let target = theory.coexistence().map_or(HOMOGENEOUS_STRETCH, |c| 0.5 * (c.lambda1 + c.lambda2));
    let peak = theory.spinodals().map_or(target, |s| target.max(1.05 * s.lambda_minus));
    let mut stretches = Vec::new();
    let mut leg = |from: f64, to: f64| {
        let n = ((to - from).abs() / RAMP_STEP).ceil().max(1.0) as usize;
        stretches.extend((1..=n).map(|k| from + (to - from) * k as f64 / n as f64));
    };
    leg(start, peak);
    if peak > target {
        leg(peak, target);
    }
    Ok((target, stretches))
}

/// Ramps one FEM cylinder at `gamma` and returns its last shape.
pub fn shape(gamma: f64) -> Result<Fig1Shape, ReportError> {
    let started = Instant::now();
    let (target, stretches) = ramp(gamma)?;
    let fem_failed = |source: Box<dyn std::error::Error + Send + Sync>| ReportError::Fig1 { gamma, source };
    let (radial, axial) = FIG1_MESH;
    let mut model =
        FemModel::new(FemConfig::new(gamma, FIG1_LENGTH, radial, axial)).map_err(|e| fem_failed(e.into()))?;
    let mut last = None;
    for &s in &stretches {
        last = Some(model.step(s).map_err(|e| fem_failed(e.into()))?);
    }
    let answer = last.ok_or_else(|| fem_failed("empty ramp".into()))?;
    let AxialProfile { z, radius, pressure, .. } =
        answer.profile.ok_or_else(|| fem_failed("the FEM returned no profile".into()))?;
    if z.len() < 2 || radius.len() != z.len() {
        return Err(fem_failed(format!("profile of {} z and {} radii", z.len(), radius.len()).into()));
    }
    let has_pressure = pressure.len() == z.len();
    // Mirror the half (z >= 0 from the bead centre) onto z < 0.
    let mirror = |v: &[f64], sign: f64| -> Vec<f64> {
        v.iter().rev().map(|x| sign * x).chain(v.iter().skip(1).copied()).collect()
    };
    let theory = Theory::new(gamma)?;
    Ok(Fig1Shape {
        gamma,
        stretch: target,
        amplitude: answer.amplitude,
        theory_amplitude: theory.coexistence().map_or(0.0, |c| c.amplitude),
        tension: answer.tension,
        phase: answer.phase,
        commands: stretches.len(),
        time_s: started.elapsed().as_secs_f64(),
        z: mirror(&z, -1.0),
        radius: mirror(&radius, 1.0),
        pressure: if has_pressure { mirror(&pressure, 1.0) } else { vec![f64::NAN; 2 * z.len() - 1] },
    })
}

/// The shapes at [`FIG1_GAMMAS`].
pub fn shapes() -> Result<Vec<Fig1Shape>, ReportError> {
    FIG1_GAMMAS.iter().map(|&g| shape(g)).collect()
}

/// The pressure range shared by all shapes (one colour scale), in `mu`.
pub fn pressure_range(shapes: &[Fig1Shape]) -> (f64, f64) {
    let (lo, hi) = shapes
        .iter()
        .flat_map(|s| s.pressure.iter().copied())
        .filter(|p| p.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p), hi.max(p)));
    if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) }
}

fn label(s: &Fig1Shape) -> String {
    match s.phase {
        Phase::Separated => format!(
            "Γ = {}: λ = {:.3}, A = {:.3} a (theory {:.3} a), T = {:.3} π μ a²",
            s.gamma, s.stretch, s.amplitude, s.theory_amplitude, s.tension
        ),
        Phase::Homogeneous => format!(
            "Γ = {}: λ = {:.3}, homogeneous (A = {:.1e} a), T = {:.3} π μ a²",
            s.gamma, s.stretch, s.amplitude, s.tension
        ),
    }
}

/// Draws the meridians `±r(z)`, stacked (smallest Gamma on top), filled in the colour of the
/// local axis pressure, with a colour bar.
pub fn write_png(path: &Path, shapes: &[Fig1Shape]) -> Result<(), PlotError> {
    crate::plot::register_embedded_font();
    let draw_error = |message: String| PlotError::Draw { path: path.to_owned(), message };
    let (width, row_height) = (1600u32, 190u32);
    let height = 150 + row_height * shapes.len().max(1) as u32;
    let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_error(e.to_string()))?;
    let (main, bar) = root.split_horizontally(width - 170);
    let (p_lo, p_hi) = pressure_range(shapes);
    let r_max = shapes.iter().flat_map(|s| s.radius.iter().copied()).fold(1.0, f64::max);
    let z_max = shapes.iter().flat_map(|s| s.z.iter().map(|z| z.abs())).fold(1.0, f64::max);
    let spacing = 2.0 * r_max + 1.2;
    let y_top = 0.5 * spacing;
    let y_bottom = y_top - spacing * shapes.len().max(1) as f64;
    let x_range = (-1.02 * z_max, 1.02 * z_max);
    let draw = || -> Result<f64, Box<dyn std::error::Error + '_>> {
        let mut chart = ChartBuilder::on(&main)
            .caption(
                "Fig. 1: FEM equilibrium shapes across Γ (L = 40 a, 2 × 40), coloured by axis pressure",
                ("sans-serif", 24),
            )
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(10)
            .build_cartesian_2d(x_range.0..x_range.1, y_bottom..y_top)?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .disable_y_axis()
            .x_desc("z [a] (current, bead centre at 0)")
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .light_line_style(WHITE)
            .bold_line_style(RGBColor(225, 225, 225))
            .draw()?;
        let (w_px, h_px) = chart.plotting_area().dim_in_pixel();
        // Pixels per a across and along: how much the radius is exaggerated.
        let exaggeration =
            (f64::from(h_px) / (y_top - y_bottom)) / (f64::from(w_px) / (x_range.1 - x_range.0));
        for (k, s) in shapes.iter().enumerate() {
            let y0 = -(k as f64) * spacing;
            let segments = s.z.len() - 1;
            chart.draw_series((0..segments).map(|i| {
                let p = 0.5 * (s.pressure[i] + s.pressure[i + 1]);
                let [r, g, b, _] = colormap(p, p_lo, p_hi);
                Polygon::new(
                    vec![
                        (s.z[i], y0 + s.radius[i]),
                        (s.z[i + 1], y0 + s.radius[i + 1]),
                        (s.z[i + 1], y0 - s.radius[i + 1]),
                        (s.z[i], y0 - s.radius[i]),
                    ],
                    RGBColor(r, g, b).filled(),
                )
            }))?;
            for sign in [1.0, -1.0] {
                chart.draw_series(LineSeries::new(
                    s.z.iter().zip(&s.radius).map(|(&z, &r)| (z, y0 + sign * r)),
                    BLACK.stroke_width(1),
                ))?;
            }
            chart.draw_series(std::iter::once(Text::new(
                label(s),
                (x_range.0 + 0.01 * (x_range.1 - x_range.0), y0 + r_max + 0.55),
                ("sans-serif", 17).into_font().color(&BLACK),
            )))?;
        }
        Ok(exaggeration)
    };
    let exaggeration = draw().map_err(|e| draw_error(e.to_string()))?;
    let bar_chart = || -> Result<(), Box<dyn std::error::Error + '_>> {
        let mut chart = ChartBuilder::on(&bar)
            .margin_top(60)
            .margin_bottom(70)
            .margin_right(10)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..1.0, p_lo..p_hi.max(p_lo + 1e-9))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc("axis pressure p [μ]")
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .draw()?;
        let bins = 120;
        chart.draw_series((0..bins).map(|i| {
            let a = p_lo + (p_hi - p_lo) * i as f64 / bins as f64;
            let b = p_lo + (p_hi - p_lo) * (i + 1) as f64 / bins as f64;
            let [r, g, bl, _] = colormap(0.5 * (a + b), p_lo, p_hi);
            Rectangle::new([(0.0, a), (1.0, b)], RGBColor(r, g, bl).filled())
        }))?;
        Ok(())
    };
    bar_chart().map_err(|e| draw_error(e.to_string()))?;
    root.draw(&Text::new(
        format!("radius drawn {exaggeration:.1}× the axial scale"),
        (20, (height - 22) as i32),
        ("sans-serif", 15).into_font().color(&RGBColor(90, 90, 90)),
    ))
    .map_err(|e| draw_error(e.to_string()))?;
    root.present().map_err(|e| draw_error(e.to_string()))
}

/// The markdown caption of the .rrd and the report's Fig. 1 section.
pub fn markdown(shapes: &[Fig1Shape], rrd_note: &str) -> String {
    let (p_lo, p_hi) = pressure_range(shapes);
    let mut md = String::new();
    let _ = writeln!(
        md,
        "## Fig. 1: FEM equilibrium shapes across Gamma\n\nFEM, L = {FIG1_LENGTH} a, {} x {} mesh, each \
         ramped from rest (steps of {RAMP_STEP}) to the middle of its plateau (lambda1 + lambda2)/2, or to \
         lambda = {HOMOGENEOUS_STRETCH} without one; colour: axis pressure, {p_lo:.4} to {p_hi:.4} mu \
         (viridis, one scale). {rrd_note}\n",
        FIG1_MESH.0, FIG1_MESH.1
    );
    let _ = writeln!(
        md,
        "| Gamma | stretch | phase | A [a] | A theory [a] | T [pi mu a^2] | commands | time [s] |\n|---|---|---|---|---|---|---|---|"
    );
    for s in shapes {
        let _ = writeln!(
            md,
            "| {} | {:.4} | {} | {:.4} | {:.4} | {:.5} | {} | {:.3} |",
            s.gamma,
            s.stretch,
            s.phase.as_str(),
            s.amplitude,
            s.theory_amplitude,
            s.tension,
            s.commands,
            s.time_s
        );
    }
    md
}

/// What [`write_figures`] wrote.
#[derive(Debug, Clone)]
pub struct Fig1Output {
    pub written: Vec<PathBuf>,
    pub shapes: Vec<Fig1Shape>,
    /// The report's Fig. 1 section (markdown).
    pub markdown: String,
}

/// Computes the shapes and writes `fig1_shapes.png` and (feature `rerun`) `fig1_shapes.rrd`
/// into `dir`.
pub fn write_figures(dir: &Path) -> Result<Fig1Output, ReportError> {
    crate::plot::ensure_folder(dir)?;
    let shapes = shapes()?;
    let png = dir.join("fig1_shapes.png");
    write_png(&png, &shapes)?;
    let mut written = vec![png];
    let rrd = dir.join("fig1_shapes.rrd");
    let rrd_note = if RERUN_BUILT {
        format!("3-D: `{}` (open it with `rerun`).", rrd.display())
    } else {
        "No .rrd: this build leaves out the Rerun SDK; rebuild with `cargo build --release --features rerun` \
         for fig1_shapes.rrd."
            .to_owned()
    };
    let caption = markdown(&shapes, &rrd_note);
    if RERUN_BUILT {
        let (p_lo, p_hi) = pressure_range(&shapes);
        let spacing = 2.0 * shapes.iter().flat_map(|s| s.radius.iter().copied()).fold(1.0, f64::max) + 3.0;
        let gallery: Vec<GalleryShape> = shapes
            .iter()
            .enumerate()
            .map(|(k, s)| GalleryShape {
                label: format!("Γ = {}: A = {:.3} a ({})", s.gamma, s.amplitude, s.phase.as_str()),
                z: s.z.clone(),
                radius: s.radius.clone(),
                colors: s.pressure.iter().map(|&p| colormap(p, p_lo, p_hi)).collect(),
                offset: [0.0, k as f64 * spacing],
            })
            .collect();
        write_gallery_rrd(&rrd, "fig1_shapes", &gallery, &caption).map_err(ReportError::Gallery)?;
        written.push(rrd);
    } else {
        log::info!("report: fig1: {rrd_note}");
    }
    Ok(Fig1Output { written, shapes, markdown: caption })
}
