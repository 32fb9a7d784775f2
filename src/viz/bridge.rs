//! The bridge node and its drawing thread.
//!
//! The node (own thread, own current-thread runtime, own DDS participant) only takes messages off
//! its reliable readers and hands them to the drawing thread over an unbounded channel, so a
//! slow viewer can never make the solver's writers wait. The drawing thread ([`Painter`]) owns the
//! Rerun recording: it maps each message to archetypes and logs them on two timelines, the
//! command `seq` and the imposed stretch (`stretch_x1000`, the stretch in thousandths: Rerun
//! timelines are integers or times).

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use futures::{StreamExt, stream::LocalBoxStream};
use tokio::sync::watch;

use crate::physics::material::Material;
use crate::rig::material::parse_model_field;
use crate::rig::protocol::Command;
use crate::ros::drain::{Drain, Draining};
use crate::ros::matching::until_matched;
use crate::ros::msgs::{CylinderProfile, Float64, RigState, StretchCommand};
use crate::ros::{
    LOSSLESS_DEPTH, NodeIdentity, RosError, SpinningNode, TOPIC_AMPLITUDE, TOPIC_PROFILE, TOPIC_STATE,
    TOPIC_STRETCH_COMMAND, TOPIC_TENSION, make_context, runtime, subscription,
};

use super::archetypes as arch;
use super::entities::{
    CYLINDER, ERROR_ESTIMATE, ERRORS, LOOP_AMPLITUDE, LOOP_LOAD, LOOP_TENSION, PROFILE_MERIDIAN,
    PROFILE_STRETCH, SERIES, SOLVER_ITERATIONS, SOLVER_RESIDUAL, SOLVER_TIME, TIMELINE_SEQ, TIMELINE_STRETCH,
};
use super::geometry::{
    ColourBy, ColourRange, DEFAULT_SEGMENTS, PlotFrame, THEORY_DRAWN_LENGTH, check_profile, colormap,
    drawn_scale, load_control_loop, mirror, mirror_z, revolve, simplify, theory_loop, theory_loop_end,
    theory_profile,
};
use super::sink::GuardedGrpcSink;
use super::{
    APPLICATION_ID, BridgeOptions, BridgeReport, BridgeTopics, DEFAULT_BRIDGE_NODE, RerunSink, VizError,
};

/// Size of the 2-D plot boxes, in view units.
const PLOT_WIDTH: f64 = 100.0;
const PLOT_HEIGHT: f64 = 60.0;
const PROFILE_HEIGHT: f64 = 30.0;
/// Meridians are simplified to within this fraction of their largest radius (0.2 %: well below a
/// pixel of any view).
const SIMPLIFY_TOLERANCE: f64 = 2e-3;
/// Commands each way of the drawn theory loop.
const THEORY_LOOP_POINTS: usize = 500;
/// Profiles waiting for their state (they may arrive first); older ones are drawn without it.
const PENDING_PROFILES: usize = 16;
/// How long `finish` waits for the recording to be flushed and closed.
const FINISH_TIMEOUT: Duration = Duration::from_secs(15);

/// What the node hands the drawing thread.
pub enum Input {
    State(Box<RigState>),
    Profile(Box<CylinderProfile>),
    /// A recorded command: what the state of its `seq` answers (counted as `other` too).
    Command(u64, Command),
    /// A message on a topic the picture does not need (counted only).
    Other,
}

/// A loop plot (tension or amplitude against stretch): its frame, the theory's curve and the
/// measured one.
struct LoopPlot {
    entity: &'static str,
    y_title: &'static str,
    frame: Option<PlotFrame>,
}

impl LoopPlot {
    fn path(&self, child: &str) -> String {
        format!("{}/{child}", self.entity)
    }
}

/// The theory's loop at one Gamma and law, up to stretch `end`: (stretch, tension, amplitude).
struct TheoryLoop {
    gamma: f64,
    material: Material,
    end: f64,
    curve: Vec<(f64, f64, f64)>,
}

