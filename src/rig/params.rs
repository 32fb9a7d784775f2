//! The solver's and the rig's settings as ROS 2 parameters: one definition each — its name, the
//! command-line flag and scene key it is the same option as, its type, range and whether a running
//! node takes a new value — shared by the nodes (which declare and serve them), `--ros-args -p` /
//! `--params-file` (rewritten into the flags, so a parameter is checked exactly as its flag) and
//! the docs. Transport-free: `ros::params` turns these into ros2-client's declarations.

use crate::physics::theory::GAMMA_MAX;
use crate::rig::core::MAX_JUMP_RATIO_LIMIT;
use crate::rig::model::{FEM_GRADING_RANGE, MAX_FEM_ELEMENTS, MAX_LENGTH, MIN_LENGTH};
use crate::rig::options::{MAX_SETTLE_S, MAX_TIMEOUT_S};

/// A parameter's type (the ROS 2 parameter types used here).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamType {
    Double,
    Integer,
    Bool,
    String,
}

/// A parameter's value.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    Double(f64),
    Integer(i64),
    Bool(bool),
    String(String),
}

impl std::fmt::Display for ParamValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Double(v) => write!(f, "{v}"),
            Self::Integer(v) => write!(f, "{v}"),
            Self::Bool(v) => write!(f, "{v}"),
            Self::String(v) => write!(f, "{v}"),
        }
    }
}

/// What a running node does with a new value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnSet {
    /// Refused with this reason (the parameter is read-only).
    Refused(&'static str),
    /// Taken; the text says from when.
    Takes(&'static str),
}

/// One parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamDef {
    /// The ROS 2 parameter name.
    pub name: &'static str,
    /// The command-line flag it is (`-p name:=v` becomes `FLAG v`; a `Bool` parameter whose flag
    /// starts with `--no-` becomes that flag for `false`).
    pub flag: &'static str,
    /// The scene key it is, for the docs.
    pub scene_key: &'static str,
    pub kind: ParamType,
    pub description: &'static str,
    /// The range of a number (`None`: any, or not a number), closed unless `above_min`.
    pub range: Option<(f64, f64)>,
    /// The range's lower end is excluded.
    pub above_min: bool,
    pub on_set: OnSet,
}

impl ParamDef {
    pub fn read_only(&self) -> bool {
        matches!(self.on_set, OnSet::Refused(_))
    }

    /// `value` as this parameter's type (an integer for a double is taken, as YAML writes `10`
    /// for 10.0), or why it is not one.
    pub fn typed(&self, value: &ParamValue) -> Result<ParamValue, String> {
        match (self.kind, value) {
            (ParamType::Double, ParamValue::Integer(i)) => Ok(ParamValue::Double(*i as f64)),
            (ParamType::Double, ParamValue::Double(_))
            | (ParamType::Integer, ParamValue::Integer(_))
            | (ParamType::Bool, ParamValue::Bool(_))
            | (ParamType::String, ParamValue::String(_)) => Ok(value.clone()),
            _ => Err(format!("{} is a {:?} parameter, got {value}", self.name, self.kind)),
        }
    }

    /// [`typed`](Self::typed), and within the range.
    pub fn check(&self, value: &ParamValue) -> Result<ParamValue, String> {
        let value = self.typed(value)?;
        let number = match value {
            ParamValue::Double(v) => Some(v),
            ParamValue::Integer(v) => Some(v as f64),
            _ => None,
        };
        if let (Some(v), Some((lo, hi))) = (number, self.range)
            && !(v.is_finite() && (lo..=hi).contains(&v) && !(self.above_min && v == lo))
        {
            return Err(format!(
                "{} must be in {}{}, {}], got {}",
                self.name,
                if self.above_min { "(" } else { "[" },
                crate::numfmt::Short(lo),
                crate::numfmt::Short(hi),
                crate::numfmt::Short(v)
            ));
        }
        Ok(value)
    }
}

const RESTART: &str = "set it when the node starts (-p, --params-file, the flag or the scene key)";

