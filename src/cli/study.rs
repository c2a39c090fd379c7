//! What `blk run` and `blk mc` share: check a model file, choose its sim or dispersion,
//! read `--set path=value` overrides (the path and the value each parsed as one
//! expression on its own, then checked by the front end like a one-run dispersion, so an
//! unknown path, a wrong unit or a malformed value gets the checker's own diagnostic on
//! the text the user gave), install the stop flag (SIGINT, SIGTERM, SIGHUP), and show
//! progress on a terminal.

use std::io::{IsTerminal, Write};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, LazyLock};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use super::render_human;
use crate::base::{Code, Diagnostic, FileId, Span};
use crate::elab::{DispersionPlan, Overrides};
use crate::front::{self, Analysis, DiskLoader};
use crate::output::{InputHash, hex};
use crate::resolve::RootSource;
use crate::resolve::hir::StudyId;
use crate::syntax;
use crate::syntax::ast::{Arg, Expr, ExprKind, Ident, Item, StudyKind, StudyStmt};

/// Name of the synthetic dispersion that carries `--set` values through the checker.
const SET_STUDY: &str = "blk_cli_set";

/// A checked model and the study chosen in it.
pub(super) struct Prepared {
    /// The analysis the study's ids refer to.
    pub analysis: Analysis,
    /// The chosen study.
    pub study: StudyId,
    /// Its name.
    pub name: String,
    /// `--set` values, in SI.
    pub overrides: Overrides,
    /// `--set` as given, for the provenance.
    pub sets: Vec<String>,
    /// The model file's SHA-256, as the loader read it.
    pub model_sha256: String,
    /// Every file the front end read (the model, its imports, their tables) with its
    /// SHA-256, for the provenance.
    pub inputs: Vec<InputHash>,
    /// The same files by their canonical paths: an output must not be one of them.
    pub read_files: Vec<PathBuf>,
}

/// Check `file`, choose the study of `kind` named `wanted` (or the only one) and apply the
/// `--set` arguments. On failure the diagnostics are printed and the exit code returned.
pub(super) fn prepare(
    file: &Path,
    kind: StudyKind,
    wanted: Option<&str>,
    sets: &[String],
) -> Result<Prepared, ExitCode> {
    if file.is_dir() {
        eprintln!(
            "error: `{}` is a directory; name a .blk model file",
            file.display()
        );
        return Err(ExitCode::from(2));
    }
    if !file.is_file() {
        eprintln!("error: cannot read `{}`: no such file", file.display());
        return Err(ExitCode::from(2));
    }
    // A malformed `--set` is a usage error, found before the model is read.
    let set_args = sets
        .iter()
        .map(|set| SetArg::split(set))
        .collect::<Result<Vec<_>, _>>()?;
    let analysis = front::analyze(&DiskLoader, &[RootSource::Path(file.to_path_buf())]);
    // With `--set`, the model is analysed again with the values: its report is the one shown.
    if sets.is_empty() || analysis.has_errors() {
        report(&analysis)?;
    }
    let (study, name) = pick(&analysis, kind, wanted).ok_or(ExitCode::from(2))?;
    if sets.is_empty() {
        let (model_sha256, inputs) = input_hashes(&analysis);
        let read_files = read_files(&analysis);
        return Ok(Prepared {
            analysis,
            study,
            name,
            overrides: Overrides::new(),
            sets: Vec::new(),
            model_sha256,
            inputs,
            read_files,
        });
    }
    let sim_name = match kind {
        StudyKind::Sim => name.clone(),
        StudyKind::Dispersion => {
            let sim = crate::elab::dispersion(&analysis.program, &analysis.checked, study)
                .map_err(|diagnostics| print(&analysis, &diagnostics))?
                .sim;
            analysis.program.studies[sim.index()].name.name.clone()
        }
    };
    let analysis = analyze_with_sets(file, &sim_name, &set_args)?;
    report(&analysis)?;
    let find = |kind: StudyKind, wanted: &str| {
        analysis
            .program
            .studies
            .iter()
            .position(|study| study.kind == kind && study.name.name == wanted)
            .map(|index| StudyId(index as u32))
    };
    let (Some(set_study), Some(study)) =
        (find(StudyKind::Dispersion, SET_STUDY), find(kind, &name))
    else {
        eprintln!("error: internal: the --set values could not be applied");
        return Err(ExitCode::from(2));
    };
    let plan: DispersionPlan =
        crate::elab::dispersion(&analysis.program, &analysis.checked, set_study)
            .map_err(|diagnostics| print(&analysis, &diagnostics))?;
    for (perturbation, set) in plan.perturbations.iter().zip(sets) {
        if let crate::elab::dispersion::Distribution::List { values, width } =
            &perturbation.distribution
            && values.len() != *width
        {
            eprintln!(
                "error: --set `{set}`: `{}` takes one value of {width} element(s), not {}",
                perturbation.name,
                values.len()
            );
            return Err(ExitCode::from(1));
        }
    }
    let (overrides, _) = plan.overrides(0);
    let (model_sha256, inputs) = input_hashes(&analysis);
    let read_files = read_files(&analysis);
    Ok(Prepared {
        analysis,
        study,
        name,
        overrides,
        sets: sets.to_vec(),
        model_sha256,
        inputs,
        read_files,
    })
}

