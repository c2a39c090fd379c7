//! `blk run`: check, elaborate, compile, integrate, write the CSV (and a plot).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use super::{DiskLoader, render_human};
use crate::base::{Code, Diagnostic};
use crate::front::{self, Analysis};
use crate::output::{Column, HistoryWriter, Provenance, RunStatus, Series, plot};
use crate::resolve::RootSource;
use crate::resolve::hir::StudyId;
use crate::solve::run::{RunEnd, run as run_plan};
use crate::syntax::ast::StudyKind;

/// Run a sim of a file.
pub fn run(
    file: &Path,
    sim: Option<&str>,
    output: Option<&Path>,
    plot_path: Option<&Path>,
) -> ExitCode {
    if !file.is_file() {
        eprintln!("error: cannot read `{}`: no such file", file.display());
        return ExitCode::from(2);
    }
    let analysis = front::analyze(&DiskLoader, &[RootSource::Path(file.to_path_buf())]);
    let errors: Vec<Diagnostic> = analysis
        .diagnostics
        .iter()
        .filter(|d| d.is_error())
        .cloned()
        .collect();
    if !errors.is_empty() {
        let _ =
            std::io::stderr().write_all(render_human(analysis.sources(), &errors, 100).as_bytes());
        eprintln!("{}", super::summary(errors.len(), 0));
        return ExitCode::from(1);
    }
    let Some((sim_id, sim_name)) = pick_sim(&analysis, sim) else {
        return ExitCode::from(2);
    };
    let elaborated = match crate::elab::elaborate(&analysis.program, &analysis.checked, sim_id) {
        Ok(elaborated) => elaborated,
        Err(diagnostics) => {
            let _ = std::io::stderr()
                .write_all(render_human(analysis.sources(), &diagnostics, 100).as_bytes());
            return ExitCode::from(1);
        }
    };
    let mut compiled = match crate::eval::compile(&elaborated.model) {
        Ok(compiled) => compiled,
        Err(error) => {
            eprintln!("error: the model could not be compiled: {}", error.message);
            return ExitCode::from(1);
        }
    };
    let plan = &elaborated.plan;
    let output: PathBuf = output
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(format!("{sim_name}.csv")));
    let mut columns = vec![Column::new("t", "s")];
    columns.extend(
        plan.columns
            .iter()
            .map(|column| Column::new(column.name.clone(), column.unit.clone())),
    );
    let source = std::fs::read(file).unwrap_or_default();
    let mut provenance = Provenance::new(
        &file.display().to_string(),
        &source,
        &sim_name,
        &plan.solver.0,
    )
    .with_seed(plan.seed);
    for (key, value) in &plan.solver.1 {
        provenance = provenance.with_setting(key, *value);
    }
    let mut writer = match HistoryWriter::create(&output, &columns, &provenance) {
        Ok(writer) => writer,
        Err(error) => {
            eprintln!("error: cannot write `{}`: {error}", output.display());
            return ExitCode::from(2);
        }
    };
    let mut history: Vec<Vec<f64>> = Vec::new();
    let keep = plot_path.is_some();
    let mut values = vec![0.0; columns.len()];
    let mut on_row = |t: f64, slots: &[f64]| -> std::io::Result<()> {
        values[0] = t;
        for (value, column) in values[1..].iter_mut().zip(&plan.columns) {
            *value = slots.get(column.slot).copied().unwrap_or(f64::NAN) / column.scale;
        }
        if keep {
            history.push(values.clone());
        }
        writer.push_row(&values)
    };
    let report = match run_plan(&mut compiled, plan, &mut on_row) {
        Ok(report) => report,
        Err(message) => {
            let _ = writer.finish(RunStatus::Partial {
                reason: message.clone(),
            });
            eprintln!("error: {message}");
            return ExitCode::from(1);
        }
    };
    let (status, code) = match &report.end {
        RunEnd::Fault(fault) => {
            let mut diagnostic = Diagnostic::new(
                Code::RunFault,
                format!("run-time fault at t = {} s: {}", fault.time, fault.message),
                fault
                    .origin
                    .as_ref()
                    .map(|origin| origin.span)
                    .unwrap_or_default(),
                "",
            )
            .with_help(format!(
                "the rows up to the fault are in `{}`, marked partial",
                output.display()
            ));
            if let Some(origin) = &fault.origin {
                diagnostic.labels[0].message = format!("in `{}`, {}", origin.instance, origin.what);
            }
            let _ = std::io::stderr()
                .write_all(render_human(analysis.sources(), &[diagnostic], 100).as_bytes());
            (
                RunStatus::Partial {
                    reason: fault.to_string(),
                },
                ExitCode::from(1),
            )
        }
        _ => (RunStatus::Complete, ExitCode::SUCCESS),
    };
    if let Err(error) = writer.finish(status) {
        eprintln!("error: cannot write `{}`: {error}", output.display());
        return ExitCode::from(1);
    }
    let ended = match report.end {
        RunEnd::Event(t) => format!("stopped by its condition at t = {t} s"),
        RunEnd::StopTime => "reached its stop time".to_string(),
        RunEnd::Fault(_) => "stopped by a fault".to_string(),
    };
    eprintln!(
        "{sim_name}: {} steps, {} rows → {} ({ended})",
        report.steps,
        report.rows,
        output.display()
    );
    if let Some(plot_path) = plot_path {
        let time: Vec<f64> = history.iter().map(|row| row[0]).collect();
        let series: Vec<Series> = columns[1..]
            .iter()
            .enumerate()
            .map(|(index, column)| Series {
                name: column.name.clone(),
                unit: column.unit.clone(),
                values: history.iter().map(|row| row[index + 1]).collect(),
            })
            .collect();
        if let Err(error) = plot(plot_path, &sim_name, &time, &series) {
            eprintln!("error: cannot plot to `{}`: {error}", plot_path.display());
            return ExitCode::from(1);
        }
    }
    code
}

/// The sim to run: the named one, or the only one of the root file.
fn pick_sim(analysis: &Analysis, wanted: Option<&str>) -> Option<(StudyId, String)> {
    let root = analysis.loaded.roots.first().copied()?;
    let sims: Vec<(StudyId, String)> = analysis
        .program
        .studies
        .iter()
        .enumerate()
        .filter(|(_, study)| study.kind == StudyKind::Sim && study.file == root)
        .map(|(index, study)| (StudyId(index as u32), study.name.name.clone()))
        .collect();
    let names = || {
        sims.iter()
            .map(|(_, name)| name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    match wanted {
        Some(name) => {
            let found = sims.iter().find(|(_, sim)| sim == name).cloned();
            if found.is_none() {
                eprintln!("error: no sim `{name}` in the file; its sims: {}", names());
            }
            found
        }
        None if sims.len() == 1 => sims.first().cloned(),
        None if sims.is_empty() => {
            eprintln!("error: the file defines no sim");
            None
        }
        None => {
            eprintln!(
                "error: the file defines several sims ({}); choose one with --sim",
                names()
            );
            None
        }
    }
}
