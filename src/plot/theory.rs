//! Figures of the theory, after the paper's Fig. 2 (energy, tension, the common tangent and the
//! characteristic stretches) and Fig. 3a-c (plateau tension, amplitude, hysteresis loop).

use std::path::{Path, PathBuf};

use super::{
    Legend, PALETTE, Panel, PlotError, Series, Stroke, ensure_folder, linspace, logspace, render_png,
};
use crate::physics::hysteresis::{HysteresisPredictor, cycle_protocol};
use crate::physics::theory::{self, GAMMA_CRITICAL, GradientCoefficient, Theory, near_critical};

const GREY: plotters::style::RGBColor = plotters::style::RGBColor(110, 110, 110);

/// Writes `fig2_energy_tension.png`, `fig3_tension_amplitude_loop.png` and
/// `wall_length_asymptotic.png` into `dir`; returns their paths.
pub fn write_figures(dir: &Path, gradient: GradientCoefficient) -> Result<Vec<PathBuf>, PlotError> {
    ensure_folder(dir)?;
    let fig2 = dir.join("fig2_energy_tension.png");
    render_png(&fig2, &figure2_panels(), 2, (1400, 1100))?;
    let fig3 = dir.join("fig3_tension_amplitude_loop.png");
    render_png(&fig3, &figure3_panels(), 2, (1400, 1100))?;
    let walls = dir.join("wall_length_asymptotic.png");
    render_png(&walls, &[wall_length_panel(gradient)], 1, (800, 600))?;
    Ok(vec![fig2, fig3, walls])
}

fn theory_at(gamma: f64) -> Theory {
    Theory::new(gamma).unwrap_or_else(|e| unreachable!("figure Gamma {gamma} is valid: {e}"))
}

fn gamma_label(gamma: f64) -> String {
    if gamma == GAMMA_CRITICAL { "Γ = √32".to_string() } else { format!("Γ = {gamma}") }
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
fn gamma_sweep(max_gamma: f64) -> Vec<Theory> {
    let near = logspace(1e-6, 0.1, 120);
    let far = linspace(GAMMA_CRITICAL + 0.1, max_gamma, 300).skip(1).map(|g| g - GAMMA_CRITICAL);
    near.chain(far).map(|eps| Theory::from_eps(eps).unwrap_or_else(|e| unreachable!("{e}"))).collect()
}

fn figure2_panels() -> Vec<Panel> {
    let gammas = [2.0, 4.0, GAMMA_CRITICAL, 8.0, 10.0];
    let x_range = (0.2, 5.0);
    let stretches: Vec<f64> = linspace(x_range.0, x_range.1, 400).collect();
    let mut energy = Vec::new();
    let mut tension = Vec::new();
    for (i, &gamma) in gammas.iter().enumerate() {
        let th = theory_at(gamma);
        let color = PALETTE[i];
        energy.push(Series::new(
            gamma_label(gamma),
            stretches.iter().map(|&l| (l, th.energy(l))).collect(),
            color,
            Stroke::Solid,
        ));
        tension.push(Series::new(
            gamma_label(gamma),
            stretches.iter().map(|&l| (l, th.tension(l))).collect(),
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
    for (i, gamma) in [6.0, 8.0, 10.0].into_iter().enumerate() {
        let th = theory_at(gamma);
        let c = th.coexistence().unwrap_or_else(|| unreachable!("Gamma {gamma} > sqrt(32)"));
        let base = th.energy(c.lambda1) - c.tension * c.lambda1;
        let points = stretches.iter().map(|&l| (l, th.energy(l) - c.tension * l - base)).collect();
        tilted.push(Series::new(gamma_label(gamma), points, PALETTE[i + 2], Stroke::Solid));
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
    let g_range = (GAMMA_CRITICAL, 12.0);
    let sweep = gamma_sweep(g_range.1);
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
            linspace(g_range.0, g_range.1, 50).map(|g| (g, theory::zero_tension_stretch(g))).collect(),
            GREY,
            Stroke::Solid,
        ),
    ];

    vec![
        Panel {
            title: "(a) energy e(λ) and common tangents".into(),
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
            y_range: (-0.6, 2.0),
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
            y_range: (-2.0, 14.0),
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

fn figure3_panels() -> Vec<Panel> {
    let g_range = (GAMMA_CRITICAL, 20.0);
    let sweep = gamma_sweep(g_range.1);
    let exact = |f: fn(&Theory) -> f64| sweep.iter().map(|t| (t.gamma(), f(t))).collect::<Vec<_>>();
    let asymptote = |f: fn(f64) -> f64| sweep.iter().map(|t| (t.gamma(), f(t.eps()))).collect::<Vec<_>>();
    let plateau = |t: &Theory| t.coexistence().map_or(f64::NAN, |c| c.tension);
    let amplitude = |t: &Theory| t.coexistence().map_or(f64::NAN, |c| c.amplitude);
    let tension_series = vec![
        Series::new("plateau tension T*", exact(plateau), PALETTE[0], Stroke::Solid),
        Series::new(
            "near-critical (9 + √2 ε)/2^(2/3)",
            asymptote(near_critical::tension),
            GREY,
            Stroke::Dashed,
        ),
    ];
    let amplitude_series = vec![
        Series::new("amplitude A", exact(amplitude), PALETTE[1], Stroke::Solid),
        Series::new(
            "near-critical 2^(1/12) √(ε/3)",
            asymptote(near_critical::amplitude),
            GREY,
            Stroke::Dashed,
        ),
    ];

    // The loop at Gamma = 10, as the rig would trace it.
    let th = theory_at(10.0);
    let c = th.coexistence().unwrap_or_else(|| unreachable!("Gamma 10 separates"));
    let protocol = cycle_protocol(th.lambda_min(), 5.0, 0.005).unwrap_or_else(|e| unreachable!("{e}"));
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
            linspace(0.25, 5.0, 300).map(|l| (l, th.tension(l))).collect(),
            GREY,
            Stroke::Dashed,
        ),
    ];
    vec![
        Panel {
            title: "(a) plateau tension vs Γ".into(),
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
            title: "(b) amplitude vs Γ".into(),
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
            title: format!("(c) hysteresis loop, Γ = 10 (A = {:.4} a)", c.amplitude),
            x_label: "imposed stretch λ".into(),
            y_label: "A  [a]".into(),
            x_range: (0.0, 5.2),
            y_range: (-0.05, 1.4),
            log_x: false,
            log_y: false,
            series: loop_amplitude,
            legend: Legend::UpperLeft,
        },
        Panel {
            title: format!("(d) tension loop, Γ = 10 (T* = {:.4})", c.tension),
            x_label: "imposed stretch λ".into(),
            y_label: "T  [π μ a²]".into(),
            x_range: (0.0, 5.2),
            y_range: (-1.0, 12.0),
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
