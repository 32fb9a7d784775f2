//! `[outputs] rerun`: where the Rerun bridge sends its data.

use std::path::PathBuf;

/// Where the Rerun bridge sends its data.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RerunOutput {
    Off,
    /// Connect to a viewer (None: the SDK's default address).
    Connect(Option<String>),
    /// Write an `.rrd` file.
    Save(PathBuf),
}

impl RerunOutput {
    /// `off`, `connect`, `connect=URL` or `save=FILE` (the `--rerun` option's syntax).
    pub fn parse(text: &str) -> Result<Self, String> {
        let text = text.trim();
        match text.split_once('=') {
            None if text == "off" => Ok(Self::Off),
            None if text == "connect" => Ok(Self::Connect(None)),
            Some(("connect", url)) if !url.trim().is_empty() => {
                // The address is checked as `--rerun connect=URL` checks it.
                text.parse::<crate::viz::RerunSink>().map_err(|e| format!("rerun = \"{text}\": {e}"))?;
                Ok(Self::Connect(Some(url.trim().into())))
            }
            Some(("save", file)) if !file.trim().is_empty() => Ok(Self::Save(PathBuf::from(file.trim()))),
            _ => Err(format!(
                "rerun = \"{text}\" is not one of \"off\", \"connect\", \"connect=URL\", \"save=FILE\""
            )),
        }
    }

    pub fn is_on(&self) -> bool {
        !matches!(self, Self::Off)
    }

    /// The bridge's sink (`None` when off).
    pub fn sink(&self) -> Option<crate::viz::RerunSink> {
        use crate::viz::{DEFAULT_CONNECT_URL, RerunSink};
        match self {
            Self::Off => None,
            Self::Connect(None) => Some(RerunSink::Connect(DEFAULT_CONNECT_URL.to_owned())),
            Self::Connect(Some(url)) => Some(RerunSink::Connect(url.clone())),
            Self::Save(path) => Some(RerunSink::Save(path.clone())),
        }
    }

    pub fn describe(&self) -> String {
        match self {
            Self::Off => "off".into(),
            Self::Connect(None) => "connect (default viewer address)".into(),
            Self::Connect(Some(url)) => format!("connect={url}"),
            Self::Save(path) => format!("save={}", path.display()),
        }
    }
}
