//! Which model the solver runs: the fidelity ([`ModelKind`], one enum for the `--model` flag and
//! the scene's `[model] kind`), its options with their defaults and limits (one definition each,
//! shared by the flags and the scene keys), their validation ([`ModelSpec::validate`]) and the
//! construction of the model ([`ModelSpec::build`]).
//!
//! A spec that validates is the user's input done right: what can still fail in
//! [`ModelSpec::build`] (a FEM set-up that does not converge, say) is a run-time failure.

use serde::{Deserialize, Serialize};

use crate::numfmt::Short;
use crate::physics::fem::adapt::ACCURACY_RANGE;
use crate::physics::fem::rig::FemModel;
use crate::physics::fem::{FemConfig, FemError, TOLERANCE as FEM_TOLERANCE};
use crate::physics::material::Material;
use crate::physics::model::{ModelError, RigModel, TheoryModel};
use crate::physics::theory::{GradientCoefficient, Theory};
use crate::physics::wall1d::{ContinuumWall, Wall1dModel, WallError};

/// The fidelity the solver runs (more as they land; the node code does not change).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    /// The closed-form phase-separation theory with its hysteresis predictor.
    #[default]
    Theory,
    /// The 1-D wall model on a cylinder of reference length --length (default 40 a, the paper's
    /// shortest FEM cylinder): finite walls, the early drop before lambda2, a profile per step.
    Wall1d,
    /// The axisymmetric incompressible neo-Hookean FEM on the same cylinder (Q2/P1-disc,
    /// default 2 x 40 elements): the full model, ~0.1-0.2 s per phase-separated command.
    Fem,
}

impl ModelKind {
    /// `theory`, `wall1d` or `fem`: the flag's value, the scene's `kind` and the `RigState` model.
    pub fn name(self) -> &'static str {
        match self {
            Self::Theory => "theory",
            Self::Wall1d => "wall1d",
            Self::Fem => "fem",
        }
    }
}

impl std::fmt::Display for ModelKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Gamma of a node started without one (`solver`, `rig`; a scene always gives its own).
pub const DEFAULT_GAMMA: f64 = 10.0;
/// Reference length of the wall1d and FEM cylinders when none is given, in `a`.
pub const DEFAULT_LENGTH: f64 = 40.0;
/// The FEM's accuracy when neither an accuracy nor a mesh is given: the adaptive mesh meets 1e-4
/// in T and A at the cost of the fixed 2 x 40 mesh on the default cylinder (docs/fem.md), which
/// is 6.5e-4 off in T and 6e-3 in A.
pub const DEFAULT_FEM_ACCURACY: f64 = 1e-4;
/// FEM fixed mesh, the keys not given when some are: elements across the radius and along `L/2`.
pub const DEFAULT_FEM_RADIAL: usize = 2;
pub const DEFAULT_FEM_AXIAL: usize = 40;
/// Default FEM axial grading (uniform).
pub const DEFAULT_FEM_GRADING: f64 = 1.0;
/// The most FEM elements across the radius or along `L/2` (the FEM's own bound).
pub const MAX_FEM_ELEMENTS: usize = crate::physics::fem::MAX_ELEMENTS;
/// The FEM axial gradings taken (ratio of consecutive axial element lengths).
pub const FEM_GRADING_RANGE: (f64, f64) = (0.5, 2.0);
/// The shortest cylinder of the wall1d and FEM models, in `a`: shorter ones have elements far
/// below the wall and interface scales (at `1e-300` they underflow) and lie far outside the
/// slender-cylinder models.
pub const MIN_LENGTH: f64 = 0.1;
/// The longest, in `a`: the 1-D model caps its mesh at 200000 elements (16 across a wall of
/// ~1.6 a at Gamma = 10 covers 2e4 a), and a FEM mesh that long is beyond this machine.
pub const MAX_LENGTH: f64 = 1e4;

/// A cylinder length that is not one the models take.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("length (L/a) must be a number from {} to {} a, got {}", Short(MIN_LENGTH), Short(MAX_LENGTH), Short(*value))]
pub struct LengthError {
    pub value: f64,
}

/// Checks a wall1d / FEM cylinder length against [`MIN_LENGTH`] and [`MAX_LENGTH`].
pub fn check_length(length: f64) -> Result<f64, LengthError> {
    if (MIN_LENGTH..=MAX_LENGTH).contains(&length) { Ok(length) } else { Err(LengthError { value: length }) }
}