/// The drawing state of one recording.
pub struct Painter {
    rec: rerun::RecordingStream,
    /// Tells a live sink that the next flush is the last one.
    finishing: Arc<AtomicBool>,
    report: BridgeReport,
    /// Measured non-error states in arrival order: (stretch, tension, amplitude).
    measured: Vec<(f64, f64, f64)>,
    /// Length of `measured` when the measured loops were last drawn.
    drawn: usize,
    /// The theory loop drawn.
    theory: Option<TheoryLoop>,
    loops: [LoopPlot; 2],
    stretch_of_seq: HashMap<u64, f64>,
    /// What each command imposed, by seq (a state whose command is unknown imposed its stretch).
    controls: HashMap<u64, Command>,
    /// Load-controlled answers in arrival order: (imposed tension, stretch).
    loaded: Vec<(f64, f64)>,
    /// The load plot's frame (recomputed when an answer falls outside it).
    load_frame: Option<PlotFrame>,
    pending: HashMap<u64, CylinderProfile>,
    pressure_range: ColourRange,
    stretch_range: ColourRange,
}

fn warn_log(result: Result<(), rerun::RecordingStreamError>) {
    if let Err(e) = result {
        log::warn!("rerun: warning: could not log: {e}");
    }
}

impl Painter {
    /// A painter of a run whose commands, if known beforehand, are `commands` (seq k answers the
    /// k-th).
    pub fn new(rec: rerun::RecordingStream, finishing: Arc<AtomicBool>, commands: &[Command]) -> Self {
        warn_log(rec.log_static(CYLINDER, &rerun::ViewCoordinates::RIGHT_HAND_Z_UP()));
        Self {
            rec,
            finishing,
            report: BridgeReport::default(),
            measured: Vec::new(),
            drawn: 0,
            theory: None,
            loops: [
                LoopPlot { entity: LOOP_TENSION, y_title: "tension [pi mu a^2]", frame: None },
                LoopPlot { entity: LOOP_AMPLITUDE, y_title: "amplitude [a]", frame: None },
            ],
            stretch_of_seq: HashMap::new(),
            controls: commands.iter().enumerate().map(|(i, &c)| (i as u64 + 1, c)).collect(),
            loaded: Vec::new(),
            load_frame: None,
            pending: HashMap::new(),
            pressure_range: ColourRange::empty(),
            stretch_range: ColourRange::empty(),
        }
    }

    pub fn handle(&mut self, input: Input) {
        match input {
            Input::State(state) => self.state(&state),
            Input::Profile(profile) => self.profile(*profile),
            Input::Command(seq, command) => {
                self.controls.insert(seq, command);
                self.report.other += 1;
            }
            Input::Other => self.report.other += 1,
        }
    }

    fn set_time(&self, seq: u64, stretch: Option<f64>) {
        self.rec.set_time_sequence(TIMELINE_SEQ, i64::try_from(seq).unwrap_or(i64::MAX));
        match stretch.filter(|s| s.is_finite()) {
            Some(s) => self.rec.set_time_sequence(TIMELINE_STRETCH, (s * 1000.0).round() as i64),
            None => self.rec.disable_timeline(TIMELINE_STRETCH),
        }
    }

    fn scalar(&self, path: &str, value: f64) {
        if value.is_finite() {
            warn_log(self.rec.log(path, &rerun::Scalars::single(value)));
        }
    }

