//! The default viewer layout: the cylinder and its profiles on the left, the hysteresis loops in
//! the middle, the time series and solver diagnostics on the right.

use rerun::blueprint::{
    Blueprint, BlueprintPanel, Horizontal, SelectionPanel, Spatial2DView, Spatial3DView, Tabs, TextLogView,
    TimePanel, TimeSeriesView, Vertical,
};

use super::entities::{
    CYLINDER, ERROR_ESTIMATE, ERRORS, LOOP_AMPLITUDE, LOOP_LOAD, LOOP_TENSION, PROFILE_MERIDIAN,
    PROFILE_STRETCH, SERIES, SOLVER_ITERATIONS, SOLVER_RESIDUAL, SOLVER_TIME, TIMELINE_SEQ,
};

pub fn default_blueprint() -> Blueprint {
    let shape = Vertical::new([
        Spatial3DView::new("cylinder (colour: pressure, or local stretch)").with_origin(CYLINDER).into(),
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
    Blueprint::new(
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
    )
}
