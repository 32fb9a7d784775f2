//! The subcritical hysteresis loop the theory predicts for a quasi-static stretch protocol.
//!
//! A homogeneous cylinder is mechanically stable wherever `e'' > 0`, so on loading it stays
//! homogeneous past the binodal `lambda1` (metastable) until the spinodal `lambda_-`, where it
//! phase-separates onto the common tangent; it then stays phase-separated, the bead shrinking at
//! constant tension and amplitude, until `lambda2`. Unloading from above `lambda2` mirrors this:
//! homogeneous down to `lambda_+`, then phase-separated down to `lambda1`. The state at each
//! command therefore depends on the path, which this predictor carries from command to command.
//!
//! Each command is taken as a quasi-static monotone ramp from the previous stretch: a ramp from a
//! homogeneous state that enters the unstable interval `(lambda_-, lambda_+)` anywhere (even if it
//! ends beyond it, e.g. one jump `0.5 -> 4` at `Gamma = 10`) separates on the way, and the
//! separated state survives while the stretch stays within `[lambda1, lambda2]`.
//! This is the infinite-cylinder limit: no domain-wall energy, so no early drop near `lambda2`
//! (the wall models and the FEM add that).

use serde::Serialize;

use crate::numfmt::Short;

use super::theory::{Theory, TheoryError};

/// Whether the cylinder is one homogeneous phase or a bead-and-string coexistence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    Homogeneous,
    Separated,
}

impl Phase {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Homogeneous => "homogeneous",
            Self::Separated => "separated",
        }
    }
}

/// The direction of the last move of the imposed stretch (a hold keeps the previous one).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Branch {
    Loading,
    Unloading,
}

impl Branch {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Loading => "loading",
            Self::Unloading => "unloading",
        }
    }
}

/// What the rig measures after one command.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Prediction {
    /// Imposed mean stretch.
    pub stretch: f64,
    pub branch: Branch,
    pub phase: Phase,
    /// Axial force in `pi mu a^2`.
    pub tension: f64,
    /// Bead-minus-string radius in `a` (0 when homogeneous).
    pub amplitude: f64,
    /// Reference-length fraction of the bead phase (homogeneous: 1 for a bead state, 0 for a
    /// string state, see [`Theory::homogeneous_bead_fraction`]).
    pub bead_fraction: f64,
}

/// Feeds imposed stretches one by one and returns the theory's measured state for each.
#[derive(Debug, Clone)]
pub struct HysteresisPredictor {
    theory: Theory,
    stretch: f64,
    phase: Phase,
    branch: Branch,
}

impl HysteresisPredictor {
    /// A free cylinder at rest: homogeneous at its zero-tension stretch.
    pub fn new(theory: Theory) -> Self {
        Self { stretch: theory.lambda_min(), theory, phase: Phase::Homogeneous, branch: Branch::Loading }
    }

    /// Continues from a homogeneous state at `stretch` (after load-controlled commands); the
    /// branch is taken as loading until the next move says otherwise.
    pub fn from_homogeneous(theory: Theory, stretch: f64) -> Self {
        Self { stretch, theory, phase: Phase::Homogeneous, branch: Branch::Loading }
    }

    pub fn theory(&self) -> &Theory {
        &self.theory
    }

    pub fn stretch(&self) -> f64 {
        self.stretch
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Ramps quasi-statically to `stretch` and reports the state there. An invalid stretch is an
    /// error and leaves the state untouched.
    pub fn step(&mut self, stretch: f64) -> Result<Prediction, TheoryError> {
        // Checked against the law too: a Gent stretch at or beyond locking is an error.
        let stretch = self.theory.check_stretch(stretch)?;
        if stretch > self.stretch {
            self.branch = Branch::Loading;
        } else if stretch < self.stretch {
            self.branch = Branch::Unloading;
        }
        if let (Some(sp), Some(c)) = (self.theory.spinodals(), self.theory.coexistence()) {
            let (from, to) = (self.stretch.min(stretch), self.stretch.max(stretch));
            let crosses_unstable = from < sp.lambda_plus && to > sp.lambda_minus;
            let on_plateau = stretch >= c.lambda1 && stretch <= c.lambda2;
            self.phase = match self.phase {
                Phase::Homogeneous if crosses_unstable && on_plateau => Phase::Separated,
                Phase::Separated if on_plateau => Phase::Separated,
                _ => Phase::Homogeneous,
            };
        }
        self.stretch = stretch;
        Ok(self.prediction())
    }

    /// The state at the current stretch.
    pub fn prediction(&self) -> Prediction {
        let stretch = self.stretch;
        match (self.phase, self.theory.coexistence()) {
            (Phase::Separated, Some(c)) => Prediction {
                stretch,
                branch: self.branch,
                phase: Phase::Separated,
                tension: c.tension,
                amplitude: c.amplitude,
                bead_fraction: (c.lambda2 - stretch) / (c.lambda2 - c.lambda1),
            },
            _ => Prediction {
                stretch,
                branch: self.branch,
                phase: Phase::Homogeneous,
                tension: self.theory.tension(stretch),
                amplitude: 0.0,
                // A metastable string on unloading (lambda_+ < stretch < lambda2) is a string.
                bead_fraction: self.theory.homogeneous_bead_fraction(stretch),
            },
        }
    }
}

/// A stretch cycle `from -> to -> from` in steps of `step` (both ends included; the turning
/// point is not repeated). Errors name the offending value.
pub fn cycle_protocol(from: f64, to: f64, step: f64) -> Result<Vec<f64>, CycleError> {
    for (name, value) in [("FROM", from), ("TO", to)] {
        if !(value.is_finite() && value > 0.0) {
            return Err(CycleError::Stretch { name, value });
        }
    }
    equal_steps_cycle(from, to, step)
}

/// `from -> to -> from` in equal steps of about `step` (both ends included, the turning point
/// once), for any finite values (stretches or tensions); `step` must be finite and > 0.
pub fn equal_steps_cycle(from: f64, to: f64, step: f64) -> Result<Vec<f64>, CycleError> {
    if !(step.is_finite() && step > 0.0) {
        return Err(CycleError::Step { value: step });
    }
    let span = (to - from).abs();
    let count = (span / step).round();
    if count > 1e6 {
        return Err(CycleError::TooManySteps { count });
    }
    // Equal steps that land exactly on `to` (the step is adjusted by less than half of itself).
    let n = (count as usize).max(1);
    let up: Vec<f64> = (0..=n).map(|i| from + (to - from) * i as f64 / n as f64).collect();
    let mut values = up.clone();
    values.extend(up.iter().rev().skip(1));
    Ok(values)
}

/// Why a ramp or cycle cannot be made. The messages name the value, not the segment kind (a
/// ramp is half a cycle): the caller says which segment it is about.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CycleError {
    #[error("{name} stretch must be finite and > 0, got {}", Short(*value))]
    Stretch { name: &'static str, value: f64 },
    #[error("{name} tension must be finite, got {}", Short(*value))]
    Tension { name: &'static str, value: f64 },
    #[error("STEP must be finite and > 0, got {}", Short(*value))]
    Step { value: f64 },
    #[error("{} steps each way (STEP too small for the span); at most 1e6 are allowed", Short(*count))]
    TooManySteps { count: f64 },
}