/// The canonical paths of every file the front end read, for the output checks.
fn read_files(analysis: &Analysis) -> Vec<PathBuf> {
    analysis
        .loaded
        .inputs
        .iter()
        .map(|input| input.path.clone())
        .collect()
}

/// The model's hash (the first file read: the root) and every file's, for the provenance.
fn input_hashes(analysis: &Analysis) -> (String, Vec<InputHash>) {
    let inputs: Vec<InputHash> = analysis
        .loaded
        .inputs
        .iter()
        .map(|input| InputHash {
            path: input.name.clone(),
            sha256: hex(&input.sha256),
        })
        .collect();
    let model = inputs
        .first()
        .map(|input| input.sha256.clone())
        .unwrap_or_default();
    (model, inputs)
}

/// One `--set path=value` argument: its text and where the path and the value lie in it.
struct SetArg {
    text: String,
    target: Range<usize>,
    value: Range<usize>,
}

impl SetArg {
    /// Cut `path=value` at its first `=`; a usage error (exit 2) when there is no `=`, no
    /// path, no value, or a line break (a `--set` is one line).
    fn split(set: &str) -> Result<SetArg, ExitCode> {
        let shown = set.escape_debug();
        if set.contains(['\n', '\r']) {
            eprintln!("error: --set `{shown}`: a --set is one line, `path=value`");
            return Err(ExitCode::from(2));
        }
        let Some(equals) = set.find('=') else {
            eprintln!(
                "error: --set takes `path=value` (e.g. `--set model.mass=60 kg`), not `{shown}`"
            );
            return Err(ExitCode::from(2));
        };
        let trimmed = |range: Range<usize>| {
            let part = &set[range.clone()];
            let start = range.start + (part.len() - part.trim_start().len());
            start..start + part.trim().len()
        };
        let (target, value) = (trimmed(0..equals), trimmed(equals + 1..set.len()));
        if target.is_empty() {
            eprintln!("error: --set `{shown}` names no param before `=`");
            return Err(ExitCode::from(2));
        }
        if value.is_empty() {
            eprintln!("error: --set `{shown}` has no value");
            return Err(ExitCode::from(2));
        }
        Ok(SetArg {
            text: set.to_string(),
            target,
            value,
        })
    }

    /// The part `range` of the argument parsed as one expression on its own, with offsets
    /// into the whole argument (everything else blanked out), so a message points into
    /// the text the user wrote.
    fn parse(
        &self,
        file: FileId,
        range: &Range<usize>,
        diagnostics: &mut Vec<Diagnostic>,
    ) -> Option<Expr> {
        let blanked: String = self
            .text
            .char_indices()
            .map(|(at, c)| {
                if range.contains(&at) {
                    c.to_string()
                } else {
                    " ".repeat(c.len_utf8())
                }
            })
            .collect();
        let parsed = syntax::parse_expr(file, &blanked);
        diagnostics.extend(parsed.diagnostics);
        if let Some(comment) = parsed.comments.first() {
            diagnostics.push(
                Diagnostic::new(
                    Code::UnexpectedToken,
                    "a --set value cannot hold a comment",
                    *comment,
                    "a comment",
                )
                .with_help("give the value alone, e.g. `--set model.mass=60 kg`"),
            );
            return None;
        }
        parsed.expr
    }

