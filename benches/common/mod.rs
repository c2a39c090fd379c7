//! What the process-timing benchmarks share.

use std::process::Command;
use std::time::{Duration, Instant};

/// Wall time of a whole process; a failed or missing command ends the benchmark, naming
/// `bench` and the command.
pub fn time(bench: &str, command: &mut Command) -> Duration {
    let start = Instant::now();
    let output = command.output();
    let elapsed = start.elapsed();
    match output {
        Ok(output) if output.status.success() => elapsed,
        Ok(output) => {
            eprintln!(
                "{bench}: {command:?} failed: {}",
                String::from_utf8_lossy(&output.stderr)
            );
            std::process::exit(1);
        }
        Err(error) => {
            eprintln!("{bench}: cannot run {command:?}: {error}");
            std::process::exit(1);
        }
    }
}
