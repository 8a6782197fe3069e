//! `terraingen eval`: success-rate tables of policies on the benchmark courses.

use anyhow::Result;
use clap::Args;

/// Options of `terraingen eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {}

/// Runs `terraingen eval`.
pub fn run(_args: &EvalArgs) -> Result<()> {
    anyhow::bail!("not yet")
}
