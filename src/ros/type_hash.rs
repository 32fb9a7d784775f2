//! REP-2011 type description hashes (`RIHS01_<sha256>`) of `ros2msg` definitions, as
//! `rosidl_generator_type_description` computes them at build time of an interface package.
//!
//! rosbag2 records the hash of every topic's type (`type_description_hash` in `metadata.yaml`,
//! `topic_type_hash` in the MCAP channel metadata) so a reader can tell whether its local
//! definition is the one the bag was written with. The hash covers the field names and types of
//! the type and of every type it references (transitively), not comments, constants or default
//! values:
//!
//! ```text
//! sha256( json.dumps({"type_description": T, "referenced_type_descriptions": [R sorted by name]},
//!                    separators=(", ", ": ")) )
//! T, R = {"type_name": "pkg/msg/Name", "fields": [{"name": n, "type": {"type_id": id,
//!         "capacity": c, "string_capacity": s, "nested_type_name": "pkg/msg/Sub" or ""}}]}
//! ```
//!
//! with the `type_id`s of `type_description_interfaces/msg/FieldType` (a sequence adds 144 to the
//! element's id, a bounded sequence 96, a fixed array 48). The input is the MCAP `ros2msg` schema
//! text: the type's .msg, then each dependency after a line of `=` and `MSG: pkg/Type`. Checked
//! against the `.json` files the Kilted build of `msg/` and of `std_msgs` ship (tests below, and
//! tests/ros_interop.rs against the installed files).

use std::collections::BTreeMap;

use sha2::{Digest, Sha256};

/// Why a definition could not be hashed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TypeHashError {
    #[error("type name '{0}' is not of the form pkg/msg/Name or pkg/Name")]
    BadTypeName(String),
    #[error("{type_name}: cannot read the field line '{line}'")]
    BadField { type_name: String, line: String },
    #[error("{type_name}: unknown field type '{field_type}' (no definition in the schema)")]
    UnknownType { type_name: String, field_type: String },
}

/// One field of a type description (without its default value, which the hash omits).
#[derive(Debug, Clone, PartialEq, Eq)]
struct Field {
    name: String,
    type_id: u32,
    capacity: u64,
    string_capacity: u64,
    nested_type_name: String,
}

/// `pkg/msg/Name` for `pkg/Name` or `pkg/msg/Name`.
fn full_type_name(name: &str) -> Result<String, TypeHashError> {
    let parts: Vec<&str> = name.split('/').collect();
    match parts[..] {
        [package, type_name] if !package.is_empty() && !type_name.is_empty() => {
            Ok(format!("{package}/msg/{type_name}"))
        }
        [package, "msg", type_name] if !package.is_empty() && !type_name.is_empty() => Ok(name.to_owned()),
        _ => Err(TypeHashError::BadTypeName(name.to_owned())),
    }
}

/// The `FieldType` id of a primitive .msg type (`None` for a nested type). In .msg, `byte` is
/// an IDL `octet` and `char` an IDL `uint8` (rosidl's .msg-to-IDL mapping).
fn primitive_type_id(base: &str) -> Option<u32> {
    Some(match base {
        "int8" => 2,
        "uint8" | "char" => 3,
        "int16" => 4,
        "uint16" => 5,
        "int32" => 6,
        "uint32" => 7,
        "int64" => 8,
        "uint64" => 9,
        "float32" => 10,
        "float64" => 11,
        "bool" => 15,
        "byte" => 16,
        "string" => 17,
        "wstring" => 18,
        _ => return None,
    })
}

/// Parses one field line's type token (`float64[]`, `string<=10`, `std_msgs/Header`,
/// `int32[3]`, `uint8[<=8]`) of a type in `package`.
fn parse_field_type(token: &str, package: &str) -> Option<(u32, u64, u64, String)> {
    let (base, array) = match token.find('[') {
        Some(open) => {
            let inner = token[open..].strip_prefix('[')?.strip_suffix(']')?;
            (&token[..open], Some(inner))
        }
        None => (token, None),
    };
    let (base, string_capacity) = match base.split_once("<=") {
        Some((b, bound)) => (b, Some(bound.parse::<u64>().ok()?)),
        None => (base, None),
    };
    let (mut type_id, nested) = match primitive_type_id(base) {
        Some(id) => (id, String::new()),
        None if string_capacity.is_some() => return None,
        None => {
            let nested = if base.contains('/') {
                full_type_name(base).ok()?
            } else if base == "Header" {
                "std_msgs/msg/Header".to_owned()
            } else {
                format!("{package}/msg/{base}")
            };
            (1, nested)
        }
    };
    if string_capacity.is_some() {
        // Bounded strings: FIELD_TYPE_BOUNDED_STRING / _WSTRING.
        type_id = match type_id {
            17 => 21,
            18 => 22,
            _ => return None,
        };
    }
    let capacity = match array {
        None => 0,
        Some("") => {
            type_id += 144;
            0
        }
        Some(inner) => match inner.strip_prefix("<=") {
            Some(bound) => {
                type_id += 96;
                bound.parse().ok()?
            }
            None => {
                type_id += 48;
                inner.parse().ok()?
            }
        },
    };
    Some((type_id, capacity, string_capacity.unwrap_or(0), nested))
}

