//! The one interface every fidelity (theory, 1-D wall model, FEM) offers the rig: a stateful
//! quasi-static step to an imposed stretch. Node, recording and visualisation code talks to
//! `dyn RigModel` only, so adding a model changes none of them.

use std::any::Any;

use serde::Serialize;

use crate::numfmt::Short;

use super::hysteresis::{HysteresisPredictor, Phase};
use super::load_control::{LoadHysteresisPredictor, TensionError};
use super::material::Material;
use super::theory::{Theory, TheoryError};

/// The answer to one stretch command.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepAnswer {
    /// Imposed mean stretch.
    pub stretch: f64,
    /// Axial force in `pi mu a^2`.
    pub tension: f64,
    /// Bead radius minus string radius, in `a` (0 when homogeneous).
    pub amplitude: f64,
    /// Reference-length fraction of the bead phase.
    pub bead_fraction: f64,
    pub phase: Phase,
    /// Newton iterations the step took (0 for closed forms).
    pub newton_iterations: u32,
    /// Final residual norm, in the model's units (0 for closed forms).
    pub residual: f64,
    /// The deformed shape along the axis, for models that resolve it.
    pub profile: Option<AxialProfile>,
    /// A posteriori estimate of the discretisation error of this answer; `None` for models that
    /// give none. The closed-form theory has no discretisation: its estimate is exactly zero.
    pub error_estimate: Option<ErrorEstimate>,
}

/// Estimated absolute discretisation errors of one answer: how far `tension` and `amplitude` are
/// from the exact solution of the same model's continuum problem (same Gamma, length, grips).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ErrorEstimate {
    /// In `pi mu a^2`.
    pub tension: f64,
    /// In `a`.
    pub amplitude: f64,
}

impl ErrorEstimate {
    pub const EXACT: ErrorEstimate = ErrorEstimate { tension: 0.0, amplitude: 0.0 };
}

/// The cylinder along its axis after a step (arrays of equal length, ordered along the axis).
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct AxialProfile {
    /// Current axial position, in `a`.
    pub z: Vec<f64>,
    /// Current surface radius, in `a`.
    pub radius: Vec<f64>,
    /// On-axis stretch `dz/dZ`.
    pub stretch: Vec<f64>,
    /// Pressure on the axis, in `mu`; empty when the model has none.
    pub pressure: Vec<f64>,
}

