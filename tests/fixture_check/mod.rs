//! What every fixture file must satisfy, shared by the per-file test binary
//! (`tests/fixture_files.rs`, one test per file) and the suite-wide coverage test
//! (`tests/it/fixtures.rs`). A fixture `tests/fixtures/<phase>/<what_it_shows>.blk` is
//! checked and snapshotted (source and rendered diagnostics together, colour off, 80
//! columns): `*_ok.blk` must give no diagnostic at all, `*_err.blk` at least one error,
//! `*_warn.blk` only warnings. Files named `*.part.blk` are only imported by other fixtures.
//! Every fixture also passes the span invariants.

// Two test binaries include this module, each using its own part of it.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use blk::base::{Diagnostic, FileId, SourceMap, Span};
use blk::cli::render_human;
use blk::front;
use blk::front::{Analysis, DiskLoader};
use blk::resolve::RootSource;
use blk::syntax::ast;

/// The folder of the fixtures.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

/// Every fixture under `root()`, sorted (imported-only `.part.blk` files left out).
pub fn all() -> Vec<PathBuf> {
    let mut paths = Vec::new();
    collect(&root(), &mut paths);
    paths.sort();
    paths
}

/// True for a file that is only imported by other fixtures.
pub fn is_part(path: &Path) -> bool {
    path.to_string_lossy().ends_with(".part.blk")
}

/// The front end's analysis of a fixture, loaded by its path from the project root as a
/// user would name it.
pub fn analyze(path: &Path) -> Analysis {
    front::analyze(&DiskLoader, &[RootSource::Path(relative_path(path))])
}

fn collect(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            collect(&path, out);
        } else if path.extension().is_some_and(|ext| ext == "blk") && !is_part(&path) {
            out.push(path);
        }
    }
}

/// Check one fixture and compare its snapshot; returns the codes it showed.
pub fn check_fixture(path: &Path) -> Vec<&'static str> {
    // insta reads a relative snapshot folder from this file's folder: make it absolute.
    let absolute = Path::new(env!("CARGO_MANIFEST_DIR")).join(path);
    let path = absolute.as_path();
    let relative = relative_path(path);
    let analysis = analyze(path);
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or_default()
        .to_string();
    let errors = analysis.diagnostics.iter().filter(|d| d.is_error()).count();
    if stem.ends_with("_ok") {
        assert!(
            analysis.diagnostics.is_empty(),
            "{}: expected no diagnostics, got:\n{}",
            relative.display(),
            render_human(analysis.sources(), &analysis.diagnostics, 80)
        );
    } else if stem.ends_with("_err") {
        assert!(errors > 0, "{}: expected an error", relative.display());
    } else if stem.ends_with("_warn") {
        assert!(
            errors == 0 && !analysis.diagnostics.is_empty(),
            "{}: expected warnings only",
            relative.display()
        );
    } else {
        panic!(
            "{}: a fixture name ends in _ok, _err or _warn",
            relative.display()
        );
    }
    check_diagnostic_spans(analysis.sources(), &analysis.diagnostics);
    for (id, file) in analysis.loaded.files.iter().enumerate() {
        check_tree_spans(analysis.sources(), FileId(id as u32), file);
    }
    let source = std::fs::read_to_string(path).unwrap_or_default();
    let rendered = render_human(analysis.sources(), &analysis.diagnostics, 80);
    let codes: Vec<&'static str> = analysis
        .diagnostics
        .iter()
        .map(|d| d.code.as_str())
        .collect();
    // What the checker inferred (each param, port, state and let with its type and unit),
    // for a fixture that must check clean: the snapshot shows what was computed.
    let inferred = if stem.ends_with("_ok") {
        format!(
            "\nINFERRED\n{}",
            blk::check::summary::describe(
                &analysis.program,
                &analysis.checked,
                &analysis.loaded.roots
            )
        )
    } else {
        String::new()
    };
    let mut settings = insta::Settings::clone_current();
    settings.set_snapshot_path(path.parent().unwrap_or(Path::new(".")));
    settings.set_prepend_module_to_snapshot(false);
    settings.set_input_file(path);
    settings.set_omit_expression(true);
    settings.bind(|| {
        insta::assert_snapshot!(
            stem.as_str(),
            format!(
                "SOURCE\n{source}\nCODES {}\n\nDIAGNOSTICS\n{rendered}{inferred}",
                codes.join(" ")
            )
        );
    });
    codes
}

