//! `--ros-args` on the node subcommands, as `ros2 run` passes them, rewritten into this CLI's own
//! options before clap sees the command line, so each is checked exactly as its flag:
//!
//! * `-r __ns:=/NS` and `-r __node:=NAME` (remapping the namespace and the node name) become
//!   `--namespace` and `--solver-name` / `--rig-name`;
//! * `-p NAME:=VALUE` and `--params-file FILE.yaml` (ROS 2 parameters, see
//!   `stretch_rig::rig::params`) become the parameter's flag (`-p gamma:=8` is `--gamma 8`); a
//!   params file's entries apply to the node they name (`/rig/solver:`, `solver:`, `/**:` or
//!   `/**/solver:`, each with `ros__parameters:`), `-p` after the file wins over it.
//!
//! Everything else a ROS 2 launch file may pass (topic remaps, `--log-level`, ...) is refused
//! with a message naming it, rather than silently ignored (`RUST_LOG` sets the log levels).

use std::ffi::OsString;

use stretch_rig::rig::params::{ParamDef, ParamType, ParamValue, for_subcommand};

/// The node-name option of each subcommand that runs exactly one named node.
fn node_name_option(subcommand: &str) -> Option<&'static str> {
    match subcommand {
        "solver" => Some("--solver-name"),
        "rig" => Some("--rig-name"),
        _ => None,
    }
}

/// Subcommands that start ROS 2 nodes (and so accept `__ns`).
const NODE_SUBCOMMANDS: [&str; 6] = ["solver", "rig", "run", "launch", "record", "play"];

/// Rewrites `... --ros-args -r __ns:=/x -r __node:=y [--] ...` into `--namespace /x
/// --<node>-name y`; the command line is returned unchanged without `--ros-args`.
pub fn expand(args: Vec<OsString>) -> Result<Vec<OsString>, String> {
    let Some(start) = args.iter().position(|a| a == "--ros-args") else {
        return Ok(args);
    };
    let subcommand =
        args.iter().skip(1).take(start - 1).find_map(|a| a.to_str().filter(|s| !s.starts_with('-')));
    let subcommand = match subcommand {
        Some(s) if NODE_SUBCOMMANDS.contains(&s) => s.to_owned(),
        Some(s) => return Err(format!("--ros-args: `{s}` starts no ROS 2 node")),
        None => return Err("--ros-args must follow a node subcommand (solver, rig, run, ...)".into()),
    };
    let mut out: Vec<OsString> = args[..start].to_vec();
    let mut rest = args[start + 1..].iter();
    // Parameters in the order given (a params file's at its place), each NAME and VALUE.
    let mut parameters: Vec<(String, ParamValue)> = Vec::new();
    let mut tail: Vec<OsString> = Vec::new();
    while let Some(arg) = rest.next() {
        let arg = arg.to_str().ok_or("--ros-args: arguments must be UTF-8")?;
        match arg {
            // `--` ends the ROS arguments; what follows is this program's again.
            "--" => {
                tail.extend(rest.cloned());
                break;
            }
            "-p" | "--param" => {
                let rule = rest
                    .next()
                    .and_then(|r| r.to_str())
                    .ok_or_else(|| format!("--ros-args: {arg} needs NAME:=VALUE"))?;
                let (name, value) = rule
                    .split_once(":=")
                    .ok_or_else(|| format!("--ros-args: parameter '{rule}' is not NAME:=VALUE"))?;
                parameters.push((name.to_owned(), yaml_scalar(value)?));
            }
            "--params-file" => {
                let path = rest.next().ok_or("--ros-args: --params-file needs a FILE")?;
                params_file(std::path::Path::new(path), &subcommand, &mut parameters, &out)?;
            }
            "-r" | "--remap" => {
                let rule = rest
                    .next()
                    .and_then(|r| r.to_str())
                    .ok_or_else(|| format!("--ros-args: {arg} needs a rule FROM:=TO"))?;
                let (from, to) = rule
                    .split_once(":=")
                    .ok_or_else(|| format!("--ros-args: remapping rule '{rule}' is not FROM:=TO"))?;
                match from {
                    "__ns" => out.extend(["--namespace".into(), to.into()]),
                    "__node" | "__name" => match node_name_option(&subcommand) {
                        Some(option) => out.extend([option.into(), to.into()]),
                        None => {
                            return Err(format!(
                                "--ros-args: `{subcommand}` runs several nodes; `{from}:=` renames one node \
                                 (use solver or rig, or their --*-name options)"
                            ));
                        }
                    },
                    _ => {
                        return Err(format!(
                            "--ros-args: remapping '{rule}' is not supported (only __ns:= and __node:=; the \
                             topics are fixed relative to the namespace)"
                        ));
                    }
                }
            }
            other => {
                return Err(format!(
                    "--ros-args: '{other}' is not supported (only -r/--remap __ns:=NS and __node:=NAME, \
                     -p NAME:=VALUE and --params-file FILE)"
                ));
            }
        }
    }
    let defs = for_subcommand(&subcommand);
    // A later value of a parameter wins (as in ROS 2), at the place of its first.
    let mut last: Vec<(String, ParamValue)> = Vec::new();
    for (name, value) in parameters {
        match last.iter_mut().find(|(n, _)| *n == name) {
            Some(entry) => entry.1 = value,
            None => last.push((name, value)),
        }
    }
    for (name, value) in last {
        let def = defs.iter().find(|d| d.name == name).ok_or_else(|| {
            let names: Vec<&str> = defs.iter().map(|d| d.name).collect();
            format!("--ros-args: `{subcommand}` has no parameter '{name}' (it has: {})", names.join(", "))
        })?;
        out.extend(as_flag(def, &value)?);
    }
    out.extend(tail);
    Ok(out)
}

