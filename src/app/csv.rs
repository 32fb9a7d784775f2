//! The answers as CSV: one row per answer, on stdout and (optionally) into a file, written as they
//! arrive.

use std::io::Write;
use std::path::Path;

use crate::ros::rig::Answer;

use super::AppError;

/// CSV rows on stdout (and into the scene's CSV file), one per answer, written as they arrive.
pub struct CsvOut {
    out: std::io::Stdout,
    file: Option<std::io::BufWriter<std::fs::File>>,
    failed: bool,
}

pub const CSV_HEADER: &str = "seq,commanded,stretch,tension,amplitude,bead_fraction,phase,model,solve_time_us,\
                              round_trip_us,tension_error_estimate,amplitude_error_estimate,error";

impl CsvOut {
    /// Creates the CSV file (and its folder) first: an unwritable path fails before any node.
    pub fn new(file: Option<&Path>) -> Result<Self, AppError> {
        let file = match file {
            None => None,
            Some(path) => {
                if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
                    std::fs::create_dir_all(parent)
                        .map_err(|source| AppError::CsvFolder { path: parent.to_owned(), source })?;
                }
                let created = std::fs::File::create(path)
                    .map_err(|source| AppError::CsvFile { path: path.to_owned(), source })?;
                let mut f = std::io::BufWriter::new(created);
                writeln!(f, "{CSV_HEADER}")?;
                Some(f)
            }
        };
        let mut out = std::io::stdout();
        let failed = writeln!(out, "{CSV_HEADER}").is_err();
        Ok(Self { out, file, failed })
    }

    pub fn row(&mut self, answer: &Answer) {
        let s = &answer.state;
        let row = format!(
            "{},{},{},{},{},{},{},{},{:.3},{:.1},{},{},{}",
            s.seq,
            answer.commanded,
            s.stretch,
            s.tension,
            s.amplitude,
            s.bead_fraction,
            s.phase_name(),
            s.model,
            s.solve_time * 1e6,
            answer.round_trip.as_secs_f64() * 1e6,
            s.tension_error_estimate,
            s.amplitude_error_estimate,
            csv_field(&s.error),
        );
        self.failed |= writeln!(self.out, "{row}").is_err();
        if let Some(file) = self.file.as_mut() {
            self.failed |= writeln!(file, "{row}").and_then(|_| file.flush()).is_err();
        }
    }
}

/// A CSV field, quoted (RFC 4180) when it holds a comma, a quote or a newline.
pub fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_owned()
    }
}
