//! The rig without a transport: what a tensile test is made of between the physics and the
//! ROS 2 graph. [`protocol`] turns a protocol into the list of commands (each a stretch or a tension),
//! [`core`] answers one command with one quasi-static step of a
//! [`RigModel`](crate::physics::model::RigModel) (one session, a cylinder, per rig),
//! [`messages`] is the data the two exchange, [`model`] says which model the solver runs (its
//! options, defaults and limits), [`material`] which law its cylinder is made of, and
//! [`options`] holds how the rig waits.
//!
//! Nothing here knows about DDS, bags or the viewer: [`crate::ros`] puts the core and the
//! protocol on the graph, and the report runs the same core in-process.

pub mod core;
pub mod material;
pub mod messages;
pub mod model;
pub mod options;
pub mod params;
pub mod protocol;
