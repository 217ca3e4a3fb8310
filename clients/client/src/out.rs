//! Standard output of the command-line clients, treated as Unix tools treat it: when its
//! reader goes away (`armctl ik 13.5 0 8 | head -0`, `armctl watch | head`), the program
//! ends quietly and successfully instead of panicking in `println!` ("failed printing to
//! stdout: Broken pipe") or printing an error.
//!
//! Why an error path and not SIGPIPE's default disposition (die at the write): the clients
//! hold iceoryx2 nodes and ports, and some hold more: `arm-traj` holds control of the arm,
//! `armctl step` has changed the daemon's gains, `armctl demo` may have started a daemon,
//! `arm-logger` has files open, `arm-vdev` a link to its pseudo-terminal. A process killed
//! by a signal runs no destructor: its node is left for the next client to clean up, and
//! what it holds is left as it was. So every write to stdout goes through [`stdout`] (or
//! [`outln!`](crate::outln) and [`out!`](crate::out)), which returns an `io::Result` like
//! any other write; a closed reader comes back as an error of kind `BrokenPipe` marked as
//! this program's standard output ([`is_closed`]), travels up through the same code that
//! releases control, restores gains and drops the ports, and `main` turns it into exit
//! status 0 without a message ([`closed`] for an error that may wrap it, such as an
//! `anyhow::Error`).
//!
//! Only stdout's own broken pipe is quiet: a `BrokenPipe` from a child's pipe or a socket
//! is not marked and stays an error.

use std::io::{self, Write};

/// The mark on the `BrokenPipe` error of a write to standard output.
#[derive(Debug)]
struct StdoutClosed;

impl std::fmt::Display for StdoutClosed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("standard output is closed")
    }
}

impl std::error::Error for StdoutClosed {}

/// Standard output, locked, whose broken pipe is marked (see the module documentation).
pub struct Stdout(io::StdoutLock<'static>);

/// Standard output (locked for as long as the value lives).
pub fn stdout() -> Stdout {
    Stdout(io::stdout().lock())
}

fn mark(e: io::Error) -> io::Error {
    if e.kind() == io::ErrorKind::BrokenPipe {
        io::Error::new(io::ErrorKind::BrokenPipe, StdoutClosed)
    } else {
        e
    }
}

impl Write for Stdout {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.0.write(buf).map_err(mark)
    }

    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.0.write_all(buf).map_err(mark)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.0.flush().map_err(mark)
    }
}

/// True when `e` is a write to standard output whose reader has gone away.
pub fn is_closed(e: &io::Error) -> bool {
    e.kind() == io::ErrorKind::BrokenPipe && e.get_ref().is_some_and(|i| i.is::<StdoutClosed>())
}

/// True when `e`, or an error it wraps, is a write to standard output whose reader has
/// gone away: `main` ends with exit status 0 and no message. `e` is anything that shows
/// itself as a `dyn Error`: an `anyhow::Error`, a `Box<dyn Error>`.
pub fn closed<E: AsRef<dyn std::error::Error + 'static>>(e: &E) -> bool {
    crate::exit::chain(e.as_ref())
        .any(|c| c.is::<StdoutClosed>() || c.downcast_ref::<io::Error>().is_some_and(is_closed))
}

/// `println!` through [`stdout`]: an `io::Result<()>` instead of a panic.
#[macro_export]
macro_rules! outln {
    () => {
        ::std::io::Write::write_all(&mut $crate::out::stdout(), b"\n")
    };
    ($($arg:tt)*) => {
        ::std::io::Write::write_fmt(
            &mut $crate::out::stdout(),
            format_args!("{}\n", format_args!($($arg)*)),
        )
    };
}

/// `print!` through [`stdout`]: an `io::Result<()>` instead of a panic.
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => {
        ::std::io::Write::write_fmt(&mut $crate::out::stdout(), format_args!($($arg)*))
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_stdouts_broken_pipe_is_a_quiet_end() {
        let marked = mark(io::Error::from(io::ErrorKind::BrokenPipe));
        assert!(is_closed(&marked));
        // A broken pipe of something else (a child's stdin, a socket) is not.
        assert!(!is_closed(&io::Error::from(io::ErrorKind::BrokenPipe)));
        assert!(!is_closed(&mark(io::Error::from(
            io::ErrorKind::PermissionDenied
        ))));
        let wrapped: Box<dyn std::error::Error> =
            Box::new(Context(mark(io::Error::from(io::ErrorKind::BrokenPipe))));
        assert!(closed(&wrapped));
        let other: Box<dyn std::error::Error> =
            Box::new(Context(io::Error::from(io::ErrorKind::BrokenPipe)));
        assert!(!closed(&other));
    }

    /// An error with context on top, as `anyhow::Context` adds it.
    #[derive(Debug, thiserror::Error)]
    #[error("cannot write the CSV")]
    struct Context(#[source] io::Error);
}
