//! The default viewer layout: the cylinder and its profiles on the left, the hysteresis loops in
//! the middle, the time series and solver diagnostics on the right.
//!
//! The 3-D view has a fixed eye. Rerun's default eye (0.36) frames no cylinder of ours: in the
//! headless renders it cut both ends of a long thin string, and of a short thick one too. The
//! bridge draws the cylinder at a uniform scale with its ends at +-1 (`geometry::drawn_scale`),
//! so this one eye frames every state. A blueprint cannot change over time, so the eye alone
//! could not follow the length; the scale alone leaves the default eye's cut.

use rerun::blueprint::{
    Blueprint, BlueprintActivation, BlueprintPanel, ContainerLike, Horizontal, SelectionPanel, Spatial2DView,
    Spatial3DView, Tabs, TextLogView, TimePanel, TimeSeriesView, Vertical,
};
use rerun::external::re_sdk_types::blueprint::archetypes::EyeControls3D;
use rerun::log::LogMsg;
use rerun::{EntityPath, RecordingStream, RecordingStreamBuilder, RecordingStreamResult, StoreKind};

use super::APPLICATION_ID;

use super::entities::{
    CYLINDER, ERROR_ESTIMATE, ERRORS, LOOP_AMPLITUDE, LOOP_LOAD, LOOP_TENSION, PROFILE_MERIDIAN,
    PROFILE_STRETCH, SERIES, SOLVER_ITERATIONS, SOLVER_RESIDUAL, SOLVER_TIME, TIMELINE_SEQ,
};

/// Where the 3-D view's eye sits, in the drawn frame (the axis along x, z up, the ends at +-1):
/// in front of the cylinder (+x to the right), a little above it. 2.2 units away, the 55 degree
/// vertical field of view shows the whole length (with a margin at each end) in a view down to
/// about square, and about 60 % of its width in the default layout's.
const EYE_POSITION: [f32; 3] = [0.0, -2.1, 0.6];
/// The 3-D view's title: the picture is to scale, but not in `a`.
const CYLINDER_TITLE: &str = "cylinder, scaled to ends at +-1 (sizes: meridian below)";

/// Sends the default layout to `rec`, with the 3-D view's eye.
pub fn send_default(rec: &RecordingStream) -> RecordingStreamResult<()> {
    let (blueprint, cylinder_view) = default_blueprint();
    // The Rust SDK (0.36) has no setter for a 3-D view's eye (`View::add_property` is crate
    // private), so the property is logged into the blueprint's store here: the blueprint's
    // messages, made through a memory recording, go out with it, then the activation.
    let (memory, storage) = RecordingStreamBuilder::new(APPLICATION_ID).memory()?;
    blueprint.send(&memory, ACTIVATION)?;
    let mut messages = Vec::new();
    let mut activation = None;
    for message in storage.take() {
        match message {
            LogMsg::BlueprintActivationCommand(command) => activation = Some(command),
            message if message.store_id().kind() == StoreKind::Blueprint => messages.push(message),
            _ => {} // the memory recording's own store
        }
    }
    let Some(activation) = activation else {
        // Not expected (the SDK always activates): the layout without its eye.
        return default_blueprint().0.send(rec, ACTIVATION);
    };
    let (eye, eye_storage) = RecordingStreamBuilder::new(APPLICATION_ID)
        .recording_id(activation.blueprint_id.recording_id().clone())
        .blueprint()
        .memory()?;
    // The timeline the SDK logs every blueprint on.
    eye.set_time_sequence("blueprint", 0);
    eye.log(
        format!("{cylinder_view}/EyeControls3D"),
        &EyeControls3D::new()
            .with_position(EYE_POSITION)
            .with_look_target([0.0f32, 0.0, 0.0])
            .with_eye_up([0.0f32, 0.0, 1.0]),
    )?;
    messages.extend(eye_storage.take().into_iter().filter(|m| matches!(m, LogMsg::ArrowMsg(..))));
    rec.send_blueprint(messages, activation);
    Ok(())
}

/// The layout is the default and the active one (live or when a file is opened).
const ACTIVATION: BlueprintActivation = BlueprintActivation { make_active: true, make_default: true };

/// The layout, and the blueprint path of its 3-D view.
fn default_blueprint() -> (Blueprint, EntityPath) {
    let cylinder: ContainerLike = Spatial3DView::new(CYLINDER_TITLE).with_origin(CYLINDER).into();
    let cylinder_view = match &cylinder {
        ContainerLike::View(view) => view.blueprint_path(),
        _ => unreachable!("a Spatial3DView is a view"),
    };
    let shape = Vertical::new([
        cylinder,
        Spatial2DView::new("meridian r(z) [a]").with_origin(PROFILE_MERIDIAN).into(),
        Spatial2DView::new("on-axis stretch lambda(z)").with_origin(PROFILE_STRETCH).into(),
    ])
    .with_row_shares([2.0f32, 1.0, 1.0]);
    let loops = Vertical::new([
        Spatial2DView::new("tension vs stretch (grey: theory)").with_origin(LOOP_TENSION).into(),
        Spatial2DView::new("amplitude vs stretch (grey: theory)").with_origin(LOOP_AMPLITUDE).into(),
        Spatial2DView::new("stretch vs imposed tension (grey: theory, dashed: T*)")
            .with_origin(LOOP_LOAD)
            .into(),
    ]);
    let diagnostics = Tabs::new([
        TimeSeriesView::new("Newton iterations").with_origin(SOLVER_ITERATIONS).into(),
        TimeSeriesView::new("residual").with_origin(SOLVER_RESIDUAL).into(),
        TimeSeriesView::new("solve time [ms]").with_origin(SOLVER_TIME).into(),
        TextLogView::new("errors").with_origin(ERRORS).into(),
    ]);
    // One quantity and unit per panel (on one axis, the tension's ~10 flattened the rest).
    let quantity =
        |title: &str, name: &str| TimeSeriesView::new(title).with_origin(format!("{SERIES}/{name}")).into();
    let series = Vertical::new([
        quantity("tension [pi mu a^2]", "tension"),
        quantity("amplitude [a]", "amplitude"),
        quantity("bead fraction", "bead_fraction"),
        quantity("tension vs theory (relative)", "error_vs_theory"),
        Tabs::new([
            TimeSeriesView::new("error estimate: tension [pi mu a^2]")
                .with_origin(format!("{ERROR_ESTIMATE}/tension"))
                .into(),
            TimeSeriesView::new("error estimate: amplitude [a]")
                .with_origin(format!("{ERROR_ESTIMATE}/amplitude"))
                .into(),
        ])
        .into(),
        diagnostics.into(),
    ])
    .with_row_shares([1.0f32, 1.0, 1.0, 1.0, 1.0, 1.5]);
    let blueprint = Blueprint::new(
        Horizontal::new([shape.into(), loops.into(), series.into()]).with_column_shares([1.2f32, 1.0, 1.0]),
    )
    .with_blueprint_panel(
        BlueprintPanel::new().with_state(rerun::blueprint::components::PanelState::Collapsed),
    )
    .with_selection_panel(
        SelectionPanel::new().with_state(rerun::blueprint::components::PanelState::Collapsed),
    )
    .with_time_panel(
        TimePanel::new()
            .with_timeline(TIMELINE_SEQ)
            // At the latest state, live or when a file is opened (rather than replaying it).
            .with_play_state(rerun::blueprint::components::PlayState::Following)
            .with_state(rerun::blueprint::components::PanelState::Collapsed),
    );
    (blueprint, cylinder_view)
}