/// Codes that a fixture file cannot produce, each tested elsewhere.
pub const UNREACHABLE_FROM_FIXTURES: &[&str] = &[
    // Its note names the file's absolute path, which differs from machine to machine:
    // tests/it/paths.rs.
    "W007",
    // Retired: a unit is written without spaces, so no name is read as a unit by surprise
    // (docs/language.md, units).
    "W006",
    // Needs a file over 64 MiB: tests/it/robustness.rs.
    "P010", // A run-time fault, not a check: tests/it/run.rs.
    "S101", // A run-time warning, not a check: tests/it/run.rs.
    "W101",
    // Found by `blk run` on the logged values, not by the checker: tests/it/faults.rs.
    "W102", "W103",
    // An elaboration limitation (no checked model should produce it): every example and
    // test model runs without it.
    "E009", // Found when a sim is elaborated, not by the checker: tests/it/filters.rs.
    "E010",
    // BOOM deck codes: decks are not .blk files; each code is shown by a case of
    // tests/fixtures/boom_decks, which tests/it/boom_decks.rs checks.
    "D001", "D002", "D003", "D004", "D005", "D006", "D007", "D008", "D009", "D010", "D011",
];

fn relative_path(path: &Path) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    path.strip_prefix(root)
        .map(Path::to_path_buf)
        .unwrap_or_else(|_| path.to_path_buf())
}

fn check_span(sources: &SourceMap, span: Span, what: &str) {
    let file = sources
        .get(span.file)
        .unwrap_or_else(|| panic!("{what}: span in unknown file {:?}", span.file));
    assert!(span.start <= span.end, "{what}: span {span:?} is reversed");
    assert!(
        (span.end as usize) <= file.text.len(),
        "{what}: span {span:?} ends past the file ({} bytes)",
        file.text.len()
    );
    assert!(
        file.text.is_char_boundary(span.start as usize)
            && file.text.is_char_boundary(span.end as usize),
        "{what}: span {span:?} splits a character"
    );
}

/// Every label lies inside its file, on character boundaries; exactly one is primary.
pub fn check_diagnostic_spans(sources: &SourceMap, diagnostics: &[Diagnostic]) {
    for diagnostic in diagnostics {
        assert!(
            !diagnostic.message.is_empty(),
            "{}: empty message",
            diagnostic.code.as_str()
        );
        assert_eq!(
            diagnostic
                .labels
                .iter()
                .filter(|label| label.primary)
                .count(),
            1,
            "{}: {} must have one primary label",
            diagnostic.code.as_str(),
            diagnostic.message
        );
        for label in &diagnostic.labels {
            check_span(
                sources,
                label.span,
                &format!("{} label", diagnostic.code.as_str()),
            );
        }
    }
}

/// Children lie inside their parents, items and statements follow each other.
pub fn check_tree_spans(sources: &SourceMap, file: FileId, tree: &ast::File) {
    check_span(sources, tree.span, "file");
    let mut last_end = 0;
    for item in &tree.items {
        let span = item_span(item);
        check_span(sources, span, "item");
        assert!(
            span.file == file && tree.span.contains(span),
            "item {span:?} outside its file"
        );
        assert!(span.start >= last_end, "items overlap at {span:?}");
        last_end = span.end;
        match item {
            ast::Item::Block(block) => {
                let mut last = block.span.start;
                for stmt in &block.body {
                    let span = stmt_span(stmt);
                    assert!(
                        block.span.contains(span),
                        "statement {span:?} outside block {:?}",
                        block.span
                    );
                    assert!(span.start >= last, "statements overlap at {span:?}");
                    last = span.end;
                    stmt_exprs(stmt, |expr| check_expr(expr, span));
                }
            }
            ast::Item::Const(constant) => check_expr(&constant.value, constant.span),
            ast::Item::Study(study) => {
                for stmt in &study.body {
                    study_exprs(stmt, |expr| check_expr(expr, study.span));
                }
            }
            ast::Item::Use(_) | ast::Item::Error(_) => {}
        }
    }
}