    /// `vary model.path ~ list([value])` (a vector or matrix value is its own list), built
    /// from the path and the value each parsed on its own: nothing of the text is pasted
    /// into a file, so a bracket in it closes nothing but its own expression.
    fn statement(&self, file: FileId, diagnostics: &mut Vec<Diagnostic>) -> Option<StudyStmt> {
        let target = self.parse(file, &self.target, diagnostics);
        let value = self.parse(file, &self.value, diagnostics);
        let target = target.and_then(|target| {
            let target = under_model(target);
            if target.is_none() {
                diagnostics.push(
                    Diagnostic::new(
                        Code::InvalidPath,
                        "a --set names a param by its path",
                        Span::new(file, self.target.start, self.target.end),
                        "not a param path",
                    )
                    .with_help("e.g. `--set model.body.mass=60 kg` (`model.` may be left out)"),
                );
            }
            target
        });
        let (target, value) = (target?, value?);
        let span = value.span;
        let list = match value.kind {
            ExprKind::Vector(_) | ExprKind::Matrix(_) => value,
            _ => Expr {
                kind: ExprKind::Vector(vec![value]),
                span,
            },
        };
        let ident = |name: &str, span: Span| Ident {
            name: name.to_string(),
            span,
        };
        Some(StudyStmt::Vary {
            key: ident("vary", target.span),
            target,
            dist: Expr {
                kind: ExprKind::Call {
                    callee: ident("list", span),
                    args: vec![Arg {
                        name: None,
                        value: list,
                    }],
                },
                span,
            },
            span: Span::new(file, 0, self.text.len()),
        })
    }
}

/// A param path (`a.b`, `sats[2].mass`) as a path from the sim's model: `model.` put in
/// front unless it is there; `None` for anything that is no path.
fn under_model(target: Expr) -> Option<Expr> {
    // The names of the path from the left, checked without recursion (a path is short,
    // but a hostile one need not be).
    let mut cursor = &target;
    loop {
        match &cursor.kind {
            ExprKind::Field { base, .. } => cursor = base,
            ExprKind::Index { base, indices } => {
                if !indices
                    .iter()
                    .all(|index| matches!(index.kind, ExprKind::Number { integer: true, .. }))
                {
                    return None;
                }
                cursor = base;
            }
            ExprKind::Name(name) if name.name == "model" => return Some(target),
            ExprKind::Name(_) => break,
            _ => return None,
        }
    }
    // Rebuild with `model.` before the leftmost name.
    let mut spine = Vec::new();
    let mut current = target;
    let first = loop {
        match current.kind {
            ExprKind::Field { base, field } => {
                spine.push((Some(field), None, current.span));
                current = *base;
            }
            ExprKind::Index { base, indices } => {
                spine.push((None, Some(indices), current.span));
                current = *base;
            }
            ExprKind::Name(name) => break name,
            _ => return None,
        }
    };
    let span = first.span;
    let mut rebuilt = Expr {
        kind: ExprKind::Field {
            base: Box::new(Expr {
                kind: ExprKind::Name(Ident {
                    name: "model".to_string(),
                    span,
                }),
                span,
            }),
            field: first,
        },
        span,
    };
    while let Some((field, indices, span)) = spine.pop() {
        let base = Box::new(rebuilt);
        rebuilt = match (field, indices) {
            (Some(field), _) => Expr {
                kind: ExprKind::Field { base, field },
                span,
            },
            (None, Some(indices)) => Expr {
                kind: ExprKind::Index { base, indices },
                span,
            },
            (None, None) => return None,
        };
    }
    Some(rebuilt)
}

