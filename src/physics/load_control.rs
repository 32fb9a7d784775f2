//! The theory of a load-controlled (imposed-tension) test: the snap-through loop of a homogeneous
//! cylinder and the Maxwell alternative, for every law.
//!
//! Under an imposed tension `T` an (infinitely long) cylinder minimises the enthalpy per unit
//! reference length `h(lambda) = e(lambda) - T lambda`, whose stationary points are the roots of
//! `e'(lambda) = T` and whose minima are those with `e'' > 0`. Between the spinodals the tension
//! falls (`e'' < 0`), so `T(lambda)` has a local maximum `T(lambda_-)` and a local minimum
//! `T(lambda_+)`. Quasi-static loading follows the bead branch `lambda < lambda_-` up to
//! `T_max = T(lambda_-)`, where that minimum of `h` merges with the maximum (a fold) and the cylinder
//! snaps to the string root of `T(lambda) = T_max` beyond `lambda_+`; unloading follows the string
//! branch down to `T_min = T(lambda_+)` and snaps back to the root of `T(lambda) = T_min` below
//! `lambda_-`. In `(lambda, T)` the loop is a Z with horizontal jumps at `T_max` and `T_min`
//! (vertical in `(T, lambda)`).
//!
//! The **Maxwell alternative** (equilibrium, no metastability) jumps both ways at the plateau
//! tension `T*` between the binodals `lambda1` and `lambda2`: there `h(lambda1) = h(lambda2)` and
//! every mixture of the two phases has the same enthalpy (neutral for an infinite cylinder).
//!
//! # Neo-Hookean in closed form
//!
//! With `s = lambda^(3/2)` the spinodals solve `s^2 - (Gamma/2) s + 2 = 0` (see
//! [`super::theory`]), so `Gamma = 2 (s + 2/s)` there and
//!
//! ```text
//! T(lambda_s) = Gamma / sqrt(lambda) + lambda - 1/lambda^2 = 3 (lambda_s + 1/lambda_s^2)
//! ```
//!
//! (no cancellation: both terms positive). With `x = sqrt(lambda)`, `T(lambda) = T_s` is the sextic
//! `x^6 - T_s x^4 + Gamma x^3 - 1 = 0`, which has the spinodal `r = sqrt(lambda_s)` as a double root.
//! Dividing it out and using the spinodal relation leaves, in `y = x / r`,
//!
//! ```text
//! q(y) = s^2 y^3 (y + 2) - (3 y^2 + 2 y + 1) = 0,       lambda_target = lambda_s y^2
//! ```
//!
//! with exactly one positive root (one sign change), `y > 1` from `lambda_-` (loading) and `y < 1`
//! from `lambda_+` (unloading). It is solved by bracketed Newton; its root is simple and O(1) away
//! from the double root even at the critical point (`s = sqrt 2`: `q = (y - 1)(2y^3 + 6y^2 + 3y + 1)`,
//! `q'(1) = 12`), so the target has full relative precision at every `Gamma`, where a root of
//! `T(lambda) - T_s` computed by subtraction would lose `1/e''(target) ~ 1/eps` of it. Near the
//! critical point the targets are `lambda_c +- 2 Delta / sqrt 3` (the cubic `T - T_s ~ (x + d)^2 (x
//! - 2d)` with `d` the spinodal half-gap `Delta / sqrt 3`).
//!
//! # Other laws
//!
//! The spinodals come from [`Theory`]; the targets are bracketed roots of `T(lambda) - T_s` on the
//! branch beyond the other spinodal (stepped out towards the range's end). The subtraction limits
//! them to `~1e-16 T_s / e''(target)` (measured against the 60-digit reference in
//! `tests/theory.rs`: below 1e-12 from `eps = 0.01` on).

use serde::Serialize;

use super::hysteresis::{Branch, Phase};
use super::law_theory::homogeneous;
use super::material::Hyperelastic;
use super::roots::newton_bracketed;
use super::theory::{STRETCH_MAX, STRETCH_MIN, Theory, TheoryError};
use crate::numfmt::Short;

/// Outward bracket steps before a root search gives up (doubling from 1 passes 1e100 in ~340).
const MAX_BRACKET_STEPS: usize = 1100;

