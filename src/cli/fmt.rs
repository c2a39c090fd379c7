//! `blk fmt [--check] FILE…`: the formatter of `syntax::format` applied to files.
//!
//! Exit codes: 0 all formatted (or already so), 1 a file has syntax errors or (with
//! `--check`) is not formatted, 2 a file cannot be read or written.

use std::path::PathBuf;
use std::process::ExitCode;

use crate::base::{SourceFile, SourceMap, SourceOrigin};

/// Format the files in place, or with `check` only report those that would change.
pub fn fmt(files: &[PathBuf], check: bool) -> ExitCode {
    let mut status = ExitCode::SUCCESS;
    for path in files {
        let text = match std::fs::read_to_string(path) {
            Ok(text) => text,
            Err(error) => {
                eprintln!("error: cannot read `{}`: {error}", path.display());
                return ExitCode::from(2);
            }
        };
        match crate::syntax::format::format(&text) {
            Ok(formatted) if formatted == text => {}
            Ok(_) if check => {
                println!("would reformat {}", path.display());
                status = ExitCode::from(1);
            }
            Ok(formatted) => {
                if let Err(error) = std::fs::write(path, formatted) {
                    eprintln!("error: cannot write `{}`: {error}", path.display());
                    return ExitCode::from(2);
                }
            }
            Err(diagnostics) => {
                let mut sources = SourceMap::new();
                let name = path.display().to_string();
                sources.add(SourceFile::new(
                    name.clone(),
                    SourceOrigin::Path(path.clone()),
                    text.into(),
                ));
                eprint!("{}", super::render_human(&sources, &diagnostics, 100));
                eprintln!("error: `{name}` has syntax errors; not formatted");
                status = ExitCode::from(1);
            }
        }
    }
    status
}
