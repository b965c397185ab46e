//! Helpers shared by the integration tests: running the `apf-arm` binary as a user would.
#![allow(dead_code)] // each test crate uses some of them

use std::path::Path;
use std::process::{Command, Output};

/// The `apf-arm` binary, to be run from the crate's root (where `scenarios/` is).
pub fn apf_arm() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_apf-arm"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

/// Run `apf-arm args` from `dir`.
pub fn run_in(dir: &Path, args: &[&str]) -> Output {
    let mut c = apf_arm();
    c.args(args).current_dir(dir).output().expect("run apf-arm")
}

/// Run `apf-arm args` from the crate's root.
pub fn run(args: &[&str]) -> Output {
    run_in(Path::new(env!("CARGO_MANIFEST_DIR")), args)
}
