//! Figures of the theory, after the paper's Fig. 2 (energy, tension, the common tangent and the
//! characteristic stretches) and Fig. 3a-c (plateau tension, amplitude, hysteresis loop).

use std::path::{Path, PathBuf};

use crate::numfmt::Short;

use super::{
    Legend, PALETTE, Panel, PlotError, Series, Stroke, ensure_folder, linspace, logspace, render_png,
};
use crate::physics::hysteresis::{HysteresisPredictor, cycle_protocol};
use crate::physics::material::{Hyperelastic, Material};
use crate::physics::theory::{GAMMA_CRITICAL, GradientCoefficient, Theory, near_critical};

const GREY: plotters::style::RGBColor = plotters::style::RGBColor(110, 110, 110);

/// Writes `fig2_energy_tension.png`, `fig3_tension_amplitude_loop.png` and
/// `wall_length_asymptotic.png` into `dir`; returns their paths.
pub fn write_figures(dir: &Path, gradient: GradientCoefficient) -> Result<Vec<PathBuf>, PlotError> {
    write_law_figures(dir, gradient, Material::NEO_HOOKEAN)
}

/// [`write_figures`] for a cylinder of `material` (a law without a critical point has no
/// theory: the caller checks it). Another law's files carry its name and parameter
/// (`fig2_energy_tension_gent_jm20.png`), so the laws' figures can share a folder; the
/// neo-Hookean ones are the paper's, unchanged.
pub fn write_law_figures(
    dir: &Path,
    gradient: GradientCoefficient,
    material: Material,
) -> Result<Vec<PathBuf>, PlotError> {
    ensure_folder(dir)?;
    let suffix = file_suffix(&material);
    let fig2 = dir.join(format!("fig2_energy_tension{suffix}.png"));
    render_png(&fig2, &figure2_panels(material), 2, (1400, 1100))?;
    let fig3 = dir.join(format!("fig3_tension_amplitude_loop{suffix}.png"));
    render_png(&fig3, &figure3_panels(material), 2, (1400, 1100))?;
    let mut written = vec![fig2, fig3];
    if material.is_neo_hookean() {
        let walls = dir.join("wall_length_asymptotic.png");
        render_png(&walls, &[wall_length_panel(gradient)], 1, (800, 600))?;
        written.push(walls);
    }
    Ok(written)
}

/// `_gent_jm20`, `_mooney-rivlin_i2_fraction0.3`; empty for neo-Hookean.
pub fn file_suffix(material: &Material) -> String {
    match material.parameter() {
        None => String::new(),
        Some(_) => {
            let words = crate::rig::material::law_words(material);
            format!("_{}", words.replace(' ', "_").replace('=', ""))
        }
    }
}

/// The law's Gamma that stands for the paper's `gamma`: as far above (or, as a share, below)
/// the law's critical Gamma as `gamma` is above (below) sqrt(32). Neo-Hookean: `gamma` exactly
/// (`x * c / c` and `(x - c) + c` are exact for these values).
fn law_gamma(gamma: f64, critical: f64) -> f64 {
    if gamma < GAMMA_CRITICAL {
        gamma * critical / GAMMA_CRITICAL
    } else {
        (gamma - GAMMA_CRITICAL) + critical
    }
}

fn critical_gamma(material: Material) -> f64 {
    crate::physics::law_theory::critical_point(&material)
        .map(|c| c.gamma)
        .unwrap_or_else(|_| unreachable!("the figures' laws have a critical point"))
}

fn theory_at(gamma: f64, material: Material) -> Theory {
    Theory::with_material(gamma, material)
        .unwrap_or_else(|e| unreachable!("figure Gamma {gamma} is valid: {e}"))
}

fn gamma_label(gamma: f64, critical: f64) -> String {
    if gamma == GAMMA_CRITICAL && critical == GAMMA_CRITICAL {
        "Γ = √32".to_string()
    } else if gamma == critical {
        format!("Γ = Γc = {gamma:.4}")
    } else if gamma.fract() == 0.0 {
        format!("Γ = {gamma}")
    } else {
        format!("Γ = {gamma:.3}")
    }
}

/// A curve's points where the law is defined (inside Gent's locking stretches).
fn admissible(material: &Material, stretches: &[f64], f: impl Fn(f64) -> f64) -> Vec<(f64, f64)> {
    let range = material.uniaxial_range();
    stretches.iter().filter(|&&l| range.contains(l)).map(|&l| (l, f(l))).filter(|p| p.1.is_finite()).collect()
}

/// Where a figure's stretch axis ends: 5 (the paper's), or just inside the tension locking
/// stretch of a law that locks before.
fn stretch_axis_end(material: &Material) -> f64 {
    5.0_f64.min(0.98 * material.uniaxial_range().upper)
}