/// A parameter value as `ros2 run` reads it: a YAML scalar (`8` an integer, `8.0` a double,
/// `true` a bool, anything else a string).
fn yaml_scalar(text: &str) -> Result<ParamValue, String> {
    let value: serde_yaml_ng::Value =
        serde_yaml_ng::from_str(text).map_err(|e| format!("--ros-args: '{text}' is not a value: {e}"))?;
    from_yaml(&value).ok_or_else(|| format!("--ros-args: '{text}' is not a single value"))
}

fn from_yaml(value: &serde_yaml_ng::Value) -> Option<ParamValue> {
    use serde_yaml_ng::Value;
    Some(match value {
        Value::Bool(b) => ParamValue::Bool(*b),
        Value::Number(n) => match n.as_i64() {
            Some(i) => ParamValue::Integer(i),
            None => ParamValue::Double(n.as_f64()?),
        },
        Value::String(s) => ParamValue::String(s.clone()),
        _ => return None,
    })
}

/// The flag (and its value) that sets `def` to `value`.
fn as_flag(def: &ParamDef, value: &ParamValue) -> Result<Vec<OsString>, String> {
    let value = def.typed(value).map_err(|e| format!("--ros-args: {e}"))?;
    Ok(match (def.kind, &value) {
        // `--no-X` for false, nothing (the default) for true.
        (ParamType::Bool, ParamValue::Bool(on)) => {
            if *on {
                vec![]
            } else {
                vec![def.flag.into()]
            }
        }
        _ => vec![def.flag.into(), value.to_string().into()],
    })
}

/// The node names a params file's keys may use for the nodes of `subcommand`, given the
/// namespace and names on the command line so far (`argv`).
fn node_keys(subcommand: &str, argv: &[OsString]) -> Vec<String> {
    let after = |flag: &str| {
        argv.iter()
            .rposition(|a| a == flag)
            .and_then(|i| argv.get(i + 1))
            .and_then(|v| v.to_str())
            .map(str::to_owned)
    };
    let namespace = after("--namespace").unwrap_or_else(|| stretch_rig::ros::DEFAULT_NAMESPACE.to_owned());
    let namespace = format!("/{}", namespace.trim_matches('/'));
    let mut names = Vec::new();
    if matches!(subcommand, "solver" | "run" | "launch") {
        names
            .push(after("--solver-name").unwrap_or_else(|| stretch_rig::ros::DEFAULT_SOLVER_NODE.to_owned()));
    }
    if matches!(subcommand, "rig" | "run" | "launch") {
        names.push(after("--rig-name").unwrap_or_else(|| stretch_rig::ros::DEFAULT_RIG_NODE.to_owned()));
    }
    let mut keys = vec!["/**".to_owned()];
    for name in names {
        let full = if namespace == "/" { format!("/{name}") } else { format!("{namespace}/{name}") };
        keys.extend([format!("/**/{name}"), name, full]);
    }
    keys
}

