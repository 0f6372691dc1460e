//! The report's errors.

use std::path::PathBuf;

/// Why a report, comparison or export could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The log could not be read.
    #[error(transparent)]
    Log(#[from] hexa_log::LogError),
    /// The log holds no scenario and none was given.
    #[error(
        "log {0} records no scenario (hexa.scenario metadata); give the scenario file it flew with --scenario"
    )]
    NoScenario(PathBuf),
    /// The scenario text does not parse.
    #[error("scenario {origin}: {message}")]
    Scenario {
        /// Where the text came from (a file, or the log's metadata).
        origin: String,
        /// The parser's message, naming the field.
        message: String,
    },
    /// The log has no true states to report on.
    #[error("log {0} holds no true_state messages: nothing to report")]
    Empty(PathBuf),
    /// A file could not be written.
    #[error("writing {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A figure could not be drawn.
    #[error("drawing {path}: {message}")]
    Draw {
        /// The figure file.
        path: PathBuf,
        /// The plotting library's message.
        message: String,
    },
}

impl ReportError {
    /// A write error for `path`.
    pub(crate) fn write(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |source| Self::Write {
            path: path.to_path_buf(),
            source,
        }
    }
}
