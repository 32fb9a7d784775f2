//! Moving a state from one mesh to another of the same cylinder: the tool of the error estimate
//! (a nested refinement, [`Cylinder::refined`]) and of the adaptive mesh (nodes moved to the
//! walls, elements added or removed, [`Cylinder::on_mesh`]).
//!
//! Both meshes cover the same reference domain `[0, 1] x [0, L/2]`, so a state is transferred in
//! the reference configuration: the current position `(r, z)` of every new node is the old
//! biquadratic field evaluated at the node's `(R, Z)`, and each new element's linear pressure is
//! the `L2` projection (on the element's reference square) of the old, element-wise linear one,
//! sampled at the new element's 3 x 3 Gauss points. For a nested refinement both are exact: the
//! old Q2 positions and P1 pressures are members of the finer spaces, so the refined cylinder
//! starts from exactly the coarse solution and Newton measures only what the finer space changes.
//! Homogeneous states (affine positions, constant pressure) are transferred exactly onto any
//! mesh.

use super::super::quadrature::{gauss_legendre, lagrange_values};
use super::{Cylinder, FemConfig, FemError, Mesh, check_elements};

/// The element of `bounds` that contains `x` and the local coordinate of `x` in it (`[-1, 1]`;
/// points outside are clamped onto the first or last element).
fn locate(bounds: &[f64], x: f64) -> (usize, f64) {
    let n = bounds.len() - 1;
    let e = bounds.partition_point(|&b| b <= x).saturating_sub(1).min(n - 1);
    let (lo, hi) = (bounds[e], bounds[e + 1]);
    (e, (2.0 * (x - lo) / (hi - lo) - 1.0).clamp(-1.0, 1.0))
}

impl Cylinder {
    /// The current position `(r, z)` of the material point `(R, Z)` (biquadratic interpolation).
    pub fn position_at(&self, r: f64, z: f64) -> (f64, f64) {
        self.position_in(&self.state, r, z)
    }

    /// [`Self::position_at`] for another state on this mesh.
    fn position_in(&self, state: &[f64], r: f64, z: f64) -> (f64, f64) {
        let (er, xi) = locate(&self.mesh.r_bounds, r);
        let (ez, eta) = locate(&self.mesh.z_bounds, z);
        let nodes = [-1.0, 0.0, 1.0];
        let (lx, _) = lagrange_values(&nodes, xi);
        let (ly, _) = lagrange_values(&nodes, eta);
        let (mut pr, mut pz) = (0.0, 0.0);
        for b in 0..3 {
            for a in 0..3 {
                let k = self.mesh.node(er, ez, 3 * b + a);
                let w = lx[a] * ly[b];
                pr += w * state[2 * k];
                pz += w * state[2 * k + 1];
            }
        }
        (pr, pz)
    }

    /// The pressure at the material point `(R, Z)`, in `mu` (discontinuous between elements:
    /// the element that [`locate`] picks on a boundary).
    pub fn pressure_at(&self, r: f64, z: f64) -> f64 {
        self.pressure_in(&self.state, r, z)
    }

    fn pressure_in(&self, state: &[f64], r: f64, z: f64) -> f64 {
        let (er, xi) = locate(&self.mesh.r_bounds, r);
        let (ez, eta) = locate(&self.mesh.z_bounds, z);
        let base = 2 * self.mesh.nodes() + 3 * (ez * self.mesh.nr + er);
        state[base] + state[base + 1] * xi + state[base + 2] * eta
    }

