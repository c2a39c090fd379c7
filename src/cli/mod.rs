//! The command line: arguments in, exit codes and printed reports out.
//!
//! In: `std::env::args`, files through [`front::DiskLoader`]. Out: rendered diagnostics on stderr
//! (or JSON on stdout), exit code 0 (clean or warnings), 1 (errors in the model), 2 (usage).
//! This is the terminal edge: the only place besides `lsp` that renders diagnostics.

mod fmt;
mod mc;
mod outputs;
mod render;
mod run;
mod study;

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

use crate::base::Code;
use crate::front::{self, DiskLoader};
use crate::resolve::RootSource;

pub use render::{render_human, render_json};

/// blk — block-diagram simulation for aerospace engineers.
#[derive(Debug, Parser)]
#[command(name = "blk", version, about, disable_help_subcommand = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Check .blk files: syntax, names, types, units, structure and algebraic loops.
    Check {
        /// Files to check.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Output format of the diagnostics.
        #[arg(long, value_enum, default_value_t = Format::Human)]
        format: Format,
    },
    /// Run a sim: write its logged signals as CSV, optionally plot them.
    Run {
        /// The model file.
        file: PathBuf,
        /// Which sim (needed when the file has several).
        #[arg(long)]
        sim: Option<String>,
        /// Output CSV (default: `<sim>.csv`).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Also plot the logged signals (`.svg` or `.png`).
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Override a param for this run: `--set model.body.mass=60 kg` (unit-checked).
        #[arg(long = "set", value_name = "PATH=VALUE")]
        sets: Vec<String>,
    },
    /// Run a dispersion (Monte Carlo): one table row per run with its realized values and
    /// recorded outputs, and summary statistics.
    Mc {
        /// The model file.
        file: PathBuf,
        /// Which dispersion (needed when the file has several).
        #[arg(long)]
        dispersion: Option<String>,
        /// Number of runs (default: the dispersion's `runs`).
        #[arg(long)]
        runs: Option<u64>,
        /// Parallel jobs (default: every core).
        #[arg(long)]
        jobs: Option<usize>,
        /// Run only shard i of N (`--shard 0/8` … `7/8`, 0-based); the shards' rows concatenate
        /// to the whole table.
        #[arg(long, value_name = "I/N")]
        shard: Option<String>,
        /// Output CSV (default: `<dispersion>.csv`).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Override a param in every run: `--set model.body.mass=60 kg` (unit-checked).
        #[arg(long = "set", value_name = "PATH=VALUE")]
        sets: Vec<String>,
    },
    /// List the standard library: every module, or one, with one block per line.
    Lib {
        /// Only this module (`ag`, `atm`, `grv`, …).
        library: Option<String>,
        /// Print the Markdown reference instead (`docs/stdlib.md`).
        #[arg(long)]
        markdown: bool,
    },
    /// Print the long explanation of a diagnostic code (e.g. `blk explain U001`).
    Explain {
        /// The code.
        code: String,
    },
    /// Serve the Language Server Protocol on stdin and stdout (for editors).
    Lsp,
    /// Format .blk files in place (or, with --check, only say which would change).
    Fmt {
        /// Files to format.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Change nothing; exit 1 if a file is not formatted.
        #[arg(long)]
        check: bool,
    },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Format {
    /// Rendered for a terminal.
    Human,
    /// One JSON document with every diagnostic.
    Json,
}

/// Most diagnostics rendered for a terminal in one run.
const MAX_RENDERED: usize = 500;

/// Run the CLI.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(error) => {
            let _ = error.print();
            return if error.use_stderr() {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    match cli.command {
        Command::Check { files, format } => check(&files, format),
        Command::Explain { code } => explain(&code),
        Command::Lib { library, markdown } => lib(library.as_deref(), markdown),
        Command::Lsp => crate::lsp::run_stdio(),
        Command::Fmt { files, check } => fmt::fmt(&files, check),
        Command::Run {
            file,
            sim,
            output,
            plot,
            sets,
        } => run::run(&run::RunArgs {
            file: &file,
            sim: sim.as_deref(),
            output: output.as_deref(),
            plot: plot.as_deref(),
            sets: &sets,
        }),
        Command::Mc {
            file,
            dispersion,
            runs,
            jobs,
            shard,
            output,
            sets,
        } => mc::mc(&mc::McArgs {
            file: &file,
            dispersion: dispersion.as_deref(),
            runs,
            jobs,
            shard: shard.as_deref(),
            output: output.as_deref(),
            sets: &sets,
        }),
    }
}

fn lib(library: Option<&str>, markdown: bool) -> ExitCode {
    use crate::resolve::stdlib;
    if markdown {
        print!("{}", stdlib::markdown());
        return ExitCode::SUCCESS;
    }
    match stdlib::listing(library) {
        Some(text) => {
            print!("{text}");
            ExitCode::SUCCESS
        }
        None => {
            let names: Vec<&str> = stdlib::module_names().collect();
            eprintln!(
                "error: no library `{}`; the libraries are {}",
                library.unwrap_or(""),
                names.join(", ")
            );
            ExitCode::from(2)
        }
    }
}

fn check(files: &[PathBuf], format: Format) -> ExitCode {
    for file in files {
        if !file.is_file() {
            eprintln!("error: cannot read `{}`: no such file", file.display());
            return ExitCode::from(2);
        }
    }
    let roots: Vec<RootSource> = files.iter().cloned().map(RootSource::Path).collect();
    let analysis = front::analyze(&DiskLoader, &roots);
    match format {
        Format::Human => print_diagnostics(&analysis),
        Format::Json => {
            let json = render_json(analysis.sources(), &analysis.diagnostics);
            println!("{json}");
        }
    }
    if analysis.has_errors() {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}

/// Print every diagnostic of the front end to stderr (at most [`MAX_RENDERED`], the rest
/// counted) and the summary line, the same way for `check`, `run` and `mc`.
pub(super) fn print_diagnostics(analysis: &front::Analysis) {
    // Beyond a few hundred, more reports help no one and rendering each costs a scan of its
    // file; the JSON format lists every one.
    let shown = analysis.diagnostics.len().min(MAX_RENDERED);
    let text = render_human(analysis.sources(), &analysis.diagnostics[..shown], 100);
    let _ = std::io::stderr().write_all(text.as_bytes());
    if analysis.diagnostics.len() > shown {
        eprintln!(
            "… and {} more diagnostics not shown; `blk check --format json` lists them all",
            analysis.diagnostics.len() - shown
        );
    }
    let errors = analysis.diagnostics.iter().filter(|d| d.is_error()).count();
    let warnings = analysis.diagnostics.len() - errors;
    if errors > 0 || warnings > 0 {
        eprintln!("{}", summary(errors, warnings));
    }
}

/// "2 errors, 1 warning"
pub fn summary(errors: usize, warnings: usize) -> String {
    let plural = |count: usize, word: &str| {
        if count == 1 {
            format!("{count} {word}")
        } else {
            format!("{count} {word}s")
        }
    };
    format!(
        "{}, {}",
        plural(errors, "error"),
        plural(warnings, "warning")
    )
}

fn explain(code: &str) -> ExitCode {
    match Code::parse(code) {
        Some(code) => {
            println!(
                "{}: {}\n\n{}",
                code.as_str(),
                code.title(),
                code.explanation()
            );
            ExitCode::SUCCESS
        }
        None => {
            eprintln!("error: unknown code `{code}`; codes look like P001, U001, L001");
            ExitCode::from(2)
        }
    }
}
