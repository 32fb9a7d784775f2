//! Scenes: a TOML file that says what an experiment is (cylinder, model, stretch protocol) and
//! what it needs (recording, profile publishing, Rerun, CSV, report, ROS options), so the
//! launcher starts exactly that and nothing else.
//!
//! ```toml
//! [scene]
//! name = "gamma10_theory_cycle"          # default: the file's stem
//! description = "Fig. 3c loop at Gamma = 10"
//!
//! [cylinder]
//! gamma = 10.0                           # or gamma_si (N/m), mu (Pa), radius (m)
//! length = 40.0                          # L/a, for wall1d and fem
//!
//! [material]                             # default: law = "neo-hookean"
//! law = "gent"                           # neo-hookean | mooney-rivlin | gent
//! jm = 20.0                              # gent: locking parameter Jm > 0
//! # i2_fraction = 0.3                    # mooney-rivlin: I2 fraction f in [0, 1)
//!
//! [model]
//! kind = "fem"                           # theory | wall1d | fem
//! radial = 2                             # fem: elements across the radius
//! axial = 40                             # fem: elements along L/2
//! grading = 1.0                          # fem: ratio of consecutive axial element lengths
//! accuracy = 1e-4                        # fem: relative error target of T and A; the solver
//!                                        # chooses and adapts the mesh (instead of radial/axial/grading;
//!                                        # 1e-4 when none of the four is given)
//! max_jump_ratio = 10.0                  # larger one-command stretch changes are rejected
//!
//! [protocol]
//! segments = [{ kind = "cycle", from = "min", to = 5.0, step = 0.05 }]
//! # or: spec = "cycle:min:5:0.05"        (the `stretch-rig rig --protocol` syntax)
//!
//! [outputs]
//! record = true                          # a bag under <bag_dir>/<name>-<UTC>/
//! topics = ["stretch_command", "state", "tension", "amplitude"]
//! bag_dir = "bags"
//! rerun = "off"                          # off | connect | connect=URL | save=FILE
//! profile = false                        # publish /rig/profile
//! csv = "out/run.csv"                    # the answers as CSV ("-": stdout; default: none)
//! report = "out/report"                  # figures + error table (stretch-rig report)
//! figures = ["fig3"]                     # paper figures the report adds: fig1, fig2, fig3, fig4
//!
//! [ros]
//! domain_id = 0
//! namespace = "/rig"
//! localhost_only = true
//! ```
//!
//! [`Scene::load`] parses (`deny_unknown_fields`: an unknown key is an error naming it and its
//! line) and validates everything before anything starts, so a bad scene exits with 2 and
//! writes nothing. Relative paths are relative to the working directory.

mod check;
mod describe;
mod file;
mod overrides;
mod rerun;
mod sections;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::physics::material::Material;
use crate::physics::theory::Theory;
use crate::report::PaperFigure;
use crate::rig::material::material_json;
use crate::rig::model::ModelSpec;
use crate::rig::protocol::{Command, Protocol};
use crate::ros::{TOPIC_AMPLITUDE, TOPIC_PROFILE, TOPIC_STATE, TOPIC_STRETCH_COMMAND, TOPIC_TENSION};

use check::{Checker, line_of};
use file::SceneFile;
pub use overrides::Overrides;
pub use rerun::RerunOutput;

/// The scene `stretch-rig run` runs without arguments: the Gamma = 10 hysteresis cycle with the
/// FEM, recorded, with its report (a copy of `launch_scripts/gamma10_fem_cycle.toml`).
pub const DEFAULT_SCENE_TOML: &str = include_str!("../../launch_scripts/gamma10_fem_cycle.toml");
/// The name the embedded default scene has when it has none of its own.
pub const DEFAULT_SCENE_NAME: &str = "gamma10_fem_cycle";

/// Folder the bag folders go into when none is given (`[outputs] bag_dir`, `record --bag-dir`).
pub const DEFAULT_BAG_DIR: &str = "bags";