/// The y range spanned by the finite points of `series` inside `x_range`, padded by 5%.
fn fit_y(series: &[Series], x_range: (f64, f64)) -> (f64, f64) {
    let ys = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|(x, y)| *x >= x_range.0 && *x <= x_range.1 && y.is_finite())
        .map(|&(_, y)| y);
    let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| (lo.min(y), hi.max(y)));
    let pad = 0.05 * (hi - lo).max(1e-12);
    (lo - pad, hi + pad)
}

/// Theories from just above the critical point to `max_gamma`: log-spaced in eps close in (where
/// everything varies like sqrt(eps)), evenly spaced in Gamma beyond, ending exactly at the edge.
fn gamma_sweep(max_gamma: f64, material: Material) -> Vec<Theory> {
    let critical = critical_gamma(material);
    let near = logspace(1e-6, 0.1, 120);
    let far = linspace(critical + 0.1, max_gamma, 300).skip(1).map(|g| g - critical);
    near.chain(far)
        .map(|eps| {
            if material.is_neo_hookean() {
                Theory::from_eps(eps)
            } else {
                Theory::with_material_from_eps(eps, material)
            }
            .unwrap_or_else(|e| unreachable!("{e}"))
        })
        .collect()
}

fn figure2_panels(material: Material) -> Vec<Panel> {
    let critical = critical_gamma(material);
    let gammas = [2.0, 4.0, GAMMA_CRITICAL, 8.0, 10.0].map(|g| law_gamma(g, critical));
    let x_range = (0.2, stretch_axis_end(&material));
    let stretches: Vec<f64> = linspace(x_range.0, x_range.1, 400).collect();
    let mut energy = Vec::new();
    let mut tension = Vec::new();
    for (i, &gamma) in gammas.iter().enumerate() {
        let th = theory_at(gamma, material);
        let color = PALETTE[i];
        energy.push(Series::new(
            gamma_label(gamma, critical),
            admissible(&material, &stretches, |l| th.energy(l)),
            color,
            Stroke::Solid,
        ));
        tension.push(Series::new(
            gamma_label(gamma, critical),
            admissible(&material, &stretches, |l| th.tension(l)),
            color,
            Stroke::Solid,
        ));
        if let Some(c) = th.coexistence() {
            let chord = vec![(c.lambda1, th.energy(c.lambda1)), (c.lambda2, th.energy(c.lambda2))];
            energy.push(Series::new("", chord, color, Stroke::Dashed));
            tension.push(Series::new(
                "",
                vec![(c.lambda1, c.tension), (c.lambda2, c.tension)],
                color,
                Stroke::Dashed,
            ));
        }
    }
    // The same energies tilted by the plateau tension: the common tangent becomes the horizontal
    // axis and the two wells of the Maxwell construction are plain to see.
    let mut tilted = Vec::new();
    for (i, gamma) in [6.0, 8.0, 10.0].map(|g| law_gamma(g, critical)).into_iter().enumerate() {
        let th = theory_at(gamma, material);
        let c = th.coexistence().unwrap_or_else(|| unreachable!("Gamma {gamma} > Gamma_c"));
        let base = th.energy(c.lambda1) - c.tension * c.lambda1;
        let points = admissible(&material, &stretches, |l| th.energy(l) - c.tension * l - base);
        tilted.push(Series::new(gamma_label(gamma, critical), points, PALETTE[i + 2], Stroke::Solid));
        tilted.push(Series::new(
            "",
            vec![(c.lambda1, 0.0), (c.lambda2, 0.0)],
            PALETTE[i + 2],
            Stroke::Markers,
        ));
    }
    tilted.push(Series::new(
        "common tangent",
        vec![(x_range.0, 0.0), (x_range.1, 0.0)],
        GREY,
        Stroke::Dashed,
    ));

    // Characteristic stretches against Gamma.
    let g_range = (critical, law_gamma(12.0, critical));
    let sweep = gamma_sweep(g_range.1, material);
    let curve = |f: &dyn Fn(&Theory) -> Option<f64>| -> Vec<(f64, f64)> {
        sweep.iter().filter_map(|th| f(th).map(|y| (th.gamma(), y))).collect()
    };
    let stretches_vs_gamma = vec![
        Series::new("λ₁ (bead)", curve(&|t| t.coexistence().map(|c| c.lambda1)), PALETTE[0], Stroke::Solid),
        Series::new("λ₂ (string)", curve(&|t| t.coexistence().map(|c| c.lambda2)), PALETTE[1], Stroke::Solid),
        Series::new(
            "λ₋ (spinodal)",
            curve(&|t| t.spinodals().map(|s| s.lambda_minus)),
            PALETTE[0],
            Stroke::Dashed,
        ),
        Series::new(
            "λ₊ (spinodal)",
            curve(&|t| t.spinodals().map(|s| s.lambda_plus)),
            PALETTE[1],
            Stroke::Dashed,
        ),
        Series::new(
            "λ_min (zero tension)",
            linspace(g_range.0, g_range.1, 50).map(|g| (g, theory_at(g, material).lambda_min())).collect(),
            GREY,
            Stroke::Solid,
        ),
    ];

    let law = law_title(&material);
    vec![
        Panel {
            title: format!("(a) energy e(λ) and common tangents{law}"),
            x_label: "stretch λ".into(),
            y_label: "e  [π μ a²]".into(),
            x_range,
            y_range: fit_y(&energy, x_range),
            log_x: false,
            log_y: false,
            series: energy,
            legend: Legend::UpperLeft,
        },
        Panel {
            title: "(a') e(λ) − T*λ: the two wells".into(),
            x_label: "stretch λ".into(),
            y_label: "e − T*λ − const  [π μ a²]".into(),
            x_range,
            y_range: if material.is_neo_hookean() { (-0.6, 2.0) } else { fit_y(&tilted, x_range) },
            log_x: false,
            log_y: false,
            series: tilted,
            legend: Legend::UpperMiddle,
        },
        Panel {
            title: "(b) tension T = de/dλ and plateaus".into(),
            x_label: "stretch λ".into(),
            y_label: "T  [π μ a²]".into(),
            x_range,
            y_range: if material.is_neo_hookean() { (-2.0, 14.0) } else { fit_y(&tension, x_range) },
            log_x: false,
            log_y: false,
            series: tension,
            legend: Legend::UpperLeft,
        },
        Panel {
            title: "(c) binodals λ₁, λ₂ and spinodals λ±".into(),
            x_label: "Γ = γ/(μa)".into(),
            y_label: "stretch".into(),
            x_range: g_range,
            y_range: (0.1, 10.0),
            log_x: false,
            log_y: true,
            series: stretches_vs_gamma,
            legend: Legend::UpperLeft,
        },
    ]
}