    fn state(&mut self, state: &RigState) {
        self.report.states += 1;
        self.set_time(state.seq, Some(state.stretch));
        self.stretch_of_seq.insert(state.seq, state.stretch);
        if state.is_error() {
            self.report.errors += 1;
            let command = match self.controls.get(&state.seq) {
                Some(Command::Tension(_)) => format!("tension {}", state.tension),
                _ => format!("stretch {}", state.stretch),
            };
            let text = format!(
                "seq {}: {command} rejected by the {} model: {}",
                state.seq, state.model, state.error
            );
            warn_log(self.rec.log(ERRORS, &rerun::TextLog::new(text).with_level(rerun::TextLogLevel::ERROR)));
            return;
        }
        self.scalar(&format!("{SERIES}/tension"), state.tension);
        self.scalar(&format!("{SERIES}/amplitude"), state.amplitude);
        self.scalar(&format!("{SERIES}/bead_fraction"), state.bead_fraction);
        self.scalar(&format!("{SERIES}/error_vs_theory"), state.error_vs_theory);
        self.scalar(SOLVER_ITERATIONS, f64::from(state.newton_iterations));
        self.scalar(SOLVER_RESIDUAL, state.residual);
        self.scalar(SOLVER_TIME, state.solve_time * 1e3);
        // RigState::NO_ESTIMATE (-1) means "none": nothing is drawn rather than a fake -1.
        for (name, estimate) in
            [("tension", state.tension_error_estimate), ("amplitude", state.amplitude_error_estimate)]
        {
            if estimate >= 0.0 {
                self.scalar(&format!("{ERROR_ESTIMATE}/{name}"), estimate);
            }
        }
        self.measured.push((state.stretch, state.tension, state.amplitude));
        let (fidelity, material) = fidelity_and_law(state);
        self.draw_loops(state, material);
        if let Some(Command::Tension(_)) = self.controls.get(&state.seq) {
            self.loaded.push((state.tension, state.stretch));
            self.draw_load(state, material);
        }
        // The closed-form theory resolves no shape: draw the sharp-walled one it implies.
        if fidelity == "theory" {
            if let Some(profile) = theory_profile(state, material, THEORY_DRAWN_LENGTH) {
                self.draw_profile(&profile);
            }
        } else if let Some(profile) = self.pending.remove(&state.seq) {
            self.draw_profile(&profile);
        }
    }

    fn profile(&mut self, profile: CylinderProfile) {
        match self.stretch_of_seq.get(&profile.seq) {
            Some(&stretch) => {
                self.set_time(profile.seq, Some(stretch));
                self.draw_profile(&profile);
            }
            None => {
                if self.pending.len() >= PENDING_PROFILES
                    && let Some(&oldest) = self.pending.keys().min()
                    && let Some(old) = self.pending.remove(&oldest)
                {
                    self.set_time(old.seq, None);
                    self.draw_profile(&old);
                }
                self.pending.insert(profile.seq, profile);
            }
        }
    }

    fn reject(&mut self, reason: String) {
        self.report.rejected += 1;
        if self.report.first_rejection.is_none() {
            log::warn!("rerun: warning: not drawn: {reason}");
            self.report.first_rejection = Some(reason);
        }
    }

    /// The theory loop for `gamma` reaching past every observed stretch (recomputed when the run
    /// goes beyond it), and the loop plots' frames around it and the measurements.
    fn update_frames(&mut self, gamma: f64, material: Material) -> bool {
        let observed_max = self.measured.iter().map(|m| m.0).fold(0.0, f64::max);
        let end = theory_loop_end(gamma, material, observed_max);
        let mut changed = false;
        if !matches!(&self.theory, Some(t) if t.gamma == gamma && t.material == material && t.end >= observed_max)
        {
            let curve = theory_loop(gamma, material, end, THEORY_LOOP_POINTS).unwrap_or_default();
            self.theory = Some(TheoryLoop { gamma, material, end, curve });
            changed = true;
        }
        let Some(TheoryLoop { end, curve, .. }) = &self.theory else { return changed };
        for (k, plot) in self.loops.iter_mut().enumerate() {
            let y = |p: &(f64, f64, f64)| if k == 0 { p.1 } else { p.2 };
            // Frames only grow to hold every point so far: the newest one decides.
            let inside = plot.frame.is_some_and(|f| {
                !changed
                    && self
                        .measured
                        .last()
                        .is_none_or(|p| !(p.0.is_finite() && y(p).is_finite()) || f.contains(p.0, y(p)))
            });
            if inside {
                continue;
            }
            let points = curve.iter().chain(&self.measured).filter(|p| p.0.is_finite() && y(p).is_finite());
            let (lo, hi) = points.fold((0.0f64, 0.0f64), |(lo, hi), p| (lo.min(y(p)), hi.max(y(p))));
            let headroom = 0.05 * (hi - lo).max(1e-3);
            plot.frame = Some(PlotFrame::around((0.0, *end), (lo, hi + headroom), PLOT_WIDTH, PLOT_HEIGHT));
            changed = true;
        }
        changed
    }

