//! Where a scene's messages point: the line of a key, or "(command line)" for an override.

use std::ops::Range;

use toml::Spanned;

use crate::numfmt::Short;
use crate::rig::options::wait_seconds;

use super::SceneError;

/// The span of a value set from the command line (no line in the file).
pub(super) const OVERRIDE_SPAN: Range<usize> = usize::MAX..usize::MAX;

/// A value set from the command line.
pub(super) fn over<T>(value: T) -> Spanned<T> {
    Spanned::new(OVERRIDE_SPAN, value)
}

/// The 1-based line of a byte offset (None for a command-line value).
pub(super) fn line_of(text: &str, span: &Range<usize>) -> Option<usize> {
    if *span == OVERRIDE_SPAN {
        return None;
    }
    let end = span.start.min(text.len());
    Some(text[..end].bytes().filter(|&b| b == b'\n').count() + 1)
}

pub(super) struct Checker<'a> {
    pub(super) origin: &'a str,
    pub(super) text: &'a str,
}

impl Checker<'_> {
    pub(super) fn invalid<T>(
        &self,
        span: Option<&Range<usize>>,
        message: impl Into<String>,
    ) -> Result<T, SceneError> {
        Err(self.error(span, message))
    }

    /// The error of a value out of range at `span`.
    pub(super) fn error(&self, span: Option<&Range<usize>>, message: impl Into<String>) -> SceneError {
        SceneError::Invalid {
            origin: self.origin.to_owned(),
            // A whole-scene problem with no key of its own points at the top of the file.
            line: span.map_or(Some(1), |s| line_of(self.text, s)),
            message: message.into(),
        }
    }

    pub(super) fn positive(&self, key: &str, value: &Spanned<f64>, unit: &str) -> Result<f64, SceneError> {
        let v = *value.get_ref();
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            self.invalid(Some(&value.span()), format!("{key} must be finite and > 0{unit}, got {}", Short(v)))
        }
    }

    /// A wait of the rig, in seconds from 0 to `max` (the rig's own limits, so a scene that
    /// loads is one the rig takes).
    pub(super) fn seconds(
        &self,
        key: &'static str,
        value: Option<&Spanned<f64>>,
        default: f64,
        max: f64,
    ) -> Result<f64, SceneError> {
        match value {
            None => Ok(default),
            Some(v) => match wait_seconds(key, *v.get_ref(), max) {
                Ok(_) => Ok(*v.get_ref()),
                Err(e) => self.invalid(Some(&v.span()), e.to_string()),
            },
        }
    }
}