    /// The predictor of a phase-separated `state` at stretch `from` for the stretch `to`: the
    /// wall translated along the axis by the lever rule, `dZ = -(L/2) (to - from) / (lambda_g -
    /// lambda_0)` with the on-axis stretches `lambda_0` at the mirror plane and `lambda_g` at the
    /// grip (the bead shrinks as the string grows), the phases on either side carried with it.
    /// On the plateau the walls move by `L/2` over the plateau's width in stretch (about 0.5 a
    /// per sub-step at Gamma 10, L 40 a, a third of a wall length): the secant and affine
    /// predictors leave the wall where it was, Newton from them stagnates, and every such
    /// sub-step fell to the arc-length continuation. `None` for a state without a wall (end
    /// stretches within 5%).
    ///
    /// The new field at `Z` is the old one at `Z - dZ`, continued past the mirror plane by its
    /// symmetry and past the grip by the string's stretch, shifted so that `z = 0` on the mirror
    /// plane and corrected affinely in `Z` so that the grip sits exactly at `to L/2`; the
    /// pressure is projected from the old one at the translated points.
    pub(super) fn translated_wall(&self, state: &[f64], from: f64, to: f64) -> Option<Vec<f64>> {
        let half = self.mesh.half_length();
        let cols = self.mesh.cols();
        let rows = 2 * self.mesh.nz + 1;
        // On-axis stretch over the first and the last element.
        let axis_z = |j: usize| state[2 * (j * cols) + 1];
        let row_z = |j: usize| self.mesh.node_z[j * cols];
        let mirror = (axis_z(2) - axis_z(0)) / (row_z(2) - row_z(0));
        let grip = (axis_z(rows - 1) - axis_z(rows - 3)) / (row_z(rows - 1) - row_z(rows - 3));
        if !(mirror > 0.0 && grip > 0.0) || (grip - mirror).abs() <= 0.05 * grip.max(mirror) {
            return None;
        }
        let shift = -half * (to - from) / (grip - mirror);
        // The old field at reference height `z` (any real `z`), for the column at radius `r`.
        let field = |r: f64, z: f64| -> (f64, f64) {
            if z < 0.0 {
                let (pr, pz) = self.position_in(state, r, -z);
                (pr, -pz)
            } else if z > half {
                let (pr, pz) = self.position_in(state, r, half);
                (pr, pz + grip * (z - half))
            } else {
                self.position_in(state, r, z)
            }
        };
        let mut next = state.to_vec();
        for i in 0..cols {
            let r = self.mesh.node_r[i];
            let offset = field(r, -shift).1;
            let end = field(r, half - shift).1 - offset;
            let correction = to * half - end;
            for j in 0..rows {
                let k = j * cols + i;
                let z = self.mesh.node_z[k];
                let (pr, pz) = field(r, z - shift);
                next[2 * k] = if i == 0 { 0.0 } else { pr };
                next[2 * k + 1] = if j == 0 { 0.0 } else { pz - offset + correction * z / half };
            }
        }
        for k in self.mesh.grip_nodes() {
            next[2 * k + 1] = to * half;
        }
        self.project_pressure(&mut next, |r, z| self.pressure_in(state, r, (z - shift).abs().min(half)));
        next.iter().all(|v| v.is_finite()).then_some(next)
    }

    /// The element boundaries of the mesh, along `R` and along `Z` (in `a`).
    pub fn bounds(&self) -> (&[f64], &[f64]) {
        (&self.mesh.r_bounds, &self.mesh.z_bounds)
    }

    /// This cylinder's state on the mesh with element boundaries `r_bounds` x `z_bounds`
    /// (increasing from 0 to 1 and to `L/2`), at the same stretch. The symbolic factorisations
    /// of `like` are reused when its element counts match (a mesh whose nodes moved).
    pub fn on_mesh(
        &self,
        r_bounds: Vec<f64>,
        z_bounds: Vec<f64>,
        like: Option<&Cylinder>,
    ) -> Result<Cylinder, FemError> {
        let (nr, nz) = (r_bounds.len().saturating_sub(1), z_bounds.len().saturating_sub(1));
        check_elements(nr, nz)?;
        let half = self.mesh.half_length();
        let increasing = |b: &[f64], end: f64| {
            b[0] == 0.0 && (b[b.len() - 1] - end).abs() <= 1e-12 * end && b.windows(2).all(|w| w[1] > w[0])
        };
        if !increasing(&r_bounds, 1.0) || !increasing(&z_bounds, half) {
            return Err(FemError::InvalidMesh {
                reason: "element boundaries must increase from 0 to 1 (radius) and to L/2 (axis)".into(),
            });
        }
        let config = FemConfig { radial_elements: nr, axial_elements: nz, axial_grading: 1.0, ..self.config };
        let mut target =
            Cylinder::build(config, Mesh::from_bounds(r_bounds, z_bounds), like.map(|c| c.system.clone()))?;
        target.transfer_from(self);
        Ok(target)
    }

