//! Plain geometry ([`super::geometry`]) as Rerun archetypes. No logic beyond the conversion.

use super::geometry::{PlotAxes, SurfaceMesh};

/// Colours of the drawing (RGBA).
pub const MEASURED: [u8; 4] = [230, 85, 13, 255];
pub const THEORY: [u8; 4] = [120, 120, 120, 255];
pub const AXES: [u8; 4] = [170, 170, 170, 255];
pub const CURRENT: [u8; 4] = [255, 220, 0, 255];

pub fn color([r, g, b, a]: [u8; 4]) -> rerun::Color {
    rerun::Color::from_unmultiplied_rgba(r, g, b, a)
}

pub fn mesh(mesh: &SurfaceMesh) -> rerun::Mesh3D {
    rerun::Mesh3D::new(mesh.positions.iter().copied())
        .with_vertex_normals(mesh.normals.iter().copied())
        .with_vertex_colors(mesh.colors.iter().map(|&c| color(c)))
        .with_triangle_indices(mesh.triangles.iter().copied())
}

/// Polylines of one colour, `width` UI points wide.
pub fn strips(lines: Vec<Vec<[f32; 2]>>, rgba: [u8; 4], width: f32) -> rerun::LineStrips2D {
    rerun::LineStrips2D::new(lines)
        .with_colors([color(rgba)])
        .with_radii([rerun::Radius::new_ui_points(width / 2.0)])
}

/// Polylines with one colour each.
pub fn coloured_strips(lines: Vec<Vec<[f32; 2]>>, colors: Vec<[u8; 4]>, width: f32) -> rerun::LineStrips2D {
    rerun::LineStrips2D::new(lines)
        .with_colors(colors.into_iter().map(color))
        .with_radii([rerun::Radius::new_ui_points(width / 2.0)])
}

/// The axis lines of a plot frame.
pub fn axis_lines(axes: &PlotAxes) -> rerun::LineStrips2D {
    strips(axes.lines.clone(), AXES, 1.0)
}

/// The tick labels and titles of a plot frame, as tiny labelled points.
pub fn axis_labels(axes: &PlotAxes) -> rerun::Points2D {
    rerun::Points2D::new(axes.labels.iter().map(|l| l.position))
        .with_labels(axes.labels.iter().map(|l| l.text.clone()))
        .with_colors([color(AXES)])
        .with_radii([rerun::Radius::new_ui_points(0.5)])
        .with_show_labels(true)
}

/// One marker for the current state.
pub fn marker(position: [f32; 2], label: String) -> rerun::Points2D {
    rerun::Points2D::new([position])
        .with_labels([label])
        .with_colors([color(CURRENT)])
        .with_radii([rerun::Radius::new_ui_points(5.0)])
}
