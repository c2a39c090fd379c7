//! The fixtures as a suite: at least 60 of them, and together they show every diagnostic
//! code (each file's own checks and snapshot are `tests/fixture_files.rs`, one test per
//! file, run by name with `cargo test --test fixtures -- parse/<name>.blk`).

use std::collections::BTreeSet;

use blk::base::Code;

#[path = "../fixture_check/mod.rs"]
mod fixture_check;

#[test]
fn fixtures_show_every_code() {
    let paths = fixture_check::all();
    assert!(
        paths.len() >= 60,
        "only {} fixtures; the suite promises at least 60",
        paths.len()
    );
    let seen: BTreeSet<&'static str> = paths
        .iter()
        .flat_map(|path| fixture_check::analyze(path).diagnostics)
        .map(|diagnostic| diagnostic.code.as_str())
        .collect();
    let missing: Vec<&str> = Code::ALL
        .iter()
        .map(|code| code.as_str())
        .filter(|code| {
            !seen.contains(code) && !fixture_check::UNREACHABLE_FROM_FIXTURES.contains(code)
        })
        .collect();
    assert!(missing.is_empty(), "codes no fixture shows: {missing:?}");
}
