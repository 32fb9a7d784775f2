//! The application: what the commands do, as library code testable without the command line.
//! [`graph`] makes a validated scene ready to run and resolves it into node configurations;
//! [`run`] wires its solver, rig, recorder and Rerun bridge in this process, [`launch`] runs the
//! solver and the rig as supervised child processes; [`nodes`] runs one node per process;
//! [`report`] gathers a report's answers (from a bag, or the models in this process); [`bench`]
//! measures the graph's round trip. Errors are [`AppError`], whose kind decides the exit status.

pub mod bench;
pub mod console;
pub mod csv;
pub mod error;
pub mod graph;
pub mod launch;
pub mod nodes;
pub mod report;
pub mod run;
pub mod summary;

pub use error::AppError;