pub const GAMMA: ParamDef = ParamDef {
    name: "gamma",
    flag: "--gamma",
    scene_key: "[cylinder] gamma",
    kind: ParamType::Double,
    description: "Elastocapillary number Gamma = gamma/(mu a)",
    range: Some((0.0, GAMMA_MAX)),
    above_min: true,
    on_set: OnSet::Refused(RESTART),
};
pub const MODEL: ParamDef = ParamDef {
    name: "model",
    flag: "--model",
    scene_key: "[model] kind",
    kind: ParamType::String,
    description: "Fidelity of the solver: theory, wall1d or fem",
    range: None,
    above_min: false,
    on_set: OnSet::Refused(RESTART),
};
pub const LAW: ParamDef = ParamDef {
    name: "law",
    flag: "--law",
    scene_key: "[material] law",
    kind: ParamType::String,
    description: "Hyperelastic law of the cylinder: neo-hookean, mooney-rivlin (--i2-fraction) or gent (--jm)",
    range: None,
    above_min: false,
    on_set: OnSet::Refused(RESTART),
};
pub const I2_FRACTION: ParamDef = ParamDef {
    name: "i2_fraction",
    flag: "--i2-fraction",
    scene_key: "[material] i2_fraction",
    kind: ParamType::Double,
    description: "Mooney-Rivlin: fraction f of the I2 term, W = (1-f)/2 (I1-3) + f/2 (I2-3), f in [0, 1)",
    // [0, 1): the open end is checked by the law itself (the message names it).
    range: Some((0.0, 1.0)),
    above_min: false,
    on_set: OnSet::Refused(RESTART),
};
pub const JM: ParamDef = ParamDef {
    name: "jm",
    flag: "--jm",
    scene_key: "[material] jm",
    kind: ParamType::Double,
    description: "Gent: locking parameter Jm > 0, W = -(Jm/2) ln(1 - (I1-3)/Jm)",
    range: Some((0.0, f64::MAX)),
    above_min: true,
    on_set: OnSet::Refused(RESTART),
};
pub const LENGTH: ParamDef = ParamDef {
    name: "length",
    flag: "--length",
    scene_key: "[cylinder] length",
    kind: ParamType::Double,
    description: "Reference length L/a of the wall1d and fem cylinders",
    range: Some((MIN_LENGTH, MAX_LENGTH)),
    above_min: false,
    on_set: OnSet::Refused(RESTART),
};
pub const RADIAL: ParamDef = ParamDef {
    name: "radial",
    flag: "--radial",
    scene_key: "[model] radial",
    kind: ParamType::Integer,
    description: "FEM elements across the radius",
    range: Some((1.0, MAX_FEM_ELEMENTS as f64)),
    above_min: false,
    on_set: OnSet::Refused(RESTART),
};
pub const AXIAL: ParamDef = ParamDef {
    name: "axial",
    flag: "--axial",
    scene_key: "[model] axial",
    kind: ParamType::Integer,
    description: "FEM elements along L/2",
    range: Some((1.0, MAX_FEM_ELEMENTS as f64)),
    above_min: false,
    on_set: OnSet::Refused(RESTART),
};
pub const GRADING: ParamDef = ParamDef {
    name: "grading",
    flag: "--grading",
    scene_key: "[model] grading",
    kind: ParamType::Double,
    description: "FEM axial grading (ratio of consecutive element lengths from the bead centre out)",
    range: Some(FEM_GRADING_RANGE),
    above_min: false,
    on_set: OnSet::Refused(RESTART),
};
pub const ACCURACY: ParamDef = ParamDef {
    name: "accuracy",
    flag: "--accuracy",
    scene_key: "[model] accuracy",
    kind: ParamType::Double,
    description: "FEM relative error target of tension and amplitude on the adaptive mesh (0: the fixed mesh)",
    range: None,
    above_min: false,
    on_set: OnSet::Refused(RESTART),
};
pub const MAX_JUMP_RATIO: ParamDef = ParamDef {
    name: "max_jump_ratio",
    flag: "--max-jump-ratio",
    scene_key: "[model] max_jump_ratio",
    kind: ParamType::Double,
    description: "Largest stretch change of one command, as a factor either way; bigger jumps are rejected",
    range: Some((1.0, MAX_JUMP_RATIO_LIMIT)),
    above_min: true,
    on_set: OnSet::Takes("from the next command on, for every rig's cylinder"),
};
pub const PUBLISH_PROFILE: ParamDef = ParamDef {
    name: "publish_profile",
    flag: "--no-profile",
    scene_key: "[outputs] profile",
    kind: ParamType::Bool,
    description: "Publish /rig/profile (models that resolve the shape)",
    range: None,
    above_min: false,
    on_set: OnSet::Refused("the profile publisher is created when the node starts; set it then"),
};