    fn draw_loops(&mut self, state: &RigState, material: Material) {
        let redraw = self.update_frames(state.gamma, material);
        // The measured loop is redrawn whole; to keep a long run linear in its length, only when
        // it has grown by 5 % (every state for the first 20), and at the end.
        let grown = self.measured.len() - self.drawn >= (self.drawn / 20).max(1);
        let curve = self.theory.as_ref().map(|t| t.curve.clone()).unwrap_or_default();
        for (k, plot) in self.loops.iter().enumerate() {
            let Some(frame) = plot.frame else { continue };
            let y = |p: &(f64, f64, f64)| if k == 0 { p.1 } else { p.2 };
            if redraw {
                let axes = frame.axes("stretch", plot.y_title);
                warn_log(self.rec.log_static(plot.path("axes"), &arch::axis_lines(&axes)));
                warn_log(self.rec.log_static(plot.path("labels"), &arch::axis_labels(&axes)));
                let line = frame.polyline(curve.iter().map(|p| (p.0, y(p))));
                warn_log(
                    self.rec.log_static(plot.path("theory"), &arch::strips(vec![line], arch::THEORY, 1.5)),
                );
            }
            if redraw || grown {
                let line = frame.polyline(self.measured.iter().map(|p| (p.0, y(p))));
                warn_log(self.rec.log(plot.path("measured"), &arch::strips(vec![line], arch::MEASURED, 2.0)));
            }
            let value = if k == 0 { state.tension } else { state.amplitude };
            let label = format!("seq {}: {:.4}", state.seq, value);
            warn_log(
                self.rec.log(plot.path("current"), &arch::marker(frame.map(state.stretch, value), label)),
            );
        }
        if redraw || grown {
            self.drawn = self.measured.len();
        }
    }

