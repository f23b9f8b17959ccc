//! The `biped` application as a library: the command-line interface, the scenario loading and
//! the loop options' checks (`config`), the fingerprints, and one module per command. The
//! `biped` binary is `main.rs` over it; the Python package (`python/`, issue 15) calls the same
//! functions so that its options are checked with the same messages and its runs carry the same
//! fingerprints as the command line's. It is the application's inside, not a stable API.
//!
//! Exit codes: 0 when the command ran (a gait that falls is a result, reported in its
//! `"outcome"`), 2 for bad input (arguments, configuration, states), 1 for anything else.

mod checkpoint;
pub mod cli;
pub mod commands;
mod computed;
pub mod config;
mod figures;
pub mod fingerprint;
pub mod output;
mod paper;
mod record;
mod report;
pub mod robots;

/// An error caused by the user's input: exit code 2.
#[derive(Debug)]
pub struct BadInput(pub String);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

/// `println!` that returns an error instead of panicking when standard output cannot be
/// written (a full disk, a closed pipe is handled by SIGPIPE): the command then exits 1 with
/// the cause.
#[macro_export]
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!($crate::output::Stdout, $($arg)*)
            .map_err(|e| anyhow::anyhow!("cannot write to standard output: {e}"))
    }};
}

/// `print!` that returns an error instead of panicking (see [`outln!`]).
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        write!($crate::output::Stdout, $($arg)*)
            .map_err(|e| anyhow::anyhow!("cannot write to standard output: {e}"))
    }};
}

/// Shorthand for a bad-input error.
pub fn bad_input(msg: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(BadInput(msg.into()))
}
