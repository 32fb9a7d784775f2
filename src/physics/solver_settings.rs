//! Settings groups the nonlinear solvers share where they mean the same thing: the backtracking
//! line search and the geometrically growing diagonal shift. Each solver keeps its defaults beside
//! its other constants ([`super::wall1d::NewtonSettings::DEFAULT`]).

use serde::Serialize;

/// A diagonal shift that grows geometrically: from `start` by `growth` per try up to `limit`, all
/// relative to a scale the solver names (the 1-D model: the Hessian's largest entry per unit of
/// `b`, at least 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ShiftSchedule {
    pub start: f64,
    pub growth: f64,
    pub limit: f64,
}

/// A backtracking (Armijo) line search along a descent direction, on the merit the solver names
/// (the 1-D model: the energy `E`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LineSearch {
    /// Accept a step `alpha` when the merit fell by at least this fraction of `alpha` times the slope.
    pub sufficient_decrease: f64,
    /// Factor by which a rejected step is shortened.
    pub backtrack: f64,
    /// The shortest step tried before the solve is reported as stagnated.
    pub min_step: f64,
    /// Full steps are taken without a test when `|slope| <= full_step_slope |merit|`: the predicted
    /// decrease is then below the merit's rounding (close to the solution).
    pub full_step_slope: f64,
}

impl LineSearch {
    /// Backtracks along `step` from `x` (merit `current`, directional derivative `slope < 0`)
    /// until the merit falls enough (or at once where the predicted decrease is below the merit's
    /// rounding); `None` when the step has shrunk below `min_step`. `merit` is `None` where it is
    /// not defined (a non-positive stretch).
    pub fn backtrack(
        &self,
        merit: impl Fn(&[f64]) -> Option<f64>,
        x: &[f64],
        step: &[f64],
        current: f64,
        slope: f64,
    ) -> Option<Vec<f64>> {
        let accept_full = slope.abs() <= self.full_step_slope * current.abs();
        let mut alpha = 1.0;
        loop {
            let trial: Vec<f64> = x.iter().zip(step).map(|(l, s)| l + alpha * s).collect();
            match merit(&trial) {
                Some(e) if accept_full || e <= current + self.sufficient_decrease * alpha * slope => {
                    return Some(trial);
                }
                _ => {
                    alpha *= self.backtrack;
                    if alpha < self.min_step {
                        return None;
                    }
                }
            }
        }
    }
}