/// The checker's view of `--set path=value …`: a one-run dispersion over the sim, in a
/// text that imports the model, whose perturbations are one-value lists built from each
/// argument's path and value parsed on their own ([`SetArg::statement`]). Their messages
/// point into the arguments as given (files named `--set`). A path or value that is not
/// one expression is a usage error (exit 2).
fn analyze_with_sets(file: &Path, sim: &str, sets: &[SetArg]) -> Result<Analysis, ExitCode> {
    // The model path is the one text written into the dispersion's file, inside a string:
    // a path that could end that string is refused.
    let path = file.display().to_string();
    if path.contains(['"', '\\', '\n', '\r']) {
        eprintln!(
            "error: --set cannot be used with a model path containing quotes, backslashes or line breaks"
        );
        return Err(ExitCode::from(2));
    }
    let text =
        format!("use \"{path}\"\ndispersion {SET_STUDY} {{\n    sim = {sim}\n    runs = 1\n}}\n");
    // The model is a root too, so that its folder is the model's folder (W007).
    let mut loaded = crate::resolve::load(
        &DiskLoader,
        &[
            RootSource::Path(file.to_path_buf()),
            RootSource::Text {
                name: "--set".to_string(),
                text,
            },
        ],
    );
    let mut diagnostics = Vec::new();
    let mut statements = Vec::new();
    for set in sets {
        let id = loaded.add_detached_text("--set".to_string(), set.text.clone());
        statements.extend(set.statement(id, &mut diagnostics));
    }
    if !diagnostics.is_empty() {
        let errors = diagnostics.iter().filter(|d| d.is_error()).count();
        let _ = std::io::stderr()
            .write_all(render_human(&loaded.sources, &diagnostics, 100).as_bytes());
        eprintln!(
            "error: a --set is `path=value`, each one expression on its own ({})",
            super::summary(errors, diagnostics.len() - errors)
        );
        return Err(ExitCode::from(2));
    }
    let study = loaded
        .roots
        .get(1)
        .and_then(|root| loaded.files.get_mut(root.0 as usize))
        .and_then(|skeleton| {
            skeleton.items.iter_mut().find_map(|item| match item {
                Item::Study(study) if study.name.name == SET_STUDY => Some(study),
                _ => None,
            })
        });
    let Some(study) = study else {
        eprintln!("error: internal: the --set values could not be applied");
        return Err(ExitCode::from(2));
    };
    study.body.extend(statements);
    Ok(front::analyze_loaded(loaded))
}

/// Print the diagnostics of the check as `blk check` does, errors and warnings alike, so
/// both commands count the same; exit code 1 if there are errors.
fn report(analysis: &Analysis) -> Result<(), ExitCode> {
    super::print_diagnostics(analysis);
    if analysis.has_errors() {
        Err(ExitCode::from(1))
    } else {
        Ok(())
    }
}

/// Print diagnostics of a later stage; exit code 1.
pub(super) fn print(analysis: &Analysis, diagnostics: &[Diagnostic]) -> ExitCode {
    let _ =
        std::io::stderr().write_all(render_human(analysis.sources(), diagnostics, 100).as_bytes());
    ExitCode::from(1)
}