/// `, gent (Jm = 20)` after a title; nothing for neo-Hookean.
/// Room above a range for the legend.
fn pad_top((lo, hi): (f64, f64)) -> (f64, f64) {
    (lo, hi + 0.3 * (hi - lo))
}

fn law_title(material: &Material) -> String {
    if material.is_neo_hookean() { String::new() } else { format!(", {material}") }
}

fn figure3_panels(material: Material) -> Vec<Panel> {
    let critical = critical_gamma(material);
    let g_range = (critical, law_gamma(20.0, critical));
    let sweep = gamma_sweep(g_range.1, material);
    let exact = |f: fn(&Theory) -> f64| sweep.iter().map(|t| (t.gamma(), f(t))).collect::<Vec<_>>();
    // The neo-Hookean closed forms, or the law's near-critical expansion.
    let asymptote = |neo: fn(f64) -> f64, law: fn(&crate::physics::law_theory::CriticalPoint, f64) -> f64| {
        sweep
            .iter()
            .map(|t| {
                (
                    t.gamma(),
                    if material.is_neo_hookean() { neo(t.eps()) } else { law(&t.critical(), t.eps()) },
                )
            })
            .collect::<Vec<_>>()
    };
    let plateau = |t: &Theory| t.coexistence().map_or(f64::NAN, |c| c.tension);
    let amplitude = |t: &Theory| t.coexistence().map_or(f64::NAN, |c| c.amplitude);
    let tension_series = vec![
        Series::new("plateau tension T*", exact(plateau), PALETTE[0], Stroke::Solid),
        Series::new(
            if material.is_neo_hookean() {
                "near-critical (9 + √2 ε)/2^(2/3)"
            } else {
                "near-critical (law)"
            },
            asymptote(near_critical::tension, |c, e| c.plateau_tension(e)),
            GREY,
            Stroke::Dashed,
        ),
    ];
    let law = law_title(&material);
    let amplitude_series = vec![
        Series::new("amplitude A", exact(amplitude), PALETTE[1], Stroke::Solid),
        Series::new(
            if material.is_neo_hookean() {
                "near-critical 2^(1/12) √(ε/3)"
            } else {
                "near-critical (law)"
            },
            asymptote(near_critical::amplitude, |c, e| c.amplitude(e)),
            GREY,
            Stroke::Dashed,
        ),
    ];

    // The loop at Gamma = 10 (the paper's; a law's Gamma as far above its critical point if it
    // does not separate there), as the rig would trace it.
    let loop_gamma = if critical < 9.0 { 10.0 } else { law_gamma(10.0, critical) };
    let th = theory_at(loop_gamma, material);
    let c = th.coexistence().unwrap_or_else(|| unreachable!("Gamma {loop_gamma} separates"));
    let end = stretch_axis_end(&material);
    let protocol = cycle_protocol(th.lambda_min(), end, 0.005).unwrap_or_else(|e| unreachable!("{e}"));
    let mut predictor = HysteresisPredictor::new(th);
    let states: Vec<_> =
        protocol.iter().map(|&l| predictor.step(l).unwrap_or_else(|e| unreachable!("{e}"))).collect();
    let turn = states.len() / 2;
    let branch = |range: std::ops::Range<usize>, f: fn(&crate::physics::hysteresis::Prediction) -> f64| {
        states[range].iter().map(|p| (p.stretch, f(p))).collect::<Vec<_>>()
    };
    let amp = |p: &crate::physics::hysteresis::Prediction| p.amplitude;
    let ten = |p: &crate::physics::hysteresis::Prediction| p.tension;
    let loop_amplitude = vec![
        Series::new("loading", branch(0..turn + 1, amp), PALETTE[0], Stroke::Solid),
        Series::new("unloading", branch(turn..states.len(), amp), PALETTE[1], Stroke::Dashed),
    ];
    let loop_tension = vec![
        Series::new("loading", branch(0..turn + 1, ten), PALETTE[0], Stroke::Solid),
        Series::new("unloading", branch(turn..states.len(), ten), PALETTE[1], Stroke::Dashed),
        Series::new(
            "homogeneous T(λ)",
            admissible(&material, &linspace(0.25, end, 300).collect::<Vec<_>>(), |l| th.tension(l)),
            GREY,
            Stroke::Dashed,
        ),
    ];
    vec![
        Panel {
            title: format!("(a) plateau tension vs Γ{law}"),
            x_label: "Γ = γ/(μa)".into(),
            y_label: "T*  [π μ a²]".into(),
            x_range: g_range,
            y_range: fit_y(&tension_series[..1], g_range),
            log_x: false,
            log_y: false,
            series: tension_series,
            legend: Legend::UpperLeft,
        },
        Panel {
            title: format!("(b) amplitude vs Γ{law}"),
            x_label: "Γ = γ/(μa)".into(),
            y_label: "A  [a]".into(),
            x_range: g_range,
            y_range: (0.0, fit_y(&amplitude_series[..1], g_range).1),
            log_x: false,
            log_y: false,
            series: amplitude_series,
            legend: Legend::UpperLeft,
        },
        Panel {
            title: format!("(c) hysteresis loop, Γ = {} (A = {:.4} a)", Short(loop_gamma), c.amplitude),
            x_label: "imposed stretch λ".into(),
            y_label: "A  [a]".into(),
            x_range: (0.0, end + 0.2),
            y_range: if material.is_neo_hookean() {
                (-0.05, 1.4)
            } else {
                pad_top(fit_y(&loop_amplitude, (0.0, end)))
            },
            log_x: false,
            log_y: false,
            series: loop_amplitude,
            legend: Legend::UpperLeft,
        },
        Panel {
            title: format!("(d) tension loop, Γ = {} (T* = {:.4})", Short(loop_gamma), c.tension),
            x_label: "imposed stretch λ".into(),
            y_label: "T  [π μ a²]".into(),
            x_range: (0.0, end + 0.2),
            // A law that locks: the string's stiffening above the plateau, up to twice T*.
            y_range: if material.is_neo_hookean() {
                (-1.0, 12.0)
            } else {
                let (lo, hi) = fit_y(&loop_tension[..2], (0.0, end));
                (lo, hi.min(2.0 * c.tension))
            },
            log_x: false,
            log_y: false,
            series: loop_tension,
            legend: Legend::LowerRight,
        },
    ]
}

