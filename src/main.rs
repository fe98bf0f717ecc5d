//! The `pdd` command line. Errors are reported with `anyhow` here and in `cli`, only.

mod cli;

fn main() {
    restore_sigpipe();
    pdd::encoders::kernels::configure_candle_threads();
    std::process::exit(cli::main());
}

/// Rust ignores SIGPIPE, so a write to a closed pipe (`pdd ... --json | head`) is an error
/// that `println!` turns into a panic, exit code 101 and a backtrace. Restored to the
/// default, the process ends as other command-line tools do when a reader leaves early.
#[cfg(unix)]
fn restore_sigpipe() {
    // SAFETY: called first thing in main, before any other thread exists; SIG_DFL is a valid
    // disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

#[cfg(not(unix))]
fn restore_sigpipe() {}
