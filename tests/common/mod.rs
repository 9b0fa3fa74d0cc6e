//! Helpers shared by the CLI integration tests (`tests/cli_*.rs`, each includes this as `mod common;`).
//!
//! A folder module, so that cargo does not build it as a test target of its own.

use std::process::Command;

/// The `partloc` binary built for this test run.
///
/// `CARGO_BIN_EXE_partloc` is set only while cargo compiles the package's integration tests, so
/// this has to be compiled inside each test crate rather than in a library.
pub fn partloc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_partloc"))
}
