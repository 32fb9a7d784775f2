//! stretch-rig: a virtual tensile-test rig for soft elastic cylinders under surface tension.
//!
//! The physics ([`physics`]) knows nothing about ROS, recording or visualisation; those are thin
//! adapters around it: [`ros`] is the ROS 2 graph (rig and solver nodes), [`plot`] draws the
//! figures of the paper from the models.

pub mod physics;
pub mod plot;
pub mod record;
pub mod ros;
