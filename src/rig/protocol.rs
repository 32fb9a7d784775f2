//! Protocols the rig runs: the list of commands, one quasi-static step each, each imposing a mean
//! stretch or (load control) a tension.
//!
//! A protocol is a sequence of segments ([`Segment`]), written `KIND:ARGS` and joined by `;`:
//!
//! * `ramp:FROM:TO:STEP`   FROM -> TO in equal steps of about STEP (both ends included);
//! * `cycle:FROM:TO:STEP`  FROM -> TO -> FROM (the turning point once);
//! * `steps:L1,L2,...`     the listed stretches;
//! * `hold:N`              the previous command N more times (a hold at constant length or load);
//! * `force-ramp:FROM:TO:STEP`, `force-cycle:FROM:TO:STEP`, `force-steps:T1,T2,...`: the same with
//!   imposed tensions in `pi mu a^2` (finite; [`Protocol::commands_for`] refuses, naming the range,
//!   a tension no homogeneous state of the law carries, as the solver would).
//!
//! Stretch and force segments mix in one protocol (a rig switching mode mid-test, as real testers
//! do): each command continues from the state the previous one left.
//!
//! `min` stands for the zero-tension stretch of the cylinder (`lambda_min` of Gamma), where a
//! free cylinder rests. The default is `cycle:min:5:0.05`. A scene gives the same segments as
//! TOML tables; both become a [`Protocol`], whose [`commands_for`](Protocol::commands_for) a cylinder
//! are the commands.

use std::fmt;

use crate::physics::hysteresis::{CycleError, cycle_protocol, equal_steps_cycle};
use crate::physics::theory::{Theory, check_stretch, zero_tension_stretch};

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

/// A stretch of a protocol: a number, or the zero-tension stretch of the cylinder (`min`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StretchPoint {
    /// `min`: `lambda_min` of Gamma.
    Min,
    Value(f64),
}

impl StretchPoint {
    /// The stretch at `gamma`, checked as the solver checks a command (finite, > 0, within the
    /// models' range).
    pub fn at(self, gamma: f64) -> Result<f64, String> {
        self.at_rest(zero_tension_stretch(gamma))
    }

    /// The stretch with `min` the given zero-tension stretch (a law's own, see
    /// [`Protocol::stretches_for`]), checked as [`at`](Self::at).
    fn at_rest(self, rest: f64) -> Result<f64, String> {
        let value = match self {
            Self::Min => rest,
            Self::Value(value) => value,
        };
        check_stretch(value).map_err(|e| e.to_string())
    }

    fn parse(text: &str) -> Result<Self, String> {
        match text.trim() {
            "min" => Ok(Self::Min),
            other => other.parse().map(Self::Value).map_err(|_| format!("'{text}' is not a number")),
        }
    }
}

impl fmt::Display for StretchPoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Min => f.write_str("min"),
            Self::Value(value) => write!(f, "{value}"),
        }
    }
}

/// One command of a protocol: what the grip imposes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// A mean stretch (displacement control).
    Stretch(f64),
    /// A tension in `pi mu a^2` (load control).
    Tension(f64),
}

impl Command {
    /// `stretch` or `tension`: what the command imposes (the CSV's `control` column).
    pub fn control_name(self) -> &'static str {
        match self {
            Self::Stretch(_) => "stretch",
            Self::Tension(_) => "tension",
        }
    }

    /// The imposed value: a stretch, or a tension in `pi mu a^2`.
    pub fn value(self) -> f64 {
        match self {
            Self::Stretch(v) | Self::Tension(v) => v,
        }
    }
}

impl fmt::Display for Command {
    /// `stretch 1.5`, `tension 10.2`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} {}", self.control_name(), crate::numfmt::Short(self.value()))
    }
}

/// One segment of a protocol.
#[derive(Debug, Clone, PartialEq)]
pub enum Segment {
    Ramp { from: StretchPoint, to: StretchPoint, step: f64 },
    Cycle { from: StretchPoint, to: StretchPoint, step: f64 },
    Steps(Vec<StretchPoint>),
    Hold(usize),
    ForceRamp { from: f64, to: f64, step: f64 },
    ForceCycle { from: f64, to: f64, step: f64 },
    ForceSteps(Vec<f64>),
}

/// `from -> to (-> from)` in tensions, each end checked finite.
fn tension_cycle(from: f64, to: f64, step: f64) -> Result<Vec<f64>, CycleError> {
    for (name, value) in [("FROM", from), ("TO", to)] {
        if !value.is_finite() {
            return Err(CycleError::Tension { name, value });
        }
    }
    equal_steps_cycle(from, to, step)
}

