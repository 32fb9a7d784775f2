//! Which hyperelastic law the cylinder is made of, as the user gives it: the law ([`LawKind`],
//! one enum for the `--law` flag and the scene's `[material] law`) and its parameter
//! (`--i2-fraction` / `[material] i2_fraction` for Mooney-Rivlin, `--jm` / `[material] jm` for
//! Gent), checked once ([`material_from`]) into the physics' [`Material`]. Neo-Hookean is the
//! default ([`LawKind::default`]), and a law's parameter has no default: a Gent cylinder without
//! its Jm is a mistake, not a choice to be made for the user.
//!
//! The law travels with the run: in the resolved configuration (`launch` -> its children, and
//! the bag's JSON, [`material_json`] / the serde form [`MaterialData`]) and in `RigState.model`
//! ([`model_field`]: `theory` for neo-Hookean, as before the laws existed; `theory gent jm=20`
//! otherwise, the keys as the scene spells them), which [`parse_model_field`] reads back for a
//! report from a bag.

use serde::{Deserialize, Serialize};

use crate::physics::law_theory::critical_point;
use crate::physics::material::{Material, MaterialError};
use crate::physics::theory::TheoryError;

/// The law (the `--law` values and `[material] law` names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum LawKind {
    /// W = (I1 - 3)/2: the paper's law.
    #[default]
    NeoHookean,
    /// W = (1 - f)/2 (I1 - 3) + f/2 (I2 - 3): the I2 fraction f in [0, 1) (--i2-fraction).
    MooneyRivlin,
    /// W = -(Jm/2) ln(1 - (I1 - 3)/Jm): finite extensibility Jm > 0 (--jm).
    Gent,
}

impl LawKind {
    /// The name as the flag and the scene spell it.
    pub fn name(self) -> &'static str {
        match self {
            Self::NeoHookean => "neo-hookean",
            Self::MooneyRivlin => "mooney-rivlin",
            Self::Gent => "gent",
        }
    }

    /// The key of the law's parameter (`None`: it has none).
    pub fn parameter_key(self) -> Option<&'static str> {
        match self {
            Self::NeoHookean => None,
            Self::MooneyRivlin => Some(I2_FRACTION_KEY),
            Self::Gent => Some(JM_KEY),
        }
    }

    pub fn of(material: &Material) -> Self {
        match material {
            Material::NeoHookean(_) => Self::NeoHookean,
            Material::MooneyRivlin(_) => Self::MooneyRivlin,
            Material::Gent(_) => Self::Gent,
        }
    }
}

impl std::fmt::Display for LawKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The scene key (and, with `--` and `-` for `_`, the flag) of Mooney-Rivlin's I2 fraction.
pub const I2_FRACTION_KEY: &str = "i2_fraction";
/// The scene key (and flag `--jm`) of Gent's locking parameter.
pub const JM_KEY: &str = "jm";

/// A law and parameters that do not go together, or a parameter out of its range. The messages
/// name the key without its section or dashes (a scene adds `[material]`, the flags are the same
/// words); [`key`](Self::key) says which one is at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MaterialSpecError {
    #[error("law = \"{law}\" needs {key} ({})", describe_parameter(*key))]
    Missing { law: LawKind, key: &'static str },
    #[error(
        "{key} is a parameter of {owner}; law = \"{law}\" takes {}",
        law.parameter_key().unwrap_or("none")
    )]
    NotOfLaw { key: &'static str, owner: LawKind, law: LawKind },
    #[error(transparent)]
    Range(#[from] MaterialError),
    /// The law admits no phase separation at any Gamma (Gent below its no-separation boundary):
    /// the theory, and so every model's reference, has no critical point to expand around.
    #[error(transparent)]
    NoCriticalPoint(TheoryError),
}

impl MaterialSpecError {
    /// The key at fault: `law`, `i2_fraction` or `jm`.
    pub fn key(&self) -> &'static str {
        match self {
            Self::Missing { key, .. } | Self::NotOfLaw { key, .. } => key,
            Self::Range(MaterialError::InvalidI2Fraction { .. }) => I2_FRACTION_KEY,
            Self::Range(MaterialError::InvalidJm { .. }) => JM_KEY,
            Self::NoCriticalPoint(_) => "law",
        }
    }
}

