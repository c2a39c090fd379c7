//! Fuzz the whole front end: any bytes, read as the loader would (invalid UTF-8 replaced),
//! must come back as diagnostics, never as a panic, a hang or an out-of-range span.
//!
//! From the repository root (on a stable toolchain `RUSTC_BOOTSTRAP=1` stands in for
//! nightly; `-s none` skips AddressSanitizer, which safe Rust hardly needs, for ~5x the
//! executions per second):
//!
//! ```text
//! RUSTC_BOOTSTRAP=1 cargo fuzz run -s none check fuzz/corpus/check fuzz/seeds examples -- \
//!     -dict=fuzz/blk.dict -max_total_time=300 -max_len=8192 -timeout=10 -rss_limit_mb=4096
//! ```

#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let analysis = blk::front::analyze_text("fuzz.blk", &text);
    for diagnostic in &analysis.diagnostics {
        assert!(
            !diagnostic.code.as_str().is_empty(),
            "diagnostic without a code: {diagnostic:?}"
        );
        assert!(
            !diagnostic.message.is_empty(),
            "diagnostic without a message: {diagnostic:?}"
        );
        let primaries = diagnostic
            .labels
            .iter()
            .filter(|label| label.primary)
            .count();
        assert_eq!(
            primaries, 1,
            "diagnostic without exactly one primary label: {diagnostic:?}"
        );
        for label in &diagnostic.labels {
            let span = label.span;
            let file = analysis.sources().get(span.file);
            assert!(file.is_some(), "label in an unknown file: {diagnostic:?}");
            if let Some(file) = file {
                let (start, end) = (span.start as usize, span.end as usize);
                assert!(start <= end, "inverted span: {diagnostic:?}");
                assert!(
                    end <= file.text.len(),
                    "span past the end of `{}`: {diagnostic:?}",
                    file.name
                );
                assert!(
                    file.text.is_char_boundary(start) && file.text.is_char_boundary(end),
                    "span not on char boundaries: {diagnostic:?}"
                );
            }
        }
    }
});
