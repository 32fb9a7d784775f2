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
//! [model]
//! kind = "fem"                           # theory | wall1d | fem
//! radial = 2                             # fem: elements across the radius
//! axial = 40                             # fem: elements along L/2
//! grading = 1.0                          # fem: ratio of consecutive axial element lengths
//! accuracy = 1e-4                        # fem: relative error target of T and A; the solver
//!                                        # chooses and adapts the mesh (instead of radial/axial/grading)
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
//! csv = "out/run.csv"                    # the answers as CSV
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

use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use crate::numfmt::Short;
use crate::physics::theory::{Theory, check_gamma};
use crate::report::PaperFigure;
use crate::ros::context::MAX_DOMAIN_ID;
use crate::rig::core::{DEFAULT_MAX_JUMP_RATIO, MAX_JUMP_RATIO_LIMIT};
use crate::rig::model::{
    DEFAULT_FEM_AXIAL, DEFAULT_FEM_GRADING, DEFAULT_FEM_RADIAL, DEFAULT_LENGTH, ModelKind, ModelSpec,
    ModelSpecError, check_length,
};
use crate::rig::options::{DEFAULT_ANSWER_TIMEOUT_S, DEFAULT_DISCOVERY_TIMEOUT_S, DEFAULT_SETTLE_S};
use crate::rig::options::{MAX_SETTLE_S, MAX_TIMEOUT_S, wait_seconds};
use crate::rig::protocol::{DEFAULT_PROTOCOL, parse_protocol};
use crate::ros::{
    DEFAULT_NAMESPACE, DEFAULT_RIG_NODE, DEFAULT_SOLVER_NODE, NodeIdentity, TOPIC_AMPLITUDE, TOPIC_PROFILE,
    TOPIC_STATE, TOPIC_STRETCH_COMMAND, TOPIC_TENSION,
};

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

/// The span of a value set from the command line (no line in the file).
const OVERRIDE_SPAN: Range<usize> = usize::MAX..usize::MAX;

fn over<T>(value: T) -> Spanned<T> {
    Spanned::new(OVERRIDE_SPAN, value)
}

