//! One test per fixture file (datatest-stable): each `tests/fixtures/**/*.blk` is checked
//! against its expectation (`_ok`, `_err`, `_warn`), its spans and its snapshot, and can be
//! run alone by its path: `cargo test --release --test fixtures -- sim/stop_err.blk`.

use std::path::Path;

mod fixture_check;

fn fixture(path: &Path) -> datatest_stable::Result<()> {
    if !fixture_check::is_part(path) {
        fixture_check::check_fixture(path);
    }
    Ok(())
}

datatest_stable::harness! {
    { test = fixture, root = "tests/fixtures", pattern = r"\.blk$" },
}
