//! SIGINT and SIGTERM: a run stopped by either removes the temporary files of its writes in
//! progress and exits with 128 + the signal number (130, 143). A batch keeps its journal, so
//! the same command resumes it.

use anyhow::Result;

/// Starts a thread that waits for SIGINT or SIGTERM, then removes the pending temporaries
/// and exits. Elsewhere than on Unix it does nothing.
#[cfg(unix)]
pub(crate) fn install() -> Result<()> {
    use anyhow::Context;
    use signal_hook::consts::{SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])
        .context("cannot install the SIGINT/SIGTERM handler")?;
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            if let Some(signal) = signals.forever().next() {
                terraingen::export::remove_pending_temporaries();
                let name = if signal == SIGINT {
                    "SIGINT"
                } else {
                    "SIGTERM"
                };
                eprintln!("terraingen: stopped by {name}; temporary files removed");
                std::process::exit(128 + signal);
            }
        })
        .context("cannot start the signal thread")?;
    Ok(())
}

/// Elsewhere than on Unix the default handling stays.
#[cfg(not(unix))]
pub(crate) fn install() -> Result<()> {
    Ok(())
}
