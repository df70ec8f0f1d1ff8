//! Errors of the core library.
//!
//! Every error that comes from a file names the file; parse errors also name the line
//! (1-based) and say what was expected and what was found. Algorithms return
//! [`Error::Invalid`] for inputs that violate their preconditions; degenerate geometry is
//! reported with `Option` by the geometric functions themselves.

use std::path::{Path, PathBuf};

/// The core library's error type.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be opened, read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A text file holds something other than what its format requires.
    #[error("{}:{line}: expected {expected}, found {found}", path.display())]
    Parse {
        /// The file concerned.
        path: PathBuf,
        /// 1-based line number (the line after the last one for a truncated file).
        line: usize,
        /// What the format requires at this place, e.g. "imx (image width, integer pixels)".
        expected: String,
        /// What the file holds there ("end of file" when truncated).
        found: String,
    },
    /// An image could not be decoded or does not fit the experiment.
    #[error("{}: {message}", path.display())]
    Image {
        /// The image file concerned.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// A value is outside what an algorithm or a struct accepts.
    #[error("invalid {what}: {message}")]
    Invalid {
        /// The parameter or input concerned.
        what: String,
        /// Why it is rejected.
        message: String,
    },
}

/// Result alias of the core library.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An [`Error::Io`] for `path`.
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().to_path_buf(),
            source,
        }
    }

    /// An [`Error::Invalid`] for the parameter `what`.
    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Invalid {
            what: what.into(),
            message: message.into(),
        }
    }
}
