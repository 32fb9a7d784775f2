//! The scene file as written: every key optional, spans kept for the messages
//! (`deny_unknown_fields`: an unknown key is an error naming it and its line).

use serde::Deserialize;
use toml::Spanned;

use crate::report::PaperFigure;
use crate::rig::material::LawKind;
use crate::rig::model::ModelKind;

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SceneFile {
    #[serde(default)]
    pub(super) scene: SceneSection,
    #[serde(default)]
    pub(super) cylinder: CylinderSection,
    #[serde(default)]
    pub(super) material: MaterialSection,
    #[serde(default)]
    pub(super) model: ModelSection,
    #[serde(default)]
    pub(super) protocol: ProtocolSection,
    #[serde(default)]
    pub(super) outputs: OutputsSection,
    #[serde(default)]
    pub(super) ros: RosSection,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SceneSection {
    pub(super) name: Option<Spanned<String>>,
    pub(super) description: Option<String>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct CylinderSection {
    pub(super) gamma: Option<Spanned<f64>>,
    pub(super) gamma_si: Option<Spanned<f64>>,
    pub(super) mu: Option<Spanned<f64>>,
    pub(super) radius: Option<Spanned<f64>>,
    pub(super) length: Option<Spanned<f64>>,
}

/// `[material]`: the law and its parameter (neo-Hookean when the section is absent).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct MaterialSection {
    pub(super) law: Option<Spanned<Choice<LawKind>>>,
    pub(super) i2_fraction: Option<Spanned<f64>>,
    pub(super) jm: Option<Spanned<f64>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ModelSection {
    pub(super) kind: Option<Spanned<Choice<ModelKind>>>,
    pub(super) radial: Option<Spanned<usize>>,
    pub(super) axial: Option<Spanned<usize>>,
    pub(super) grading: Option<Spanned<f64>>,
    pub(super) accuracy: Option<Spanned<f64>>,
    pub(super) max_jump_ratio: Option<Spanned<f64>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ProtocolSection {
    pub(super) spec: Option<Spanned<String>>,
    pub(super) segments: Option<Vec<Spanned<Segment>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct Segment {
    pub(super) kind: String,
    pub(super) from: Option<StretchValue>,
    pub(super) to: Option<StretchValue>,
    pub(super) step: Option<f64>,
    pub(super) stretches: Option<Vec<f64>>,
    /// `force-steps`: the imposed tensions [pi mu a^2].
    pub(super) tensions: Option<Vec<f64>>,
    pub(super) count: Option<usize>,
}

/// A stretch: a number, or `"min"` (the zero-tension stretch of Gamma).
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub(super) enum StretchValue {
    Number(f64),
    Word(String),
}

/// A key whose value names one of `T`'s variants (their clap names: the same list as the flag's),
/// or a word that is not one, kept to be named in the message.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub(super) enum Choice<T> {
    Known(T),
    Unknown(String),
}

/// The names of `T`'s variants, for a message.
pub(super) fn names<T: clap::ValueEnum>() -> Vec<String> {
    T::value_variants()
        .iter()
        .filter_map(|v| v.to_possible_value())
        .map(|p| p.get_name().to_owned())
        .collect()
}

/// `"a", "b", "c"`: the names of `T`'s variants, quoted.
pub(super) fn quoted_names<T: clap::ValueEnum>() -> String {
    names::<T>().iter().map(|n| format!("\"{n}\"")).collect::<Vec<_>>().join(", ")
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct OutputsSection {
    pub(super) record: Option<Spanned<bool>>,
    pub(super) topics: Option<Spanned<Vec<String>>>,
    pub(super) bag_dir: Option<Spanned<String>>,
    pub(super) rerun: Option<Spanned<String>>,
    pub(super) profile: Option<Spanned<bool>>,
    pub(super) csv: Option<String>,
    pub(super) report: Option<String>,
    pub(super) figures: Option<Spanned<Vec<Choice<PaperFigure>>>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RosSection {
    pub(super) domain_id: Option<Spanned<i64>>,
    pub(super) namespace: Option<Spanned<String>>,
    pub(super) localhost_only: Option<bool>,
    pub(super) rig_name: Option<Spanned<String>>,
    pub(super) solver_name: Option<Spanned<String>>,
    pub(super) settle_s: Option<Spanned<f64>>,
    pub(super) discovery_timeout_s: Option<Spanned<f64>>,
    pub(super) answer_timeout_s: Option<Spanned<f64>>,
}
