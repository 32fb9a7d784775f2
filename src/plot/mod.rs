//! PNG figures: a small declarative layer (panels of line series) over plotters, with an
//! embedded DejaVu Sans so no system font library is needed.

pub mod phase;
pub mod theory;
pub mod walls;

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::prelude::*;

/// An error while writing a figure, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("cannot create figure folder {path}: {source}")]
    Folder { path: PathBuf, source: std::io::Error },
    #[error("cannot draw {path}: {message}")]
    Draw { path: PathBuf, message: String },
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stroke {
    Solid,
    Dashed,
    /// Circles at the points, no line.
    Markers,
    /// Filled squares of this many pixels across centred on the points (a shaded map on a grid
    /// of points; the legend shows the colour).
    Cells(u32),
}

/// One curve of a panel.
#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub color: RGBColor,
    pub stroke: Stroke,
}

impl Series {
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, color: RGBColor, stroke: Stroke) -> Self {
        Self { label: label.into(), points, color, stroke }
    }
}

/// One set of axes.
#[derive(Debug, Clone)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
    pub log_x: bool,
    pub log_y: bool,
    pub series: Vec<Series>,
    pub legend: Legend,
}

/// Where a panel's legend goes (pick the corner its curves leave empty).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Legend {
    #[default]
    UpperLeft,
    UpperMiddle,
    LowerRight,
}

/// A qualitative palette that stays distinguishable in print.
pub const PALETTE: [RGBColor; 6] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(120, 94, 40),
];

pub(crate) fn register_embedded_font() {
    static FONT: Once = Once::new();
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .unwrap_or_else(|_| unreachable!("the embedded DejaVu Sans is a valid TrueType font"));
    });
}

/// Writes `panels` laid out in `columns` columns into a PNG of `width x height` pixels.
pub fn render_png(
    path: &Path,
    panels: &[Panel],
    columns: usize,
    (width, height): (u32, u32),
) -> Result<(), PlotError> {
    register_embedded_font();
    let draw_error = |message: String| PlotError::Draw { path: path.to_owned(), message };
    let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_error(e.to_string()))?;
    let rows = panels.len().div_ceil(columns);
    for (area, panel) in root.split_evenly((rows, columns)).iter().zip(panels) {
        draw_panel(area, panel).map_err(draw_error)?;
    }
    root.present().map_err(|e| draw_error(e.to_string()))
}

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, panel: &Panel) -> Result<(), String> {
    let (x0, x1) = panel.x_range;
    let (y0, y1) = panel.y_range;
    match (panel.log_x, panel.log_y) {
        (false, false) => draw_on(area, panel, x0..x1, y0..y1),
        (false, true) => draw_on(area, panel, x0..x1, (y0..y1).log_scale()),
        (true, false) => draw_on(area, panel, (x0..x1).log_scale(), y0..y1),
        (true, true) => draw_on(area, panel, (x0..x1).log_scale(), (y0..y1).log_scale()),
    }
}

/// An axis tick's label: its value rounded to 6 significant digits, in the shortest form (a log
/// axis computes `10^-5` as `9.99999...e-6`).
fn tick_label(value: &f64) -> String {
    let rounded: f64 = format!("{value:.5e}").parse().unwrap_or(*value);
    crate::numfmt::Short(rounded).to_string()
}