    /// The load plot: the load-controlled answers as stretch against the imposed tension, over
    /// the theory's Z-loop (its jumps vertical at T_max and T_min) and the Maxwell plateau at T*
    /// (dashed: a line of short pieces). Its frame holds every answer and both theory jumps; the
    /// whole plot is redrawn when it grows (load-controlled runs are a few hundred commands).
    fn draw_load(&mut self, state: &RigState, material: Material) {
        let inside = self.load_frame.is_some_and(|f| f.contains(state.tension, state.stretch));
        let (s_lo, s_hi) =
            self.loaded.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
        let Some((z, maxwell)) = load_control_loop(state.gamma, material, s_lo, s_hi) else { return };
        let swap =
            |points: &mut dyn Iterator<Item = &(f64, f64)>| points.map(|&(l, t)| (t, l)).collect::<Vec<_>>();
        let z = swap(&mut z.iter());
        if !inside {
            let points = || z.iter().chain(&self.loaded);
            let (x_lo, x_hi) =
                points().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.0), hi.max(p.0)));
            let (y_lo, y_hi) =
                points().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
            let pad = 0.05 * (x_hi - x_lo).max(1e-3);
            let frame = PlotFrame::around(
                (x_lo - pad, x_hi + pad),
                (y_lo.min(0.0), y_hi * 1.05),
                PLOT_WIDTH,
                PLOT_HEIGHT,
            );
            self.load_frame = Some(frame);
            let axes = frame.axes("imposed tension [pi mu a^2]", "stretch");
            warn_log(self.rec.log_static(format!("{LOOP_LOAD}/axes"), &arch::axis_lines(&axes)));
            warn_log(self.rec.log_static(format!("{LOOP_LOAD}/labels"), &arch::axis_labels(&axes)));
            let line = frame.polyline(z.iter().copied());
            warn_log(
                self.rec
                    .log_static(format!("{LOOP_LOAD}/theory"), &arch::strips(vec![line], arch::THEORY, 1.5)),
            );
            // Dashed: 20 pieces, every other one drawn.
            let [(l1, t), (l2, _)] = maxwell;
            let dashes = (0..20)
                .step_by(2)
                .map(|k| {
                    frame.polyline([
                        (t, l1 + (l2 - l1) * k as f64 / 20.0),
                        (t, l1 + (l2 - l1) * (k + 1) as f64 / 20.0),
                    ])
                })
                .collect();
            warn_log(
                self.rec.log_static(format!("{LOOP_LOAD}/maxwell"), &arch::strips(dashes, arch::THEORY, 1.0)),
            );
        }
        let Some(frame) = self.load_frame else { return };
        let line = frame.polyline(self.loaded.iter().copied());
        warn_log(
            self.rec.log(format!("{LOOP_LOAD}/measured"), &arch::strips(vec![line], arch::MEASURED, 2.0)),
        );
        let label = format!("seq {}: T {:.4} -> stretch {:.4}", state.seq, state.tension, state.stretch);
        warn_log(self.rec.log(
            format!("{LOOP_LOAD}/current"),
            &arch::marker(frame.map(state.tension, state.stretch), label),
        ));
    }

    fn draw_profile(&mut self, profile: &CylinderProfile) {
        if let Err(e) = check_profile(profile) {
            self.reject(e.to_string());
            return;
        }
        self.report.profiles += 1;
        let by = ColourBy::for_profile(profile);
        let r_max = profile.radius.iter().copied().fold(0.0, f64::max);
        let kept = simplify(&profile.z, &profile.radius, SIMPLIFY_TOLERANCE * r_max.max(1e-3));
        let pick = |values: &[f64]| kept.iter().map(|&i| values[i]).collect::<Vec<f64>>();
        let all_values = by.values(profile);
        let profile = &CylinderProfile {
            header: profile.header.clone(),
            seq: profile.seq,
            z: pick(&profile.z),
            radius: pick(&profile.radius),
            stretch: pick(&profile.stretch),
            pressure: if by == ColourBy::Pressure { pick(&profile.pressure) } else { vec![] },
        };
        let values = by.values(profile);
        let range = match by {
            ColourBy::Pressure => &mut self.pressure_range,
            ColourBy::Stretch => &mut self.stretch_range,
        };
        range.include(all_values);
        let colors: Vec<[u8; 4]> = values.iter().map(|&v| colormap(v, range.lo, range.hi)).collect();
        // The whole cylinder, bead in the middle: the computed half and its mirror image.
        let mesh = revolve(
            &mirror_z(&profile.z),
            &mirror(&profile.z, &profile.radius),
            &mirror(&profile.z, &colors),
            DEFAULT_SEGMENTS,
        );
        // Drawn at a uniform scale, its ends at +-1 (the mesh keeps its sizes in a; the meridian
        // view shows them): Rerun's default eye frames no such shape, from the thick short
        // cylinder at lambda_min to a long thin string, and the layout's fixed eye (see
        // `blueprint`) frames this one extent at every state.
        let half_length = profile.z.iter().fold(0.0f64, |m, z| m.max(z.abs()));
        let scale = rerun::Transform3D::from_scale(drawn_scale(half_length, r_max) as f32);
        warn_log(
            self.rec.log(
                format!("{CYLINDER}/surface"),
                &[&arch::mesh(&mesh) as &dyn rerun::AsComponents, &scale],
            ),
        );

        let (z0, z1) = (profile.z[0], *profile.z.last().unwrap_or(&profile.z[0]));
        let meridian = PlotFrame::around((z0, z1), (-r_max, r_max), PLOT_WIDTH, PROFILE_HEIGHT);
        let axes = meridian.axes("z [a]", &format!("r [a], colour: {}", by.as_str()));
        warn_log(self.rec.log(format!("{PROFILE_MERIDIAN}/axes"), &arch::axis_lines(&axes)));
        warn_log(self.rec.log(format!("{PROFILE_MERIDIAN}/labels"), &arch::axis_labels(&axes)));
        // Upper and lower outline, each segment in its node's colour.
        let mut lines = Vec::new();
        let mut line_colors = Vec::new();
        for sign in [1.0, -1.0] {
            for (i, &color) in colors.iter().enumerate().take(profile.z.len() - 1) {
                lines.push(meridian.polyline([
                    (profile.z[i], sign * profile.radius[i]),
                    (profile.z[i + 1], sign * profile.radius[i + 1]),
                ]));
                line_colors.push(color);
            }
        }
        warn_log(
            self.rec
                .log(format!("{PROFILE_MERIDIAN}/outline"), &arch::coloured_strips(lines, line_colors, 2.0)),
        );

        let (s_lo, s_hi) = profile
            .stretch
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &s| (lo.min(s), hi.max(s)));
        let stretch_frame = PlotFrame::around((z0, z1), (s_lo.min(0.0), s_hi), PLOT_WIDTH, PROFILE_HEIGHT);
        let axes = stretch_frame.axes("z [a]", "lambda(z)");
        warn_log(self.rec.log(format!("{PROFILE_STRETCH}/axes"), &arch::axis_lines(&axes)));
        warn_log(self.rec.log(format!("{PROFILE_STRETCH}/labels"), &arch::axis_labels(&axes)));
        let line = stretch_frame.polyline(profile.z.iter().copied().zip(profile.stretch.iter().copied()));
        warn_log(
            self.rec.log(format!("{PROFILE_STRETCH}/curve"), &arch::strips(vec![line], arch::MEASURED, 2.0)),
        );
    }

    /// Draws what is still pending, flushes (bounded) and closes the recording.
    pub fn finish(mut self) -> BridgeReport {
        let pending: Vec<CylinderProfile> = {
            let mut p: Vec<_> = self.pending.drain().map(|(_, p)| p).collect();
            p.sort_by_key(|p| p.seq);
            p
        };
        for profile in pending {
            self.set_time(profile.seq, None);
            self.draw_profile(&profile);
        }
        if self.drawn < self.measured.len() {
            self.draw_final_loops();
        }
        self.finishing.store(true, Ordering::Relaxed);
        if let Err(e) = self.rec.flush_with_timeout(FINISH_TIMEOUT) {
            log::warn!("rerun: warning: the recording was not fully flushed: {e}");
        }
        self.report
    }

    /// The measured loops at their full length (the throttled redraw may have skipped the tail).
    fn draw_final_loops(&mut self) {
        for (k, plot) in self.loops.iter().enumerate() {
            let Some(frame) = plot.frame else { continue };
            let y = |p: &(f64, f64, f64)| if k == 0 { p.1 } else { p.2 };
            let line = frame.polyline(self.measured.iter().map(|p| (p.0, y(p))));
            warn_log(self.rec.log(plot.path("measured"), &arch::strips(vec![line], arch::MEASURED, 2.0)));
        }
        self.drawn = self.measured.len();
    }
}

