//! Exit codes shared by the command-line clients: 2 for the user's input (a bad value, a
//! refused plan), 1 for everything else (no daemon, a fault, a lost connection).

use crate::ConnectError;
use std::error::Error;

/// An error caused by the user's input or a refusal; exits with code 2.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

/// Wraps an error as bad input (exit 2). The binaries' `?` turns it into their own error
/// type (an `anyhow::Error`), which [`exit_code`] still recognises.
pub fn input_error(e: impl std::fmt::Display) -> InputError {
    InputError(e.to_string())
}

/// The error and the errors it wraps, outermost first (what `anyhow::Error::chain` walks).
pub(crate) fn chain<'a>(
    e: &'a (dyn Error + 'static),
) -> impl Iterator<Item = &'a (dyn Error + 'static)> {
    std::iter::successors(Some(e), |&e| e.source())
}

/// The error and its causes in one line, outermost first, as `anyhow`'s `{:#}` prints a
/// chain, but without a cause whose text the line already holds. The libraries' errors put
/// their cause's words into their own message (so a caller that shows only the message, as
/// a ROS goal's error string or a JSON report does, still says why) *and* keep the cause as
/// their `source()`; printed as a chain that would say it twice.
pub fn describe<E: AsRef<dyn Error + 'static>>(e: &E) -> String {
    let mut line = String::new();
    for cause in chain(e.as_ref()) {
        let text = cause.to_string();
        if text.is_empty() || line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

/// 2 for bad input (an [`InputError`] or a network configuration the clients cannot use,
/// [`ConnectError::RemoteConfig`], or an error that wraps one, such as an `anyhow::Error`
/// with context added), 1 otherwise.
pub fn exit_code<E: AsRef<dyn Error + 'static>>(e: &E) -> u8 {
    let input = |c: &(dyn Error + 'static)| {
        c.is::<InputError>() || matches!(c.downcast_ref(), Some(ConnectError::RemoteConfig(_)))
    };
    if chain(e.as_ref()).any(input) {
        2
    } else {
        1
    }
}

#[cfg(test)]
mod tests {
    #[derive(Debug, thiserror::Error)]
    #[error("cannot open service `arm/state`: {0}")]
    struct Outer(#[source] std::io::Error);

    #[derive(Debug, thiserror::Error)]
    #[error("the daemon is gone")]
    struct Wrapper(#[source] Outer);

    #[test]
    fn describe_says_each_cause_once() {
        let io = || std::io::Error::other("no such service");
        let e: Box<dyn std::error::Error> = Box::new(Wrapper(Outer(io())));
        assert_eq!(
            super::describe(&e),
            "the daemon is gone: cannot open service `arm/state`: no such service"
        );
        // A cause the message does not hold is added, as a chain prints it.
        #[derive(Debug, thiserror::Error)]
        #[error("cannot start")]
        struct Bare(#[source] std::io::Error);
        let e: Box<dyn std::error::Error> = Box::new(Bare(io()));
        assert_eq!(super::describe(&e), "cannot start: no such service");
    }

    use super::*;

    /// An error with context on top, as `anyhow::Context` adds it.
    #[derive(Debug, thiserror::Error)]
    #[error("while planning")]
    struct Context(#[source] Box<dyn Error + Send + Sync>);

    #[test]
    fn input_errors_exit_2_even_under_context() {
        let bad: Box<dyn Error> = Box::new(input_error("`x` is not a number"));
        assert_eq!(bad.to_string(), "`x` is not a number");
        assert_eq!(exit_code(&bad), 2);
        let wrapped: Box<dyn Error> = Box::new(Context(Box::new(input_error("bad"))));
        assert_eq!(exit_code(&wrapped), 2);
        let other: Box<dyn Error> = Box::new(std::io::Error::other("link lost"));
        assert_eq!(exit_code(&other), 1);
        let wrapped: Box<dyn Error> = Box::new(Context(Box::new(std::io::Error::other("x"))));
        assert_eq!(exit_code(&wrapped), 1);
        let remote: Box<dyn Error> = Box::new(Context(Box::new(ConnectError::RemoteConfig(
            "bad endpoint".into(),
        ))));
        assert_eq!(exit_code(&remote), 2);
        let remote: Box<dyn Error> = Box::new(ConnectError::Remote("no bridge".into()));
        assert_eq!(exit_code(&remote), 1);
    }
}