/// The study to run: the named one, or the only one of its kind in the root file.
fn pick(analysis: &Analysis, kind: StudyKind, wanted: Option<&str>) -> Option<(StudyId, String)> {
    let root = analysis.loaded.roots.first().copied()?;
    let what = match kind {
        StudyKind::Sim => "sim",
        StudyKind::Dispersion => "dispersion",
    };
    let found: Vec<(StudyId, String)> = analysis
        .program
        .studies
        .iter()
        .enumerate()
        .filter(|(_, study)| study.kind == kind && study.file == root)
        .map(|(index, study)| (StudyId(index as u32), study.name.name.clone()))
        .collect();
    let names = || {
        found
            .iter()
            .map(|(_, name)| name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    match wanted {
        Some(name) => {
            let chosen = found.iter().find(|(_, study)| study == name).cloned();
            if chosen.is_none() {
                if found.is_empty() {
                    eprintln!("error: no {what} `{name}` in the file; it defines no {what}");
                } else {
                    eprintln!(
                        "error: no {what} `{name}` in the file; its {what}s: {}",
                        names()
                    );
                }
            }
            chosen
        }
        None if found.len() == 1 => found.first().cloned(),
        None if found.is_empty() => {
            eprintln!("error: the file defines no {what}");
            None
        }
        None => {
            eprintln!(
                "error: the file defines several {what}s ({}); choose one with --{what}",
                names()
            );
            None
        }
    }
}

/// Set by SIGINT (Ctrl-C), SIGTERM or SIGHUP: runs stop after their current step and keep
/// what they wrote.
pub(super) static INTERRUPTED: LazyLock<Arc<AtomicBool>> =
    LazyLock::new(|| Arc::new(AtomicBool::new(false)));

/// The number of the signal that set [`INTERRUPTED`] (0 before any).
static SIGNAL: LazyLock<Arc<AtomicUsize>> = LazyLock::new(|| Arc::new(AtomicUsize::new(0)));

/// The signals that stop a run cleanly: Ctrl-C, and what `timeout`, Slurm and Kubernetes
/// send (SIGTERM) or a closed terminal (SIGHUP).
#[cfg(unix)]
const STOP_SIGNALS: &[i32] = &[
    signal_hook::consts::SIGINT,
    signal_hook::consts::SIGTERM,
    signal_hook::consts::SIGHUP,
];
#[cfg(not(unix))]
const STOP_SIGNALS: &[i32] = &[signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM];

/// Route the stop signals to [`INTERRUPTED`]; a second one ends the process at once, with
/// the exit code of that signal (128 + its number; the temporary file it leaves is removed
/// by the next run to the same output).
pub(super) fn catch_interrupts() {
    for &signal in STOP_SIGNALS {
        let code = 128 + signal;
        // Registered first, so that it sees the flag as it was before this signal.
        let _ = signal_hook::flag::register_conditional_shutdown(
            signal,
            code,
            Arc::clone(&INTERRUPTED),
        );
        let _ = signal_hook::flag::register_usize(signal, Arc::clone(&SIGNAL), signal as usize);
        let _ = signal_hook::flag::register(signal, Arc::clone(&INTERRUPTED));
    }
}

/// The signal that interrupted the work, if one did: its name (`SIGTERM`) and the exit code
/// that reports it (128 + its number: 130 for SIGINT, 143 for SIGTERM, 129 for SIGHUP).
pub(super) fn interruption() -> Option<(&'static str, u8)> {
    if !INTERRUPTED.load(Ordering::SeqCst) {
        return None;
    }
    let signal = SIGNAL.load(Ordering::SeqCst);
    let name = match signal as i32 {
        signal_hook::consts::SIGTERM => "SIGTERM",
        #[cfg(unix)]
        signal_hook::consts::SIGHUP => "SIGHUP",
        _ => "SIGINT",
    };
    let code = u8::try_from(128 + signal).unwrap_or(130);
    Some((name, if signal == 0 { 130 } else { code }))
}

/// A progress bar on stderr, drawn only when stderr is a terminal and only once the work
/// has lasted a second (short runs print nothing).
pub(super) struct Progress {
    bar: ProgressBar,
    started: Instant,
    shown: AtomicBool,
    terminal: bool,
}

impl Progress {
    /// A bar of `total` units with the given message template (indicatif syntax).
    pub fn new(total: u64, template: &str) -> Progress {
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::hidden());
        if let Ok(style) = ProgressStyle::with_template(template) {
            bar.set_style(style);
        }
        Progress {
            bar,
            started: Instant::now(),
            shown: AtomicBool::new(false),
            terminal: std::io::stderr().is_terminal(),
        }
    }

    /// Move to `position`.
    pub fn set(&self, position: u64) {
        self.reveal();
        self.bar.set_position(position);
    }

    /// Advance by one.
    pub fn tick(&self, message: impl Into<std::borrow::Cow<'static, str>>) {
        self.reveal();
        self.bar.set_message(message);
        self.bar.inc(1);
    }

    fn reveal(&self) {
        if self.terminal
            && !self.shown.load(Ordering::Relaxed)
            && self.started.elapsed() > Duration::from_secs(1)
            && !self.shown.swap(true, Ordering::SeqCst)
        {
            self.bar.set_draw_target(ProgressDrawTarget::stderr());
        }
    }

    /// Remove the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
