//! Why a recording or an `inspect` failed. Each error says what the logger was doing; the
//! error that made it fail is its [`source`](std::error::Error::source), so a binary that
//! prints the chain (`arm-logger: cannot write the log files: /d/a.csv: Input/output
//! error`) says all of it.

use armd_client::ConnectError;
use std::io;
use std::path::PathBuf;

/// Why arm-logger failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Options that do not fit together, or that name nothing there is (exit code 2, like
    /// clap's own refusals).
    #[error("{0}")]
    BadArguments(String),
    /// The SIGINT/SIGTERM handlers could not be installed.
    #[error("cannot install the signal handlers")]
    Signals(#[source] io::Error),
    /// The `--out` directory could not be created.
    #[error("cannot create the directory {}", .path.display())]
    CreateDir {
        /// The directory.
        path: PathBuf,
        /// Why not.
        #[source]
        source: io::Error,
    },
    /// The writer thread could not be started.
    #[error("cannot start the writer thread")]
    StartWriter(#[source] io::Error),
    /// The writer thread panicked.
    #[error("the writer thread panicked")]
    WriterPanicked,
    /// The writer thread ended (on an error of its own, reported instead where known).
    #[error("the writer thread stopped")]
    WriterStopped,
    /// A log file could not be written for another reason than a full disk.
    #[error("cannot write the log files")]
    Write(#[source] io::Error),
    /// A log file could not be closed (its last data written, its summary added).
    #[error("cannot close the log files")]
    Close(#[source] io::Error),
    /// The daemon (or the bridge serving it) could not be reached or used.
    #[error(transparent)]
    Connect(#[from] ConnectError),
    /// A `--remote` configuration the bridge refused as bad input.
    #[error(transparent)]
    RemoteConfig(#[from] armd_client::exit::InputError),
    /// With `--remote`: the session opened, but no arm-zenoh serves the robot there.
    #[error("no arm-zenoh serves {0} (is it running, with this --robot?)")]
    NoBridge(String),
    /// With `--remote`: the bridge went away before its first sample (without `--wait`).
    #[error("arm-zenoh serving {0} went away before the first state")]
    BridgeGone(String),
    /// The daemon speaks another version of the IPC protocol.
    #[error(
        "armd publishes IPC protocol version {daemon}, this logger reads version {logger}: \
         update one of them"
    )]
    Protocol {
        /// The daemon's version.
        daemon: u32,
        /// This logger's (`armd_ipc_types::PROTOCOL_VERSION`).
        logger: u32,
    },
    /// `inspect`: the file could not be opened.
    #[error("cannot open {}", .path.display())]
    Open {
        /// The file.
        path: PathBuf,
        /// Why not.
        #[source]
        source: io::Error,
    },
    /// `inspect`: the file could not be read.
    #[error("cannot read {}", .path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why not.
        #[source]
        source: io::Error,
    },
    /// `inspect`: the file holds no message of either format.
    #[error(
        "{} is neither a readable MCAP file nor an arm-logger CSV file: {why}",
        .path.display()
    )]
    NotALog {
        /// The file.
        path: PathBuf,
        /// Why reading it stopped.
        why: String,
    },
    /// Standard output could not be written (a closed reader is a quiet end: see
    /// [`armd_client::out`]).
    #[error("cannot write to standard output")]
    Stdout(#[source] io::Error),
}

impl Error {
    /// The program's exit code for this error: 2 for bad arguments, 1 for any other.
    pub fn exit_code(&self) -> u8 {
        match self {
            Error::BadArguments(_) => 2,
            _ => 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::error::Error as _;

    /// The error says what failed and keeps why as its source, which a chain printer
    /// (the binary's) shows after it.
    #[test]
    fn the_cause_is_the_source() {
        let e = Error::Write(io::Error::other("/d/a.csv: EIO"));
        assert_eq!(e.to_string(), "cannot write the log files");
        assert_eq!(e.source().unwrap().to_string(), "/d/a.csv: EIO");
        let first: &(dyn std::error::Error + 'static) = &e;
        let chain: Vec<String> = std::iter::successors(Some(first), |&e| e.source())
            .map(|e| e.to_string())
            .collect();
        assert_eq!(chain, ["cannot write the log files", "/d/a.csv: EIO"]);
        let e = Error::Protocol {
            daemon: 3,
            logger: 2,
        };
        assert!(e.source().is_none());
        assert_eq!(e.exit_code(), 1);
        assert_eq!(Error::BadArguments("x".into()).exit_code(), 2);
    }
}