/// Opens the recording on its sink, with the default layout.
fn open_recording(
    sink: &RerunSink,
    name: &str,
    warning: Arc<Mutex<Option<String>>>,
    finishing: Arc<AtomicBool>,
) -> Result<rerun::RecordingStream, VizError> {
    let builder = rerun::RecordingStreamBuilder::new(APPLICATION_ID).recording_name(name);
    let rec = match sink {
        RerunSink::Save(path) => {
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)
                    .map_err(|e| VizError::Sink(format!("cannot create {}: {e}", dir.display())))?;
            }
            builder.save(path).map_err(|e| VizError::Sink(format!("cannot write {}: {e}", path.display())))?
        }
        RerunSink::Connect(url) => {
            let guarded = GuardedGrpcSink::new(url, warning, finishing).map_err(VizError::Sink)?;
            let rec = builder.buffered().map_err(|e| VizError::Sink(e.to_string()))?;
            rec.set_sink(Box::new(guarded));
            rec
        }
    };
    super::blueprint::send_default(&rec)
        .map_err(|e| VizError::Sink(format!("cannot send the viewer layout: {e}")))?;
    Ok(rec)
}

/// The node: reads the rig's topics until `shutdown`, then drains, forwarding to `out`.
async fn run_node(
    options: &BridgeOptions,
    out: mpsc::Sender<Input>,
    ready: watch::Sender<bool>,
    mut shutdown: watch::Receiver<bool>,
) -> Result<(), RosError> {
    let context = make_context(options.participant)?;
    let identity = NodeIdentity::new(&options.namespace, DEFAULT_BRIDGE_NODE);
    let mut node = SpinningNode::start(&context, &identity)?;
    let states = subscription::<RigState>(&mut node.node, TOPIC_STATE, LOSSLESS_DEPTH)?;
    let profiles = subscription::<CylinderProfile>(&mut node.node, TOPIC_PROFILE, LOSSLESS_DEPTH)?;
    let (commands, tensions, amplitudes) = match options.topics {
        BridgeTopics::Outputs => (None, None, None),
        BridgeTopics::All => (
            Some(subscription::<StretchCommand>(&mut node.node, TOPIC_STRETCH_COMMAND, LOSSLESS_DEPTH)?),
            Some(subscription::<Float64>(&mut node.node, TOPIC_TENSION, LOSSLESS_DEPTH)?),
            Some(subscription::<Float64>(&mut node.node, TOPIC_AMPLITUDE, LOSSLESS_DEPTH)?),
        ),
    };
    async {
        type Item = Result<Input, String>;
        let mut streams: Vec<LocalBoxStream<'_, Item>> = vec![
            states
                .async_stream()
                .map(|r| r.map(|(m, _)| Input::State(Box::new(m))).map_err(|e| format!("{e:?}")))
                .boxed_local(),
            profiles
                .async_stream()
                .map(|r| r.map(|(m, _)| Input::Profile(Box::new(m))).map_err(|e| format!("{e:?}")))
                .boxed_local(),
        ];
        if let Some(c) = &commands {
            streams.push(
                c.async_stream()
                    .map(|r| {
                        r.map(|(m, _)| match m.command() {
                            Ok(command) => Input::Command(m.seq, command),
                            Err(_) => Input::Other,
                        })
                        .map_err(|e| format!("{e:?}"))
                    })
                    .boxed_local(),
            );
        }
        for s in [&tensions, &amplitudes].into_iter().flatten() {
            streams.push(
                s.async_stream().map(|r| r.map(|_| Input::Other).map_err(|e| format!("{e:?}"))).boxed_local(),
            );
        }
        let mut merged = futures::stream::select_all(streams);
        let matched = until_matched(|| states.wait_for_publisher(&node.node));
        let mut matched = std::pin::pin!(matched);
        let mut is_ready = false;
        let mut ticker = tokio::time::interval(Duration::from_millis(50));
        // After the stop request: the recorder's drain, so a lost and repaired tail is drawn.
        let mut draining = Draining::new(Drain::default());
        loop {
            tokio::select! {
                _ = &mut matched, if !is_ready => {
                    is_ready = true;
                    let _ = ready.send(true);
                }
                _ = shutdown.wait_for(|stop| *stop), if !draining.is_stopping() => draining.stop(),
                _ = ticker.tick() => {
                    if draining.is_done() {
                        break;
                    }
                }
                item = merged.next() => match item {
                    Some(Ok(input)) => {
                        draining.message();
                        if out.send(input).is_err() {
                            break; // the drawing thread is gone
                        }
                    }
                    Some(Err(e)) => log::warn!("rerun bridge: dropped an unreadable message: {e}"),
                    None => break,
                },
            }
        }
    }
    .await;
    node.stop(move || drop((states, profiles, commands, tensions, amplitudes))).await;
    drop(context);
    Ok(())
}

