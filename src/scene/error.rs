//! Errors of the scene layer: every message names the file, the line where known, the field and the value.
use std::fmt;
use std::path::PathBuf;

/// Where in which file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Location {
    pub file: PathBuf,
    pub line: Option<usize>,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{}", self.file.display(), l),
            None => write!(f, "{}", self.file.display()),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{file}: cannot read the file: {source}")]
    Read {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Syntax errors, unknown keys, missing fields, wrong types (reported by the TOML/CSV parser).
    #[error("{at}: {message}")]
    Parse { at: Location, message: String },
    /// A value that parses but is not allowed.
    #[error("{at}: {field} = {value}: {reason}")]
    Invalid {
        at: Location,
        field: String,
        value: String,
        reason: String,
    },
}

impl SceneError {
    /// The field path the error names (empty for read and parse errors).
    pub fn field(&self) -> &str {
        match self {
            SceneError::Invalid { field, .. } => field,
            _ => "",
        }
    }
}