/// The largest axial element of a FEM mesh along `L/2`, in `a` (reference lengths).
pub fn largest_axial_element(config: &FemConfig) -> f64 {
    let n = config.axial_elements.max(1);
    let g = config.axial_grading;
    let widths: Vec<f64> = (0..n).map(|j| g.powi(j as i32)).collect();
    let total: f64 = widths.iter().sum();
    widths.iter().fold(0.0_f64, |m, &w| m.max(w)) * 0.5 * config.length / total
}

/// Which fidelity the solver runs, with its options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ModelSpec {
    /// The closed-form theory (an infinite cylinder): no mesh, no profile.
    Theory,
    /// The 1-D wall model on a cylinder of `length` a (its mesh follows the exact wall width).
    Wall1d { length: f64 },
    /// The axisymmetric FEM: on the fixed mesh of `config`, or, with `accuracy`, on the adaptive
    /// mesh that meets it (`config` then gives Gamma and the length only).
    Fem { config: FemConfig, accuracy: Option<f64> },
}

/// A model option out of range: the user's to fix. The message names the option without its
/// section; [`key`](Self::key) says which one it is (a scene points at its line).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelSpecError {
    #[error(transparent)]
    Length(#[from] LengthError),
    #[error(
        "kind = \"wall1d\" needs phase separation, Gamma > Gamma_c = {critical:.6} for the {material} \
         law; got Gamma = {gamma}"
    )]
    NoPhaseSeparation { gamma: f64, critical: f64, material: Material },
    #[error("{key} must be 1 to {MAX_FEM_ELEMENTS} elements, got {value}")]
    Elements { key: &'static str, value: usize },
    #[error(
        "grading (ratio of consecutive axial element lengths) must be in [{}, {}], got {}",
        Short(FEM_GRADING_RANGE.0), Short(FEM_GRADING_RANGE.1), Short(*value)
    )]
    Grading { value: f64 },
    #[error(
        "accuracy (relative error of tension and amplitude) must be in [{}, {}], got {}",
        Short(ACCURACY_RANGE.0), Short(ACCURACY_RANGE.1), Short(*value)
    )]
    Accuracy { value: f64 },
    #[error(
        "the FEM mesh is too coarse to represent a wall: its largest axial element is {largest:.4} a, \
         more than half the wall length l_wall = {l_wall:.4} a at Gamma = {gamma} (need axial >= \
         {needed} on L = {length} a with uniform grading)"
    )]
    TooCoarse { largest: f64, l_wall: f64, gamma: f64, needed: usize, length: f64 },
}

impl ModelSpecError {
    /// The option at fault: `length`, `kind`, `radial`, `axial`, `grading` or `accuracy`.
    pub fn key(&self) -> &'static str {
        match self {
            Self::Length(_) => "length",
            Self::NoPhaseSeparation { .. } => "kind",
            Self::Elements { key, .. } => key,
            Self::Grading { .. } => "grading",
            Self::Accuracy { .. } => "accuracy",
            Self::TooCoarse { .. } => "axial",
        }
    }
}

