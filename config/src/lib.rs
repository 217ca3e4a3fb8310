//! The TOML configuration of `armd` and its offline simulator.
//!
//! Every section has `#[serde(default)]` and an explicit [`Default`] equal to the shipped
//! file [`DEFAULT_TOML`] (a test keeps the two in step). Unknown keys are rejected by serde;
//! values out of range are rejected by [`Config::validate`] with the key's dotted name.
//!
//! ```
//! let cfg = armd_config::Config::from_toml_str("[loop]\nrate_hz = 500\n", "inline").unwrap();
//! assert_eq!(cfg.loop_.rate_hz, 500);
//! assert_eq!(cfg.controller.kp, [60.0; 3]);
//! ```

#![deny(missing_docs)]

mod error;
mod types;
mod validate;
mod wire;

pub use error::ConfigError;
pub use types::*;
pub use validate::InvalidValue;

use std::path::Path;

/// The shipped default configuration file, identical to `Config::default()`.
pub const DEFAULT_TOML: &str = include_str!("../armd.toml");

impl Config {
    /// Parses and validates a TOML document; `origin` names it in error messages.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let cfg: Config = toml::from_str(text).map_err(|e| ConfigError::Parse {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        cfg.validate().map_err(|e| ConfigError::Invalid {
            origin: origin.to_string(),
            key: e.key,
            reason: e.reason,
        })?;
        Ok(cfg)
    }

    /// Reads, parses and validates a TOML file.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// The control period in ns: the loop's deadlines are this far apart. The one
    /// definition ([`period_ns_at`]); everything on the loop's grid takes it from here.
    pub fn period_ns(&self) -> u64 {
        period_ns_at(self.loop_.rate_hz)
    }

    /// The control period in seconds: [`Config::period_ns`] as seconds.
    pub fn period_s(&self) -> f64 {
        self.period_ns() as f64 / 1e9
    }
}

/// The period of a loop at `rate_hz`, ns, truncated to whole ns (at 1500 Hz 666 666 ns;
/// a rounded copy elsewhere would differ by 1 ns at 600, 1500 or 6000 Hz). 0 Hz gives
/// 1 s, so that a caller never divides by zero (validation refuses 0 Hz).
pub fn period_ns_at(rate_hz: u32) -> u64 {
    1_000_000_000 / u64::from(rate_hz.max(1))
}
