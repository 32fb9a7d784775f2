//! A node's parameters on ros2-client's parameter services (`ros2 param list|get|set|describe`,
//! rclpy's parameter client): the node declares [`crate::rig::params`]' definitions with their
//! values at start; a set on the running node is checked against the definition (type, range)
//! and refused with its reason when the parameter is read-only; a taken value is handed to the
//! node through [`ParamChanges`], which applies it at the moment the definition names.
//!
//! ros2-client 0.12 answers `describe_parameters` with a generic descriptor (type only): the
//! description, range and read-only flag of each parameter are enforced here and documented
//! (docs/ros.md, `--help`), not served.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;

use ros2_client::NodeOptions;
use ros2_client::parameters::ParameterValue;

use crate::rig::params::{Declared, ParamDef, ParamValue};

fn to_ros(value: &ParamValue) -> ParameterValue {
    match value {
        ParamValue::Double(v) => ParameterValue::Double(*v),
        ParamValue::Integer(v) => ParameterValue::Integer(*v),
        ParamValue::Bool(v) => ParameterValue::Boolean(*v),
        ParamValue::String(v) => ParameterValue::String(v.clone()),
    }
}

fn from_ros(value: &ParameterValue) -> Option<ParamValue> {
    Some(match value {
        ParameterValue::Double(v) => ParamValue::Double(*v),
        ParameterValue::Integer(v) => ParamValue::Integer(*v),
        ParameterValue::Boolean(v) => ParamValue::Bool(*v),
        ParameterValue::String(v) => ParamValue::String(v.clone()),
        _ => return None,
    })
}

/// The values set on the running node and taken, in order, for the node to apply.
pub struct ParamChanges {
    receiver: mpsc::Receiver<(ParamDef, ParamValue)>,
}

impl ParamChanges {
    /// The changes taken since the last call.
    pub fn take(&self) -> Vec<(ParamDef, ParamValue)> {
        self.receiver.try_iter().collect()
    }
}

/// What [`node_options`] gives beside the options: the taken changes and the switch that makes
/// later sets run-time sets.
pub struct ParamRuntime {
    pub changes: ParamChanges,
    running: Arc<AtomicBool>,
}

impl ParamRuntime {
    /// Call once the node is created: from now on a set is a change of the running node.
    pub fn node_started(&self) {
        self.running.store(true, Ordering::SeqCst);
    }
}

/// Node options that declare `declared` and start the parameter services, with the checks of a
/// set (the value's type and range; a read-only parameter is refused once the node runs).
pub fn node_options(declared: &Declared) -> (NodeOptions, ParamRuntime) {
    let defs: Vec<ParamDef> = declared.iter().map(|(def, _)| *def).collect();
    let running = Arc::new(AtomicBool::new(false));
    let (sender, receiver) = mpsc::channel();
    let mut options = NodeOptions::new().start_parameter_services(true);
    for (def, value) in declared {
        options = options.declare_parameter(def.name, to_ros(value));
    }
    let validator_defs = defs.clone();
    let validator_running = Arc::clone(&running);
    let validator = move |name: &str, value: &ParameterValue| -> Result<(), String> {
        // use_sim_time and the like are ros2-client's own.
        let Some(def) = validator_defs.iter().find(|d| d.name == name) else { return Ok(()) };
        let value = from_ros(value).ok_or_else(|| format!("{name}: an array is not a value of it"))?;
        def.check(&value)?;
        match def.on_set {
            crate::rig::params::OnSet::Refused(reason) if validator_running.load(Ordering::SeqCst) => {
                Err(format!("{name} is read-only while the node runs: {reason}"))
            }
            _ => Ok(()),
        }
    };
    let action_running = Arc::clone(&running);
    let sender = std::sync::Mutex::new(sender);
    let action = move |name: &str, value: &ParameterValue| -> Result<(), String> {
        if !action_running.load(Ordering::SeqCst) {
            return Ok(());
        }
        let Some(def) = defs.iter().find(|d| d.name == name) else { return Ok(()) };
        let value = from_ros(value).and_then(|v| def.check(&v).ok()).ok_or("not a value of it")?;
        let _ = sender.lock().unwrap_or_else(|e| e.into_inner()).send((*def, value));
        Ok(())
    };
    options = options.parameter_validator(Box::new(validator)).parameter_set_action(Box::new(action));
    (options, ParamRuntime { changes: ParamChanges { receiver }, running })
}
