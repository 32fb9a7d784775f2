//! Stretch protocols the rig runs: the list of imposed stretches, one quasi-static command each.
//!
//! A protocol is a sequence of segments, written `KIND:ARGS` and joined by `;`:
//!
//! * `ramp:FROM:TO:STEP`   FROM -> TO in equal steps of about STEP (both ends included);
//! * `cycle:FROM:TO:STEP`  FROM -> TO -> FROM (the turning point once);
//! * `steps:L1,L2,...`     the listed stretches;
//! * `hold:N`              the previous stretch N more times (a hold at constant length).
//!
//! `min` stands for the zero-tension stretch of the cylinder (`lambda_min` of Gamma), where a
//! free cylinder rests. The default is `cycle:min:5:0.05`.

use crate::physics::hysteresis::cycle_protocol;
use crate::physics::theory::{check_stretch, zero_tension_stretch};

/// The protocol `stretch-rig run` and `stretch-rig rig` use when none is given.
pub const DEFAULT_PROTOCOL: &str = "cycle:min:5:0.05";

/// At most this many commands in one protocol (a typo like `ramp:1:5:1e-9` is refused).
pub const MAX_COMMANDS: usize = 10_000_000;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("bad protocol segment '{segment}': {reason}")]
pub struct ProtocolError {
    pub segment: String,
    pub reason: String,
}

/// Parses a protocol (see the module docs) into its stretches; `gamma` resolves `min`.
pub fn parse_protocol(text: &str, gamma: f64) -> Result<Vec<f64>, ProtocolError> {
    let mut stretches: Vec<f64> = Vec::new();
    let segments: Vec<&str> = text.split(';').map(str::trim).filter(|s| !s.is_empty()).collect();
    if segments.is_empty() {
        return Err(ProtocolError { segment: text.to_owned(), reason: "the protocol is empty".into() });
    }
    for segment in segments {
        let fail = |reason: String| ProtocolError { segment: segment.to_owned(), reason };
        let (kind, args) = segment.split_once(':').ok_or_else(|| fail("expected KIND:ARGS".into()))?;
        let stretch = |text: &str| -> Result<f64, ProtocolError> {
            let value = if text.trim() == "min" {
                zero_tension_stretch(gamma)
            } else {
                text.trim().parse::<f64>().map_err(|_| fail(format!("'{text}' is not a number")))?
            };
            // The solver's own check (finite, > 0, within the models' range), here at load.
            check_stretch(value).map_err(|e| fail(e.to_string()))
        };
        let range = |args: &str| -> Result<(f64, f64, f64), ProtocolError> {
            let parts: Vec<&str> = args.split(':').collect();
            let [from, to, step] = parts[..] else {
                return Err(fail("expected FROM:TO:STEP".into()));
            };
            let step_value =
                step.trim().parse::<f64>().map_err(|_| fail(format!("'{step}' is not a number")))?;
            Ok((stretch(from)?, stretch(to)?, step_value))
        };
        match kind.trim() {
            "cycle" => {
                let (from, to, step) = range(args)?;
                let cycle = cycle_protocol(from, to, step).map_err(|e| fail(format!("cycle {e}")))?;
                stretches.extend(cycle);
            }
            "ramp" => {
                let (from, to, step) = range(args)?;
                let cycle = cycle_protocol(from, to, step).map_err(|e| fail(format!("ramp {e}")))?;
                // The loading half of the cycle is the ramp.
                stretches.extend(&cycle[..cycle.len() / 2 + 1]);
            }
            "steps" => {
                for value in args.split(',') {
                    stretches.push(stretch(value)?);
                }
            }
            "hold" => {
                let count: usize =
                    args.trim().parse().map_err(|_| fail(format!("'{args}' is not a count")))?;
                let &last =
                    stretches.last().ok_or_else(|| fail("a hold needs a stretch before it".into()))?;
                if count > MAX_COMMANDS {
                    return Err(fail(format!("at most {MAX_COMMANDS} commands")));
                }
                stretches.extend(std::iter::repeat_n(last, count));
            }
            other => return Err(fail(format!("unknown kind '{other}' (ramp, cycle, steps or hold)"))),
        }
        if stretches.len() > MAX_COMMANDS {
            return Err(fail(format!("the protocol has more than {MAX_COMMANDS} commands")));
        }
    }
    Ok(stretches)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_compose_in_order() {
        let stretches = parse_protocol("ramp:1:2:0.5; hold:2; steps:3,1.5 ;cycle:1:2:1", 10.0).unwrap();
        assert_eq!(stretches, [1.0, 1.5, 2.0, 2.0, 2.0, 3.0, 1.5, 1.0, 2.0, 1.0]);
    }

    #[test]
    fn the_default_cycles_from_rest_to_five_and_back() {
        let stretches = parse_protocol(DEFAULT_PROTOCOL, 10.0).unwrap();
        let lambda_min = zero_tension_stretch(10.0);
        assert_eq!(stretches[0], lambda_min);
        assert_eq!(*stretches.last().unwrap(), lambda_min);
        assert!(stretches.contains(&5.0));
        assert_eq!(stretches.len() % 2, 1);
    }

    #[test]
    fn bad_protocols_name_the_segment() {
        for (text, needle) in [
            ("", "empty"),
            ("cycle:1:5", "FROM:TO:STEP"),
            ("steps:1,nan", "finite"),
            ("steps:1,-2", "finite"),
            ("steps:1,x", "not a number"),
            ("hold:3", "needs a stretch"),
            ("jump:1", "unknown kind"),
            ("ramp:1:5:0", "ramp STEP"),
            ("cycle:1:5:0", "cycle STEP"),
            ("steps:1,1e-300", "outside [1e-100, 1e100]"),
            ("ramp:1:5:1e-9", "at most"),
            ("cycle", "KIND:ARGS"),
        ] {
            let message = parse_protocol(text, 10.0).unwrap_err().to_string();
            assert!(message.contains(needle), "{text}: {message}");
        }
    }
}