fn parse_tension(text: &str) -> Result<f64, String> {
    let value: f64 = text.trim().parse().map_err(|_| format!("'{text}' is not a number"))?;
    if value.is_finite() { Ok(value) } else { Err(format!("tension must be finite, got {}", text.trim())) }
}

impl fmt::Display for Segment {
    /// The `--protocol` syntax of the segment.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Ramp { from, to, step } => write!(f, "ramp:{from}:{to}:{step}"),
            Self::Cycle { from, to, step } => write!(f, "cycle:{from}:{to}:{step}"),
            Self::Steps(list) => {
                let list: Vec<String> = list.iter().map(StretchPoint::to_string).collect();
                write!(f, "steps:{}", list.join(","))
            }
            Self::Hold(count) => write!(f, "hold:{count}"),
            Self::ForceRamp { from, to, step } => write!(f, "force-ramp:{from}:{to}:{step}"),
            Self::ForceCycle { from, to, step } => write!(f, "force-cycle:{from}:{to}:{step}"),
            Self::ForceSteps(list) => {
                let list: Vec<String> = list.iter().map(f64::to_string).collect();
                write!(f, "force-steps:{}", list.join(","))
            }
        }
    }
}

impl Segment {
    /// Parses one `KIND:ARGS` segment (the reason of a refusal, without the segment).
    fn parse(segment: &str) -> Result<Self, String> {
        let (kind, args) = segment.split_once(':').ok_or("expected KIND:ARGS")?;
        let range = |args: &str| -> Result<(StretchPoint, StretchPoint, f64), String> {
            let parts: Vec<&str> = args.split(':').collect();
            let [from, to, step] = parts[..] else {
                return Err("expected FROM:TO:STEP".into());
            };
            let step_value = step.trim().parse::<f64>().map_err(|_| format!("'{step}' is not a number"))?;
            Ok((StretchPoint::parse(from)?, StretchPoint::parse(to)?, step_value))
        };
        match kind.trim() {
            "cycle" => range(args).map(|(from, to, step)| Self::Cycle { from, to, step }),
            "ramp" => range(args).map(|(from, to, step)| Self::Ramp { from, to, step }),
            "steps" => args.split(',').map(StretchPoint::parse).collect::<Result<_, _>>().map(Self::Steps),
            "hold" => args.trim().parse().map(Self::Hold).map_err(|_| format!("'{args}' is not a count")),
            "force-ramp" | "force-cycle" => {
                let parts: Vec<&str> = args.split(':').collect();
                let [from, to, step] = parts[..] else {
                    return Err("expected FROM:TO:STEP (tensions in pi mu a^2)".into());
                };
                let step = step.trim().parse::<f64>().map_err(|_| format!("'{step}' is not a number"))?;
                let (from, to) = (parse_tension(from)?, parse_tension(to)?);
                Ok(if kind.trim() == "force-ramp" {
                    Self::ForceRamp { from, to, step }
                } else {
                    Self::ForceCycle { from, to, step }
                })
            }
            "force-steps" => {
                args.split(',').map(parse_tension).collect::<Result<_, _>>().map(Self::ForceSteps)
            }
            other => Err(format!(
                "unknown kind '{other}' (ramp, cycle, steps, hold, force-ramp, force-cycle or force-steps)"
            )),
        }
    }

    /// Appends this segment's commands to `commands`, `min` resolved to `rest`.
    fn extend(&self, rest: f64, commands: &mut Vec<Command>) -> Result<(), String> {
        let stretches = |values: Vec<f64>| values.into_iter().map(Command::Stretch);
        let tensions = |values: Vec<f64>| values.into_iter().map(Command::Tension);
        match self {
            Self::Cycle { from, to, step } => {
                let cycle = cycle_protocol(from.at_rest(rest)?, to.at_rest(rest)?, *step)
                    .map_err(|e| format!("cycle {e}"))?;
                commands.extend(stretches(cycle));
            }
            Self::Ramp { from, to, step } => {
                let mut cycle = cycle_protocol(from.at_rest(rest)?, to.at_rest(rest)?, *step)
                    .map_err(|e| format!("ramp {e}"))?;
                // The loading half of the cycle is the ramp.
                cycle.truncate(cycle.len() / 2 + 1);
                commands.extend(stretches(cycle));
            }
            Self::Steps(list) => {
                for point in list {
                    commands.push(Command::Stretch(point.at_rest(rest)?));
                }
            }
            Self::ForceCycle { from, to, step } => {
                commands.extend(tensions(
                    tension_cycle(*from, *to, *step).map_err(|e| format!("force-cycle {e}"))?,
                ));
            }
            Self::ForceRamp { from, to, step } => {
                let mut cycle = tension_cycle(*from, *to, *step).map_err(|e| format!("force-ramp {e}"))?;
                cycle.truncate(cycle.len() / 2 + 1);
                commands.extend(tensions(cycle));
            }
            Self::ForceSteps(list) => commands.extend(list.iter().map(|&t| Command::Tension(t))),
            Self::Hold(count) => {
                let &last = commands.last().ok_or("a hold needs a command before it")?;
                if *count > MAX_COMMANDS {
                    return Err(format!("at most {MAX_COMMANDS} commands"));
                }
                commands.extend(std::iter::repeat_n(last, *count));
            }
        }
        if commands.len() > MAX_COMMANDS {
            return Err(format!("the protocol has more than {MAX_COMMANDS} commands"));
        }
        Ok(())
    }
}

