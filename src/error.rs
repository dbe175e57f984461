//! Typed errors of the library.
//!
//! Every error names what the user can act on: the file, the position in it
//! (line, byte offset or frame) and what was expected. The binary prints an
//! error as one line and maps [`Error::is_bad_input`] to exit code 2.

use std::path::{Path, PathBuf};

/// Result alias used throughout the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// All failures of the library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be opened, read or written.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file's content is malformed at a known position.
    #[error("{}: {pos}: {msg}", path.display())]
    Parse {
        path: PathBuf,
        /// Where in the file, e.g. `line 12` or `byte 1536`.
        pos: String,
        msg: String,
    },
    /// A file is well-formed but of a kind or version facepem does not handle.
    #[error("{}: {msg}", path.display())]
    Unsupported { path: PathBuf, msg: String },
    /// Input data or options are inconsistent (NaN coordinates, a gap that is
    /// too long, marker sets that differ between takes).
    #[error("{0}")]
    Invalid(String),
    /// A configuration value is out of range: `setting` names the field
    /// (`blend_s`, `weights.phoneme`), which a front end may show as its own
    /// name for it (the CLI shows its flag).
    #[error("{setting} {msg}")]
    Setting { setting: &'static str, msg: String },
    /// Several problems of one input, all found before giving up (an import
    /// reports every bad file at once); the binary prints one line each.
    #[error("{} problems, the first: {}", .0.len(), .0.first().map_or(String::new(), |e| e.to_string()))]
    Problems(Vec<Error>),
    /// A bug or an unexpected numerical failure inside facepem.
    #[error("internal error: {0}")]
    Internal(String),
}

impl Error {
    /// True when the user's input or options caused the error (exit code 2),
    /// false for an internal failure (exit code 1).
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, Error::Internal(_))
    }

    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Error::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    pub fn invalid(msg: impl Into<String>) -> Self {
        Error::Invalid(msg.into())
    }

    /// A setting out of range: `Error::setting("blend_s", "must be 0.001 to 0.5 s, got 3")`.
    pub fn setting(setting: &'static str, msg: impl Into<String>) -> Self {
        Error::Setting {
            setting,
            msg: msg.into(),
        }
    }

    /// The same error with its settings shown under other names (`names`
    /// maps settings to names, such as a CLI's flags): the setting of a
    /// [`Error::Setting`], and every `` `setting` `` a message mentions.
    pub fn renamed(self, names: &[(&str, &str)]) -> Self {
        let rename = |msg: String| {
            names.iter().fold(msg, |m, (setting, name)| {
                m.replace(&format!("`{setting}`"), name)
            })
        };
        match self {
            Error::Setting { setting, msg } => match names.iter().find(|(s, _)| *s == setting) {
                Some((_, name)) => Error::Invalid(rename(format!("{name} {msg}"))),
                None => Error::Setting { setting, msg },
            },
            Error::Invalid(msg) => Error::Invalid(rename(msg)),
            Error::Parse { path, pos, msg } => Error::Parse {
                path,
                pos,
                msg: rename(msg),
            },
            Error::Unsupported { path, msg } => Error::Unsupported {
                path,
                msg: rename(msg),
            },
            Error::Problems(all) => {
                Error::Problems(all.into_iter().map(|e| e.renamed(names)).collect())
            }
            e => e,
        }
    }
}

/// A parse failure inside a format reader, before the file name is known.
///
/// Readers work on bytes or text; the file-level functions attach the path
/// with [`ParseError::in_file`].
#[derive(Debug, Clone, PartialEq)]
pub struct ParseError {
    pub pos: String,
    pub msg: String,
}

impl ParseError {
    pub fn at_line(line: usize, msg: impl Into<String>) -> Self {
        ParseError {
            pos: format!("line {line}"),
            msg: msg.into(),
        }
    }

    pub fn at_byte(offset: usize, msg: impl Into<String>) -> Self {
        ParseError {
            pos: format!("byte {offset}"),
            msg: msg.into(),
        }
    }

    pub fn whole(msg: impl Into<String>) -> Self {
        ParseError {
            pos: "file".into(),
            msg: msg.into(),
        }
    }

    pub fn in_file(self, path: &Path) -> Error {
        Error::Parse {
            path: path.to_path_buf(),
            pos: self.pos,
            msg: self.msg,
        }
    }
}

impl From<csv::Error> for ParseError {
    fn from(e: csv::Error) -> Self {
        ParseError::at_line(e.position().map_or(0, |p| p.line() as usize), e.to_string())
    }
}

impl std::fmt::Display for ParseError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.pos, self.msg)
    }
}

/// Checks the `format`/`version` fields every facepem JSON or text data file carries.
pub(crate) fn check_format(
    found_format: &str,
    found_version: u64,
    expected: &str,
    supported: u64,
) -> Result<(), String> {
    if found_format != expected {
        return Err(format!(
            "expected a '{expected}' file, found format '{found_format}'"
        ));
    }
    if found_version != supported {
        return Err(format!(
            "'{expected}' version {found_version} is not supported (this facepem reads version {supported})"
        ));
    }
    Ok(())
}

/// Reads a JSON data file whose `format` and `version` must match, then parses it.
pub fn read_versioned_json<T: serde::de::DeserializeOwned>(
    path: &Path,
    format: &str,
    version: u64,
) -> Result<T> {
    let bytes = crate::input::read_limited(path, crate::input::MAX_DATA_BYTES)?;
    let bad = |msg: String| Error::Parse {
        path: path.to_path_buf(),
        pos: "file".into(),
        msg,
    };
    let head: serde_json::Value = serde_json::from_slice(&bytes).map_err(|e| bad(e.to_string()))?;
    let found = head.get("format").and_then(|f| f.as_str()).unwrap_or("");
    let found_version = head.get("version").and_then(|v| v.as_u64()).unwrap_or(0);
    check_format(found, found_version, format, version).map_err(bad)?;
    serde_json::from_value(head).map_err(|e| bad(e.to_string()))
}