/// One snap-through of the load-controlled homogeneous cylinder: at `tension` the state at
/// stretch `from` (a spinodal) loses stability and the cylinder jumps to `to`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SnapThrough {
    /// In `pi mu a^2`.
    pub tension: f64,
    pub from: f64,
    pub to: f64,
}

/// The load-controlled loop the theory predicts, with the Maxwell alternative beside it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoadControlLoop {
    /// At the tension maximum `T(lambda_-)`: bead `lambda_-` -> string beyond `lambda_+`.
    pub loading: SnapThrough,
    /// At the tension minimum `T(lambda_+)`: string `lambda_+` -> bead below `lambda_-`.
    pub unloading: SnapThrough,
    /// Equilibrium (Maxwell) jumps: at `T*`, `lambda1 -> lambda2` (and back).
    pub maxwell: SnapThrough,
}

/// Which homogeneous branch a load-controlled state is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HomogeneousBranch {
    /// `lambda < lambda_-` (or every stretch without phase separation).
    Bead,
    /// `lambda > lambda_+`.
    String,
}

/// An imposed tension the model cannot take, or a branch that has no state at it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TensionError {
    #[error("tension T must be finite, got {}", Short(*value))]
    NotFinite { value: f64 },
    #[error(
        "tension T = {} (pi mu a^2) is beyond what any homogeneous state carries in the models' \
         stretch range [{}, {}]: T must lie in [{}, {}]",
        Short(*value), Short(STRETCH_MIN), Short(STRETCH_MAX), Short(range.0), Short(range.1)
    )]
    OutOfRange { value: f64, range: (f64, f64) },
    #[error(transparent)]
    Theory(#[from] TheoryError),
}

impl Theory {
    /// The tensions the homogeneous states within the models' stretch range (and inside a
    /// law's locking stretches) carry: `T` of the range's ends, open at a locking stretch (where
    /// `T -> -+oo`). Below its lower end the cylinder would have to be compressed beyond
    /// `STRETCH_MIN`; above its upper end stretched beyond `STRETCH_MAX`.
    pub fn tension_range(&self) -> (f64, f64) {
        let range = self.material().uniaxial_range();
        let lo = if range.lower > STRETCH_MIN { f64::NEG_INFINITY } else { self.tension(STRETCH_MIN) };
        let hi = if range.upper < STRETCH_MAX { f64::INFINITY } else { self.tension(STRETCH_MAX) };
        (lo, hi)
    }

    /// Checks an imposed tension: finite and within [`Theory::tension_range`].
    pub fn check_tension(&self, tension: f64) -> Result<f64, TensionError> {
        if !tension.is_finite() {
            return Err(TensionError::NotFinite { value: tension });
        }
        let range = self.tension_range();
        if tension < range.0 || tension > range.1 {
            return Err(TensionError::OutOfRange { value: tension, range });
        }
        Ok(tension)
    }

    /// The load-controlled loop; `None` without phase separation (the tension is then monotone:
    /// no jump either way).
    pub fn load_control(&self) -> Option<LoadControlLoop> {
        let sp = self.spinodals()?;
        let co = self.coexistence()?;
        let (t_max, t_min) = (self.spinodal_tension(sp.lambda_minus), self.spinodal_tension(sp.lambda_plus));
        let (load_to, unload_to) = if self.material().is_neo_hookean() {
            (neo_hookean_snap_target(sp.lambda_minus), neo_hookean_snap_target(sp.lambda_plus))
        } else {
            (
                self.root_on_branch(t_max, HomogeneousBranch::String),
                self.root_on_branch(t_min, HomogeneousBranch::Bead),
            )
        };
        Some(LoadControlLoop {
            loading: SnapThrough { tension: t_max, from: sp.lambda_minus, to: load_to },
            unloading: SnapThrough { tension: t_min, from: sp.lambda_plus, to: unload_to },
            maxwell: SnapThrough { tension: co.tension, from: co.lambda1, to: co.lambda2 },
        })
    }

    /// `T` at a spinodal: `3 (lambda + 1/lambda^2)` for neo-Hookean (exact there), `e'` otherwise.
    fn spinodal_tension(&self, stretch: f64) -> f64 {
        if self.material().is_neo_hookean() {
            3.0 * (stretch + 1.0 / (stretch * stretch))
        } else {
            self.tension(stretch)
        }
    }

