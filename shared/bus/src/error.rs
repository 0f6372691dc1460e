//! The bus's error type.

/// What went wrong on the bus.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The configuration cannot be used.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// iceoryx2 failed.
    #[error("iceoryx2: {what}: {detail}")]
    Iceoryx {
        /// What was being done.
        what: &'static str,
        /// iceoryx2's error.
        detail: String,
    },
    /// Zenoh failed.
    #[error("zenoh: {what}: {detail}")]
    Zenoh {
        /// What was being done.
        what: &'static str,
        /// Zenoh's error.
        detail: String,
    },
    /// The subscription's source is gone for good (the session closed).
    #[error("the subscription was closed")]
    Closed,
}

impl BusError {
    pub(crate) fn iox(what: &'static str, e: impl std::fmt::Debug) -> Self {
        BusError::Iceoryx {
            what,
            detail: format!("{e:?}"),
        }
    }

    pub(crate) fn zenoh(what: &'static str, e: impl std::fmt::Display) -> Self {
        BusError::Zenoh {
            what,
            detail: e.to_string(),
        }
    }
}