/// A stretch protocol: its segments, each with the text it was written as (for the messages), and
/// the whole text.
#[derive(Debug, Clone, PartialEq)]
pub struct Protocol {
    segments: Vec<(Segment, String)>,
    text: String,
}

impl Protocol {
    /// A protocol of typed segments (a scene's tables); at least one.
    pub fn new(segments: Vec<Segment>) -> Result<Self, ProtocolError> {
        if segments.is_empty() {
            return Err(ProtocolError { segment: String::new(), reason: "the protocol is empty".into() });
        }
        let segments: Vec<(Segment, String)> =
            segments.into_iter().map(|s| (s.clone(), s.to_string())).collect();
        let text = segments.iter().map(|(_, text)| text.as_str()).collect::<Vec<_>>().join(";");
        Ok(Self { segments, text })
    }

    /// Parses a protocol in `--protocol` syntax (see the module docs).
    pub fn parse(text: &str) -> Result<Self, ProtocolError> {
        let written: Vec<&str> = text.split(';').map(str::trim).filter(|s| !s.is_empty()).collect();
        if written.is_empty() {
            return Err(ProtocolError { segment: text.to_owned(), reason: "the protocol is empty".into() });
        }
        let segments = written
            .into_iter()
            .map(|segment| {
                Segment::parse(segment)
                    .map(|parsed| (parsed, segment.to_owned()))
                    .map_err(|reason| ProtocolError { segment: segment.to_owned(), reason })
            })
            .collect::<Result<_, _>>()?;
        Ok(Self { segments, text: text.to_owned() })
    }

    pub fn segments(&self) -> impl Iterator<Item = &Segment> {
        self.segments.iter().map(|(segment, _)| segment)
    }

    /// The commands at `gamma` (which resolves `min`), each stretch checked.
    pub fn commands(&self, gamma: f64) -> Result<Vec<Command>, ProtocolError> {
        self.commands_resting_at(zero_tension_stretch(gamma), |_| Ok(()))
    }

    /// The commands to the cylinder of `theory` (any law): `min` is its law's zero-tension
    /// stretch, each stretch is checked by the law too (inside Gent's locking stretches), and each
    /// tension against what the law's homogeneous states carry ([`Theory::check_tension`]: the
    /// solver's own check, so a protocol it would refuse is refused before it runs).
    /// Neo-Hookean: the stretches of [`commands`](Self::commands) at its Gamma.
    pub fn commands_for(&self, theory: &Theory) -> Result<Vec<Command>, ProtocolError> {
        self.commands_resting_at(theory.lambda_min(), |c| match c {
            Command::Stretch(s) => theory.check_stretch(s).map(|_| ()).map_err(|e| e.to_string()),
            Command::Tension(t) => theory.check_tension(t).map(|_| ()).map_err(|e| e.to_string()),
        })
    }

    fn commands_resting_at(
        &self,
        rest: f64,
        check: impl Fn(Command) -> Result<(), String>,
    ) -> Result<Vec<Command>, ProtocolError> {
        let mut commands = Vec::new();
        for (segment, text) in &self.segments {
            let from = commands.len();
            segment
                .extend(rest, &mut commands)
                .and_then(|()| commands[from..].iter().try_for_each(|&c| check(c)))
                .map_err(|reason| ProtocolError { segment: text.clone(), reason })?;
        }
        Ok(commands)
    }

    /// Whether any segment imposes a tension.
    pub fn has_force_segments(&self) -> bool {
        self.segments().any(|s| {
            matches!(s, Segment::ForceRamp { .. } | Segment::ForceCycle { .. } | Segment::ForceSteps(_))
        })
    }
}

