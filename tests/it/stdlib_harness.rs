//! Running small models that use the standard library, through the real pipeline
//! (analyze → elaborate → compile → run), and reading the logged columns back; plus the
//! readers of the reference CSVs in `tests/fixtures/stdlib`.
//!
//! In: model text. Out: the logged rows by column name. It does not compute references:
//! each `stdlib_*` test computes its own, independently of the blocks.

use std::path::PathBuf;

use blk::cli::render_human;
use blk::elab::elaborate;
use blk::front;
use blk::resolve::hir::StudyId;
use blk::solve::run::{RunEnd, run};
use blk::syntax::ast::StudyKind;

/// The logged history of one run.
pub struct History {
    /// Column names, `t` first.
    pub names: Vec<String>,
    /// One row per logged instant.
    pub rows: Vec<Vec<f64>>,
    /// How the run ended.
    pub end: RunEnd,
    /// The `warn when` conditions that held (once each).
    pub warnings: Vec<blk::solve::run::RunWarning>,
}

impl History {
    fn index(&self, name: &str) -> usize {
        self.names
            .iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("no column `{name}` in {:?}", self.names))
    }

    /// One scalar column.
    pub fn column(&self, name: &str) -> Vec<f64> {
        let i = self.index(name);
        self.rows.iter().map(|row| row[i]).collect()
    }

    /// The columns of a logged vector, matrix or quaternion `base` (`base.x`, `base[1,2]` …),
    /// in slot order, as one vector per row.
    pub fn value(&self, base: &str) -> Vec<Vec<f64>> {
        let indices: Vec<usize> = self
            .names
            .iter()
            .enumerate()
            .filter(|(_, n)| {
                n.strip_prefix(base)
                    .is_some_and(|rest| rest.starts_with('.') || rest.starts_with('['))
            })
            .map(|(i, _)| i)
            .collect();
        assert!(
            !indices.is_empty(),
            "no columns `{base}…` in {:?}",
            self.names
        );
        self.rows
            .iter()
            .map(|row| indices.iter().map(|&i| row[i]).collect())
            .collect()
    }
}

/// Check, elaborate, compile and run the first sim of `text`; panics with the rendered
/// diagnostics when the text does not check.
pub fn run_text(text: &str) -> History {
    let analysis = front::analyze_text("test.blk", text);
    assert!(
        !analysis.has_errors(),
        "the model does not check:\n{}\n{text}",
        render_human(analysis.sources(), &analysis.diagnostics, 100)
    );
    let root = analysis.loaded.roots[0];
    let id = analysis
        .program
        .studies
        .iter()
        .position(|study| study.kind == StudyKind::Sim && study.file == root)
        .map(|index| StudyId(index as u32))
        .expect("a sim");
    let elaborated = match elaborate(&analysis.program, &analysis.checked, id) {
        Ok(elaborated) => elaborated,
        Err(diagnostics) => panic!(
            "the sim does not elaborate:\n{}",
            render_human(analysis.sources(), &diagnostics, 100)
        ),
    };
    let mut evaluator = blk::eval::compile(&elaborated.model).expect("the model compiles");
    let plan = &elaborated.plan;
    let mut names = vec!["t".to_string()];
    names.extend(plan.columns.iter().map(|column| column.name.clone()));
    let mut rows = Vec::new();
    let report = run(&mut evaluator, plan, &mut |t, slots| {
        let mut row = vec![t];
        row.extend(
            plan.columns
                .iter()
                .map(|column| slots[column.slot] / column.scale),
        );
        rows.push(row);
        Ok(())
    })
    .expect("the run completes");
    History {
        names,
        rows,
        end: report.end,
        warnings: report.warnings,
    }
}

/// A vector literal of numbers, each printed so that it reads back exactly.
pub fn literal(values: &[f64]) -> String {
    let cells: Vec<String> = values.iter().map(|v| format_exact(*v)).collect();
    format!("[{}]", cells.join(", "))
}

/// A number as the language reads it: `1e0`, `-2.5e-3` (a digit on both sides of any
/// point), reading back to the same f64.
pub fn format_exact(v: f64) -> String {
    format!("{v:e}")
}

/// A reference CSV from `tests/fixtures/stdlib/` (copies of the project's reference data).
/// Comment lines (`#`) are skipped; returns the header and the rows as strings.
pub fn reference_csv(name: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/stdlib")
        .join(name);
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|error| panic!("reference data {}: {error}", path.display()));
    let mut lines = text.lines().filter(|line| !line.starts_with('#'));
    let header = lines
        .next()
        .expect("a header")
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .filter(|line| !line.trim().is_empty())
        .map(|line| line.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}

/// Column `name` of a reference CSV as numbers (empty cells are NaN).
pub fn numbers(header: &[String], rows: &[Vec<String>], name: &str) -> Vec<f64> {
    let i = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column `{name}` in {header:?}"));
    rows.iter()
        .map(|row| {
            let cell = row[i].trim();
            if cell.is_empty() {
                f64::NAN
            } else {
                cell.parse()
                    .unwrap_or_else(|_| panic!("`{cell}` is not a number"))
            }
        })
        .collect()
}

/// Relative difference, with `floor` as the smallest magnitude divided by.
pub fn rel(a: f64, b: f64, floor: f64) -> f64 {
    (a - b).abs() / b.abs().max(floor)
}
