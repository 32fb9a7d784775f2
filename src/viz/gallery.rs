//! A gallery .rrd from plain geometry: closed surfaces of revolution side by side, each with a
//! label, plus a markdown caption. No ROS, no timeline: one static picture (paper Fig. 1).

use std::path::Path;

use rerun::blueprint::components::PanelState;
use rerun::blueprint::{
    Blueprint, BlueprintPanel, Horizontal, SelectionPanel, Spatial3DView, TextDocumentView, TimePanel,
};

use super::archetypes as arch;
use super::geometry::{DEFAULT_SEGMENTS, revolve};
use super::{APPLICATION_ID, GalleryShape, VizError};

/// Entity of the shapes (one child per shape) and of the caption.
pub const GALLERY: &str = "gallery";
pub const CAPTION: &str = "caption";

pub fn write(
    path: &Path,
    recording_name: &str,
    shapes: &[GalleryShape],
    caption: &str,
) -> Result<(), VizError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| VizError::Sink(format!("cannot create {}: {e}", dir.display())))?;
    }
    let rec = rerun::RecordingStreamBuilder::new(APPLICATION_ID)
        .recording_name(recording_name)
        .save(path)
        .map_err(|e| VizError::Sink(format!("cannot write {}: {e}", path.display())))?;
    let layout = Blueprint::new(
        Horizontal::new([
            Spatial3DView::new("shapes (colour: pressure)").with_origin(GALLERY).into(),
            TextDocumentView::new("caption").with_origin(CAPTION).into(),
        ])
        .with_column_shares([3.0f32, 1.0]),
    )
    .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
    .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
    // One static picture: no timeline to play.
    .with_time_panel(TimePanel::new().with_state(PanelState::Collapsed));
    layout
        .send(&rec, rerun::blueprint::BlueprintActivation { make_active: true, make_default: true })
        .map_err(|e| VizError::Sink(format!("cannot send the viewer layout: {e}")))?;
    let failed = |e: rerun::RecordingStreamError| VizError::Sink(format!("{}: {e}", path.display()));
    rec.log_static(GALLERY, &rerun::ViewCoordinates::RIGHT_HAND_Z_UP()).map_err(failed)?;
    for (k, shape) in shapes.iter().enumerate() {
        let mesh = revolve(&shape.z, &shape.radius, &shape.colors, DEFAULT_SEGMENTS);
        let entity = format!("{GALLERY}/shape_{k}");
        rec.log_static(entity.as_str(), &arch::mesh(&mesh)).map_err(failed)?;
        // The mesh sits on its own axis; the transform places it in the row.
        rec.log_static(
            entity.as_str(),
            &rerun::Transform3D::from_translation([shape.offset[0] as f32, shape.offset[1] as f32, 0.0]),
        )
        .map_err(failed)?;
        let r_max = shape.radius.iter().copied().fold(0.0, f64::max);
        // Above the left end, where the shapes do not overlap the labels.
        let label_at = [shape.z[0] as f32, 0.0, (r_max + 0.6) as f32];
        rec.log_static(
            format!("{entity}/label"),
            &rerun::Points3D::new([label_at])
                .with_labels([shape.label.clone()])
                .with_colors([arch::color(arch::AXES)])
                .with_radii([rerun::Radius::new_ui_points(1.0)])
                .with_show_labels(true),
        )
        .map_err(failed)?;
    }
    rec.log_static(CAPTION, &rerun::TextDocument::from_markdown(caption)).map_err(failed)?;
    rec.flush_blocking().map_err(|e| VizError::Sink(format!("{}: {e}", path.display())))?;
    Ok(())
}
