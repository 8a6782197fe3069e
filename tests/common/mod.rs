//! Helpers shared by the tests that run the `terraingen` binary.

// each test crate uses its own subset
#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

/// A small evaluation: one policy, one trial on each obstacle course, into `e/`, one thread.
pub const SMALL_EVAL: &[&str] = &[
    "eval",
    "--policy",
    "builtin:high",
    "--courses",
    "obstacle",
    "--trials",
    "1",
    "-o",
    "e",
    "-j",
    "1",
];

/// The binary under test.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_terraingen"))
}

/// Runs the binary with `args` in `dir`.
pub fn run(args: &[&str], dir: &Path) -> Output {
    bin()
        .args(args)
        .current_dir(dir)
        .output()
        .expect("terraingen runs")
}

/// What it printed to stderr.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}