pub const PROTOCOL: ParamDef = ParamDef {
    name: "protocol",
    flag: "--protocol",
    scene_key: "[protocol] spec",
    kind: ParamType::String,
    description: "Stretch protocol: `;`-joined segments ramp:FROM:TO:STEP, cycle:FROM:TO:STEP, steps:L1,L2,..., hold:N (empty: the rig serves RunProtocol goals)",
    range: None,
    above_min: false,
    on_set: OnSet::Refused("the rig runs the protocol it started with"),
};
pub const DISCOVERY_TIMEOUT: ParamDef = ParamDef {
    name: "discovery_timeout",
    flag: "--discovery-timeout",
    scene_key: "[ros] discovery_timeout_s",
    kind: ParamType::Double,
    description: "Seconds to wait for the solver to be discovered",
    range: Some((0.0, MAX_TIMEOUT_S)),
    above_min: false,
    on_set: OnSet::Refused("used once, when the rig starts"),
};
pub const ANSWER_TIMEOUT: ParamDef = ParamDef {
    name: "answer_timeout",
    flag: "--answer-timeout",
    scene_key: "[ros] answer_timeout_s",
    kind: ParamType::Double,
    description: "Seconds to wait for each answer",
    range: Some((0.0, MAX_TIMEOUT_S)),
    above_min: false,
    on_set: OnSet::Refused(RESTART),
};
pub const SETTLE: ParamDef = ParamDef {
    name: "settle",
    flag: "--settle",
    scene_key: "[ros] settle_s",
    kind: ParamType::Double,
    description: "Seconds to wait after discovery before the first command",
    range: Some((0.0, MAX_SETTLE_S)),
    above_min: false,
    on_set: OnSet::Refused("used once, when the rig starts"),
};

/// The solver node's parameters.
pub const SOLVER: &[ParamDef] = &[
    GAMMA,
    LAW,
    I2_FRACTION,
    JM,
    MODEL,
    LENGTH,
    RADIAL,
    AXIAL,
    GRADING,
    ACCURACY,
    MAX_JUMP_RATIO,
    PUBLISH_PROFILE,
];
/// The rig node's parameters (the law with Gamma: `min` is its zero-tension stretch).
pub const RIG: &[ParamDef] =
    &[GAMMA, LAW, I2_FRACTION, JM, PROTOCOL, DISCOVERY_TIMEOUT, ANSWER_TIMEOUT, SETTLE];

/// The parameters `-p` and `--params-file` may set on `subcommand`: the node's, or for `run` and
/// `launch` (two nodes, overrides of a scene) those a flag of theirs overrides.
pub fn for_subcommand(subcommand: &str) -> &'static [ParamDef] {
    match subcommand {
        "solver" => SOLVER,
        "rig" => RIG,
        "run" | "launch" => &[
            GAMMA,
            LAW,
            I2_FRACTION,
            JM,
            MODEL,
            MAX_JUMP_RATIO,
            PROTOCOL,
            DISCOVERY_TIMEOUT,
            ANSWER_TIMEOUT,
            SETTLE,
        ],
        _ => &[],
    }
}

/// The parameter `name` of a node with `defs`.
pub fn find(defs: &[ParamDef], name: &str) -> Option<ParamDef> {
    defs.iter().find(|d| d.name == name).copied()
}

/// A node's declared parameters and their values at start.
pub type Declared = Vec<(ParamDef, ParamValue)>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_are_checked_by_type_and_range() {
        assert_eq!(GAMMA.check(&ParamValue::Integer(8)), Ok(ParamValue::Double(8.0)));
        assert!(GAMMA.check(&ParamValue::Double(-1.0)).unwrap_err().ends_with("got -1"));
        assert!(GAMMA.check(&ParamValue::Double(0.0)).unwrap_err().starts_with("gamma must be in (0, "));
        assert!(GAMMA.check(&ParamValue::String("x".into())).unwrap_err().contains("Double"));
        assert!(RADIAL.check(&ParamValue::Integer(0)).is_err());
        assert!(MAX_JUMP_RATIO.check(&ParamValue::Double(1.0)).is_err());
        assert_eq!(MAX_JUMP_RATIO.check(&ParamValue::Double(5.0)), Ok(ParamValue::Double(5.0)));
        assert!(GAMMA.read_only() && !MAX_JUMP_RATIO.read_only());
        let names: Vec<_> = SOLVER.iter().chain(RIG).map(|d| d.flag).collect();
        assert!(names.iter().all(|f| f.starts_with("--")));
    }
}
