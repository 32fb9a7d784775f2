//! The answers as CSV: one row type, [`StateRow`], for the rows `run` and `rig`
//! write as the answers arrive (with `--csv FILE`, or `--csv -` for stdout) and the rows `bag export` writes from a bag, each in its own
//! column layout ([`RUN_COLUMNS`], [`EXPORT_COLUMNS`]).

use std::io::Write;
use std::path::Path;
use std::time::Duration;

use crate::rig::messages::RigState;
use crate::rig::protocol::Command;
use crate::ros::rig::Answer;

use super::AppError;

/// A column of a state CSV.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Column {
    /// Seconds from the bag's first message.
    TimeS,
    Seq,
    /// What the command imposed: `stretch` or `tension`.
    Control,
    /// The imposed value (a stretch, or a tension in pi mu a^2).
    Commanded,
    Stretch,
    Tension,
    Amplitude,
    BeadFraction,
    Phase,
    Model,
    SolveTimeUs,
    RoundTripUs,
    TensionErrorEstimate,
    AmplitudeErrorEstimate,
    Error,
}

impl Column {
    pub fn name(self) -> &'static str {
        match self {
            Self::TimeS => "time_s",
            Self::Seq => "seq",
            Self::Control => "control",
            Self::Commanded => "commanded",
            Self::Stretch => "stretch",
            Self::Tension => "tension",
            Self::Amplitude => "amplitude",
            Self::BeadFraction => "bead_fraction",
            Self::Phase => "phase",
            Self::Model => "model",
            Self::SolveTimeUs => "solve_time_us",
            Self::RoundTripUs => "round_trip_us",
            Self::TensionErrorEstimate => "tension_error_estimate",
            Self::AmplitudeErrorEstimate => "amplitude_error_estimate",
            Self::Error => "error",
        }
    }
}

/// The columns of `run` and `rig`: each answer as it arrives.
pub const RUN_COLUMNS: &[Column] = &[
    Column::Seq,
    Column::Commanded,
    Column::Stretch,
    Column::Tension,
    Column::Amplitude,
    Column::BeadFraction,
    Column::Phase,
    Column::Model,
    Column::SolveTimeUs,
    Column::RoundTripUs,
    Column::TensionErrorEstimate,
    Column::AmplitudeErrorEstimate,
    Column::Error,
    // Last, so the columns before load control keep their places.
    Column::Control,
];

/// The columns of `bag export`: each recorded state, at its log time.
pub const EXPORT_COLUMNS: &[Column] = &[
    Column::TimeS,
    Column::Seq,
    Column::Commanded,
    Column::Stretch,
    Column::Tension,
    Column::Amplitude,
    Column::BeadFraction,
    Column::Phase,
    Column::Model,
    Column::TensionErrorEstimate,
    Column::AmplitudeErrorEstimate,
    Column::Error,
    // Last, so the columns before load control keep their places.
    Column::Control,
];

/// One state with what is known beside it (empty fields for what is not).
#[derive(Debug, Clone, Copy)]
pub struct StateRow<'a> {
    pub state: &'a RigState,
    /// What the rig imposed (unknown: not recorded).
    pub commanded: Option<Command>,
    /// Command sent -> state received.
    pub round_trip: Option<Duration>,
    /// Seconds from the bag's first message.
    pub time_s: Option<f64>,
}

impl<'a> StateRow<'a> {
    /// The row of a live answer.
    pub fn answer(answer: &'a Answer) -> Self {
        Self {
            state: &answer.state,
            commanded: Some(answer.commanded),
            round_trip: Some(answer.round_trip),
            time_s: None,
        }
    }

    /// The field of `column`.
    pub fn field(&self, column: Column) -> String {
        let s = self.state;
        let or_empty = |value: Option<String>| value.unwrap_or_default();
        match column {
            Column::TimeS => or_empty(self.time_s.map(|t| format!("{t:.9}"))),
            Column::Seq => s.seq.to_string(),
            Column::Control => or_empty(self.commanded.map(|c| c.control_name().to_owned())),
            Column::Commanded => or_empty(self.commanded.map(|c| c.value().to_string())),
            Column::Stretch => s.stretch.to_string(),
            Column::Tension => s.tension.to_string(),
            Column::Amplitude => s.amplitude.to_string(),
            Column::BeadFraction => s.bead_fraction.to_string(),
            Column::Phase => s.phase_name(),
            Column::Model => s.model.clone(),
            Column::SolveTimeUs => format!("{:.3}", s.solve_time * 1e6),
            Column::RoundTripUs => or_empty(self.round_trip.map(|t| format!("{:.1}", t.as_secs_f64() * 1e6))),
            Column::TensionErrorEstimate => s.tension_error_estimate.to_string(),
            Column::AmplitudeErrorEstimate => s.amplitude_error_estimate.to_string(),
            Column::Error => s.error.clone(),
        }
    }
}

