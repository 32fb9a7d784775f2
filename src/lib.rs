//! stretch-rig: a virtual tensile-test rig for soft elastic cylinders under surface tension.
//!
//! The physics ([`physics`]) knows nothing about ROS, recording or visualisation; those are thin
//! adapters around it: [`ros`] is the ROS 2 graph (rig and solver nodes), [`plot`] draws the
//! figures of the paper from the models, [`viz`] draws the rig's topics in the Rerun viewer
//! (the SDK behind the `rerun` feature).
//!
//! ```
//! use stretch_rig::physics::theory::Theory;
//!
//! // Gamma = gamma / (mu a) = 10: a bead (lambda1) and a string (lambda2) coexist at T*.
//! let theory = Theory::new(10.0)?;
//! let phases = theory.coexistence().expect("Gamma = 10 > sqrt(32) phase-separates");
//! assert!((phases.lambda1 - 0.353142).abs() < 1e-6 && (phases.lambda2 - 4.495079).abs() < 1e-6);
//! assert!((phases.tension - 9.162213).abs() < 1e-6); // in pi mu a^2
//! # Ok::<(), stretch_rig::physics::theory::TheoryError>(())
//! ```

pub mod numfmt;
pub mod physics;
pub mod plot;
pub mod record;
pub mod report;
pub mod ros;
pub mod scene;
pub mod viz;
