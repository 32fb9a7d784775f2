//! The rig's vocabulary: the command the rig sends, the state the solver answers with and the
//! shape it resolves. Plain data (serde), shared by the transport-free core ([`super::core`]),
//! the report and the ROS 2 nodes, which send them as the messages of the interface package
//! `msg/` ([`crate::ros::msgs`] adds their ROS 2 type names and definitions, and the CDR codec).
//! CDR is positional, so every struct lists the fields of its .msg in the same order with the
//! same types.

use serde::{Deserialize, Serialize};

use crate::physics::hysteresis::Phase;
use crate::physics::model::{AxialProfile, StepAnswer};

use super::protocol::Command;

/// builtin_interfaces/msg/Time (wire form `int32 sec, uint32 nanosec`).
pub use ros2_client::builtin_interfaces::Time;

/// std_msgs/msg/Header
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

impl Header {
    /// Stamped with the current wall-clock time, no frame.
    pub fn now() -> Self {
        Self { stamp: Time::now(), frame_id: String::new() }
    }
}

/// stretch_rig_msgs/msg/StretchCommand: one quasi-static step for the solver, imposing a stretch
/// or a tension (`control`).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct StretchCommand {
    pub header: Header,
    pub seq: u64,
    pub rig_id: String,
    pub stretch: f64,
    pub has_rate: bool,
    pub rate: f64,
    pub control: u8,
    pub tension: f64,
}

/// The StretchCommand layout before the control mode (issue 17): bags recorded then hold it.
/// Its commands all imposed the stretch. The fields repeat the current struct's first six on
/// purpose: this is a frozen, recorded layout that must not follow later changes.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct LegacyStretchCommand {
    pub header: Header,
    pub seq: u64,
    pub rig_id: String,
    pub stretch: f64,
    pub has_rate: bool,
    pub rate: f64,
}

impl From<LegacyStretchCommand> for StretchCommand {
    fn from(old: LegacyStretchCommand) -> Self {
        let LegacyStretchCommand { header, seq, rig_id, stretch, has_rate, rate } = old;
        Self {
            header,
            seq,
            rig_id,
            stretch,
            has_rate,
            rate,
            control: Self::CONTROL_STRETCH,
            tension: f64::NAN,
        }
    }
}

impl StretchCommand {
    // The .msg constants are not on the wire; these mirror them.
    pub const CONTROL_STRETCH: u8 = 0;
    pub const CONTROL_TENSION: u8 = 1;

    /// A quasi-static stretch command (no rate) from no particular rig (`rig_id` empty), stamped
    /// now.
    pub fn quasi_static(seq: u64, stretch: f64) -> Self {
        Self::imposing(seq, Command::Stretch(stretch))
    }

    /// A quasi-static command imposing `command`'s stretch or tension; the field its mode does
    /// not read is NaN (so nothing mistakes it for an imposed value).
    pub fn imposing(seq: u64, command: Command) -> Self {
        let (control, stretch, tension) = match command {
            Command::Stretch(s) => (Self::CONTROL_STRETCH, s, f64::NAN),
            Command::Tension(t) => (Self::CONTROL_TENSION, f64::NAN, t),
        };
        Self {
            header: Header::now(),
            seq,
            rig_id: String::new(),
            stretch,
            has_rate: false,
            rate: 0.0,
            control,
            tension,
        }
    }

    /// What the command imposes, by its `control`; an unknown control value is returned as is.
    pub fn command(&self) -> Result<Command, u8> {
        match self.control {
            Self::CONTROL_STRETCH => Ok(Command::Stretch(self.stretch)),
            Self::CONTROL_TENSION => Ok(Command::Tension(self.tension)),
            other => Err(other),
        }
    }

    /// The same command sent by the rig `rig_id` (see [`rig_id`](crate::ros::rig::rig_id)).
    pub fn from_rig(mut self, rig_id: &str) -> Self {
        rig_id.clone_into(&mut self.rig_id);
        self
    }
}