fn describe_parameter(key: &str) -> &'static str {
    if key == JM_KEY { "Gent's locking parameter, Jm > 0" } else { "the I2 fraction, in [0, 1)" }
}

/// The one check of a law and its parameters, as typed on the command line or in a scene:
/// each parameter belongs to its law, the law's parameter is given, and it is in range (the
/// physics' constructors say the limit), and the law has a critical point (else no theory).
pub fn material_from(
    law: LawKind,
    i2_fraction: Option<f64>,
    jm: Option<f64>,
) -> Result<Material, MaterialSpecError> {
    for (key, given, owner) in [
        (I2_FRACTION_KEY, i2_fraction.is_some(), LawKind::MooneyRivlin),
        (JM_KEY, jm.is_some(), LawKind::Gent),
    ] {
        if given && law != owner {
            return Err(MaterialSpecError::NotOfLaw { key, owner, law });
        }
    }
    let missing = |key| MaterialSpecError::Missing { law, key };
    let material = match law {
        LawKind::NeoHookean => Material::NEO_HOOKEAN,
        LawKind::MooneyRivlin => {
            Material::mooney_rivlin(i2_fraction.ok_or_else(|| missing(I2_FRACTION_KEY))?)?
        }
        LawKind::Gent => Material::gent(jm.ok_or_else(|| missing(JM_KEY))?)?,
    };
    check_critical_point(material)?;
    Ok(material)
}

/// Whether the theory can be built for `material` at all (at any Gamma: it expands around the
/// law's critical point).
fn check_critical_point(material: Material) -> Result<(), MaterialSpecError> {
    match critical_point(&material) {
        Ok(_) => Ok(()),
        Err(_) => Err(MaterialSpecError::NoCriticalPoint(TheoryError::NoCriticalPoint { material })),
    }
}

/// The serde form of a [`Material`] (the resolved configuration `launch` hands its children and
/// the bag's JSON record): tagged by `law`, the parameter under its scene key.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "law", rename_all = "kebab-case", deny_unknown_fields)]
pub enum MaterialData {
    NeoHookean,
    MooneyRivlin { i2_fraction: f64 },
    Gent { jm: f64 },
}

impl From<Material> for MaterialData {
    fn from(material: Material) -> Self {
        match material {
            Material::NeoHookean(_) => Self::NeoHookean,
            Material::MooneyRivlin(m) => Self::MooneyRivlin { i2_fraction: m.i2_fraction() },
            Material::Gent(g) => Self::Gent { jm: g.jm() },
        }
    }
}

impl TryFrom<MaterialData> for Material {
    type Error = MaterialSpecError;

    fn try_from(data: MaterialData) -> Result<Self, Self::Error> {
        match data {
            MaterialData::NeoHookean => material_from(LawKind::NeoHookean, None, None),
            MaterialData::MooneyRivlin { i2_fraction } => {
                material_from(LawKind::MooneyRivlin, Some(i2_fraction), None)
            }
            MaterialData::Gent { jm } => material_from(LawKind::Gent, None, Some(jm)),
        }
    }
}

/// `#[serde(with = "crate::rig::material::serde_form")]` for a [`Material`] field: the
/// [`MaterialData`] form, checked on the way in; absent means neo-Hookean (with
/// `#[serde(default)]`).
pub mod serde_form {
    use super::*;

    pub fn serialize<S: serde::Serializer>(material: &Material, serializer: S) -> Result<S::Ok, S::Error> {
        MaterialData::from(*material).serialize(serializer)
    }

    pub fn deserialize<'de, D: serde::Deserializer<'de>>(deserializer: D) -> Result<Material, D::Error> {
        Material::try_from(MaterialData::deserialize(deserializer)?).map_err(serde::de::Error::custom)
    }
}

/// The law as JSON, `{"law": "gent", "jm": 20}` (the bag's resolved configuration).
pub fn material_json(material: &Material) -> serde_json::Value {
    serde_json::to_value(MaterialData::from(*material)).unwrap_or(serde_json::Value::Null)
}