impl fmt::Display for Protocol {
    /// The `--protocol` syntax: as written, or the segments joined by `;`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

impl serde::Serialize for Protocol {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for Protocol {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let text = String::deserialize(deserializer)?;
        Self::parse(&text).map_err(serde::de::Error::custom)
    }
}

/// Parses a protocol (see the module docs) into its commands; `gamma` resolves `min`.
pub fn parse_protocol(text: &str, gamma: f64) -> Result<Vec<Command>, ProtocolError> {
    Protocol::parse(text)?.commands(gamma)
}
#[cfg(test)]
mod tests {
    use super::*;

    /// The stretches of a stretch-only protocol.
    fn stretches(text: &str, gamma: f64) -> Result<Vec<f64>, ProtocolError> {
        Ok(parse_protocol(text, gamma)?
            .into_iter()
            .map(|c| match c {
                Command::Stretch(s) => s,
                Command::Tension(t) => panic!("a tension {t} in {text}"),
            })
            .collect())
    }

    #[test]
    fn segments_compose_in_order() {
        let stretches = stretches("ramp:1:2:0.5; hold:2; steps:3,1.5 ;cycle:1:2:1", 10.0).unwrap();
        assert_eq!(stretches, [1.0, 1.5, 2.0, 2.0, 2.0, 3.0, 1.5, 1.0, 2.0, 1.0]);
    }

    #[test]
    fn the_default_cycles_from_rest_to_five_and_back() {
        let stretches = stretches(DEFAULT_PROTOCOL, 10.0).unwrap();
        let lambda_min = zero_tension_stretch(10.0);
        assert_eq!(stretches[0], lambda_min);
        assert_eq!(*stretches.last().unwrap(), lambda_min);
        assert!(stretches.contains(&5.0));
        assert_eq!(stretches.len() % 2, 1);
    }

    #[test]
    fn force_and_stretch_segments_mix_in_order() {
        let p =
            Protocol::parse("ramp:1:2:1; force-ramp:9:10:0.5; hold:1; force-steps:-1,3; steps:2").unwrap();
        use Command::{Stretch as S, Tension as T};
        assert_eq!(
            p.commands(10.0).unwrap(),
            [S(1.0), S(2.0), T(9.0), T(9.5), T(10.0), T(10.0), T(-1.0), T(3.0), S(2.0)]
        );
        assert_eq!(
            Protocol::parse(&p.to_string()).unwrap().commands(10.0).unwrap(),
            p.commands(10.0).unwrap()
        );
        let cycle = Protocol::parse("force-cycle:0:2:1").unwrap().commands(10.0).unwrap();
        assert_eq!(cycle, [T(0.0), T(1.0), T(2.0), T(1.0), T(0.0)]);
        assert!(p.has_force_segments() && !Protocol::parse("cycle:1:2:1").unwrap().has_force_segments());
        // The theory's checks name the segment and the limit.
        let theory = Theory::new(10.0).unwrap();
        for (text, needle) in [
            ("ramp:1:2:1; force-steps:9,1e150", "force-steps:9,1e150"),
            ("force-ramp:-1e250:0:1e249", "must lie in ["),
        ] {
            let e = Protocol::parse(text).unwrap().commands_for(&theory).unwrap_err().to_string();
            assert!(e.contains(needle) && e.contains("beyond what any homogeneous state carries"), "{e}");
        }
        assert_eq!(Protocol::parse("force-steps:8.4,11").unwrap().commands_for(&theory).unwrap().len(), 2);
    }

    #[test]
    fn bad_protocols_name_the_segment() {
        for (text, needle) in [
            ("", "empty"),
            ("cycle:1:5", "FROM:TO:STEP"),
            ("steps:1,nan", "finite"),
            ("steps:1,-2", "finite"),
            ("steps:1,x", "not a number"),
            ("hold:3", "needs a command"),
            ("jump:1", "unknown kind"),
            ("ramp:1:5:0", "ramp STEP"),
            ("cycle:1:5:0", "cycle STEP"),
            ("steps:1,1e-300", "outside [1e-100, 1e100]"),
            ("ramp:1:5:1e-9", "at most"),
            ("cycle", "KIND:ARGS"),
            ("force-ramp:0:nan:0.1", "finite"),
            ("force-cycle:0:5", "FROM:TO:STEP"),
            ("force-ramp:0:5:0", "force-ramp STEP"),
            ("force-steps:1,x", "not a number"),
            ("force-steps:1,inf", "finite"),
            ("force-cycle:0:5:1e-9", "at most"),
        ] {
            let message = parse_protocol(text, 10.0).unwrap_err().to_string();
            assert!(message.contains(needle), "{text}: {message}");
        }
    }
}