/// Why a model refused or failed a step. The model's state is unchanged after any error, so the
/// next command continues from the last good state.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    #[error(transparent)]
    Invalid(#[from] TheoryError),
    #[error(
        "stretch jump {} -> {} is beyond what the {model} model can take in one step (at most x{})",
        Short(*from), Short(*to), Short(*max_ratio)
    )]
    JumpTooLarge { model: &'static str, from: f64, to: f64, max_ratio: f64 },
    #[error("{model} solver failed at stretch {}: {reason}", Short(*stretch))]
    SolverFailed { model: &'static str, stretch: f64, reason: String },
    #[error(transparent)]
    Tension(#[from] TensionError),
    #[error("the {model} model takes stretch commands only (no imposed tension)")]
    NoLoadControl { model: &'static str },
    #[error("{model} solver failed at tension {}: {reason}", Short(*tension))]
    TensionSolveFailed { model: &'static str, tension: f64, reason: String },
}

/// A model's stepping state, saved by [`RigModel::checkpoint`] and put back by
/// [`RigModel::restore`]; opaque (only the model that saved it reads it).
pub struct Checkpoint(Box<dyn Any + Send>);

impl Checkpoint {
    pub fn new<T: Any + Send>(state: T) -> Self {
        Self(Box::new(state))
    }

    /// The saved state, if it is a `T`.
    pub fn take<T: Any>(self) -> Option<T> {
        self.0.downcast::<T>().ok().map(|b| *b)
    }
}

/// A fidelity level the solver node can run.
pub trait RigModel: Send {
    /// `theory`, `wall1d` or `fem`.
    fn name(&self) -> &'static str;
    fn gamma(&self) -> f64;
    /// The law of the cylinder (the solver's theory reference is built for the same one).
    fn material(&self) -> Material;
    /// The current imposed stretch (the state the next step starts from).
    fn stretch(&self) -> f64;
    /// One quasi-static step to `stretch`, carrying the state (this is what makes hysteresis).
    fn step(&mut self, stretch: f64) -> Result<StepAnswer, ModelError>;

    /// One quasi-static step to an imposed tension (load control, the grip force as the natural
    /// boundary condition), carrying the state; the answer's `stretch` is the mean stretch the
    /// cylinder takes. A model that cannot (the default) refuses with
    /// [`ModelError::NoLoadControl`] and keeps its state.
    fn step_tension(&mut self, tension: f64) -> Result<StepAnswer, ModelError> {
        let _ = tension;
        Err(ModelError::NoLoadControl { model: self.name() })
    }

    /// The state [`step`](Self::step) changes, so the solver can undo a step whose answer it
    /// refuses (a non-finite value in an `Ok` answer); `None` (the default): the model cannot.
    fn checkpoint(&self) -> Option<Checkpoint> {
        None
    }

    /// Puts back a state from [`checkpoint`](Self::checkpoint); `false` if it is not this
    /// model's (nothing changes then).
    fn restore(&mut self, checkpoint: Checkpoint) -> bool {
        let _ = checkpoint;
        false
    }
}

/// The closed-form theory with its hysteresis predictors, as a rig model: stretch commands run
/// the displacement-controlled predictor, tension commands the load-controlled one, each
/// continuing from the state the other left (a rig switching mode mid-test).
#[derive(Debug, Clone)]
pub struct TheoryModel {
    mode: TheoryMode,
}

#[derive(Debug, Clone)]
enum TheoryMode {
    Stretch(HysteresisPredictor),
    Load(LoadHysteresisPredictor),
}

impl TheoryModel {
    pub fn new(gamma: f64) -> Result<Self, ModelError> {
        Ok(Self::from_theory(Theory::new(gamma)?))
    }

    /// The theory of a cylinder of `material` (a stretch at or beyond a locking stretch is an
    /// error that keeps the state).
    pub fn with_material(gamma: f64, material: Material) -> Result<Self, ModelError> {
        Ok(Self::from_theory(Theory::with_material(gamma, material)?))
    }

    fn from_theory(theory: Theory) -> Self {
        Self { mode: TheoryMode::Stretch(HysteresisPredictor::new(theory)) }
    }

    fn theory(&self) -> &Theory {
        match &self.mode {
            TheoryMode::Stretch(p) => p.theory(),
            TheoryMode::Load(p) => p.theory(),
        }
    }
}

impl RigModel for TheoryModel {
    fn name(&self) -> &'static str {
        "theory"
    }

    fn gamma(&self) -> f64 {
        self.theory().gamma()
    }

    fn material(&self) -> Material {
        self.theory().material()
    }

    fn stretch(&self) -> f64 {
        match &self.mode {
            TheoryMode::Stretch(p) => p.stretch(),
            TheoryMode::Load(p) => p.stretch(),
        }
    }

    fn step(&mut self, stretch: f64) -> Result<StepAnswer, ModelError> {
        let mut predictor = match &self.mode {
            TheoryMode::Stretch(p) => p.clone(),
            // Load-controlled states are homogeneous: continue from that stretch.
            TheoryMode::Load(p) => HysteresisPredictor::from_homogeneous(*p.theory(), p.stretch()),
        };
        let p = predictor.step(stretch)?;
        self.mode = TheoryMode::Stretch(predictor);
        Ok(StepAnswer {
            stretch: p.stretch,
            tension: p.tension,
            amplitude: p.amplitude,
            bead_fraction: p.bead_fraction,
            phase: p.phase,
            newton_iterations: 0,
            residual: 0.0,
            profile: None,
            error_estimate: Some(ErrorEstimate::EXACT),
        })
    }

    fn step_tension(&mut self, tension: f64) -> Result<StepAnswer, ModelError> {
        let mut predictor = match &self.mode {
            TheoryMode::Load(p) => p.clone(),
            TheoryMode::Stretch(p) => {
                let state = p.prediction();
                LoadHysteresisPredictor::from_state(*p.theory(), state.stretch, state.tension, state.phase)
            }
        };
        let p = predictor.step(tension)?;
        let bead_fraction = predictor.theory().homogeneous_bead_fraction(p.stretch);
        self.mode = TheoryMode::Load(predictor);
        Ok(StepAnswer {
            stretch: p.stretch,
            tension: p.tension,
            amplitude: 0.0,
            bead_fraction,
            phase: p.phase,
            newton_iterations: 0,
            residual: 0.0,
            profile: None,
            error_estimate: Some(ErrorEstimate::EXACT),
        })
    }

    fn checkpoint(&self) -> Option<Checkpoint> {
        Some(Checkpoint::new(self.mode.clone()))
    }

    fn restore(&mut self, checkpoint: Checkpoint) -> bool {
        checkpoint.take::<TheoryMode>().map(|m| self.mode = m).is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn theory_model_keeps_its_state_across_a_bad_command() {
        let mut model: Box<dyn RigModel> = Box::new(TheoryModel::new(10.0).unwrap());
        let first = model.step(1.0).unwrap();
        assert_eq!(first.phase, Phase::Separated);
        assert!(model.step(f64::NAN).is_err());
        assert!(model.step(-2.0).is_err());
        assert_eq!(model.stretch(), 1.0);
        assert_eq!(model.step(1.0).unwrap(), first);
        assert_eq!(model.name(), "theory");
    }
}
