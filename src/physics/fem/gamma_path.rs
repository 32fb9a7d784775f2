//! Continuation in `Gamma`: the way to a phase-separated state of a stiff cylinder (`Gamma` 50,
//! 100) that Newton cannot reach from the 1-D model's wall.
//!
//! At `Gamma` 50 the bead is 15 times thicker than the string and the wall between them about half
//! a radius long; the slowly-varying ansatz `r = R / sqrt(lambda(Z))` leaves out the wall's shear,
//! and every full Newton step from it folds the surface at the bead's edge (`dr/dR < 0`, measured
//! at `Gamma` 50, stretch 8.0, on 2, 4, 6 and 8 radial elements): the line search creeps and the
//! solve stagnates. At `Gamma` 20 the same ansatz converges. So the rig
//! ([`super::rig::FemModel`]) separates at `Gamma` 20 and follows the separated state to the
//! cylinder's `Gamma` along a path on which it changes smoothly: the stretch moves with `Gamma`
//! so that the lever rule keeps the phase fraction, and with it the walls' reference positions,
//! fixed, `lambda(Gamma) = lambda1(Gamma) + f (lambda2(Gamma) - lambda1(Gamma))`. The states on the
//! path are stable separated states inside each `Gamma`'s plateau; only the walls sharpen and
//! the string thins. This module is the path's step; the rig owns the path and the mesh.

use super::{Cylinder, FemError, FemStep, check_gamma};

impl Cylinder {
    /// `Gamma = gamma / (mu a)`, the surface tension the cylinder is solved with.
    pub fn gamma(&self) -> f64 {
        self.config.gamma
    }

    /// One step of a continuation in `Gamma`: the state at `(gamma, stretch)` by Newton from an
    /// extrapolation of the path, `x + t (x - x0)` for `secant = Some((x0, t))` with `x0` the
    /// state one step back on this mesh and `t` the ratio of this step to that one, or from the
    /// current state mapped affinely to `stretch`. On error the cylinder is unchanged.
    pub fn step_in_gamma(
        &mut self,
        gamma: f64,
        stretch: f64,
        secant: Option<(&[f64], f64)>,
    ) -> Result<FemStep, FemError> {
        check_gamma(gamma)?;
        let stretch = self.check_stretch(stretch)?;
        let start = match secant {
            Some((x0, t)) if x0.len() == self.state.len() && t.is_finite() => {
                let mut x: Vec<f64> = self.state.iter().zip(x0).map(|(x1, x0)| x1 + t * (x1 - x0)).collect();
                for k in self.mesh.grip_nodes() {
                    x[2 * k + 1] = stretch * self.mesh.half_length();
                }
                x
            }
            _ => self.predict(&self.state, self.stretch, stretch),
        };
        let kept = self.config.gamma;
        self.config.gamma = gamma;
        match self.newton(start, stretch) {
            Ok((state, newton)) => {
                self.state = state;
                self.stretch = stretch;
                self.previous = None;
                self.report(newton, 1)
            }
            Err(e) => {
                self.config.gamma = kept;
                Err(e)
            }
        }
    }

    /// Sets `Gamma` without re-solving (the state is then an equilibrium of the old `Gamma`).
    pub fn set_gamma(&mut self, gamma: f64) -> Result<(), FemError> {
        check_gamma(gamma)?;
        self.config.gamma = gamma;
        self.previous = None;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Cylinder, FemConfig};

    /// A homogeneous state stays homogeneous and exact along a path in `Gamma`: the pressure
    /// follows `1/lambda + Gamma sqrt(lambda)`.
    #[test]
    fn a_homogeneous_state_follows_gamma_exactly() {
        let mut c = Cylinder::new(FemConfig::new(10.0, 8.0, 1, 4)).unwrap();
        c.step_to(1.5).unwrap();
        let before = c.state.clone();
        c.step_in_gamma(12.0, 1.6, None).unwrap();
        assert_eq!(c.gamma(), 12.0);
        assert!(c.homogeneity_defect() < 1e-12, "{}", c.homogeneity_defect());
        let p = c.homogeneous_pressure(1.6);
        let np = 2 * c.mesh.nodes();
        assert!((c.state[np] - p).abs() < 1e-10 * p, "{} vs {p}", c.state[np]);
        // The secant through the two states of the path, back one step: exactly the first one.
        let back = c.step_in_gamma(10.0, 1.5, Some((&before, -1.0))).unwrap();
        assert_eq!(back.newton.iterations, 0, "{:?}", back.newton);
        assert_eq!(c.gamma(), 10.0);
    }

    #[test]
    fn a_failed_step_leaves_gamma_and_state() {
        let mut c = Cylinder::new(FemConfig::new(10.0, 8.0, 1, 4)).unwrap();
        c.step_to(1.5).unwrap();
        let before = c.state.clone();
        assert!(c.step_in_gamma(f64::NAN, 1.6, None).is_err());
        assert!(c.step_in_gamma(12.0, -1.0, None).is_err());
        assert_eq!(c.gamma(), 10.0);
        assert_eq!(c.state, before);
    }
}