/// Attachment names in the bag.
pub const SCENE_ATTACHMENT: &str = "scene.toml";
pub const SCENE_METADATA: &str = "stretch_rig/scene";

/// Every topic the rig graph can carry, relative to its namespace.
pub const ALL_TOPICS: [&str; 5] =
    [TOPIC_STRETCH_COMMAND, TOPIC_STATE, TOPIC_PROFILE, TOPIC_TENSION, TOPIC_AMPLITUDE];

/// Why a scene cannot run. Every variant is the user's to fix (exit status 2).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SceneError {
    #[error("cannot read scene {path}: {detail}")]
    Read { path: PathBuf, detail: String },
    /// A TOML or schema error (syntax, unknown key, wrong type) at a line.
    #[error("scene {origin}: {}{message}", line_prefix(*line))]
    Syntax { origin: String, line: Option<usize>, message: String },
    /// A value out of range, or options that do not go together.
    #[error("scene {origin}: {}{message}", line_prefix(*line))]
    Invalid { origin: String, line: Option<usize>, message: String },
    #[error("scene {origin} needs cargo feature `{feature}`: rebuild with --features {feature} ({why})")]
    FeatureMissing { origin: String, feature: &'static str, why: String },
}

fn line_prefix(line: Option<usize>) -> String {
    line.map(|n| format!("line {n}: ")).unwrap_or_else(|| "(command line) ".into())
}

/// What the scene writes.
#[derive(Debug, Clone, PartialEq)]
pub struct Outputs {
    /// Record a bag under `<bag_dir>/<name>-<UTC>/`.
    pub record: bool,
    /// Recorded topics, relative to the namespace (empty when not recording).
    pub topics: Vec<String>,
    pub bag_dir: PathBuf,
    pub rerun: RerunOutput,
    /// Whether the solver publishes `/rig/profile` (only models that resolve the shape do).
    pub profile: bool,
    /// The answers as CSV (the rows `run` prints).
    pub csv: Option<PathBuf>,
    /// Folder of the report written after the run.
    pub report: Option<PathBuf>,
    pub figures: Vec<PaperFigure>,
}

/// ROS options of the scene.
#[derive(Debug, Clone, PartialEq)]
pub struct RosSettings {
    /// None: `ROS_DOMAIN_ID` (default 0) decides.
    pub domain_id: Option<u16>,
    pub namespace: String,
    pub localhost_only: bool,
    pub rig_name: String,
    pub solver_name: String,
    pub settle_s: f64,
    pub discovery_timeout_s: f64,
    pub answer_timeout_s: f64,
}

/// A validated scene: everything a run needs, nothing built yet.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub name: String,
    /// The file, or `<embedded default scene>`.
    pub origin: String,
    /// The TOML text as given (stored in the bag).
    pub text: String,
    pub description: Option<String>,
    pub gamma: f64,
    /// `(gamma [N/m], mu [Pa], radius [m])` when the cylinder was given in SI units.
    pub gamma_si: Option<(f64, f64, f64)>,
    /// The law of the cylinder (`[material]`; neo-Hookean without one).
    pub material: Material,
    pub model: ModelSpec,
    pub max_jump_ratio: f64,
    /// The protocol, and its commands (each imposing a stretch or a tension).
    pub protocol: Protocol,
    pub commands: Vec<Command>,
    pub outputs: Outputs,
    pub ros: RosSettings,
    /// What the validation decided on the scene's behalf (shown by `--dry-run`).
    pub notes: Vec<String>,
    /// Command-line overrides applied, as `key=value`.
    pub overrides: Vec<String>,
}

