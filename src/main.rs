//! The `apf-arm` binary: parse, dispatch, map the outcome to an exit code.

mod cli;

use clap::Parser;
use cli::{Cli, error_code, run};
use std::process::ExitCode;

fn main() -> ExitCode {
    // Die quietly on a closed stdout (`apf-arm ... | head`), as command-line tools do, instead
    // of panicking on the failed write.
    #[cfg(unix)]
    // SAFETY: restoring the default action of a signal before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    // A panic is a bug: say so on one line instead of a backtrace dump.
    std::panic::set_hook(Box::new(|info| {
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into());
        let at = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        eprintln!("error: internal error (a bug in apf-arm, please report it): {msg}{at}");
    }));
    let cli = Cli::parse();
    match run(cli) {
        Ok(exit) => ExitCode::from(exit.code()),
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(error_code(&e))
        }
    }
}