    /// The nested refinement: every element split in two along `R` (if `radial`) and along `Z`
    /// (if `axial`), with this state transferred exactly.
    pub fn refined(&self, radial: bool, axial: bool, like: Option<&Cylinder>) -> Result<Cylinder, FemError> {
        let split = |b: &[f64], yes: bool| -> Vec<f64> {
            if !yes {
                return b.to_vec();
            }
            let mut out = Vec::with_capacity(2 * b.len());
            for w in b.windows(2) {
                out.push(w[0]);
                out.push(0.5 * (w[0] + w[1]));
            }
            out.push(b[b.len() - 1]);
            out
        };
        let mut refined =
            self.on_mesh(split(&self.mesh.r_bounds, radial), split(&self.mesh.z_bounds, axial), like)?;
        // The children keep their parent's stabilisation: the same discrete problem, refined.
        let (nr, nz) = (refined.mesh.nr, refined.mesh.nz);
        refined.mesh.stabilisation = (0..nr * nz)
            .map(|e| {
                let (er, ez) = (e % nr, e / nr);
                let (pr, pz) = (if radial { er / 2 } else { er }, if axial { ez / 2 } else { ez });
                self.mesh.stabilisation[pz * self.mesh.nr + pr]
            })
            .collect();
        Ok(refined)
    }

    /// Sets each element's volume stabilisation ([`super::element::Geometry::stabilisation`],
    /// `e = ez nr + er`); refused unless there is one finite, non-negative value per element.
    pub fn set_stabilisation(&mut self, kappa: Vec<f64>) -> Result<(), FemError> {
        if kappa.len() != self.mesh.elements() || !kappa.iter().all(|k| k.is_finite() && *k >= 0.0) {
            return Err(FemError::InvalidMesh {
                reason: format!(
                    "a stabilisation needs one finite, non-negative value per element ({} given for {})",
                    kappa.len(),
                    self.mesh.elements()
                ),
            });
        }
        self.mesh.stabilisation = kappa;
        Ok(())
    }

    /// Each element's volume stabilisation (`e = ez nr + er`; 0 unless set).
    pub fn stabilisation(&self) -> &[f64] {
        &self.mesh.stabilisation
    }

    /// Sets every element's linear pressure in `state` to the `L2` projection (on the element's
    /// reference square, 3 x 3 Gauss points) of `pressure(R, Z)`.
    fn project_pressure(&self, state: &mut [f64], pressure: impl Fn(f64, f64) -> f64) {
        let np = 2 * self.mesh.nodes();
        let (x, w) = gauss_legendre(3);
        for e in 0..self.mesh.elements() {
            let g = self.mesh.geometry(e);
            let mut p = [0.0; 3];
            for (j, &eta) in x.iter().enumerate() {
                for (i, &xi) in x.iter().enumerate() {
                    let value = pressure(g.r0 + 0.5 * g.hr * (xi + 1.0), g.z0 + 0.5 * g.hz * (eta + 1.0));
                    let weight = w[i] * w[j];
                    p[0] += 0.25 * weight * value;
                    p[1] += 0.75 * weight * value * xi;
                    p[2] += 0.75 * weight * value * eta;
                }
            }
            state[np + 3 * e..np + 3 * e + 3].copy_from_slice(&p);
        }
    }