fn item_span(item: &ast::Item) -> Span {
    match item {
        ast::Item::Use(use_item) => use_item.span,
        ast::Item::Const(constant) => constant.span,
        ast::Item::Block(block) => block.span,
        ast::Item::Study(study) => study.span,
        ast::Item::Error(span) => *span,
    }
}

fn stmt_span(stmt: &ast::Stmt) -> Span {
    match stmt {
        ast::Stmt::Decl(decl) => decl.span,
        ast::Stmt::Der { span, .. }
        | ast::Stmt::Assign { span, .. }
        | ast::Stmt::Warn { span, .. }
        | ast::Stmt::Error(span) => *span,
    }
}

fn stmt_exprs(stmt: &ast::Stmt, mut visit: impl FnMut(&ast::Expr)) {
    match stmt {
        ast::Stmt::Decl(decl) => {
            if let Some(value) = &decl.value {
                visit(value);
            }
        }
        ast::Stmt::Der { value, .. } => visit(value),
        ast::Stmt::Assign { target, value, .. } => {
            visit(target);
            visit(value);
        }
        ast::Stmt::Warn { cond, message, .. } => {
            visit(cond);
            if let Some(message) = message {
                visit(message);
            }
        }
        ast::Stmt::Error(_) => {}
    }
}

fn study_exprs(stmt: &ast::StudyStmt, mut visit: impl FnMut(&ast::Expr)) {
    match stmt {
        ast::StudyStmt::Setting { value, .. } => visit(value),
        ast::StudyStmt::When { cond, .. } => visit(cond),
        ast::StudyStmt::Directive { entries, every, .. } => {
            for entry in entries {
                visit(&entry.path);
            }
            if let Some(every) = every {
                visit(every);
            }
        }
        ast::StudyStmt::Vary { target, dist, .. } => {
            visit(target);
            visit(dist);
        }
        ast::StudyStmt::Error(_) => {}
    }
}

/// Every expression lies inside its parent (iteratively: fixtures may be deep).
fn check_expr(root: &ast::Expr, parent: Span) {
    let mut stack = vec![(root, parent)];
    while let Some((expr, parent)) = stack.pop() {
        assert!(
            parent.contains(expr.span),
            "expression {:?} outside its parent {parent:?}",
            expr.span
        );
        let span = expr.span;
        let mut push = |child| stack.push((child, span));
        match &expr.kind {
            ast::ExprKind::Field { base, .. } => push(base),
            ast::ExprKind::Index { base, indices } => {
                push(base);
                indices.iter().for_each(&mut push);
            }
            ast::ExprKind::Call { args, .. } => args.iter().for_each(|arg| push(&arg.value)),
            ast::ExprKind::Unary { operand, .. } => push(operand),
            ast::ExprKind::Compare { lhs, rhs, .. } => {
                push(lhs);
                push(rhs);
            }
            ast::ExprKind::Chain { first, rest } => {
                push(first);
                rest.iter().for_each(|(_, _, operand)| push(operand));
            }
            ast::ExprKind::If {
                cond,
                then,
                otherwise,
            } => {
                push(cond);
                push(then);
                push(otherwise);
            }
            ast::ExprKind::Vector(elements) => elements.iter().for_each(&mut push),
            ast::ExprKind::Matrix(rows) => rows.iter().flatten().for_each(&mut push),
            ast::ExprKind::WithUnit { value, .. } => push(value),
            ast::ExprKind::Comprehension { body, iter, .. } => {
                push(body);
                push(iter);
            }
            ast::ExprKind::Range { lo, hi } => {
                push(lo);
                push(hi);
            }
            ast::ExprKind::Paren(inner) => push(inner),
            _ => {}
        }
    }
}
