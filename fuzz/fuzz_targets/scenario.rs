//! Fuzz the scenario parser: any bytes, read as a scenario file's text, must give a scenario
//! or a one-line input error, never a panic (nor a hang or an unbounded allocation).
//!
//! The scenario is anchored in the repository's `scenarios/` directory, so that relative
//! `robot` and mesh `file` paths of mutated shipped scenarios resolve to the real assets.

#![no_main]

use apf_arm::scenario::Scenario;
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    // A scenario file is UTF-8 text: the loader refuses anything else before parsing.
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let origin = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/fuzz.toml"));
    if let Err(e) = Scenario::from_str(text, origin).and_then(|s| s.check_tables()) {
        let msg = e.to_string();
        assert!(!msg.contains('\n'), "an error of more than one line: {msg}");
        assert_eq!(e.exit_code(), 2, "not an input error: {msg}");
    }
});
