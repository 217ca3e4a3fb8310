use thiserror::Error;

/// Why a configuration could not be used. Every variant names its file (or origin).
#[derive(Debug, Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: String,
        /// Why not.
        #[source]
        source: std::io::Error,
    },
    /// The text is not TOML of the configuration's shape (an unknown key included).
    #[error("{origin}: {message}")]
    Parse {
        /// The file or origin of the text.
        origin: String,
        /// The TOML parser's message.
        message: String,
    },
    /// A value is out of its range ([`crate::Config::validate`]).
    #[error("{origin}: `{key}`: {reason}")]
    Invalid {
        /// The file or origin of the text.
        origin: String,
        /// The key's dotted name, e.g. `controller.kp`.
        key: String,
        /// What is wrong with its value.
        reason: String,
    },
}
