//! A node's parameters on the six ROS 2 parameter services (`ros2 param list|get|set|describe`,
//! rclpy's parameter client), served here from [`crate::rig::params`]' definitions: a set on the
//! running node is checked against its definition (type, range) and refused with its reason when
//! the parameter is read-only; a taken value is published on `/parameter_events` and handed to
//! the node through [`ParamChanges`], which applies it at the moment the definition names.
//!
//! Why not ros2-client's own parameter services (`NodeOptions::start_parameter_services`):
//! ros2-client 0.12.1 answers `describe_parameters` from its store of values only
//! (`ParameterStore::describe` -> `ParameterDescriptor::from_value`): the type, the description
//! "(description missing, not implemented)", `read_only: false`, no range, and nothing in its API
//! declares a descriptor. Its six servers start together inside its spinner, so one of them
//! cannot be replaced (a second `describe_parameters` server would answer each request twice).
//! So the node starts none of them and this module serves all six, with ros2-client's own
//! `rcl_interfaces` types and servers; `get`, `set` and `list` behave as before (rclcpp's
//! semantics), `describe` answers each parameter's description, range and read-only flag.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, mpsc};

use futures::StreamExt;
use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces::{
    DescribeParametersRequest, DescribeParametersResponse, GetParameterTypesRequest,
    GetParameterTypesResponse, GetParametersRequest, GetParametersResponse, ListParametersRequest,
    ListParametersResponse, ListParametersResult, SetParametersAtomicallyResponse, SetParametersRequest,
    SetParametersResponse,
};
use ros2_client::{Context, Name, Node, NodeOptions, Publisher, Server, ServiceMapping, ServiceTypeName};

use super::{RosError, service_qos};
use crate::rig::params::{Declared, OnSet, ParamDef, ParamType, ParamValue};

/// ROS 2's `use_sim_time`, on every node: read-only here (the rig has no `/clock`; stamps come
/// from the system clock).
const USE_SIM_TIME: ParamDef = ParamDef {
    name: "use_sim_time",
    flag: "",
    scene_key: "",
    kind: ParamType::Bool,
    description: "Stamp with the simulated time of /clock (not supported: the rig has no /clock)",
    range: None,
    above_min: false,
    on_set: OnSet::Refused("the nodes stamp with the system clock"),
};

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

/// A node's parameters: their definitions and current values, and where taken changes go.
struct Store {
    values: Mutex<BTreeMap<&'static str, (ParamDef, ParamValue)>>,
    taken: Mutex<mpsc::Sender<(ParamDef, ParamValue)>>,
}

impl Store {
    fn get(&self, name: &str) -> Option<(ParamDef, ParamValue)> {
        self.values.lock().unwrap_or_else(|e| e.into_inner()).get(name).cloned()
    }

    /// `value` for `name` as it would be taken, or why it is refused (undeclared, wrong type, out
    /// of range, read-only).
    fn check(&self, name: &str, value: &raw::ParameterValue) -> Result<(ParamDef, ParamValue), String> {
        let Some((def, _)) = self.get(name) else {
            return Err(format!("Setting undeclared parameter '{name}' is not allowed."));
        };
        let value = from_raw(value).ok_or_else(|| format!("{name}: that type is not a value of it"))?;
        let value = def.check(&value)?;
        match def.on_set {
            OnSet::Refused(reason) => Err(format!("{name} is read-only while the node runs: {reason}")),
            OnSet::Takes(_) => Ok((def, value)),
        }
    }

    /// Stores checked values and hands them to the node; the parameter event of the change.
    fn take(&self, checked: Vec<(ParamDef, ParamValue)>) -> Vec<raw::Parameter> {
        let mut values = self.values.lock().unwrap_or_else(|e| e.into_inner());
        let taken = self.taken.lock().unwrap_or_else(|e| e.into_inner());
        checked
            .into_iter()
            .map(|(def, value)| {
                values.insert(def.name, (def, value.clone()));
                let _ = taken.send((def, value.clone()));
                raw::Parameter { name: def.name.to_owned(), value: to_raw(&value) }
            })
            .collect()
    }

    /// Answers `ListParameters` as rclcpp does: with no `prefixes`, the names with fewer than
    /// `depth` dots (0: any); else the names equal to a prefix or below `prefix.` within `depth`
    /// more levels; `prefixes` are the listed names' namespaces.
    fn list(&self, prefixes: &[String], depth: u64) -> ListParametersResult {
        let within = |s: &str| depth == 0 || (s.matches('.').count() as u64) < depth;
        let mut result = ListParametersResult { names: vec![], prefixes: vec![] };
        for name in self.values.lock().unwrap_or_else(|e| e.into_inner()).keys() {
            let listed = (prefixes.is_empty() && within(name))
                || prefixes.iter().any(|prefix| {
                    *name == prefix.as_str()
                        || name
                            .strip_prefix(prefix.as_str())
                            .and_then(|rest| rest.strip_prefix('.'))
                            .is_some_and(|rest| within(&format!(".{rest}")))
                });
            if listed {
                result.names.push((*name).to_owned());
                if let Some((namespace, _)) = name.rsplit_once('.')
                    && !result.prefixes.iter().any(|p| p == namespace)
                {
                    result.prefixes.push(namespace.to_owned());
                }
            }
        }
        result
    }
}

