//! `biped`: simulate, control and analyse an underactuated three-link biped whose orientation
//! is estimated by finite-time sliding-mode observers.
//!
//! Exit codes: 0 when the command ran (a gait that falls is a result, reported in its
//! `"outcome"`), 2 for bad input (arguments, configuration, states), 1 for anything else.

use biped::{BadInput, cli, commands};
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    // Rust ignores SIGPIPE, so writing to a closed pipe (`biped ... | head`) would panic; the
    // default action ends the process quietly, as other command-line tools do.
    #[cfg(unix)]
    #[allow(unsafe_code)] // The workspace denies unsafe code; this call has no safe wrapper.
    // SAFETY: called once at start-up, before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let args = cli::Cli::parse();
    match commands::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if let Some(b) = e.downcast_ref::<BadInput>() {
                eprintln!("error: {b}");
                ExitCode::from(2)
            } else {
                eprintln!("error: {e:#}");
                ExitCode::from(1)
            }
        }
    }
}
