//! `terraingen course`: one benchmark course, or the whole grid with a manifest.

use anyhow::Result;
use clap::Args;

/// Options of `terraingen course`.
#[derive(Args, Debug)]
pub struct CourseArgs {}

/// Runs `terraingen course`.
pub fn run(_args: &CourseArgs) -> Result<()> {
    anyhow::bail!("not yet")
}