fn draw_on<DB, X, Y>(area: &DrawingArea<DB, Shift>, panel: &Panel, x: X, y: Y) -> Result<(), String>
where
    DB: DrawingBackend,
    X: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
    Y: AsRangedCoord<Value = f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(64)
        .build_cartesian_2d(x, y)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_label_formatter(&tick_label)
        .y_label_formatter(&tick_label)
        .x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| e.to_string())?;
    let (xr, yr) = (panel.x_range, panel.y_range);
    let inside = |&(px, py): &(f64, f64)| {
        px.is_finite() && py.is_finite() && px >= xr.0 && px <= xr.1 && py >= yr.0 && py <= yr.1
    };
    // Lines are 2 px wide, drawn as four 1-px copies offset by one pixel: plotters fills a wider
    // stroke as a polygon whose vertices it rounds to whole pixels, which leaves steep segments
    // dotted.
    let (width_px, height_px) = chart.plotting_area().dim_in_pixel();
    // One pixel along an axis: a step in the value on a linear axis, a factor on a log one.
    let one_pixel = |(lo, hi): (f64, f64), log: bool, px: u32| -> Box<dyn Fn(f64, f64) -> f64> {
        let px = f64::from(px.max(1));
        if log {
            let factor = (hi / lo).ln() / px;
            Box::new(move |v, k| v * (k * factor).exp())
        } else {
            let step = (hi - lo) / px;
            Box::new(move |v, k| v + k * step)
        }
    };
    let (move_x, move_y) = (one_pixel(xr, panel.log_x, width_px), one_pixel(yr, panel.log_y, height_px));
    let offsets = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)];
    for series in &panel.series {
        let color = series.color;
        let style = ShapeStyle::from(&color).stroke_width(1);
        // Clip to the axes by splitting at points outside them, so lines never cross the frame.
        let runs: Vec<Vec<(f64, f64)>> =
            series.points.split(|p| !inside(p)).filter(|run| !run.is_empty()).map(<[_]>::to_vec).collect();
        for (i, run) in runs.into_iter().enumerate() {
            let (move_x, move_y) = (&move_x, &move_y);
            let shifted =
                |(dx, dy): (f64, f64)| run.iter().map(move |&(x, y)| (move_x(x, dx), move_y(y, dy)));
            let drawn = match series.stroke {
                Stroke::Solid => {
                    for &offset in &offsets[1..] {
                        chart
                            .draw_series(LineSeries::new(shifted(offset), style))
                            .map_err(|e| e.to_string())?;
                    }
                    chart.draw_series(LineSeries::new(shifted(offsets[0]), style))
                }
                Stroke::Dashed => {
                    for &offset in &offsets[1..] {
                        chart
                            .draw_series(DashedLineSeries::new(shifted(offset), 8, 5, style))
                            .map_err(|e| e.to_string())?;
                    }
                    chart.draw_series(DashedLineSeries::new(shifted(offsets[0]), 8, 5, style))
                }
                Stroke::Markers => chart.draw_series(run.iter().map(|&p| Circle::new(p, 3, color.filled()))),
                Stroke::Cells(size) => {
                    let (lo, hi) = (-(size as i32) / 2, (size as i32 + 1) / 2);
                    chart.draw_series(
                        run.iter().map(|&p| {
                            EmptyElement::at(p) + Rectangle::new([(lo, lo), (hi, hi)], color.filled())
                        }),
                    )
                }
            }
            .map_err(|e| e.to_string())?;
            if i == 0 && !series.label.is_empty() {
                drawn.label(series.label.as_str()).legend(move |(lx, ly)| {
                    PathElement::new(vec![(lx, ly), (lx + 20, ly)], color.stroke_width(2))
                });
            }
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .label_font(("sans-serif", 14))
        .position(match panel.legend {
            Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
            Legend::UpperMiddle => SeriesLabelPosition::UpperMiddle,
            Legend::LowerRight => SeriesLabelPosition::LowerRight,
        })
        .draw()
        .map_err(|e| e.to_string())
}

/// `n` points evenly spaced on `[a, b]`.
pub fn linspace(a: f64, b: f64, n: usize) -> impl Iterator<Item = f64> + Clone {
    (0..n).map(move |i| a + (b - a) * i as f64 / (n - 1) as f64)
}

/// `n` points evenly spaced in log on `[a, b]`.
pub fn logspace(a: f64, b: f64, n: usize) -> impl Iterator<Item = f64> + Clone {
    linspace(a.ln(), b.ln(), n).map(f64::exp)
}

pub(crate) fn ensure_folder(dir: &Path) -> Result<(), PlotError> {
    std::fs::create_dir_all(dir).map_err(|source| PlotError::Folder { path: dir.to_owned(), source })
}