/// A started bridge (see [`super::BridgeHandle`]).
pub struct Running {
    stop: watch::Sender<bool>,
    node: std::thread::JoinHandle<Result<(), RosError>>,
    done: mpsc::Receiver<BridgeReport>,
    warning: Arc<Mutex<Option<String>>>,
}

impl Running {
    pub fn start(
        sink: &RerunSink,
        options: &BridgeOptions,
    ) -> Result<(Self, watch::Receiver<bool>), VizError> {
        // Checked here so a bad name fails before anything starts.
        NodeIdentity::new(&options.namespace, DEFAULT_BRIDGE_NODE)
            .node_name()
            .map_err(|e| VizError::Node(e.to_string()))?;
        let warning = Arc::new(Mutex::new(None));
        let finishing = Arc::new(AtomicBool::new(false));
        let rec =
            open_recording(sink, &options.recording_name, Arc::clone(&warning), Arc::clone(&finishing))?;
        let (inputs, received) = mpsc::channel::<Input>();
        let commands = options.commands.clone();
        let (report_tx, done) = mpsc::channel();
        std::thread::Builder::new()
            .name("rerun-draw".into())
            .spawn(move || {
                let mut painter = Painter::new(rec, finishing, &commands);
                while let Ok(input) = received.recv() {
                    painter.handle(input);
                }
                let _ = report_tx.send(painter.finish());
            })
            .map_err(|e| VizError::Node(format!("cannot start the drawing thread: {e}")))?;
        let (stop, stopped) = watch::channel(false);
        let (ready_tx, ready) = watch::channel(false);
        let options = options.clone();
        let node = std::thread::Builder::new()
            .name("rerun-bridge".into())
            .spawn(move || {
                let rt = runtime()?;
                rt.block_on(run_node(&options, inputs, ready_tx, stopped))
            })
            .map_err(|e| VizError::Node(format!("cannot start the bridge node: {e}")))?;
        Ok((Self { stop, node, done, warning }, ready))
    }

    pub fn finish(self) -> Result<BridgeReport, VizError> {
        let _ = self.stop.send(true);
        let node = match self.node.join() {
            Ok(result) => result.map_err(|e| VizError::Node(e.to_string())),
            Err(_) => Err(VizError::Node("the bridge node panicked".into())),
        };
        // The node's end closed the channel: the drawing thread finishes and flushes.
        let mut report = match self.done.recv_timeout(FINISH_TIMEOUT + Duration::from_secs(5)) {
            Ok(report) => report,
            Err(_) => {
                log::warn!(
                    "rerun: warning: the recording did not close within {} s; giving up on it",
                    FINISH_TIMEOUT.as_secs() + 5
                );
                BridgeReport::default()
            }
        };
        report.sink_warning = self.warning.lock().unwrap_or_else(|e| e.into_inner()).clone();
        node?;
        Ok(report)
    }
}

/// The fidelity and law a state names in `model` (neo-Hookean for a field that names none, e.g.
/// an older bag's).
fn fidelity_and_law(state: &RigState) -> (&str, Material) {
    parse_model_field(&state.model).unwrap_or((state.model.as_str(), Material::NEO_HOOKEAN))
}