// ---------------------------------------------------------------------------------------------
// The file as written (every key optional; spans kept for the messages).

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    #[serde(default)]
    scene: SceneSection,
    #[serde(default)]
    cylinder: CylinderSection,
    #[serde(default)]
    model: ModelSection,
    #[serde(default)]
    protocol: ProtocolSection,
    #[serde(default)]
    outputs: OutputsSection,
    #[serde(default)]
    ros: RosSection,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneSection {
    name: Option<Spanned<String>>,
    description: Option<String>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct CylinderSection {
    gamma: Option<Spanned<f64>>,
    gamma_si: Option<Spanned<f64>>,
    mu: Option<Spanned<f64>>,
    radius: Option<Spanned<f64>>,
    length: Option<Spanned<f64>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct ModelSection {
    kind: Option<Spanned<Choice<ModelKind>>>,
    radial: Option<Spanned<usize>>,
    axial: Option<Spanned<usize>>,
    grading: Option<Spanned<f64>>,
    accuracy: Option<Spanned<f64>>,
    max_jump_ratio: Option<Spanned<f64>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct ProtocolSection {
    spec: Option<Spanned<String>>,
    segments: Option<Vec<Spanned<Segment>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Segment {
    kind: String,
    from: Option<StretchValue>,
    to: Option<StretchValue>,
    step: Option<f64>,
    stretches: Option<Vec<f64>>,
    count: Option<usize>,
}

/// A stretch: a number, or `"min"` (the zero-tension stretch of Gamma).
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum StretchValue {
    Number(f64),
    Word(String),
}

impl StretchValue {
    fn spec(&self) -> String {
        match self {
            Self::Number(x) => x.to_string(),
            Self::Word(w) => w.clone(),
        }
    }
}

/// A key whose value names one of `T`'s variants (their clap names: the same list as the flag's),
/// or a word that is not one, kept to be named in the message.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum Choice<T> {
    Known(T),
    Unknown(String),
}

/// The names of `T`'s variants, for a message.
fn names<T: clap::ValueEnum>() -> Vec<String> {
    T::value_variants().iter().filter_map(|v| v.to_possible_value()).map(|p| p.get_name().to_owned()).collect()
}

/// `"a", "b", "c"`: the names of `T`'s variants, quoted.
fn quoted_names<T: clap::ValueEnum>() -> String {
    names::<T>().iter().map(|n| format!("\"{n}\"")).collect::<Vec<_>>().join(", ")
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct OutputsSection {
    record: Option<Spanned<bool>>,
    topics: Option<Spanned<Vec<String>>>,
    bag_dir: Option<Spanned<String>>,
    rerun: Option<Spanned<String>>,
    profile: Option<Spanned<bool>>,
    csv: Option<String>,
    report: Option<String>,
    figures: Option<Spanned<Vec<Choice<PaperFigure>>>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RosSection {
    domain_id: Option<Spanned<i64>>,
    namespace: Option<Spanned<String>>,
    localhost_only: Option<bool>,
    rig_name: Option<Spanned<String>>,
    solver_name: Option<Spanned<String>>,
    settle_s: Option<Spanned<f64>>,
    discovery_timeout_s: Option<Spanned<f64>>,
    answer_timeout_s: Option<Spanned<f64>>,
}

// ---------------------------------------------------------------------------------------------
// The validated scene.

/// Where the Rerun bridge sends its data.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RerunOutput {
    Off,
    /// Connect to a viewer (None: the SDK's default address).
    Connect(Option<String>),
    /// Write an `.rrd` file.
    Save(PathBuf),
}

impl RerunOutput {
    /// `off`, `connect`, `connect=URL` or `save=FILE` (the `--rerun` option's syntax).
    pub fn parse(text: &str) -> Result<Self, String> {
        let text = text.trim();
        match text.split_once('=') {
            None if text == "off" => Ok(Self::Off),
            None if text == "connect" => Ok(Self::Connect(None)),
            Some(("connect", url)) if !url.trim().is_empty() => {
                // The address is checked as `--rerun connect=URL` checks it.
                text.parse::<crate::viz::RerunSink>().map_err(|e| format!("rerun = \"{text}\": {e}"))?;
                Ok(Self::Connect(Some(url.trim().into())))
            }
            Some(("save", file)) if !file.trim().is_empty() => Ok(Self::Save(PathBuf::from(file.trim()))),
            _ => Err(format!(
                "rerun = \"{text}\" is not one of \"off\", \"connect\", \"connect=URL\", \"save=FILE\""
            )),
        }
    }

    pub fn is_on(&self) -> bool {
        !matches!(self, Self::Off)
    }

    /// The bridge's sink (`None` when off).
    pub fn sink(&self) -> Option<crate::viz::RerunSink> {
        use crate::viz::{DEFAULT_CONNECT_URL, RerunSink};
        match self {
            Self::Off => None,
            Self::Connect(None) => Some(RerunSink::Connect(DEFAULT_CONNECT_URL.to_owned())),
            Self::Connect(Some(url)) => Some(RerunSink::Connect(url.clone())),
            Self::Save(path) => Some(RerunSink::Save(path.clone())),
        }
    }

    pub fn describe(&self) -> String {
        match self {
            Self::Off => "off".into(),
            Self::Connect(None) => "connect (default viewer address)".into(),
            Self::Connect(Some(url)) => format!("connect={url}"),
            Self::Save(path) => format!("save={}", path.display()),
        }
    }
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
    pub model: ModelSpec,
    pub max_jump_ratio: f64,
    /// The protocol in `--protocol` syntax, and its stretches.
    pub protocol: String,
    pub stretches: Vec<f64>,
    pub outputs: Outputs,
    pub ros: RosSettings,
    /// What the validation decided on the scene's behalf (shown by `--dry-run`).
    pub notes: Vec<String>,
    /// Command-line overrides applied, as `key=value`.
    pub overrides: Vec<String>,
}

/// Command-line values that replace the scene's (the old `run`/`launch` flags).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    pub gamma: Option<f64>,
    pub model: Option<ModelKind>,
    pub max_jump_ratio: Option<f64>,
    /// Joined with `;` when given several times.
    pub protocol: Vec<String>,
    pub namespace: Option<String>,
    pub localhost_only: bool,
    pub rig_name: Option<String>,
    pub solver_name: Option<String>,
    pub settle_s: Option<f64>,
    pub discovery_timeout_s: Option<f64>,
    pub answer_timeout_s: Option<f64>,
    pub no_record: bool,
    pub bag_dir: Option<PathBuf>,
    /// The scene (and bag) name.
    pub name: Option<String>,
    /// Write no report.
    pub no_report: bool,
}

impl Overrides {
    fn apply(&self, file: &mut SceneFile, applied: &mut Vec<String>) {
        if let Some(g) = self.gamma {
            file.cylinder = CylinderSection {
                gamma: Some(over(g)),
                length: file.cylinder.length.take(),
                ..Default::default()
            };
            applied.push(format!("gamma={g}"));
        }
        if let Some(kind) = self.model {
            let same = match file.model.kind.as_ref().map(|k| k.get_ref()) {
                None => kind == ModelKind::default(),
                Some(Choice::Known(previous)) => *previous == kind,
                Some(Choice::Unknown(_)) => false,
            };
            if !same {
                // The mesh options belong to the scene's model, not the one asked for.
                file.model.radial = None;
                file.model.axial = None;
                file.model.grading = None;
                file.model.accuracy = None;
            }
            file.model.kind = Some(over(Choice::Known(kind)));
            applied.push(format!("model={kind}"));
        }
        if let Some(r) = self.max_jump_ratio {
            file.model.max_jump_ratio = Some(over(r));
            applied.push(format!("max_jump_ratio={r}"));
        }
        if !self.protocol.is_empty() {
            let spec = self.protocol.join(";");
            file.protocol = ProtocolSection { spec: Some(over(spec.clone())), segments: None };
            applied.push(format!("protocol={spec}"));
        }
        let ros = &mut file.ros;
        for (target, value, key) in [
            (&mut ros.namespace, &self.namespace, "namespace"),
            (&mut ros.rig_name, &self.rig_name, "rig_name"),
            (&mut ros.solver_name, &self.solver_name, "solver_name"),
        ] {
            if let Some(v) = value {
                *target = Some(over(v.clone()));
                applied.push(format!("{key}={v}"));
            }
        }
        for (target, value, key) in [
            (&mut ros.settle_s, self.settle_s, "settle_s"),
            (&mut ros.discovery_timeout_s, self.discovery_timeout_s, "discovery_timeout_s"),
            (&mut ros.answer_timeout_s, self.answer_timeout_s, "answer_timeout_s"),
        ] {
            if let Some(v) = value {
                *target = Some(over(v));
                applied.push(format!("{key}={v}"));
            }
        }
        if self.localhost_only {
            ros.localhost_only = Some(true);
            applied.push("localhost_only=true".into());
        }
        if self.no_record {
            let outputs = &mut file.outputs;
            outputs.record = Some(over(false));
            outputs.topics = None;
            outputs.bag_dir = None;
            applied.push("record=false".into());
        } else if let Some(dir) = &self.bag_dir {
            file.outputs.bag_dir = Some(over(dir.display().to_string()));
            applied.push(format!("bag_dir={}", dir.display()));
        }
        if self.no_report {
            file.outputs.report = None;
            file.outputs.figures = None;
            applied.push("report=none".into());
        }
        if let Some(name) = &self.name {
            file.scene.name = Some(over(name.clone()));
            applied.push(format!("name={name}"));
        }
    }
}

/// The 1-based line of a byte offset (None for a command-line value).
fn line_of(text: &str, span: &Range<usize>) -> Option<usize> {
    if *span == OVERRIDE_SPAN {
        return None;
    }
    let end = span.start.min(text.len());
    Some(text[..end].bytes().filter(|&b| b == b'\n').count() + 1)
}

struct Checker<'a> {
    origin: &'a str,
    text: &'a str,
}

impl Checker<'_> {
    fn invalid<T>(&self, span: Option<&Range<usize>>, message: impl Into<String>) -> Result<T, SceneError> {
        Err(SceneError::Invalid {
            origin: self.origin.to_owned(),
            // A whole-scene problem with no key of its own points at the top of the file.
            line: span.map_or(Some(1), |s| line_of(self.text, s)),
            message: message.into(),
        })
    }

    fn positive(&self, key: &str, value: &Spanned<f64>, unit: &str) -> Result<f64, SceneError> {
        let v = *value.get_ref();
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            self.invalid(Some(&value.span()), format!("{key} must be finite and > 0{unit}, got {}", Short(v)))
        }
    }

    /// A wait of the rig, in seconds from 0 to `max` (the rig's own limits, so a scene that
    /// loads is one the rig takes).
    fn seconds(
        &self,
        key: &'static str,
        value: Option<&Spanned<f64>>,
        default: f64,
        max: f64,
    ) -> Result<f64, SceneError> {
        match value {
            None => Ok(default),
            Some(v) => match wait_seconds(key, *v.get_ref(), max) {
                Ok(_) => Ok(*v.get_ref()),
                Err(e) => self.invalid(Some(&v.span()), e.to_string()),
            },
        }
    }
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

        // [scene]
        let name = match &file.scene.name {
            Some(n) => (n.get_ref().clone(), Some(n.span())),
            None => (default_name.to_owned(), None),
        };
        let name_ok = !name.0.is_empty()
            && name.0.chars().all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
            && !name.0.starts_with('.');
        if !name_ok {
            return check.invalid(
                name.1.as_ref(),
                format!(
                    "[scene] name '{}' must be letters, digits, '_', '-' or '.' (it names the bag folder)",
                    name.0
                ),
            );
        }
        let name = name.0;

        // [cylinder]
        let c = &file.cylinder;
        let (gamma, gamma_si) = match (&c.gamma, &c.gamma_si, &c.mu, &c.radius) {
            (Some(g), None, None, None) => {
                let value = *g.get_ref();
                let gamma = check_gamma(value)
                    .or_else(|e| check.invalid(Some(&g.span()), format!("[cylinder] gamma: {e}")))?;
                (gamma, None)
            }
            (Some(g), _, _, _) => {
                return check.invalid(
                    Some(&g.span()),
                    "[cylinder] give either gamma (= gamma/(mu a)) or gamma_si with mu and radius, not both",
                );
            }
            (None, Some(g), Some(mu), Some(r)) => {
                let g_si = check.positive("[cylinder] gamma_si", g, " N/m")?;
                let mu_si = check.positive("[cylinder] mu", mu, " Pa")?;
                let r_si = check.positive("[cylinder] radius", r, " m")?;
                let gamma = g_si / (mu_si * r_si);
                let gamma = check_gamma(gamma).or_else(|e| {
                    check.invalid(
                        Some(&g.span()),
                        format!("[cylinder] gamma_si/(mu radius) = {}: {e}", Short(gamma)),
                    )
                })?;
                notes.push(format!("Gamma = gamma/(mu a) = {g_si} N/m / ({mu_si} Pa x {r_si} m) = {gamma}"));
                (gamma, Some((g_si, mu_si, r_si)))
            }
            (None, None, None, None) => {
                return check
                    .invalid(None, "[cylinder] needs gamma (or gamma_si, mu and radius in SI units)");
            }
            (None, g, mu, r) => {
                let missing: Vec<&str> =
                    [("gamma_si", g.is_none()), ("mu", mu.is_none()), ("radius", r.is_none())]
                        .into_iter()
                        .filter_map(|(k, m)| m.then_some(k))
                        .collect();
                let span = g.as_ref().or(mu.as_ref()).or(r.as_ref()).map(|s| s.span());
                return check.invalid(
                    span.as_ref(),
                    format!(
                        "[cylinder] SI units need gamma_si, mu and radius together; missing {}",
                        missing.join(", ")
                    ),
                );
            }
        };
        let length = match &c.length {
            Some(l) => {
                let v = *l.get_ref();
                if let Err(e) = check_length(v) {
                    return check.invalid(Some(&l.span()), format!("[cylinder] {e}"));
                }
                Some((v, l.span()))
            }
            None => None,
        };
        Theory::new(gamma).or_else(|e| check.invalid(None, e.to_string()))?;

        // [model]
        let m = &file.model;
        let kind_span = m.kind.as_ref().map(|k| k.span());
        let kind = match m.kind.as_ref().map(|k| k.get_ref()) {
            None => ModelKind::default(),
            Some(Choice::Known(kind)) => *kind,
            Some(Choice::Unknown(other)) => {
                return check.invalid(
                    kind_span.as_ref(),
                    format!("[model] kind = \"{other}\" is not one of {}", quoted_names::<ModelKind>()),
                );
            }
        };
        let mesh_keys: Vec<(&str, Range<usize>)> = [
            ("radial", m.radial.as_ref().map(|s| s.span())),
            ("axial", m.axial.as_ref().map(|s| s.span())),
            ("grading", m.grading.as_ref().map(|s| s.span())),
            ("accuracy", m.accuracy.as_ref().map(|s| s.span())),
        ]
        .into_iter()
        .filter_map(|(k, s)| s.map(|s| (k, s)))
        .collect();
        if kind != ModelKind::Fem
            && let Some((key, span)) = mesh_keys.first()
        {
            return check
                .invalid(Some(span), format!("[model] {key} is a FEM option; kind = \"{kind}\" takes none"));
        }
        let length_value = length.as_ref().map_or(DEFAULT_LENGTH, |l| l.0);
        let model = match kind {
            ModelKind::Theory => {
                if let Some((l, _)) = length {
                    notes.push(format!(
                        "the theory is the infinite cylinder: length = {l} is not used by the model"
                    ));
                }
                ModelSpec::Theory
            }
            ModelKind::Wall1d => ModelSpec::Wall1d { length: length_value },
            ModelKind::Fem => {
                let value = |v: &Option<Spanned<usize>>, default| v.as_ref().map_or(default, |v| *v.get_ref());
                let mesh = (
                    value(&m.radial, DEFAULT_FEM_RADIAL),
                    value(&m.axial, DEFAULT_FEM_AXIAL),
                    m.grading.as_ref().map_or(DEFAULT_FEM_GRADING, |g| *g.get_ref()),
                );
                ModelSpec::fem(gamma, length_value, mesh, m.accuracy.as_ref().map(|a| *a.get_ref()))
            }
        };
        if let Err(e) = model.validate(gamma) {
            let span = match &e {
                ModelSpecError::Length(_) => length.as_ref().map(|l| l.1.clone()),
                ModelSpecError::NoPhaseSeparation { .. } => kind_span.clone(),
                ModelSpecError::TooCoarse { .. } => {
                    m.axial.as_ref().map(|s| s.span()).or(length.as_ref().map(|l| l.1.clone()))
                }
                other => mesh_keys.iter().find(|(k, _)| *k == other.key()).map(|(_, s)| s.clone()),
            };
            let section = if matches!(e, ModelSpecError::Length(_)) { "cylinder" } else { "model" };
            return check.invalid(span.as_ref(), format!("[{section}] {e}"));
        }
        if let (Some(accuracy), Some((key, _))) =
            (&m.accuracy, mesh_keys.iter().find(|(k, _)| *k != "accuracy"))
        {
            return check.invalid(
                Some(&accuracy.span()),
                format!(
                    "[model] accuracy chooses the mesh: give either accuracy or {key} (the fixed mesh), not both"
                ),
            );
        }
        let max_jump_ratio = match &m.max_jump_ratio {
            None => DEFAULT_MAX_JUMP_RATIO,
            Some(r) if *r.get_ref() > 1.0 && *r.get_ref() <= MAX_JUMP_RATIO_LIMIT => *r.get_ref(),
            Some(r) => {
                return check.invalid(
                    Some(&r.span()),
                    format!(
                        "[model] max_jump_ratio must be > 1 and at most {} (the ratio of the largest to \
                         the smallest stretch), got {}",
                        Short(MAX_JUMP_RATIO_LIMIT),
                        Short(*r.get_ref())
                    ),
                );
            }
        };

        // [protocol]
        let p = &file.protocol;
        let (protocol, protocol_span) = match (&p.spec, &p.segments) {
            (Some(_), Some(segments)) if !segments.is_empty() => {
                return check
                    .invalid(Some(&segments[0].span()), "[protocol] give either spec or segments, not both");
            }
            (Some(spec), _) => (spec.get_ref().clone(), Some(spec.span())),
            (None, Some(segments)) if !segments.is_empty() => {
                let mut parts = Vec::new();
                for segment in segments {
                    parts.push(segment_spec(&check, segment)?);
                }
                (parts.join(";"), Some(segments[0].span()))
            }
            (None, Some(empty)) => {
                let _ = empty;
                return check.invalid(None, "[protocol] segments is empty");
            }
            (None, None) => (DEFAULT_PROTOCOL.to_owned(), None),
        };
        let stretches = parse_protocol(&protocol, gamma)
            .or_else(|e| check.invalid(protocol_span.as_ref(), format!("[protocol] {e}")))?;

        // [ros]
        let r = &file.ros;
        let domain_id = match &r.domain_id {
            None => None,
            Some(d) => match u16::try_from(*d.get_ref()) {
                Ok(id) if id <= MAX_DOMAIN_ID => Some(id),
                _ => {
                    return check.invalid(
                        Some(&d.span()),
                        format!(
                            "[ros] domain_id must be an integer from 0 to {MAX_DOMAIN_ID}, got {}",
                            d.get_ref()
                        ),
                    );
                }
            },
        };
        let text_or = |v: &Option<Spanned<String>>, default: &str| {
            (v.as_ref().map_or(default.to_owned(), |s| s.get_ref().clone()), v.as_ref().map(|s| s.span()))
        };
        let namespace = text_or(&r.namespace, DEFAULT_NAMESPACE);
        let rig_name = text_or(&r.rig_name, DEFAULT_RIG_NODE);
        let solver_name = text_or(&r.solver_name, DEFAULT_SOLVER_NODE);
        for (node, span) in [(&rig_name.0, &rig_name.1), (&solver_name.0, &solver_name.1)] {
            if let Err(e) = NodeIdentity::new(&namespace.0, node).node_name() {
                return check.invalid(span.as_ref().or(namespace.1.as_ref()), format!("[ros] {e}"));
            }
        }
        let ros = RosSettings {
            domain_id,
            namespace: namespace.0,
            localhost_only: r.localhost_only.unwrap_or(false),
            rig_name: rig_name.0,
            solver_name: solver_name.0,
            settle_s: check.seconds("[ros] settle_s", r.settle_s.as_ref(), DEFAULT_SETTLE_S, MAX_SETTLE_S)?,
            discovery_timeout_s: check.seconds(
                "[ros] discovery_timeout_s",
                r.discovery_timeout_s.as_ref(),
                DEFAULT_DISCOVERY_TIMEOUT_S,
                MAX_TIMEOUT_S,
            )?,
            answer_timeout_s: check.seconds(
                "[ros] answer_timeout_s",
                r.answer_timeout_s.as_ref(),
                DEFAULT_ANSWER_TIMEOUT_S,
                MAX_TIMEOUT_S,
            )?,
        };

        // [outputs]
        let o = &file.outputs;
        let rerun = match &o.rerun {
            None => RerunOutput::Off,
            Some(text) => RerunOutput::parse(text.get_ref())
                .or_else(|e| check.invalid(Some(&text.span()), format!("[outputs] {e}")))?,
        };
        let profile = match &o.profile {
            Some(p) if !*p.get_ref() && rerun.is_on() => {
                return check.invalid(
                    Some(&p.span()),
                    "[outputs] profile = false with rerun on: the Rerun bridge draws the shapes from /rig/profile",
                );
            }
            Some(p) => *p.get_ref(),
            // The Rerun bridge is a consumer of the profile.
            None => rerun.is_on(),
        };
        // Checked after the options' consistency: a contradictory scene is wrong in any build.
        if rerun.is_on() && !cfg!(feature = "rerun") {
            return Err(SceneError::FeatureMissing {
                origin: origin.to_owned(),
                feature: "rerun",
                why: format!("[outputs] rerun = \"{}\"", o.rerun.as_ref().map_or("", |r| r.get_ref())),
            });
        }
        let profile = if profile && !model.resolves_shape() {
            notes.push("profile = true, but the theory model resolves no shape: no profile publisher".into());
            false
        } else {
            profile
        };
        let record = o.record.as_ref().is_none_or(|r| *r.get_ref());
        if !record {
            if let Some(topics) = &o.topics {
                return check.invalid(
                    Some(&topics.span()),
                    "[outputs] topics is set but record = false: nothing would record them",
                );
            }
            if let Some(dir) = &o.bag_dir {
                return check.invalid(Some(&dir.span()), "[outputs] bag_dir is set but record = false");
            }
        }
        let topics: Vec<String> = if !record {
            Vec::new()
        } else if let Some(list) = &o.topics {
            let mut topics = Vec::new();
            for topic in list.get_ref() {
                let relative = topic
                    .strip_prefix(&format!("{}/", ros.namespace.trim_end_matches('/')))
                    .unwrap_or(topic.as_str());
                if !ALL_TOPICS.contains(&relative) {
                    return check.invalid(
                        Some(&list.span()),
                        format!(
                            "[outputs] topics: '{topic}' is not a rig topic (one of {} below {})",
                            ALL_TOPICS.join(", "),
                            ros.namespace
                        ),
                    );
                }
                if relative == TOPIC_PROFILE && !profile {
                    return check.invalid(
                        Some(&list.span()),
                        "[outputs] topics lists profile, but no profile is published (set profile = true \
                         with the wall1d or fem model)",
                    );
                }
                if topics.iter().any(|t| t == relative) {
                    return check
                        .invalid(Some(&list.span()), format!("[outputs] topics lists '{topic}' twice"));
                }
                topics.push(relative.to_owned());
            }
            if topics.is_empty() {
                return check.invalid(Some(&list.span()), "[outputs] topics is empty (use record = false)");
            }
            topics
        } else {
            ALL_TOPICS.iter().filter(|t| profile || **t != TOPIC_PROFILE).map(|t| (*t).to_owned()).collect()
        };
        let figures = match &o.figures {
            None => Vec::new(),
            Some(list) => {
                let mut figures = Vec::new();
                for f in list.get_ref() {
                    match f {
                        Choice::Known(figure) => figures.push(*figure),
                        Choice::Unknown(other) => {
                            return check.invalid(
                                Some(&list.span()),
                                format!(
                                    "[outputs] figures: '{other}' is not one of {}",
                                    names::<PaperFigure>().join(", ")
                                ),
                            );
                        }
                    }
                }
                figures
            }
        };
        let outputs = Outputs {
            record,
            topics,
            bag_dir: PathBuf::from(o.bag_dir.as_ref().map_or(DEFAULT_BAG_DIR, |d| d.get_ref().as_str())),
            rerun,
            profile,
            csv: o.csv.as_ref().map(PathBuf::from),
            report: o.report.as_ref().map(PathBuf::from),
            figures,
        };
        Ok(Self {
            name,
            origin: origin.to_owned(),
            text: text.to_owned(),
            description: file.scene.description.clone(),
            gamma,
            gamma_si,
            model,
            max_jump_ratio,
            protocol,
            stretches,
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
                "model": self.model.kind().name(),
                "model_options": model,
                "max_jump_ratio": self.max_jump_ratio,
                "name": self.ros.solver_name,
                "profile": self.outputs.profile,
            },
            "rig": {
                "protocol": self.protocol,
                "commands": self.stretches.len(),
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

    /// What `--dry-run` prints: the nodes, topics, model and outputs a run would start.
    pub fn describe(&self, launch: bool) -> String {
        let ns = |t: &str| NodeIdentity::new(&self.ros.namespace, "x").topic_path(t);
        let mut out = String::new();
        let mut line = |s: String| {
            out.push_str(&s);
            out.push('\n');
        };
        line(format!("scene:    {} ({})", self.name, self.origin));
        if let Some(d) = &self.description {
            line(format!("          {d}"));
        }
        if !self.overrides.is_empty() {
            line(format!("overrides: {}", self.overrides.join(", ")));
        }
        line(format!(
            "cylinder: Gamma = {}{}",
            self.gamma,
            self.model.length().map(|l| format!(", L = {l} a")).unwrap_or_default()
        ));
        line(format!("model:    {}", self.model.describe()));
        line(format!(
            "protocol: {} ({} commands, stretch {:.4} .. {:.4})",
            self.protocol,
            self.stretches.len(),
            self.stretches.iter().copied().fold(f64::INFINITY, f64::min),
            self.stretches.iter().copied().fold(0.0, f64::max)
        ));
        let domain = self.ros.domain_id.map_or("ROS_DOMAIN_ID (default 0)".to_owned(), |d| d.to_string());
        line(format!(
            "ros:      domain {domain}, namespace {}, {}",
            self.ros.namespace,
            if self.ros.localhost_only { "localhost only" } else { "discovery range from the environment" }
        ));
        let how = if launch { "process" } else { "participant in this process" };
        line("nodes:".into());
        line(format!(
            "  {}/{} ({how}): {} model",
            self.ros.namespace.trim_end_matches('/'),
            self.ros.solver_name,
            self.model.kind()
        ));
        let mut published = vec![ns(TOPIC_STATE), ns(TOPIC_TENSION), ns(TOPIC_AMPLITUDE)];
        if self.outputs.profile {
            published.push(ns(TOPIC_PROFILE));
        }
        line(format!("    subscribes {}; publishes {}", ns(TOPIC_STRETCH_COMMAND), published.join(", ")));
        line(format!(
            "  {}/{} ({how}): {} commands, one in flight",
            self.ros.namespace.trim_end_matches('/'),
            self.ros.rig_name,
            self.stretches.len()
        ));
        line(format!("    publishes {}; subscribes {}", ns(TOPIC_STRETCH_COMMAND), ns(TOPIC_STATE)));
        if self.outputs.record {
            let where_ = if launch { "in the launcher" } else { "participant in this process" };
            line(format!(
                "  {}/recorder ({where_}): {}",
                self.ros.namespace.trim_end_matches('/'),
                self.outputs.topics.iter().map(|t| ns(t)).collect::<Vec<_>>().join(", ")
            ));
        }
        if self.outputs.rerun.is_on() {
            line(format!("  rerun bridge: {}", self.outputs.rerun.describe()));
        }
        line("outputs:".into());
        line(format!(
            "  bag:     {}",
            if self.outputs.record {
                format!(
                    "{}/{}-<UTC>/{}_0.mcap (+ metadata.yaml; scene and config attached)",
                    self.outputs.bag_dir.display(),
                    self.name,
                    self.name
                )
            } else {
                "none (record = false)".into()
            }
        ));
        line(format!("  profile: {}", if self.outputs.profile { "published" } else { "not published" }));
        line(format!("  rerun:   {}", self.outputs.rerun.describe()));
        line(format!(
            "  csv:     {}",
            self.outputs
                .csv
                .as_ref()
                .map_or("stdout only".into(), |p| format!("{} (and stdout)", p.display()))
        ));
        line(format!(
            "  report:  {}",
            self.outputs.report.as_ref().map_or("none".into(), |p| {
                let figures: Vec<&str> = self.outputs.figures.iter().map(|f| f.name()).collect();
                format!(
                    "{}{}",
                    p.display(),
                    if figures.is_empty() { String::new() } else { format!(" (+ {})", figures.join(", ")) }
                )
            })
        ));
        for note in &self.notes {
            line(format!("note:     {note}"));
        }
        out
    }
}

fn segment_spec(check: &Checker, segment: &Spanned<Segment>) -> Result<String, SceneError> {
    let span = segment.span();
    let s = segment.get_ref();
    let fail = |m: String| {
        check.invalid::<String>(Some(&span), format!("[protocol] segment kind = \"{}\": {m}", s.kind))
    };
    let allowed: &[&str] = match s.kind.as_str() {
        "ramp" | "cycle" => &["from", "to", "step"],
        "steps" => &["stretches"],
        "hold" => &["count"],
        other => {
            return check.invalid(
                Some(&span),
                format!("[protocol] segment kind = \"{other}\" is not one of ramp, cycle, steps, hold"),
            );
        }
    };
    let present = [
        ("from", s.from.is_some()),
        ("to", s.to.is_some()),
        ("step", s.step.is_some()),
        ("stretches", s.stretches.is_some()),
        ("count", s.count.is_some()),
    ];
    for (key, is_set) in present {
        if is_set && !allowed.contains(&key) {
            return fail(format!("takes {}, not {key}", allowed.join(", ")));
        }
        if !is_set && allowed.contains(&key) {
            return fail(format!("needs {key}"));
        }
    }
    Ok(match s.kind.as_str() {
        "ramp" | "cycle" => format!(
            "{}:{}:{}:{}",
            s.kind,
            s.from.as_ref().map(StretchValue::spec).unwrap_or_default(),
            s.to.as_ref().map(StretchValue::spec).unwrap_or_default(),
            s.step.unwrap_or_default()
        ),
        "steps" => {
            let list = s.stretches.as_deref().unwrap_or_default();
            if list.is_empty() {
                return fail("stretches is empty".into());
            }
            format!("steps:{}", list.iter().map(f64::to_string).collect::<Vec<_>>().join(","))
        }
        _ => format!("hold:{}", s.count.unwrap_or_default()),
    })
}