/// The entries of a ROS 2 params file (`NODE: {ros__parameters: {NAME: VALUE}}`) for this
/// subcommand's nodes, appended to `parameters` in file order.
fn params_file(
    path: &std::path::Path,
    subcommand: &str,
    parameters: &mut Vec<(String, ParamValue)>,
    argv: &[OsString],
) -> Result<(), String> {
    use serde_yaml_ng::Value;
    let shown = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| format!("--params-file {shown}: {e}"))?;
    let file: Value = serde_yaml_ng::from_str(&text).map_err(|e| format!("--params-file {shown}: {e}"))?;
    let Value::Mapping(nodes) = file else {
        return Err(format!("--params-file {shown}: not a mapping of node names (e.g. `/rig/solver:`)"));
    };
    let keys = node_keys(subcommand, argv);
    for (node, entry) in &nodes {
        let node = node.as_str().ok_or_else(|| format!("--params-file {shown}: a node key is not a name"))?;
        if !keys.iter().any(|k| k == node) {
            continue;
        }
        let values = entry
            .get("ros__parameters")
            .and_then(Value::as_mapping)
            .ok_or_else(|| format!("--params-file {shown}: `{node}` has no `ros__parameters:` mapping"))?;
        for (name, value) in values {
            let name = name
                .as_str()
                .ok_or_else(|| format!("--params-file {shown}: a parameter name is not text"))?;
            let value = from_yaml(value)
                .ok_or_else(|| format!("--params-file {shown}: {node}: {name} is not a single value"))?;
            parameters.push((name.to_owned(), value));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn expand_str(line: &str) -> Result<Vec<String>, String> {
        let args = line.split_whitespace().map(OsString::from).collect();
        expand(args).map(|v| v.into_iter().map(|a| a.into_string().unwrap()).collect())
    }

    #[test]
    fn namespace_and_node_name_become_options() {
        assert_eq!(
            expand_str("stretch-rig solver --gamma 8 --ros-args -r __ns:=/lab -r __node:=fem_solver")
                .unwrap(),
            ["stretch-rig", "solver", "--gamma", "8", "--namespace", "/lab", "--solver-name", "fem_solver"]
        );
        assert_eq!(
            expand_str("stretch-rig rig --ros-args --remap __node:=r2 -- --protocol steps:1,2").unwrap(),
            ["stretch-rig", "rig", "--rig-name", "r2", "--protocol", "steps:1,2"]
        );
        assert_eq!(
            expand_str("stretch-rig run --ros-args -r __ns:=/a").unwrap(),
            ["stretch-rig", "run", "--namespace", "/a"]
        );
        assert_eq!(
            expand_str("stretch-rig theory --gamma 8").unwrap(),
            ["stretch-rig", "theory", "--gamma", "8"]
        );
    }

    #[test]
    fn parameters_become_their_flags() {
        assert_eq!(
            expand_str("stretch-rig solver --ros-args -p gamma:=8 -p model:=fem -p radial:=3 -p publish_profile:=false")
                .unwrap(),
            ["stretch-rig", "solver", "--gamma", "8", "--model", "fem", "--radial", "3", "--no-profile"]
        );
        assert_eq!(
            expand_str("stretch-rig rig --ros-args -p settle:=0.5 -- --protocol steps:1").unwrap(),
            ["stretch-rig", "rig", "--settle", "0.5", "--protocol", "steps:1"]
        );
        let dir = tempfile_dir();
        let file = dir.join("params.yaml");
        std::fs::write(
            &file,
            "/rig/solver:\n  ros__parameters:\n    gamma: 7.5\n    max_jump_ratio: 4\n\
             rig:\n  ros__parameters:\n    settle: 0.2\n/other/solver:\n  ros__parameters:\n    gamma: 99\n",
        )
        .unwrap();
        let line = format!("stretch-rig solver --ros-args --params-file {} -p gamma:=9", file.display());
        assert_eq!(
            expand_str(&line).unwrap(),
            ["stretch-rig", "solver", "--gamma", "9", "--max-jump-ratio", "4"]
        );
        let line = format!("stretch-rig run --ros-args --params-file {}", file.display());
        assert_eq!(
            expand_str(&line).unwrap(),
            ["stretch-rig", "run", "--gamma", "7.5", "--max-jump-ratio", "4", "--settle", "0.2"]
        );
        std::fs::write(&file, "solver:\n  gamma: 3\n").unwrap();
        let line = format!("stretch-rig solver --ros-args --params-file {}", file.display());
        assert!(expand_str(&line).unwrap_err().contains("no `ros__parameters:`"));
        let _ = std::fs::remove_dir_all(dir);
    }

    fn tempfile_dir() -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("stretch-rig-ros-args-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn everything_else_is_refused_by_name() {
        for (line, needle) in [
            ("stretch-rig solver --ros-args --log-level debug", "'--log-level'"),
            ("stretch-rig solver --ros-args -p nope:=8", "no parameter 'nope'"),
            ("stretch-rig solver --ros-args -p gamma:=abc", "gamma is a Double parameter"),
            ("stretch-rig solver --ros-args -p gamma", "not NAME:=VALUE"),
            ("stretch-rig run --ros-args -p radial:=3", "no parameter 'radial'"),
            ("stretch-rig solver --ros-args -r /rig/tension:=/t", "'/rig/tension:=/t'"),
            ("stretch-rig solver --ros-args -r __ns", "not FROM:=TO"),
            ("stretch-rig solver --ros-args -r", "needs a rule"),
            ("stretch-rig run --ros-args -r __node:=x", "several nodes"),
            ("stretch-rig theory --ros-args -r __ns:=/x", "starts no ROS 2 node"),
            ("stretch-rig --ros-args", "must follow a node subcommand"),
        ] {
            let error = expand_str(line).unwrap_err();
            assert!(error.contains(needle), "{line}: {error}");
        }
    }
}