impl Scene {
    /// Reads and validates a scene file.
    pub fn load(path: &Path, overrides: &Overrides) -> Result<Self, SceneError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| SceneError::Read { path: path.to_owned(), detail: e.to_string() })?;
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        Self::parse(&text, &path.display().to_string(), &stem, overrides)
    }

    /// The embedded default scene (`launch_scripts/gamma10_fem_cycle.toml`).
    pub fn default_scene(overrides: &Overrides) -> Result<Self, SceneError> {
        Self::parse(DEFAULT_SCENE_TOML, "<embedded default scene>", DEFAULT_SCENE_NAME, overrides)
    }

    /// Parses and validates scene text; `origin` names it in messages, `default_name` is used
    /// when `[scene] name` is missing.
    pub fn parse(
        text: &str,
        origin: &str,
        default_name: &str,
        overrides: &Overrides,
    ) -> Result<Self, SceneError> {
        let mut file: SceneFile = toml::from_str(text).map_err(|e| SceneError::Syntax {
            origin: origin.to_owned(),
            line: Some(e.span().map_or(1, |s| line_of(text, &s).unwrap_or(1))),
            message: e.message().trim().to_owned(),
        })?;
        let mut applied = Vec::new();
        overrides.apply(&mut file, &mut applied);
        let check = Checker { origin, text };
        let mut notes = Vec::new();
        let name = sections::scene_name(&check, &file.scene, default_name)?;
        let cylinder = sections::cylinder(&check, &file.cylinder, &mut notes)?;
        let material = sections::material(&check, &file.material)?;
        let (model, max_jump_ratio) = sections::model(&check, &file.model, &cylinder, material, &mut notes)?;
        // Both were checked: the law has a critical point, and Gamma is in range.
        let theory = Theory::with_material(cylinder.gamma, material)
            .or_else(|e| check.invalid(None, e.to_string()))?;
        let (protocol, commands) = sections::protocol(&check, &file.protocol, &theory)?;
        let ros = sections::ros(&check, &file.ros)?;
        let outputs = sections::outputs(&check, &file.outputs, &ros, &model, &mut notes)?;
        Ok(Self {
            name,
            origin: origin.to_owned(),
            text: text.to_owned(),
            description: file.scene.description.clone(),
            gamma: cylinder.gamma,
            gamma_si: cylinder.gamma_si,
            material,
            model,
            max_jump_ratio,
            protocol,
            commands,
            outputs,
            ros,
            notes,
            overrides: applied,
        })
    }

    /// The resolved configuration as JSON (stored in the bag beside the scene text: with it and
    /// this program's version, a bag reproduces its run).
    pub fn config_json(&self) -> String {
        let model = self.model.options_json();
        serde_json::json!({
            "stretch_rig_version": env!("CARGO_PKG_VERSION"),
            "command": "run",
            "scene": self.name,
            "scene_origin": self.origin,
            "overrides": self.overrides,
            "namespace": self.ros.namespace,
            "solver": {
                "gamma": self.gamma,
                "gamma_si": self.gamma_si.map(|(g, mu, a)| serde_json::json!({"gamma_n_per_m": g, "mu_pa": mu, "radius_m": a})),
                "material": material_json(&self.material),
                "model": self.model.kind().name(),
                "model_options": model,
                "max_jump_ratio": self.max_jump_ratio,
                "name": self.ros.solver_name,
                "profile": self.outputs.profile,
            },
            "rig": {
                "protocol": self.protocol,
                "commands": self.commands.len(),
                "name": self.ros.rig_name,
                "settle_s": self.ros.settle_s,
                "answer_timeout_s": self.ros.answer_timeout_s,
                "discovery_timeout_s": self.ros.discovery_timeout_s,
            },
            "outputs": {
                "record": self.outputs.record,
                "topics": self.outputs.topics,
                "rerun": self.outputs.rerun.describe(),
            },
        })
        .to_string()
    }

    /// Metadata entries of the scene record in the bag.
    pub fn metadata(&self) -> BTreeMap<String, String> {
        BTreeMap::from([
            ("name".to_owned(), self.name.clone()),
            ("origin".to_owned(), self.origin.clone()),
            ("toml".to_owned(), self.text.clone()),
            ("overrides".to_owned(), self.overrides.join(" ")),
        ])
    }
}