    /// Sets this cylinder's state (and stretch) from `source`'s, which covers the same domain.
    fn transfer_from(&mut self, source: &Cylinder) {
        let np = 2 * self.mesh.nodes();
        for k in 0..self.mesh.nodes() {
            let (r, z) = source.position_at(self.mesh.node_r[k], self.mesh.node_z[k]);
            self.state[2 * k] = r;
            self.state[2 * k + 1] = z;
        }
        // The constraints exactly: the axis, the mirror plane, the grip.
        let half = self.mesh.half_length();
        for (k, f) in self.free.iter().enumerate().take(np) {
            if f.is_none() {
                let node = k / 2;
                self.state[k] = if k % 2 == 0 {
                    0.0
                } else if self.mesh.node_z[node] == 0.0 {
                    0.0
                } else {
                    source.stretch * half
                };
            }
        }
        let mut state = std::mem::take(&mut self.state);
        self.project_pressure(&mut state, |r, z| source.pressure_at(r, z));
        self.state = state;
        self.stretch = source.stretch;
        self.previous = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_nested_refinement_carries_the_state_exactly() {
        let mut coarse = Cylinder::new(FemConfig::new(10.0, 8.0, 1, 3)).unwrap();
        coarse.step_to(1.3).unwrap();
        coarse.perturb(|r, z| (0.01 * r * (z * 0.7).cos(), 0.02 * r * r * z.sin()));
        let fine = coarse.refined(true, true, None).unwrap();
        for (r, z) in [(0.3, 0.1), (0.9, 3.7), (1.0, 4.0), (0.55, 2.2)] {
            let (a, b) = (coarse.position_at(r, z), fine.position_at(r, z));
            assert!((a.0 - b.0).abs() < 1e-14 && (a.1 - b.1).abs() < 1e-14, "{a:?} vs {b:?}");
            assert!((coarse.pressure_at(r, z) - fine.pressure_at(r, z)).abs() < 1e-12);
        }
        assert_eq!(fine.stretch(), 1.3);
    }

    #[test]
    fn translated_wall_predicts_the_next_plateau_state() {
        use super::super::super::model::RigModel;
        use super::super::rig::FemModel;
        let mut model = FemModel::new(FemConfig::new(10.0, 40.0, 2, 40)).unwrap();
        for s in [0.3, 0.5, 0.7, 0.9, 1.2, 1.5, 1.8, 2.0] {
            model.step(s).unwrap();
        }
        let start = model.cylinder().clone();
        let predicted = start.translated_wall(&start.state, 2.0, 2.1).expect("a wall");
        let mut solved = start.clone();
        solved.step_to(2.1).unwrap();
        let affine = start.predict(&start.state, 2.0, 2.1);
        let error = |x: &[f64]| {
            x.iter()
                .zip(&solved.state)
                .take(2 * start.mesh.nodes())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        };
        println!(
            "max position error: translated wall {:.3e} a, affine {:.3e} a",
            error(&predicted),
            error(&affine)
        );
        let newton = start.newton(predicted, 2.1);
        println!(
            "Newton from the translated wall: {:?}",
            newton.as_ref().map(|(_, r)| r.clone()).map_err(|e| e.to_string())
        );
        assert!(error(&start.translated_wall(&start.state, 2.0, 2.1).unwrap()) < 0.5 * error(&affine));
        assert!(newton.is_ok());
    }

    #[test]
    fn homogeneous_states_move_exactly_onto_any_mesh_and_stay_solved() {
        let mut coarse = Cylinder::new(FemConfig::new(10.0, 8.0, 2, 4)).unwrap();
        let step = coarse.step_to(2.0).unwrap();
        let moved = coarse.on_mesh(vec![0.0, 0.3, 1.0], vec![0.0, 0.5, 1.7, 2.0, 4.0], None).unwrap();
        let residual = moved.residual().unwrap();
        assert!(residual.iter().all(|r| r.abs() < 1e-11), "{residual:?}");
        assert!((moved.tension().unwrap() - step.tension).abs() < 1e-11);
    }
}
