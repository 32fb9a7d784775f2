//! stretch-rig: a virtual tensile-test rig for soft elastic cylinders under surface tension.
//!
//! The layers, each using only those before it:
//!
//! * [`physics`]: the theory, the continuum wall, the 1-D wall model and the FEM;
//! * [`rig`]: the test without a transport: stretch protocols, the solver core that answers a
//!   command, its sessions, the messages and the rig's waits;
//! * [`ros`]: the ROS 2 nodes (rig and solver) and their messages on the wire;
//! * [`record`] (MCAP bags) and [`viz`] (the Rerun viewer; the SDK behind the `rerun` feature);
//! * [`scene`]: a run described as typed, validated TOML;
//! * [`app`]: the `run` and `launch` graphs wired from a scene, child processes supervised;
//!
//! beside them [`plot`] draws the paper's figures from the models and [`report`] compares a
//! run with the theory (on [`rig`], without ROS). The binary's `cli` parses the command line
//! into these types and calls [`app`].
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

pub mod app;
pub mod numfmt;
pub mod physics;
pub mod plot;
pub mod record;
pub mod report;
pub mod rig;
pub mod ros;
pub mod scene;
pub mod viz;