fn type_code(kind: ParamType) -> u8 {
    match kind {
        ParamType::Double => raw::ParameterType::DOUBLE,
        ParamType::Integer => raw::ParameterType::INTEGER,
        ParamType::Bool => raw::ParameterType::BOOL,
        ParamType::String => raw::ParameterType::STRING,
    }
}

fn to_raw(value: &ParamValue) -> raw::ParameterValue {
    use ros2_client::ParameterValue as P;
    raw::ParameterValue::from(match value {
        ParamValue::Double(v) => P::Double(*v),
        ParamValue::Integer(v) => P::Integer(*v),
        ParamValue::Bool(v) => P::Boolean(*v),
        ParamValue::String(v) => P::String(v.clone()),
    })
}

fn from_raw(value: &raw::ParameterValue) -> Option<ParamValue> {
    use ros2_client::ParameterValue as P;
    Some(match P::from(value.clone()) {
        P::Double(v) => ParamValue::Double(v),
        P::Integer(v) => ParamValue::Integer(v),
        P::Boolean(v) => ParamValue::Bool(v),
        P::String(v) => ParamValue::String(v),
        _ => return None,
    })
}

/// What `describe_parameters` answers for `def`: its type, description, range (ROS 2 ranges are
/// closed: an open lower end is said in `additional_constraints`) and read-only flag.
pub fn descriptor(def: &ParamDef) -> raw::ParameterDescriptor {
    let (mut floating_point_range, mut integer_range) = (vec![], vec![]);
    match (def.kind, def.range) {
        (ParamType::Double, Some((from_value, to_value))) => {
            floating_point_range.push(raw::FloatingPointRange { from_value, to_value, step: 0.0 })
        }
        (ParamType::Integer, Some((lo, hi))) => {
            integer_range.push(raw::IntegerRange { from_value: lo as i64, to_value: hi as i64, step: 1 })
        }
        _ => {}
    }
    let mut constraints = match def.on_set {
        OnSet::Refused(reason) => format!("read-only while the node runs: {reason}"),
        OnSet::Takes(when) => format!("a new value is taken {when}"),
    };
    if let (true, Some((lo, _))) = (def.above_min, def.range) {
        constraints = format!("{} excluded; {constraints}", crate::numfmt::Short(lo));
    }
    raw::ParameterDescriptor {
        name: def.name.to_owned(),
        r#type: type_code(def.kind),
        description: def.description.to_owned(),
        additional_constraints: constraints,
        read_only: def.read_only(),
        dynamic_typing: false,
        floating_point_range,
        integer_range,
    }
}

/// The descriptor of a name the node does not have (as rclcpp: type NOT_SET).
fn unknown_descriptor(name: &str) -> raw::ParameterDescriptor {
    raw::ParameterDescriptor {
        name: name.to_owned(),
        r#type: raw::ParameterType::NOT_SET,
        description: String::new(),
        additional_constraints: String::new(),
        read_only: true,
        dynamic_typing: false,
        floating_point_range: vec![],
        integer_range: vec![],
    }
}

/// What [`node_options`] gives beside the options: the taken changes, and [`serve`](Self::serve).
pub struct ParamRuntime {
    pub changes: ParamChanges,
    store: Arc<Store>,
}

/// Node options for a node with parameters: ros2-client's parameter services off (this module
/// serves them, see the module header), and the runtime that serves `declared`.
pub fn node_options(declared: &Declared) -> (NodeOptions, ParamRuntime) {
    let (sender, receiver) = mpsc::channel();
    let values = declared
        .iter()
        .cloned()
        .chain([(USE_SIM_TIME, ParamValue::Bool(false))])
        .map(|(def, value)| (def.name, (def, value)))
        .collect();
    let store = Arc::new(Store { values: Mutex::new(values), taken: Mutex::new(sender) });
    (
        NodeOptions::new().start_parameter_services(false),
        ParamRuntime { changes: ParamChanges { receiver }, store },
    )
}

