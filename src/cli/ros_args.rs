//! `--ros-args` on the node subcommands, as `ros2 run` passes them: the remapping rules a ROS 2
//! user reaches for first — `-r __ns:=/NS` (the namespace) and `-r __node:=NAME` (the node name)
//! — are rewritten into this CLI's own options before clap sees the command line
//! (`--namespace`, `--solver-name` / `--rig-name`). Everything else a ROS 2 launch file may pass
//! (topic remaps, `-p` parameters, `--log-level`, ...) is refused with a message naming it,
//! rather than silently ignored.

use std::ffi::OsString;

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
    while let Some(arg) = rest.next() {
        let arg = arg.to_str().ok_or("--ros-args: arguments must be UTF-8")?;
        match arg {
            // `--` ends the ROS arguments; what follows is this program's again.
            "--" => {
                out.extend(rest.cloned());
                break;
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
                    "--ros-args: '{other}' is not supported (only -r/--remap __ns:=NS and __node:=NAME)"
                ));
            }
        }
    }
    Ok(out)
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
    fn everything_else_is_refused_by_name() {
        for (line, needle) in [
            ("stretch-rig solver --ros-args -p gamma:=8", "'-p'"),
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
