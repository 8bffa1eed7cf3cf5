//! The crate's error type. Every variant that comes from user input names the file and what is
//! wrong with it, in lower case, so the CLI can print it as one line: `hagg: <file>: <reason>`.
//!
//! Only the boundaries fail (`io`, `cli::config`); the algorithms take validated data and
//! return values plus diagnostics.

use std::path::PathBuf;

/// Errors at hagg's boundaries.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The operating system refused to open, map, read or write a file.
    #[error("{path}: {source}")]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The file's content is not what its format requires.
    #[error("{path}: {reason}")]
    Format {
        /// The file concerned.
        path: PathBuf,
        /// What is wrong, with the offending values.
        reason: String,
    },
    /// The file's format is not one hagg reads or writes.
    #[error("{path}: unknown format: {reason}")]
    UnknownFormat {
        /// The file concerned.
        path: PathBuf,
        /// What was found instead.
        reason: String,
    },
    /// A parameter is outside its valid range.
    #[error("invalid parameter {name}: {reason}")]
    Parameter {
        /// The parameter's command-line name.
        name: &'static str,
        /// Why it was refused.
        reason: String,
    },
}

impl Error {
    /// A format error for `path`.
    pub fn format(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        Error::Format {
            path: path.into(),
            reason: one_line(&reason.into()),
        }
    }

    /// An I/O error for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}

/// Folds a multi-line message (some parsers' errors span lines) into one line.
pub fn one_line(message: &str) -> String {
    message.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
