//! The imperfection load that unfolds the pitchforks for the arc-length continuation
//! ([`super::arclength`]): a radial surface load `epsilon cos(pi Z / (L/2))` on the longest mode,
//! bead-at-the-mirror-plane sign. It is a dead load, conservative and linear in the positions, so
//! it adds to the residual and the Lagrangian and nothing to the tangent; the assembly adds it
//! whenever the cylinder's `imperfection` amplitude is not zero (inside the continuation only).

use super::Cylinder;

/// Default amplitude of the imperfection load `epsilon cos(pi Z / (L/2))`, per unit reference
/// area of the lateral surface, in `mu` (against the surface tension's `Gamma / r`, here ~10).
pub const IMPERFECTION: f64 = 1e-3;

impl Cylinder {
    /// The longest mode's surface weights: `(node, w)` with `int cos(pi Z/(L/2)) f(Z) dZ =
    /// sum w f(node)` for a piecewise-quadratic `f` on the surface `R = 1` (Simpson per edge; a
    /// node shared by two edges appears twice).
    fn mode_weights(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        let nodes = self.mesh.surface_nodes();
        let half = self.mesh.half_length();
        (0..self.mesh.nz).flat_map(move |ez| {
            let hz = self.mesh.z_bounds[ez + 1] - self.mesh.z_bounds[ez];
            let k = [nodes[2 * ez], nodes[2 * ez + 1], nodes[2 * ez + 2]];
            [1.0, 4.0, 1.0].into_iter().zip(k).map(move |(w, k)| {
                (k, w * hz / 6.0 * (std::f64::consts::PI * self.mesh.node_z[k] / half).cos())
            })
        })
    }

    /// Adds the imperfection load to an assembly: `-2 epsilon int cos(pi Z/(L/2)) r dZ` on the
    /// surface, and returns its Lagrangian term.
    pub(super) fn add_imperfection(&self, state: &[f64], residual: &mut [f64], scale: &mut [f64]) -> f64 {
        let mut lagrangian = 0.0;
        for (k, w) in self.mode_weights() {
            let load = 2.0 * self.imperfection * w;
            residual[2 * k] -= load;
            scale[2 * k] += load.abs();
            lagrangian -= load * state[2 * k];
        }
        lagrangian
    }

    /// Projection of the surface radius on the longest mode, `int cos(pi Z/(L/2)) r dZ` (zero
    /// for a homogeneous state): positive with the bead at the mirror plane, the sign the
    /// imperfection favours.
    pub(super) fn mode_amplitude(&self, state: &[f64]) -> f64 {
        self.mode_weights().map(|(k, w)| w * state[2 * k]).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Cylinder, FemConfig};

    /// The imperfection load's residual is the gradient of its Lagrangian term, and it pushes the
    /// surface outwards at the mirror plane (positive `cos` mode).
    #[test]
    fn imperfection_is_a_conservative_load_favouring_the_bead_at_the_mirror_plane() {
        // A stable homogeneous state (inside the convex region of e), where the response to a
        // load has the load's sign.
        let mut cylinder = Cylinder::new(FemConfig::new(10.0, 8.0, 1, 4)).unwrap();
        cylinder.step_to(0.45).unwrap();
        assert!(cylinder.is_stable().unwrap());
        let perfect = cylinder.state.clone();
        cylinder.imperfection = 1e-3;
        let (solved, _) = cylinder.newton(perfect.clone(), 0.45).unwrap();
        assert!(cylinder.mode_amplitude(&solved) > 0.0);
        assert!(cylinder.mode_amplitude(&perfect).abs() < 1e-14);
        let (mut residual, mut scale) = (vec![0.0; perfect.len()], vec![0.0; perfect.len()]);
        let base = cylinder.add_imperfection(&perfect, &mut residual, &mut scale);
        let k = cylinder.mesh.surface_nodes()[3];
        let mut moved = perfect.clone();
        moved[2 * k] += 1e-3;
        let (mut r2, mut s2) = (vec![0.0; perfect.len()], vec![0.0; perfect.len()]);
        let shifted = cylinder.add_imperfection(&moved, &mut r2, &mut s2);
        assert!(((shifted - base) / 1e-3 - residual[2 * k]).abs() < 1e-12);
    }
}