/// Why a model that validated could not be built (a run-time failure, exit status 1).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelBuildError {
    #[error(transparent)]
    Spec(#[from] ModelSpecError),
    #[error(transparent)]
    Theory(#[from] ModelError),
    #[error(transparent)]
    Wall(#[from] WallError),
    #[error(transparent)]
    Fem(#[from] FemError),
}

impl ModelSpec {
    /// The FEM on a fixed mesh of `radial` x `axial` elements with `grading`, or (with
    /// `accuracy`) on the adaptive mesh that meets it.
    pub fn fem(gamma: f64, length: f64, mesh: (usize, usize, f64), accuracy: Option<f64>) -> Self {
        let (radial, axial, grading) = mesh;
        let config = FemConfig { axial_grading: grading, ..FemConfig::new(gamma, length, radial, axial) };
        Self::Fem { config, accuracy }
    }

    /// The FEM from the user's mesh keys (the `solver` flags and the scene's `[model]` keys, one
    /// rule for both): an accuracy chooses the adaptive mesh; any of `radial`, `axial`, `grading`
    /// the fixed mesh, the others at their defaults; none at all the adaptive mesh at
    /// [`DEFAULT_FEM_ACCURACY`]. (Both an accuracy and a mesh key is the caller's error to report.)
    pub fn fem_from_keys(
        gamma: f64,
        length: f64,
        radial: Option<usize>,
        axial: Option<usize>,
        grading: Option<f64>,
        accuracy: Option<f64>,
    ) -> Self {
        let fixed = radial.is_some() || axial.is_some() || grading.is_some();
        let accuracy = match (accuracy, fixed) {
            (Some(a), _) => Some(a),
            (None, true) => None,
            (None, false) => Some(DEFAULT_FEM_ACCURACY),
        };
        let mesh = (
            radial.unwrap_or(DEFAULT_FEM_RADIAL),
            axial.unwrap_or(DEFAULT_FEM_AXIAL),
            grading.unwrap_or(DEFAULT_FEM_GRADING),
        );
        Self::fem(gamma, length, mesh, accuracy)
    }

    pub fn kind(&self) -> ModelKind {
        match self {
            Self::Theory => ModelKind::Theory,
            Self::Wall1d { .. } => ModelKind::Wall1d,
            Self::Fem { .. } => ModelKind::Fem,
        }
    }

    /// Whether the model resolves the shape (so it has a profile to publish).
    pub fn resolves_shape(&self) -> bool {
        !matches!(self, Self::Theory)
    }

    /// The cylinder length the model uses (None: infinite).
    pub fn length(&self) -> Option<f64> {
        match self {
            Self::Theory => None,
            Self::Wall1d { length } => Some(*length),
            Self::Fem { config, .. } => Some(config.length),
        }
    }

    /// Checks every option against its limits at `gamma` (already a valid Gamma) for a cylinder
    /// of `material` (already a valid law), in the order length, kind, mesh: the one validation
    /// of the `solver` flags and the scene's keys.
    pub fn validate(&self, gamma: f64, material: Material) -> Result<(), ModelSpecError> {
        if let Some(length) = self.length() {
            check_length(length)?;
        }
        match self {
            Self::Theory => Ok(()),
            Self::Wall1d { .. } => match Theory::with_material(gamma, material) {
                Ok(theory) if !theory.phase_separates() => Err(ModelSpecError::NoPhaseSeparation {
                    gamma,
                    critical: theory.critical().gamma,
                    material,
                }),
                _ => Ok(()),
            },
            Self::Fem { config, accuracy } => {
                for (key, value) in [("radial", config.radial_elements), ("axial", config.axial_elements)] {
                    if !(1..=MAX_FEM_ELEMENTS).contains(&value) {
                        return Err(ModelSpecError::Elements { key, value });
                    }
                }
                let grading = config.axial_grading;
                let (lo, hi) = FEM_GRADING_RANGE;
                if !(grading.is_finite() && (lo..=hi).contains(&grading)) {
                    return Err(ModelSpecError::Grading { value: grading });
                }
                if let Some(accuracy) = *accuracy {
                    let (lo, hi) = ACCURACY_RANGE;
                    if !(accuracy.is_finite() && (lo..=hi).contains(&accuracy)) {
                        return Err(ModelSpecError::Accuracy { value: accuracy });
                    }
                    // The adaptive mesh puts its elements on the walls itself.
                    return Ok(());
                }
                // A wall must span at least two axial elements, or the mesh cannot represent it.
                if let Ok(wall) =
                    ContinuumWall::with_material(gamma, GradientCoefficient::NeoHookean, material)
                {
                    let config = FemConfig { gamma, ..*config };
                    let largest = largest_axial_element(&config);
                    if largest > 0.5 * wall.l_wall {
                        return Err(ModelSpecError::TooCoarse {
                            largest,
                            l_wall: wall.l_wall,
                            gamma,
                            needed: (config.length / wall.l_wall).ceil() as usize,
                            length: config.length,
                        });
                    }
                }
                Ok(())
            }
        }
    }

    /// Builds the model of a cylinder of `material` (for the FEM: the mesh and its
    /// factorisation).
    pub fn build(&self, gamma: f64, material: Material) -> Result<Box<dyn RigModel>, ModelBuildError> {
        if let Some(length) = self.length() {
            check_length(length).map_err(ModelSpecError::from)?;
        }
        Ok(match *self {
            Self::Theory => Box::new(TheoryModel::with_material(gamma, material)?),
            Self::Wall1d { length } => Box::new(Wall1dModel::with_material(
                gamma,
                length,
                GradientCoefficient::NeoHookean,
                material,
                crate::physics::wall1d::rig::IMPERFECTION,
            )?),
            Self::Fem { config, accuracy: None } => {
                Box::new(FemModel::new(FemConfig { gamma, ..config }.with_material(material))?)
            }
            Self::Fem { config, accuracy: Some(accuracy) } => {
                Box::new(FemModel::adaptive_with_material(gamma, config.length, accuracy, material)?)
            }
        })
    }

    /// One line for `--dry-run` and the report.
    pub fn describe(&self) -> String {
        match self {
            Self::Theory => "theory (closed form, infinite cylinder; no mesh)".into(),
            Self::Wall1d { length } => format!("wall1d (1-D wall model, L = {length} a, degree-4 elements)"),
            Self::Fem { config, accuracy: None } => format!(
                "fem (axisymmetric Q2/P1-disc, L = {} a, fixed mesh {} x {} elements, axial grading {}, Newton \
                 tolerance {:e}; every answer with its error estimate)",
                config.length,
                config.radial_elements,
                config.axial_elements,
                config.axial_grading,
                FEM_TOLERANCE,
            ),
            Self::Fem { config, accuracy: Some(accuracy) } => format!(
                "fem (axisymmetric Q2/P1-disc, L = {} a, adaptive mesh to accuracy {accuracy:e} in T and A, \
                 Newton tolerance {:e}; every answer with its error estimate)",
                config.length, FEM_TOLERANCE,
            ),
        }
    }

    /// The options as JSON (the bag's resolved configuration).
    pub fn options_json(&self) -> serde_json::Value {
        match self {
            Self::Theory => serde_json::json!({ "kind": "theory" }),
            Self::Wall1d { length } => serde_json::json!({ "kind": "wall1d", "length": length }),
            Self::Fem { config, accuracy: None } => serde_json::json!({
                "kind": "fem",
                "length": config.length,
                "radial": config.radial_elements,
                "axial": config.axial_elements,
                "grading": config.axial_grading,
                "newton_tolerance": FEM_TOLERANCE,
            }),
            Self::Fem { config, accuracy: Some(accuracy) } => serde_json::json!({
                "kind": "fem",
                "length": config.length,
                "accuracy": accuracy,
                "newton_tolerance": FEM_TOLERANCE,
            }),
        }
    }
}

/// The serde form of a [`ModelSpec`] (what `launch` hands its solver, and what a bag's
/// configuration records): tagged by `kind`, the FEM mesh flat.
#[derive(Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
enum ModelSpecData {
    Theory,
    Wall1d { length: f64 },
    Fem { gamma: f64, length: f64, radial: usize, axial: usize, grading: f64, accuracy: Option<f64> },
}

impl Serialize for ModelSpec {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match *self {
            Self::Theory => ModelSpecData::Theory,
            Self::Wall1d { length } => ModelSpecData::Wall1d { length },
            Self::Fem { config, accuracy } => ModelSpecData::Fem {
                gamma: config.gamma,
                length: config.length,
                radial: config.radial_elements,
                axial: config.axial_elements,
                grading: config.axial_grading,
                accuracy,
            },
        }
        .serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for ModelSpec {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        Ok(match ModelSpecData::deserialize(deserializer)? {
            ModelSpecData::Theory => Self::Theory,
            ModelSpecData::Wall1d { length } => Self::Wall1d { length },
            ModelSpecData::Fem { gamma, length, radial, axial, grading, accuracy } => {
                Self::fem(gamma, length, (radial, axial, grading), accuracy)
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mesh_of(spec: &ModelSpec) -> ((usize, usize, f64), Option<f64>) {
        match spec {
            ModelSpec::Fem { config, accuracy } => {
                ((config.radial_elements, config.axial_elements, config.axial_grading), *accuracy)
            }
            other => panic!("not the FEM: {other:?}"),
        }
    }

    #[test]
    fn fem_keys_choose_the_adaptive_mesh_unless_a_mesh_is_given() {
        let keys = |r, z, g, a| mesh_of(&ModelSpec::fem_from_keys(10.0, 40.0, r, z, g, a));
        // Nothing given: the adaptive mesh at the default accuracy.
        assert_eq!(keys(None, None, None, None).1, Some(DEFAULT_FEM_ACCURACY));
        assert_eq!(keys(None, None, None, Some(1e-6)).1, Some(1e-6));
        // Any mesh key: the fixed mesh, the others at their defaults.
        assert_eq!(keys(None, Some(60), None, None), ((DEFAULT_FEM_RADIAL, 60, DEFAULT_FEM_GRADING), None));
        assert_eq!(keys(Some(3), None, None, None), ((3, DEFAULT_FEM_AXIAL, DEFAULT_FEM_GRADING), None));
        assert_eq!(keys(None, None, Some(1.1), None), ((DEFAULT_FEM_RADIAL, DEFAULT_FEM_AXIAL, 1.1), None));
    }
}