/// The six servers, under the node's name (`/rig/solver/get_parameters`, ...).
struct Servers {
    get: Server<GetParametersRequest, GetParametersResponse>,
    types: Server<GetParameterTypesRequest, GetParameterTypesResponse>,
    set: Server<SetParametersRequest, SetParametersResponse>,
    set_atomically: Server<SetParametersRequest, SetParametersAtomicallyResponse>,
    list: Server<ListParametersRequest, ListParametersResponse>,
    describe: Server<DescribeParametersRequest, DescribeParametersResponse>,
}

fn server<Req, Resp>(node: &mut Node, name: &str, service_type: &str) -> Result<Server<Req, Resp>, RosError>
where
    Req: ros2_client::Message + Clone + 'static,
    Resp: ros2_client::Message + 'static,
{
    let node_name = node.fully_qualified_name();
    let service = Name::new(&node_name, name)
        .map_err(|source| RosError::TopicName { name: format!("{node_name}/{name}"), source })?;
    node.create_server(
        ServiceMapping::Enhanced,
        &service,
        &ServiceTypeName::new("rcl_interfaces", service_type),
        service_qos(),
        service_qos(),
    )
    .map_err(|e| RosError::dds(&format!("creating the {name} service"), e))
}

impl ParamRuntime {
    /// Starts serving the parameters on `node` (right after [`super::SpinningNode::start_with`],
    /// so a set from then on is a change of the running node), on a task of the current runtime
    /// that ends with the node's spinner.
    pub fn serve(&self, context: &Context, node: &mut Node) -> Result<(), RosError> {
        let servers = Servers {
            get: server(node, "get_parameters", "GetParameters")?,
            types: server(node, "get_parameter_types", "GetParameterTypes")?,
            set: server(node, "set_parameters", "SetParameters")?,
            set_atomically: server(node, "set_parameters_atomically", "SetParametersAtomically")?,
            list: server(node, "list_parameters", "ListParameters")?,
            describe: server(node, "describe_parameters", "DescribeParameters")?,
        };
        let events: Publisher<raw::ParameterEvent> = node
            .create_publisher(&context.get_parameter_events_topic(), None)
            .map_err(|e| RosError::dds("creating the parameter event publisher", e))?;
        // Its channel closes when the node and its spinner are gone: the task (and its servers)
        // end then.
        let status = node.status_receiver();
        let spinner_gone = async move {
            match status {
                Some(status) => while status.recv().await.is_ok() {},
                None => std::future::pending().await,
            }
        };
        let store = Arc::clone(&self.store);
        let node_name = node.fully_qualified_name();
        tokio::spawn(async move {
            let publish = |changed: Vec<raw::Parameter>| {
                if changed.is_empty() {
                    return;
                }
                let event = raw::ParameterEvent {
                    stamp: ros2_client::builtin_interfaces::Time::now(),
                    node: node_name.clone(),
                    new_parameters: vec![],
                    changed_parameters: changed,
                    deleted_parameters: vec![],
                };
                if let Err(e) = events.publish(event) {
                    log::warn!("ros: could not publish a parameter event: {e:?}");
                }
            };
            serve_requests(&store, &servers, spinner_gone, publish).await;
            drop(servers);
        });
        Ok(())
    }
}

/// Answers one request on `server` with `respond`'s response (a request that cannot be read, or
/// an answer that cannot be sent, is logged and skipped).
async fn answer<Req, Resp>(
    server: &Server<Req, Resp>,
    request: ros2_client::ReadResult<(ros2_client::RmwRequestId, Req)>,
    respond: impl FnOnce(Req) -> Resp,
) where
    Req: ros2_client::Message + Clone + 'static,
    Resp: ros2_client::Message + 'static,
{
    match request {
        Ok((id, request)) => {
            if let Err(e) = server.async_send_response(id, respond(request)).await {
                log::warn!("ros: a parameter answer was not sent: {e:?}");
            }
        }
        Err(e) => log::warn!("ros: an unreadable parameter request: {e:?}"),
    }
}