/// The fields of one .msg text (comments, blank lines and constants skipped).
fn parse_fields(type_name: &str, text: &str) -> Result<Vec<Field>, TypeHashError> {
    let package = type_name.split('/').next().unwrap_or_default();
    let mut fields = Vec::new();
    for raw in text.lines() {
        let line = raw.split('#').next().unwrap_or_default().trim();
        if line.is_empty() {
            continue;
        }
        let mut words = line.split_whitespace();
        let (Some(field_type), Some(rest)) = (words.next(), words.next()) else {
            return Err(TypeHashError::BadField { type_name: type_name.to_owned(), line: line.to_owned() });
        };
        // A constant: `TYPE NAME=VALUE` or `TYPE NAME = VALUE`.
        if rest.contains('=') || words.clone().next().is_some_and(|w| w.starts_with('=')) {
            continue;
        }
        let (type_id, capacity, string_capacity, nested_type_name) = parse_field_type(field_type, package)
            .ok_or_else(|| TypeHashError::BadField {
                type_name: type_name.to_owned(),
                line: line.to_owned(),
            })?;
        fields.push(Field { name: rest.to_owned(), type_id, capacity, string_capacity, nested_type_name });
    }
    if fields.is_empty() {
        // rosidl gives an empty structure one placeholder member.
        fields.push(Field {
            name: "structure_needs_at_least_one_member".into(),
            type_id: 3,
            capacity: 0,
            string_capacity: 0,
            nested_type_name: String::new(),
        });
    }
    Ok(fields)
}

/// Splits a `ros2msg` schema into `pkg/msg/Name -> fields` for the top type and each `MSG:`
/// dependency.
fn parse_schema(type_name: &str, schema: &str) -> Result<BTreeMap<String, Vec<Field>>, TypeHashError> {
    let mut types = BTreeMap::new();
    let mut current = full_type_name(type_name)?;
    let mut text = String::new();
    for line in schema.lines() {
        if line.len() >= 3 && line.chars().all(|c| c == '=') {
            types.insert(current.clone(), parse_fields(&current, &text)?);
            text.clear();
            current = String::new();
        } else if current.is_empty() {
            let name = line.trim().strip_prefix("MSG:").map(str::trim).unwrap_or_default();
            current = full_type_name(name)?;
        } else {
            text.push_str(line);
            text.push('\n');
        }
    }
    if !current.is_empty() {
        types.insert(current.clone(), parse_fields(&current, &text)?);
    }
    Ok(types)
}