    /// The homogeneous stretch at tension `tension` on `branch` (a stable state of the
    /// load-controlled problem: `e'' > 0`); `None` if the branch has no state at that tension
    /// (above `T_max` on the bead branch, below `T_min` on the string branch). Without phase
    /// separation every tension in range has one state, on [`HomogeneousBranch::Bead`].
    pub fn stretch_at_tension(
        &self,
        tension: f64,
        branch: HomogeneousBranch,
    ) -> Result<Option<f64>, TensionError> {
        let tension = self.check_tension(tension)?;
        let Some(sp) = self.spinodals() else {
            return Ok(match branch {
                HomogeneousBranch::Bead => Some(self.root_on_branch(tension, HomogeneousBranch::Bead)),
                HomogeneousBranch::String => None,
            });
        };
        Ok(match branch {
            HomogeneousBranch::Bead if tension <= self.spinodal_tension(sp.lambda_minus) => {
                Some(self.root_on_branch(tension, branch))
            }
            HomogeneousBranch::String if tension >= self.spinodal_tension(sp.lambda_plus) => {
                Some(self.root_on_branch(tension, branch))
            }
            _ => None,
        })
    }

    /// The root of `T(lambda) = tension` on `branch`, where `T` increases: the bead branch from
    /// the range's lower end to `lambda_-` (the whole range without phase separation), the string
    /// branch from `lambda_+` up. The caller knows the root exists.
    fn root_on_branch(&self, tension: f64, branch: HomogeneousBranch) -> f64 {
        let range = self.material().uniaxial_range();
        let (low_end, high_end) = (range.lower.max(STRETCH_MIN), range.upper.min(STRETCH_MAX));
        let f = |l: f64| {
            let h = homogeneous(&self.material(), self.gamma(), l);
            (h[1] - tension, h[2])
        };
        // The branch's own spinodal is one end of its bracket (never crossed: the other side is
        // unstable); the far end steps out to a sign change, towards the range's end.
        let toward_low = |x: f64| if range.lower > 0.0 { x - 0.5 * (x - range.lower) } else { 0.5 * x };
        let toward_high =
            |x: f64| if range.upper.is_finite() { x + 0.5 * (range.upper - x) } else { 2.0 * x };
        let (mut lo, mut hi, step_low, step_high) = match (branch, self.spinodals()) {
            (HomogeneousBranch::Bead, Some(sp)) => (sp.lambda_minus, sp.lambda_minus, true, false),
            (HomogeneousBranch::String, Some(sp)) => (sp.lambda_plus, sp.lambda_plus, false, true),
            (_, None) => (1.0, 1.0, true, true),
        };
        for _ in 0..MAX_BRACKET_STEPS {
            if !step_low || f(lo).0 <= 0.0 || lo <= low_end {
                break;
            }
            lo = toward_low(lo).max(low_end);
        }
        for _ in 0..MAX_BRACKET_STEPS {
            if !step_high || f(hi).0 >= 0.0 || hi >= high_end {
                break;
            }
            hi = toward_high(hi).min(high_end);
        }
        if lo == hi {
            return lo;
        }
        newton_bracketed(f, lo, hi, 0.5 * (lo + hi), 1e-16, 0.0).x
    }
}

/// The neo-Hookean snap target from the spinodal `lambda_s`: the positive root of
/// `q(y) = s^2 y^3 (y + 2) - (3 y^2 + 2 y + 1)`, `s = lambda_s^(3/2)`, as `lambda_s y^2` (see the
/// module documentation).
fn neo_hookean_snap_target(lambda_s: f64) -> f64 {
    let s2 = lambda_s * lambda_s * lambda_s;
    let q = |y: f64| {
        let value = s2 * y * y * y * (y + 2.0) - (3.0 * y * y + 2.0 * y + 1.0);
        let slope = s2 * y * y * (4.0 * y + 6.0) - (6.0 * y + 2.0);
        (value, slope)
    };
    // q(0) = -1 < 0; step out from 1 to a positive value.
    let mut hi = 1.0;
    while q(hi).0 <= 0.0 {
        hi *= 2.0;
    }
    // Leading order: y = 1 + (2 - s^2)/4 (s^2 -> 2), a start in the quadratic regime near the critical point.
    let guess = 1.0 + 0.25 * (2.0 - s2);
    let y = newton_bracketed(q, 0.0, hi, guess, 1e-16, 0.0).x;
    lambda_s * y * y
}