/// The law's words in `RigState.model`: empty for neo-Hookean, else `gent jm=20` /
/// `mooney-rivlin i2_fraction=0.3` (Rust's shortest round-trip formatting, so it reads back
/// exactly).
pub fn law_words(material: &Material) -> String {
    match MaterialData::from(*material) {
        MaterialData::NeoHookean => String::new(),
        MaterialData::MooneyRivlin { i2_fraction } => {
            format!("mooney-rivlin {I2_FRACTION_KEY}={i2_fraction}")
        }
        MaterialData::Gent { jm } => format!("gent {JM_KEY}={jm}"),
    }
}

/// `RigState.model`: the fidelity, then the law's words unless neo-Hookean (so a neo-Hookean
/// run's states are what they were before the laws existed).
pub fn model_field(fidelity: &str, material: &Material) -> String {
    let words = law_words(material);
    if words.is_empty() { fidelity.to_owned() } else { format!("{fidelity} {words}") }
}

/// The fidelity and law of a `RigState.model` ([`model_field`]'s inverse); `None` if it is not
/// one (an older or foreign bag: the caller decides).
pub fn parse_model_field(field: &str) -> Option<(&str, Material)> {
    let mut words = field.split_whitespace();
    let fidelity = words.next()?;
    let material = match (words.next(), words.next(), words.next()) {
        (None, _, _) => Material::NEO_HOOKEAN,
        (Some(law), Some(parameter), None) => {
            let law = <LawKind as clap::ValueEnum>::from_str(law, false).ok()?;
            let (key, value) = parameter.split_once('=')?;
            let value: f64 = value.parse().ok()?;
            match (law.parameter_key(), key) {
                (Some(k), key) if k == key => {}
                _ => return None,
            }
            let (f, jm) = if key == JM_KEY { (None, Some(value)) } else { (Some(value), None) };
            material_from(law, f, jm).ok()?
        }
        _ => return None,
    };
    Some((fidelity, material))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_belong_to_their_law_and_are_checked() {
        assert_eq!(material_from(LawKind::NeoHookean, None, None), Ok(Material::NEO_HOOKEAN));
        assert_eq!(material_from(LawKind::Gent, None, Some(20.0)), Ok(Material::gent(20.0).unwrap()));
        let e = material_from(LawKind::Gent, None, None).unwrap_err();
        assert_eq!((e.key(), e.to_string().contains("needs jm")), ("jm", true));
        let e = material_from(LawKind::Gent, Some(0.2), Some(20.0)).unwrap_err();
        assert_eq!(e.key(), "i2_fraction");
        assert!(e.to_string().contains("i2_fraction is a parameter of mooney-rivlin"), "{e}");
        let e = material_from(LawKind::Gent, None, Some(0.0)).unwrap_err();
        assert!(e.to_string().contains("> 0") && e.key() == "jm", "{e}");
        let e = material_from(LawKind::MooneyRivlin, Some(1.0), None).unwrap_err();
        assert!(e.to_string().contains("[0, 1)") && e.key() == "i2_fraction", "{e}");
        let e = material_from(LawKind::NeoHookean, None, Some(5.0)).unwrap_err();
        assert!(e.to_string().contains("takes none"), "{e}");
    }

    #[test]
    fn the_model_field_reads_back_and_is_unchanged_for_neo_hookean() {
        for material in [
            Material::NEO_HOOKEAN,
            Material::gent(20.0).unwrap(),
            Material::gent(0.1 + 0.2).unwrap(),
            Material::mooney_rivlin(0.3).unwrap(),
        ] {
            let field = model_field("fem", &material);
            assert_eq!(parse_model_field(&field), Some(("fem", material)), "{field}");
            let json = serde_json::to_string(&MaterialData::from(material)).unwrap();
            let back: MaterialData = serde_json::from_str(&json).unwrap();
            assert_eq!(Material::try_from(back), Ok(material));
        }
        assert_eq!(model_field("theory", &Material::NEO_HOOKEAN), "theory");
        assert_eq!(model_field("theory", &Material::gent(20.0).unwrap()), "theory gent jm=20");
        assert_eq!(parse_model_field("theory gent jm=-1"), None);
        assert_eq!(parse_model_field("theory gent i2_fraction=0.1"), None);
    }
}
