//! Fuzz the run pipeline: any bytes that the checker accepts are elaborated, compiled and
//! run for a bounded number of steps. Each stage must answer with diagnostics, a build
//! error or a run-time fault — never a panic, a stack overflow or a hang — and a fault must
//! keep the rows written before it.
//!
//! From the repository root (see `check.rs` for the flags):
//!
//! ```text
//! RUSTC_BOOTSTRAP=1 cargo fuzz run -s none run fuzz/corpus/run fuzz/seeds examples -- \
//!     -dict=fuzz/blk.dict -max_total_time=300 -max_len=8192 -timeout=20 -rss_limit_mb=4096
//! ```

#![no_main]

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use blk::elab::Overrides;
use blk::resolve::hir::StudyId;
use blk::solve::run::{Control, run_with};
use blk::syntax::ast::StudyKind;
use libfuzzer_sys::fuzz_target;

/// Accepted steps after which a run is stopped (progress is reported every 1024 steps).
const MAX_PROGRESS_CALLS: u64 = 8;

/// Rows after which a run is stopped.
const MAX_ROWS: u64 = 2_000;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let analysis = blk::front::analyze_text("fuzz.blk", &text);
    if analysis.diagnostics.iter().any(|d| d.is_error()) {
        return;
    }
    for (index, study) in analysis.program.studies.iter().enumerate() {
        if study.kind != StudyKind::Sim {
            continue;
        }
        let Ok(elaborated) = blk::elab::elaborate_with(
            &analysis.program,
            &analysis.checked,
            StudyId(index as u32),
            &Overrides::new(),
            &[],
        ) else {
            continue;
        };
        let Ok(mut compiled) = blk::eval::compile(&elaborated.model) else {
            continue;
        };
        let cancel = AtomicBool::new(false);
        let progress_calls = AtomicU64::new(0);
        let progress = |_t: f64| {
            if progress_calls.fetch_add(1, Ordering::Relaxed) + 1 >= MAX_PROGRESS_CALLS {
                cancel.store(true, Ordering::Relaxed);
            }
        };
        let mut rows = 0u64;
        let mut last_time = f64::NEG_INFINITY;
        let mut on_row = |t: f64, _slots: &[f64]| -> std::io::Result<()> {
            assert!(t >= last_time || t.is_nan(), "rows out of time order: {t} after {last_time}");
            last_time = t;
            rows += 1;
            if rows >= MAX_ROWS {
                cancel.store(true, Ordering::Relaxed);
            }
            Ok(())
        };
        let control = Control {
            cancel: Some(&cancel),
            progress: Some(&progress),
        };
        // A fault is an answer, not a failure: only a panic or an abort is a finding.
        let _ = run_with(&mut compiled, &elaborated.plan, &mut on_row, control);
    }
});