/// stretch_rig_msgs/msg/RigState: the solver's answer to one command, or its error report.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct RigState {
    pub header: Header,
    pub seq: u64,
    pub rig_id: String,
    pub stretch: f64,
    pub gamma: f64,
    pub tension: f64,
    pub amplitude: f64,
    pub bead_fraction: f64,
    pub phase: u8,
    pub model: String,
    pub solve_time: f64,
    pub newton_iterations: u32,
    pub residual: f64,
    pub error_vs_theory: f64,
    pub tension_error_estimate: f64,
    pub amplitude_error_estimate: f64,
    pub error: String,
}

impl RigState {
    // The .msg constants are not on the wire; these mirror them.
    pub const PHASE_HOMOGENEOUS: u8 = 0;
    pub const PHASE_SEPARATED: u8 = 1;
    pub const PHASE_ERROR: u8 = 255;
    /// `tension_error_estimate` / `amplitude_error_estimate` of a model that gives no estimate
    /// (and of a rejected command).
    pub const NO_ESTIMATE: f64 = -1.0;

    /// The state reporting a model's answer to command `seq`.
    pub fn from_answer(
        seq: u64,
        answer: &StepAnswer,
        gamma: f64,
        model: &str,
        solve_time: f64,
        error_vs_theory: f64,
    ) -> Self {
        Self {
            header: Header::now(),
            seq,
            rig_id: String::new(),
            stretch: answer.stretch,
            gamma,
            tension: answer.tension,
            amplitude: answer.amplitude,
            bead_fraction: answer.bead_fraction,
            phase: phase_code(answer.phase),
            model: model.to_owned(),
            solve_time,
            newton_iterations: answer.newton_iterations,
            residual: answer.residual,
            error_vs_theory,
            tension_error_estimate: answer.error_estimate.map_or(Self::NO_ESTIMATE, |e| e.tension),
            amplitude_error_estimate: answer.error_estimate.map_or(Self::NO_ESTIMATE, |e| e.amplitude),
            error: String::new(),
        }
    }

    /// The report for a rejected command: measured quantities are NaN (nothing was measured),
    /// `stretch` is the stretch that was asked for, the estimates are [`Self::NO_ESTIMATE`].
    pub fn rejection(seq: u64, stretch: f64, gamma: f64, model: &str, error: String) -> Self {
        Self {
            header: Header::now(),
            seq,
            rig_id: String::new(),
            stretch,
            gamma,
            tension: f64::NAN,
            amplitude: f64::NAN,
            bead_fraction: f64::NAN,
            phase: Self::PHASE_ERROR,
            model: model.to_owned(),
            solve_time: 0.0,
            newton_iterations: 0,
            residual: f64::NAN,
            error_vs_theory: f64::NAN,
            tension_error_estimate: Self::NO_ESTIMATE,
            amplitude_error_estimate: Self::NO_ESTIMATE,
            error,
        }
    }

    pub fn is_error(&self) -> bool {
        self.phase == Self::PHASE_ERROR
    }

    /// `homogeneous`, `separated`, `error` (or the number for a code this build does not know).
    pub fn phase_name(&self) -> String {
        match self.phase {
            Self::PHASE_HOMOGENEOUS => Phase::Homogeneous.as_str().to_owned(),
            Self::PHASE_SEPARATED => Phase::Separated.as_str().to_owned(),
            Self::PHASE_ERROR => "error".to_owned(),
            other => other.to_string(),
        }
    }
}

/// The RigState code of a phase.
pub fn phase_code(phase: Phase) -> u8 {
    match phase {
        Phase::Homogeneous => RigState::PHASE_HOMOGENEOUS,
        Phase::Separated => RigState::PHASE_SEPARATED,
    }
}

/// stretch_rig_msgs/msg/CylinderProfile: the deformed shape after one step.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct CylinderProfile {
    pub header: Header,
    pub seq: u64,
    pub z: Vec<f64>,
    pub radius: Vec<f64>,
    pub stretch: Vec<f64>,
    pub pressure: Vec<f64>,
}

impl CylinderProfile {
    pub fn from_profile(seq: u64, profile: &AxialProfile) -> Self {
        Self {
            header: Header::now(),
            seq,
            z: profile.z.clone(),
            radius: profile.radius.clone(),
            stretch: profile.stretch.clone(),
            pressure: profile.pressure.clone(),
        }
    }
}