async fn serve_requests(
    store: &Store,
    servers: &Servers,
    spinner_gone: impl std::future::Future<Output = ()>,
    publish: impl Fn(Vec<raw::Parameter>),
) {
    let mut spinner_gone = std::pin::pin!(spinner_gone);
    let mut get = servers.get.receive_request_stream();
    let mut types = servers.types.receive_request_stream();
    let mut set = servers.set.receive_request_stream();
    let mut set_atomically = servers.set_atomically.receive_request_stream();
    let mut list = servers.list.receive_request_stream();
    let mut describe = servers.describe.receive_request_stream();
    // A set takes its checked values, or answers the refusal's reason.
    let take = |checked: Result<Vec<(ParamDef, ParamValue)>, String>| -> raw::SetParametersResult {
        checked.map(|checked| publish(store.take(checked))).into()
    };
    loop {
        tokio::select! {
            () = &mut spinner_gone => break,
            Some(request) = get.next() => answer(&servers.get, request, |request| {
                let value = |name: &String| match store.get(name) {
                    Some((_, value)) => to_raw(&value),
                    None => ros2_client::ParameterValue::NotSet.into(),
                };
                GetParametersResponse { values: request.names.iter().map(value).collect() }
            }).await,
            Some(request) = types.next() => answer(&servers.types, request, |request| {
                let code = |name: &String| {
                    store.get(name).map_or(raw::ParameterType::NOT_SET, |(def, _)| type_code(def.kind))
                };
                GetParameterTypesResponse { values: request.names.iter().map(code).collect() }
            }).await,
            Some(request) = set.next() => answer(&servers.set, request, |request| {
                // One by one: each is taken or refused on its own.
                let results = request
                    .parameter
                    .iter()
                    .map(|p| take(store.check(&p.name, &p.value).map(|checked| vec![checked])))
                    .collect();
                SetParametersResponse { results }
            }).await,
            Some(request) = set_atomically.next() => answer(&servers.set_atomically, request, |request| {
                // All or nothing: every value is checked before any is taken.
                let checked = request.parameter.iter().map(|p| store.check(&p.name, &p.value)).collect();
                SetParametersAtomicallyResponse { result: take(checked) }
            }).await,
            Some(request) = list.next() => answer(&servers.list, request, |request| {
                ListParametersResponse { result: store.list(&request.prefixes, request.depth) }
            }).await,
            Some(request) = describe.next() => answer(&servers.describe, request, |request| {
                let describe = |name: &String| {
                    store.get(name).map_or_else(|| unknown_descriptor(name), |(def, _)| descriptor(&def))
                };
                DescribeParametersResponse { values: request.names.iter().map(describe).collect() }
            }).await,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::params::{GAMMA, MAX_JUMP_RATIO, RADIAL};

    fn store() -> (Store, mpsc::Receiver<(ParamDef, ParamValue)>) {
        let (sender, receiver) = mpsc::channel();
        let values = [(GAMMA, ParamValue::Double(10.0)), (MAX_JUMP_RATIO, ParamValue::Double(8.0))]
            .into_iter()
            .map(|(def, value)| (def.name, (def, value)))
            .collect();
        (Store { values: Mutex::new(values), taken: Mutex::new(sender) }, receiver)
    }

    #[test]
    fn descriptors_carry_the_range_the_read_only_flag_and_the_description() {
        let gamma = descriptor(&GAMMA);
        assert_eq!((gamma.r#type, gamma.read_only), (raw::ParameterType::DOUBLE, true));
        assert_eq!(gamma.description, GAMMA.description);
        let range = &gamma.floating_point_range[0];
        assert_eq!((range.from_value, range.to_value), GAMMA.range.unwrap());
        assert!(gamma.additional_constraints.starts_with("0 excluded; read-only while the node runs"));
        let ratio = descriptor(&MAX_JUMP_RATIO);
        assert!(!ratio.read_only && ratio.additional_constraints.contains("taken from the next command on"));
        let radial = descriptor(&RADIAL);
        assert!(radial.floating_point_range.is_empty());
        assert_eq!((radial.integer_range[0].from_value, radial.integer_range[0].step), (1, 1));
    }

    #[test]
    fn a_set_is_checked_taken_and_handed_over_or_refused_with_its_reason() {
        let (store, taken) = store();
        let double = |v: f64| to_raw(&ParamValue::Double(v));
        assert!(
            store
                .check("gamma", &double(12.0))
                .unwrap_err()
                .contains("gamma is read-only while the node runs")
        );
        assert_eq!(
            store.check("max_jump_ratio", &double(0.5)).unwrap_err(),
            "max_jump_ratio must be in (1, 1e200], got 0.5"
        );
        assert!(store.check("nope", &double(1.0)).unwrap_err().contains("undeclared parameter 'nope'"));
        // An integer for a double parameter is taken as the double (as YAML writes 4 for 4.0).
        let checked = store.check("max_jump_ratio", &to_raw(&ParamValue::Integer(4))).unwrap();
        let event = store.take(vec![checked]);
        assert_eq!(event[0].name, "max_jump_ratio");
        assert_eq!(store.get("max_jump_ratio").unwrap().1, ParamValue::Double(4.0));
        assert_eq!(taken.try_recv().unwrap().1, ParamValue::Double(4.0));
    }

    #[test]
    fn listing_follows_rclcpp() {
        let (store, _) = store();
        assert_eq!(store.list(&[], 0).names, ["gamma", "max_jump_ratio"]);
        assert_eq!(store.list(&["gamma".into()], 0).names, ["gamma"]);
        assert!(store.list(&["gam".into()], 0).names.is_empty());
    }
}
