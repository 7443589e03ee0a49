//! Ctrl-C (SIGINT) for the commands that write an output directory.
//!
//! While a [`Staging`] guard is alive (an `OutputDir` is being filled), the first Ctrl-C only
//! sets the cancel flag: the simulation stops at its next step (`run_until`), the command
//! returns an error, the `OutputDir` is dropped and removes its staging directory, and the
//! process exits 2 with one `error: interrupted` line. Outside a guard, or at a second Ctrl-C,
//! the process exits 130 at once (nothing staged to clean).

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

static CANCEL: AtomicBool = AtomicBool::new(false);
static STAGING: AtomicUsize = AtomicUsize::new(0);

/// Install the handler (once; a failure leaves the default action, which ends the process).
pub fn install() {
    let _ = ctrlc::set_handler(|| {
        if CANCEL.swap(true, Ordering::SeqCst) || STAGING.load(Ordering::SeqCst) == 0 {
            eprintln!("error: interrupted (Ctrl-C)");
            std::process::exit(130);
        }
    });
}

/// The cancel flag, for `*_until` calls.
pub fn flag() -> &'static AtomicBool {
    &CANCEL
}

/// Marks an output directory being staged; create it before the `OutputDir` so that it is
/// dropped after it (locals drop in reverse order).
pub struct Staging(());

impl Staging {
    /// Enter the staged section.
    pub fn begin() -> Self {
        STAGING.fetch_add(1, Ordering::SeqCst);
        Self(())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        STAGING.fetch_sub(1, Ordering::SeqCst);
    }
}

/// `Err` once Ctrl-C was pressed: nothing is written to `out`.
pub fn check(out: &Path) -> anyhow::Result<()> {
    if CANCEL.load(Ordering::SeqCst) {
        anyhow::bail!(
            "interrupted (Ctrl-C): nothing was written to {} (its staging directory was removed)",
            out.display()
        );
    }
    Ok(())
}