/// A CSV writer of state rows in one column layout.
pub struct StateCsv<W: Write> {
    out: W,
    columns: &'static [Column],
}

impl<W: Write> StateCsv<W> {
    /// Writes the header.
    pub fn new(mut out: W, columns: &'static [Column]) -> std::io::Result<Self> {
        write_record(&mut out, columns.iter().map(|c| c.name()))?;
        Ok(Self { out, columns })
    }

    pub fn row(&mut self, row: &StateRow) -> std::io::Result<()> {
        write_record(&mut self.out, self.columns.iter().map(|&c| row.field(c)))
    }

    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }

    /// The underlying writer, flushed.
    pub fn into_inner(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

/// Writes one record with csv-core's writer (the `csv` crate's core: RFC 4180, a field quoted
/// when it holds a comma, a quote or a line break, quotes doubled; `\n` ends the record). The
/// `csv` crate itself is not used: it would turn on features of `serde_core` that the Rerun SDK's
/// crates build with, and so rebuild them.
pub fn write_record<S: AsRef<str>>(
    out: &mut impl Write,
    fields: impl Iterator<Item = S>,
) -> std::io::Result<()> {
    use csv_core::WriteResult;
    // Every call gets room for its worst case, so none can run out of output.
    fn append(bytes: &mut Vec<u8>, room: usize, write: impl FnOnce(&mut [u8]) -> (WriteResult, usize)) {
        let start = bytes.len();
        bytes.resize(start + room, 0);
        let (result, written) = write(&mut bytes[start..]);
        debug_assert_eq!(result, WriteResult::InputEmpty);
        bytes.truncate(start + written);
    }
    let mut writer = csv_core::Writer::new();
    let mut bytes = Vec::new();
    for (i, field) in fields.enumerate() {
        let field = field.as_ref().as_bytes();
        if i > 0 {
            // A closing quote and the comma.
            append(&mut bytes, 2, |o| writer.delimiter(o));
        }
        // Opening and closing quotes, every byte doubled.
        append(&mut bytes, 2 + 2 * field.len(), |o| {
            let (result, _, written) = writer.field(field, o);
            (result, written)
        });
    }
    // A closing quote (or `""` for an empty record) and the line break.
    append(&mut bytes, 4, |o| writer.terminator(o));
    out.write_all(&bytes)
}

/// The `--csv` / `[outputs] csv` value that means stdout.
pub const STDOUT: &str = "-";

/// The rows of a run, one per answer, written and flushed as they arrive: into a file, or on
/// stdout for [`STDOUT`]; nowhere when not asked for.
pub struct CsvOut {
    out: Option<StateCsv<Box<dyn Write>>>,
    failed: bool,
}

impl CsvOut {
    /// Creates the CSV file (and its folder) first: an unwritable path fails before any node.
    pub fn new(target: Option<&Path>) -> Result<Self, AppError> {
        let out: Option<Box<dyn Write>> = match target {
            None => None,
            Some(path) if path.as_os_str() == STDOUT => Some(Box::new(std::io::stdout())),
            Some(path) => {
                if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
                    std::fs::create_dir_all(parent)
                        .map_err(|source| AppError::CsvFolder { path: parent.to_owned(), source })?;
                }
                let created = std::fs::File::create(path)
                    .map_err(|source| AppError::CsvFile { path: path.to_owned(), source })?;
                Some(Box::new(created))
            }
        };
        let mut out = out.map(|w| StateCsv::new(w, RUN_COLUMNS)).transpose()?;
        let failed = out.as_mut().is_some_and(|o| o.flush().is_err());
        Ok(Self { out, failed })
    }

    pub fn row(&mut self, answer: &Answer) {
        if let Some(out) = self.out.as_mut() {
            self.failed |= out.row(&StateRow::answer(answer)).is_err() || out.flush().is_err();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(fields: &[&str]) -> String {
        let mut out = Vec::new();
        write_record(&mut out, fields.iter()).unwrap();
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn fields_are_quoted_where_rfc_4180_needs_it() {
        assert_eq!(record(&["1", "0.5", ""]), "1,0.5,\n");
        assert_eq!(record(&["a,b", "say \"x\"", "two\nlines"]), "\"a,b\",\"say \"\"x\"\"\",\"two\nlines\"\n");
        assert_eq!(record(&["\"\""]), "\"\"\"\"\"\"\n");
    }
}