/// What the load-controlled theory reports after one command.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoadPrediction {
    /// Imposed tension, in `pi mu a^2`.
    pub tension: f64,
    /// The stretch the cylinder takes.
    pub stretch: f64,
    pub branch: Branch,
    pub homogeneous_branch: HomogeneousBranch,
    /// Whether this command snapped through (the state left its branch on the way).
    pub snapped: bool,
    /// Always homogeneous: no phase-separated state is stable under an imposed tension (neutral
    /// at `T*` for an infinite cylinder, unstable for a finite one; see docs/theory.md).
    pub phase: Phase,
}

/// Feeds imposed tensions one by one: the infinite cylinder's quasi-static load-controlled path.
#[derive(Debug, Clone)]
pub struct LoadHysteresisPredictor {
    theory: Theory,
    tension: f64,
    /// `None`: a phase-separated state at `T*` (after stretch control), neutral under load.
    on: Option<HomogeneousBranch>,
    /// The stretch of the current state.
    stretch: f64,
    branch: Branch,
}

impl LoadHysteresisPredictor {
    /// A free cylinder: zero tension, on the bead branch.
    pub fn new(theory: Theory) -> Self {
        let stretch = theory.lambda_min();
        Self { theory, tension: 0.0, on: Some(HomogeneousBranch::Bead), stretch, branch: Branch::Loading }
    }

    /// Continues from a stretch-controlled state (a rig switching mode mid-test): a homogeneous
    /// state stays on the branch of its stretch (below or above the bead/string divide); a
    /// separated one is at `T*`, where every mixture has the same enthalpy, so the first tension
    /// above `T*` sends it all to the string and one below all to the bead.
    pub fn from_state(theory: Theory, stretch: f64, tension: f64, phase: Phase) -> Self {
        let on = match phase {
            Phase::Separated => None,
            Phase::Homogeneous if stretch < theory.bead_string_divide() => Some(HomogeneousBranch::Bead),
            Phase::Homogeneous => Some(HomogeneousBranch::String),
        };
        Self { theory, tension, on, stretch, branch: Branch::Loading }
    }

    pub fn theory(&self) -> &Theory {
        &self.theory
    }

    pub fn tension(&self) -> f64 {
        self.tension
    }

    /// The stretch of the current state.
    pub fn stretch(&self) -> f64 {
        self.stretch
    }

    /// Ramps the tension quasi-statically to `tension`; an invalid tension is an error and leaves
    /// the state untouched.
    pub fn step(&mut self, tension: f64) -> Result<LoadPrediction, TensionError> {
        let tension = self.theory.check_tension(tension)?;
        let on = self.on.unwrap_or_else(|| {
            let plateau = self.theory.coexistence().map_or(f64::INFINITY, |c| c.tension);
            if tension >= plateau { HomogeneousBranch::String } else { HomogeneousBranch::Bead }
        });
        let (stretch, on, snapped) = match self.theory.stretch_at_tension(tension, on)? {
            Some(stretch) => (stretch, on, false),
            None => {
                let other = match on {
                    HomogeneousBranch::Bead => HomogeneousBranch::String,
                    HomogeneousBranch::String => HomogeneousBranch::Bead,
                };
                let stretch = self.theory.stretch_at_tension(tension, other)?.unwrap_or_else(|| {
                    unreachable!("every tension in range has a stable state on one branch")
                });
                (stretch, other, true)
            }
        };
        if tension > self.tension {
            self.branch = Branch::Loading;
        } else if tension < self.tension {
            self.branch = Branch::Unloading;
        }
        self.on = Some(on);
        self.tension = tension;
        self.stretch = stretch;
        Ok(LoadPrediction {
            tension,
            stretch,
            branch: self.branch,
            homogeneous_branch: on,
            snapped,
            phase: Phase::Homogeneous,
        })
    }
}
