//! The phase diagram of the laws beyond neo-Hookean: where a long cylinder beads (`Gamma` above
//! the law's critical `Gamma_c`), against Gent's `Jm` and against Mooney-Rivlin's I2 fraction `f`,
//! shaded by the theory's bead amplitude, with the critical curve `Gamma_c` on top.
//!
//! Each cell is one [`Theory::with_material`] solve (binodals to 1e-12, see `docs/theory.md`), so
//! the shading is the theory's amplitude at the cell's centre, not an interpolation.

use std::path::{Path, PathBuf};

use plotters::style::RGBColor;

use super::{Legend, Panel, PlotError, Series, Stroke, ensure_folder, linspace, logspace, render_png};
use crate::physics::law_theory::critical_point;
use crate::physics::material::Material;
use crate::physics::theory::{GAMMA_CRITICAL, Theory};

/// Cells along each axis of a panel.
const CELLS: usize = 36;
/// Gamma axis of both panels.
const GAMMA_RANGE: (f64, f64) = (0.5, 20.0);
/// Gent's `Jm` axis (log): from nearly inextensible to nearly neo-Hookean.
const JM_RANGE: (f64, f64) = (0.1, 1000.0);
/// Mooney-Rivlin's `f` axis.
const FRACTION_RANGE: (f64, f64) = (0.0, 0.95);
/// Amplitude bins, in `a`: the shading's upper edges (the last bin is open).
const AMPLITUDE_EDGES: [f64; 6] = [0.25, 0.5, 0.75, 1.0, 1.25, 1.5];
/// Light to dark blue, one per bin (7 bins).
const SHADES: [RGBColor; 7] = [
    RGBColor(222, 235, 247),
    RGBColor(198, 219, 239),
    RGBColor(158, 202, 225),
    RGBColor(107, 174, 214),
    RGBColor(66, 146, 198),
    RGBColor(33, 113, 181),
    RGBColor(8, 69, 148),
];
const NO_BEADING: RGBColor = RGBColor(232, 226, 214);

/// Writes `phase_diagram.png` into `dir`; returns its path.
pub fn write_phase_diagram(dir: &Path) -> Result<PathBuf, PlotError> {
    ensure_folder(dir)?;
    let gent = |jm: f64| Material::gent(jm).unwrap_or_else(|e| unreachable!("Jm {jm} on the axis: {e}"));
    let mooney =
        |f: f64| Material::mooney_rivlin(f).unwrap_or_else(|e| unreachable!("f {f} on the axis: {e}"));
    let panels = [
        panel(
            "Gent: beading where Γ > Γc(Jm), shaded by amplitude",
            "Jm (finite extensibility)",
            centres(JM_RANGE, true),
            JM_RANGE,
            true,
            &gent,
        ),
        panel(
            "Mooney–Rivlin: beading where Γ > Γc(f), shaded by amplitude",
            "f (I2 fraction)",
            centres(FRACTION_RANGE, false),
            FRACTION_RANGE,
            false,
            &mooney,
        ),
    ];
    let path = dir.join("phase_diagram.png");
    render_png(&path, &panels, 2, (1500, 620))?;
    Ok(path)
}

/// The centres of [`CELLS`] equal cells across `range` (equal in log with `log`), so the edge
/// cells end at the axes instead of spilling over the frame.
fn centres((lo, hi): (f64, f64), log: bool) -> Vec<f64> {
    let (a, b) = if log { (lo.ln(), hi.ln()) } else { (lo, hi) };
    let step = (b - a) / CELLS as f64;
    (0..CELLS).map(|i| a + (i as f64 + 0.5) * step).map(|v| if log { v.exp() } else { v }).collect()
}

/// The bin of an amplitude.
fn shade(amplitude: f64) -> usize {
    AMPLITUDE_EDGES.iter().position(|&edge| amplitude < edge).unwrap_or(AMPLITUDE_EDGES.len())
}

fn panel(
    title: &str,
    x_label: &str,
    xs: Vec<f64>,
    x_range: (f64, f64),
    log_x: bool,
    law: &dyn Fn(f64) -> Material,
) -> Panel {
    let gammas = centres(GAMMA_RANGE, false);
    let mut cells: Vec<Vec<(f64, f64)>> = vec![Vec::new(); SHADES.len() + 1];
    for &x in &xs {
        let material = law(x);
        for &gamma in &gammas {
            let amplitude = Theory::with_material(gamma, material)
                .ok()
                .and_then(|theory| theory.coexistence())
                .map(|c| c.amplitude);
            let bin = amplitude.map_or(SHADES.len(), shade);
            cells[bin].push((x, gamma));
        }
    }
    let critical: Vec<(f64, f64)> = match log_x {
        true => logspace(x_range.0, x_range.1, 200).collect::<Vec<_>>(),
        false => linspace(x_range.0, x_range.1, 200).collect(),
    }
    .into_iter()
    .filter_map(|x| critical_point(&law(x)).ok().map(|c| (x, c.gamma)))
    .collect();
    // A cell's squares a little larger than the spacing (about 18 px across by 14 down), so the
    // map has no gaps.
    let size = 22;
    let mut series = vec![Series::new(
        "no beading (Γ ≤ Γc)",
        std::mem::take(&mut cells[SHADES.len()]),
        NO_BEADING,
        Stroke::Cells(size),
    )];
    for (bin, points) in cells.into_iter().take(SHADES.len()).enumerate() {
        let lower = if bin == 0 { 0.0 } else { AMPLITUDE_EDGES[bin - 1] };
        let label = match AMPLITUDE_EDGES.get(bin) {
            Some(upper) => format!("A in [{lower}, {upper}) a"),
            None => format!("A ≥ {lower} a"),
        };
        series.push(Series::new(label, points, SHADES[bin], Stroke::Cells(size)));
    }
    series.push(Series::new("Γc (critical point)", critical, RGBColor(0, 0, 0), Stroke::Solid));
    series.push(Series::new(
        "√32 (neo-Hookean)",
        vec![(x_range.0, GAMMA_CRITICAL), (x_range.1, GAMMA_CRITICAL)],
        RGBColor(213, 94, 0),
        Stroke::Dashed,
    ));
    Panel {
        title: title.into(),
        x_label: x_label.into(),
        y_label: "Γ = γ/(μa)".into(),
        x_range,
        y_range: GAMMA_RANGE,
        log_x,
        log_y: false,
        series,
        legend: Legend::UpperLeft,
    }
}