/// A JSON string as Python's `json.dumps(..., ensure_ascii=True)` writes it.
fn json_string(text: &str) -> String {
    let mut out = String::from('"');
    for c in text.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c if (c as u32) < 0x20 || (c as u32) > 0x7e => {
                let mut units = [0u16; 2];
                for unit in c.encode_utf16(&mut units) {
                    out.push_str(&format!("\\u{unit:04x}"));
                }
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn description_json(type_name: &str, fields: &[Field]) -> String {
    let fields: Vec<String> = fields
        .iter()
        .map(|f| {
            format!(
                "{{\"name\": {}, \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": {}, \
                 \"nested_type_name\": {}}}}}",
                json_string(&f.name),
                f.type_id,
                f.capacity,
                f.string_capacity,
                json_string(&f.nested_type_name)
            )
        })
        .collect();
    format!("{{\"type_name\": {}, \"fields\": [{}]}}", json_string(type_name), fields.join(", "))
}

/// The hashed JSON text of a type (exposed for tests and for inspection).
pub fn hashable_description(type_name: &str, schema: &str) -> Result<String, TypeHashError> {
    let types = parse_schema(type_name, schema)?;
    let top = full_type_name(type_name)?;
    let mut referenced = std::collections::BTreeSet::new();
    let mut queue: Vec<(String, String)> = vec![(top.clone(), top.clone())];
    while let Some((referrer, name)) = queue.pop() {
        let fields = types
            .get(&name)
            .ok_or(TypeHashError::UnknownType { type_name: referrer, field_type: name.clone() })?;
        for field in fields.iter().filter(|f| !f.nested_type_name.is_empty()) {
            if referenced.insert(field.nested_type_name.clone()) {
                queue.push((name.clone(), field.nested_type_name.clone()));
            }
        }
    }
    let references: Vec<String> =
        referenced.iter().map(|name| description_json(name, &types[name.as_str()])).collect();
    Ok(format!(
        "{{\"type_description\": {}, \"referenced_type_descriptions\": [{}]}}",
        description_json(&top, &types[&top]),
        references.join(", ")
    ))
}

/// `RIHS01_<64 hex digits>` of a type given its name and `ros2msg` schema.
pub fn rihs01(type_name: &str, schema: &str) -> Result<String, TypeHashError> {
    let digest = Sha256::digest(hashable_description(type_name, schema)?.as_bytes());
    let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
    Ok(format!("RIHS01_{hex}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::msgs::{
        CylinderProfile, FLOAT64_MSG, Float64, HEADER_MSG, RigState, RosMessage, StretchCommand, TIME_MSG,
    };

    // From the Kilted wheels' share/std_msgs/msg/*.json and share/builtin_interfaces/msg/Time.json,
    // and from the .json files `colcon`/cmake build of this repository's msg/ (package
    // stretch_rig_msgs: the package name is part of every type name, so of the hash) writes.
    const FLOAT64_HASH: &str = "RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a";
    const TIME_HASH: &str = "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197";
    const HEADER_HASH: &str = "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01";
    const RIG_STATE_HASH: &str = "RIHS01_3f755304eace9ef9d2243376f276aa36a074b3a98e57d6431a1d83fabbee2abe";
    // Issue 17 added `control` and `tension`; bags recorded before carry the hash of the layout
    // without them, RIHS01_5736df9d8ee2cae1644254c34b06e7a5117e11df70196ec43a698f6d582f1298.
    const STRETCH_COMMAND_HASH: &str =
        "RIHS01_90aaf112824b61ab40afa6b78a9fe16fcbea5d3d8d0db18c3e13fdf89b7b42de";
    const CYLINDER_PROFILE_HASH: &str =
        "RIHS01_8ad932e3028e588e3e16805d8d3f67d38d0e475d4a9ffd5224c4456e33dcda39";

    #[test]
    fn hashes_match_the_ros2_build() {
        assert_eq!(rihs01("std_msgs/msg/Float64", FLOAT64_MSG).unwrap(), FLOAT64_HASH);
        assert_eq!(rihs01("builtin_interfaces/Time", TIME_MSG).unwrap(), TIME_HASH);
        let header = format!("{HEADER_MSG}{}\nMSG: builtin_interfaces/Time\n{TIME_MSG}", "=".repeat(80));
        assert_eq!(rihs01("std_msgs/Header", &header).unwrap(), HEADER_HASH);
        assert_eq!(rihs01(&RigState::type_name(), &RigState::schema()).unwrap(), RIG_STATE_HASH);
        assert_eq!(
            rihs01(&StretchCommand::type_name(), &StretchCommand::schema()).unwrap(),
            STRETCH_COMMAND_HASH
        );
        assert_eq!(
            rihs01(&CylinderProfile::type_name(), &CylinderProfile::schema()).unwrap(),
            CYLINDER_PROFILE_HASH
        );
        assert_eq!(rihs01(&Float64::type_name(), &Float64::schema()).unwrap(), FLOAT64_HASH);
    }

    #[test]
    fn field_types_map_to_field_type_ids() {
        let cases = [
            ("float64[]", (155, 0, 0, "")),
            ("int32[3]", (54, 3, 0, "")),
            ("uint8[<=8]", (99, 8, 0, "")),
            ("string<=10", (21, 0, 10, "")),
            ("string<=10[]", (165, 0, 10, "")),
            ("byte", (16, 0, 0, "")),
            ("char", (3, 0, 0, "")),
            ("Header", (1, 0, 0, "std_msgs/msg/Header")),
            ("Sub[]", (145, 0, 0, "pkg/msg/Sub")),
            ("geometry_msgs/Point[2]", (49, 2, 0, "geometry_msgs/msg/Point")),
        ];
        for (token, (id, capacity, string_capacity, nested)) in cases {
            assert_eq!(
                parse_field_type(token, "pkg"),
                Some((id, capacity, string_capacity, nested.to_owned())),
                "{token}"
            );
        }
        assert_eq!(parse_field_type("float64[x]", "pkg"), None);
        assert_eq!(parse_field_type("Sub<=3", "pkg"), None);
    }

    #[test]
    fn constants_comments_and_defaults_do_not_change_the_hash() {
        let plain = rihs01("p/msg/T", "uint8 a\nstring b\n").unwrap();
        let decorated =
            "# doc\nuint8 A_CONST = 3\nuint8 B_CONST=4\nuint8 a 7  # default 7\n\nstring b \"x\"\n";
        assert_eq!(rihs01("p/msg/T", decorated).unwrap(), plain);
    }

    #[test]
    fn bad_definitions_are_named() {
        assert!(matches!(rihs01("NoPackage", "uint8 a\n"), Err(TypeHashError::BadTypeName(_))));
        assert!(matches!(rihs01("p/T", "uint8\n"), Err(TypeHashError::BadField { .. })));
        let error = rihs01("p/T", "q/Missing m\n").unwrap_err();
        assert!(error.to_string().contains("q/msg/Missing"), "{error}");
    }
}
