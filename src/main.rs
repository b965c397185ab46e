//! The `apf-arm` binary: parse, dispatch, map the outcome to an exit code.

mod cli;

use clap::Parser;
use cli::{Cli, error_code, run};
use std::process::ExitCode;

fn main() -> ExitCode {
    // A build for a higher x86-64 level (.cargo/config.toml) on a processor without it: say
    // so first, before the rest of the program meets an instruction the processor lacks
    // (std itself is built for the baseline; seen under qemu-x86_64 -cpu Westmere).
    #[cfg(target_arch = "x86_64")]
    if let Some(feature) = missing_processor_feature() {
        eprintln!(
            "error: this build of apf-arm uses the processor feature `{feature}`, which this \
             processor lacks; build it for this machine with \
             RUSTFLAGS=\"-C target-cpu=native\" cargo build --release"
        );
        return ExitCode::from(2);
    }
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

/// The first instruction-set extension this build was compiled to use (the x86-64-v3 level
/// of `.cargo/config.toml`, or whatever `RUSTFLAGS` chose) that the processor running it
/// lacks, if any, read from CPUID (`is_x86_feature_detected!` answers `true` for a feature
/// the build enables, whatever the processor).
#[cfg(target_arch = "x86_64")]
#[inline(never)]
fn missing_processor_feature() -> Option<&'static str> {
    let cpuid = raw_cpuid::CpuId::new();
    let basic = cpuid.get_feature_info();
    let leaf7 = cpuid.get_extended_feature_info();
    let ext = cpuid.get_extended_processor_and_feature_identifiers();
    let b = |f: fn(&raw_cpuid::FeatureInfo) -> bool| basic.as_ref().is_some_and(f);
    let e = |f: fn(&raw_cpuid::ExtendedFeatures) -> bool| leaf7.as_ref().is_some_and(f);
    let avx = b(|f| f.has_avx() && f.has_oxsave());
    // (built for it, its name, the processor has it)
    macro_rules! feature {
        ($name:tt, $present:expr) => {
            (cfg!(target_feature = $name), $name, $present)
        };
    }
    [
        feature!("sse3", b(|f| f.has_sse3())),
        feature!("ssse3", b(|f| f.has_ssse3())),
        feature!("sse4.1", b(|f| f.has_sse41())),
        feature!("sse4.2", b(|f| f.has_sse42())),
        feature!("popcnt", b(|f| f.has_popcnt())),
        feature!("avx", avx),
        feature!("avx2", avx && e(|f| f.has_avx2())),
        feature!("fma", avx && b(|f| f.has_fma())),
        feature!("f16c", avx && b(|f| f.has_f16c())),
        feature!("bmi1", e(|f| f.has_bmi1())),
        feature!("bmi2", e(|f| f.has_bmi2())),
        feature!("movbe", b(|f| f.has_movbe())),
        feature!("lzcnt", ext.as_ref().is_some_and(|f| f.has_lzcnt())),
    ]
    .into_iter()
    .find(|&(built_for, _, present)| built_for && !present)
    .map(|(_, name, _)| name)
}