fn wall_length_panel(gradient: GradientCoefficient) -> Panel {
    let eps: Vec<f64> = logspace(1e-3, 10.0, 200).collect();
    let curve = |g: GradientCoefficient| eps.iter().map(|&e| (e, near_critical::wall_length(e, g))).collect();
    let name = |g: GradientCoefficient| match g {
        GradientCoefficient::NeoHookean => "2√17 a/(2^(3/4)√ε)  (neo-Hookean 1/8)",
        GradientCoefficient::PaperPrinted => "2√(33/2) a/(2^(3/4)√ε)  (printed 1/16)",
    };
    let other = match gradient {
        GradientCoefficient::NeoHookean => GradientCoefficient::PaperPrinted,
        GradientCoefficient::PaperPrinted => GradientCoefficient::NeoHookean,
    };
    Panel {
        title: "near-critical wall length l_wall (tanh law)".into(),
        x_label: "ε = Γ − √32".into(),
        y_label: "l_wall  [a]".into(),
        x_range: (1e-3, 10.0),
        y_range: (1.0, 300.0),
        log_x: true,
        log_y: true,
        series: vec![
            Series::new(name(gradient), curve(gradient), PALETTE[0], Stroke::Solid),
            Series::new(name(other), curve(other), PALETTE[1], Stroke::Dashed),
        ],
        legend: Legend::UpperMiddle,
    }
}
