//! Hand-written native Rust reference for the `ballistic6dof` workload and
//! its `constellation` and `montecarlo` variants, defined exactly in
//! `benches/WORKLOAD.md`.
//!
//! It is the baseline that `blk` models are compared against, number for
//! number and in speed, so it uses only `std`, plain `f64` arrays and the
//! simplest direct code.
//!
//! Build and run it as the `native` example target, e.g.
//! `cargo run --release --example native -- ballistic --t-final 60 --csv out.csv`
//! (`--help` lists the modes); its unit tests, including the comparisons with
//! benches/WORKLOAD.md's reference results, run with
//! `cargo test --release --example native`.
//!
//! Results (final states, statistics) go to stdout with 12 significant
//! digits; wall times and rates go to stderr, so stdout is deterministic and
//! can be diffed between runs and machines.

mod atmosphere;
mod ballistic;
mod constellation;
mod gravity;
mod linalg;
mod montecarlo;

use std::hint::black_box;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Command-line usage, printed on `--help` and after a usage error.
const USAGE: &str = "\
usage: native <mode> [options] [--repeat K]

modes:
  ballistic      [--t-final S] [--csv PATH]
                 6-DOF ballistic run (default 60 s, RK4 dt = 1e-3 s); prints the
                 final state; --csv writes the rows recorded every 100 steps
  constellation  --n N [--t-final S]
                 N satellites, point mass + J2, RK4 dt = 10 s (default 86400 s);
                 prints satellite 0 and ns per satellite-step
  montecarlo     [--runs M] [--jobs J] [--seed S] [--t-final S]
                 M perturbed ballistic runs (default 1000 x 10 s, seed 42) on J
                 threads (default 1); prints mean and sample std of final r

  --repeat K     run the whole mode K times (default 1); report min/median wall";

/// A fully parsed command line.
#[derive(Debug, PartialEq)]
struct Cli {
    /// What to run.
    mode: Mode,
    /// How many times to run it (for timing), at least 1.
    repeat: usize,
}

/// The workload selected on the command line, with its parameters.
#[derive(Debug, PartialEq)]
enum Mode {
    /// benches/WORKLOAD.md `ballistic6dof`.
    Ballistic {
        /// Simulated time, s.
        t_final: f64,
        /// Where to write the recorded rows, if anywhere.
        csv: Option<PathBuf>,
    },
    /// benches/WORKLOAD.md variant `constellation`.
    Constellation {
        /// Number of satellites N.
        satellites: usize,
        /// Simulated time, s.
        t_final: f64,
    },
    /// benches/WORKLOAD.md variant `montecarlo`.
    MonteCarlo {
        /// Number of runs M.
        runs: usize,
        /// Number of worker threads.
        jobs: usize,
        /// SplitMix64 seed.
        seed: u64,
        /// Simulated time of each run, s.
        t_final: f64,
    },
}

/// Parses the value following option `name`, or explains what is wrong.
fn parse_value<T: std::str::FromStr>(name: &str, value: Option<String>) -> Result<T, String> {
    let value = value.ok_or_else(|| format!("option {name} needs a value"))?;
    value
        .parse()
        .map_err(|_| format!("invalid value {value:?} for {name}"))
}

/// Parses a strictly positive, finite duration in seconds.
fn parse_seconds(name: &str, value: Option<String>) -> Result<f64, String> {
    let t: f64 = parse_value(name, value)?;
    if t.is_finite() && t > 0.0 {
        Ok(t)
    } else {
        Err(format!("{name} must be a positive number of seconds"))
    }
}

/// Parses a count that must be at least 1.
fn parse_count(name: &str, value: Option<String>) -> Result<usize, String> {
    match parse_value(name, value)? {
        0 => Err(format!("{name} must be at least 1")),
        n => Ok(n),
    }
}

/// Parses the arguments after the program name. `Ok(None)` means help was
/// requested.
fn parse_args(args: impl IntoIterator<Item = String>) -> Result<Option<Cli>, String> {
    let mut args = args.into_iter();
    let mode_name = args.next().ok_or("missing mode")?;
    if mode_name == "--help" || mode_name == "-h" {
        return Ok(None);
    }
    let mut t_final = None;
    let mut csv = None;
    let mut satellites = None;
    let mut runs = None;
    let mut jobs = None;
    let mut seed = None;
    let mut repeat = 1;
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--help" | "-h" => return Ok(None),
            "--t-final" => t_final = Some(parse_seconds(&arg, args.next())?),
            "--repeat" => repeat = parse_count(&arg, args.next())?,
            "--csv" if mode_name == "ballistic" => {
                csv = Some(PathBuf::from(
                    args.next().ok_or("option --csv needs a path")?,
                ));
            }
            "--n" if mode_name == "constellation" => {
                satellites = Some(parse_count(&arg, args.next())?);
            }
            "--runs" if mode_name == "montecarlo" => runs = Some(parse_count(&arg, args.next())?),
            "--jobs" if mode_name == "montecarlo" => jobs = Some(parse_count(&arg, args.next())?),
            "--seed" if mode_name == "montecarlo" => seed = Some(parse_value(&arg, args.next())?),
            // `cargo bench` appends `--bench` to the arguments of a
            // harness-less bench target; accept it so both target kinds work.
            "--bench" => {}
            _ => {
                return Err(format!(
                    "unexpected argument {arg:?} for mode {mode_name:?}"
                ));
            }
        }
    }
    let mode = match mode_name.as_str() {
        "ballistic" => Mode::Ballistic {
            t_final: t_final.unwrap_or(60.0),
            csv,
        },
        "constellation" => Mode::Constellation {
            satellites: satellites.ok_or("constellation needs --n N")?,
            t_final: t_final.unwrap_or(constellation::T_FINAL),
        },
        "montecarlo" => Mode::MonteCarlo {
            runs: runs.unwrap_or(montecarlo::DEFAULT_RUNS),
            jobs: jobs.unwrap_or(1),
            seed: seed.unwrap_or(montecarlo::DEFAULT_SEED),
            t_final: t_final.unwrap_or(montecarlo::T_FINAL),
        },
        other => return Err(format!("unknown mode {other:?}")),
    };
    Ok(Some(Cli { mode, repeat }))
}

/// Runs `work` `repeat` times (at least once) and returns the last result and
/// all wall times.
fn timed<T>(repeat: usize, mut work: impl FnMut() -> T) -> (T, Vec<Duration>) {
    let mut run = || {
        let start = Instant::now();
        // black_box keeps the optimiser from dropping repetitions whose
        // result is not printed.
        let value = black_box(work());
        (value, start.elapsed())
    };
    let (mut result, first) = run();
    let mut times = vec![first];
    for _ in 1..repeat {
        let (value, time) = run();
        result = value;
        times.push(time);
    }
    (result, times)
}

/// Minimum and median of the wall times, s.
fn min_median(times: &[Duration]) -> (f64, f64) {
    let mut secs: Vec<f64> = times.iter().map(Duration::as_secs_f64).collect();
    secs.sort_by(f64::total_cmp);
    let n = secs.len();
    let median = if n % 2 == 1 {
        secs[n / 2]
    } else {
        0.5 * (secs[n / 2 - 1] + secs[n / 2])
    };
    (secs[0], median)
}

/// One-line description of the wall times for stderr.
fn describe_times(times: &[Duration]) -> String {
    let (min, median) = min_median(times);
    format!(
        "wall min {:.3} ms, median {:.3} ms over {} run(s)",
        min * 1e3,
        median * 1e3,
        times.len()
    )
}

/// Writes the results to stdout. A closed pipe (`native ... | head`) is not
/// an error worth a panic: the reader has seen what it wanted.
fn write_stdout(text: &str) -> Result<(), String> {
    let mut stdout = std::io::stdout().lock();
    match stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush())
    {
        Err(err) if err.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(format!("cannot write to stdout: {err}"))
        }
        _ => Ok(()),
    }
}

/// Mode `ballistic`: one run, final state to stdout, optional CSV.
fn run_ballistic(t_final: f64, csv: Option<PathBuf>, repeat: usize) -> Result<(), String> {
    let steps = ballistic::step_count(t_final, ballistic::DT);
    let vehicle = ballistic::Vehicle::reference();
    let x0 = ballistic::initial_state();
    let (rows, times) = timed(repeat, || {
        ballistic::simulate(&x0, steps, ballistic::DT, &vehicle)
    });
    // `simulate` always records the t = 0 row, so this cannot fail.
    let last = rows.last().ok_or("no rows recorded")?;
    let mut out = String::new();
    out.push_str(&format!("t  = {:.11e}\n", last[0]));
    for (name, value) in ballistic::STATE_NAMES.iter().zip(&last[1..]) {
        out.push_str(&format!("{name:<2} = {value:.11e}\n"));
    }
    write_stdout(&out)?;

    let (min, _) = min_median(&times);
    eprintln!(
        "ballistic: {steps} steps, {}; {:.4e} steps/s, {:.1} ns/step (min)",
        describe_times(&times),
        steps as f64 / min,
        min * 1e9 / steps as f64
    );

    if let Some(path) = csv {
        let written = std::fs::File::create(&path).and_then(|file| {
            let mut writer = std::io::BufWriter::new(file);
            ballistic::write_csv(&mut writer, &rows)?;
            writer.flush()
        });
        written.map_err(|err| format!("cannot write {}: {err}", path.display()))?;
        eprintln!("wrote {} rows to {}", rows.len(), path.display());
    }
    Ok(())
}

/// Mode `constellation`: satellite 0 to stdout, ns per satellite-step.
fn run_constellation(satellites: usize, t_final: f64, repeat: usize) -> Result<(), String> {
    let steps = ballistic::step_count(t_final, constellation::DT);
    let (x, times) = timed(repeat, || constellation::propagate(satellites, steps));
    let sat0 = &x[..constellation::STATES_PER_SAT];
    write_stdout(&format!(
        "satellite 0 at t = {:.11e}: r = ({:.11e}, {:.11e}, {:.11e}) m, v = ({:.11e}, {:.11e}, {:.11e}) m/s\n",
        steps as f64 * constellation::DT,
        sat0[0],
        sat0[1],
        sat0[2],
        sat0[3],
        sat0[4],
        sat0[5]
    ))?;
    let (min, median) = min_median(&times);
    let sat_steps = (satellites * steps) as f64;
    eprintln!(
        "constellation: N = {satellites}, {steps} steps, {}; {:.2} ns per satellite-step (min), {:.2} (median)",
        describe_times(&times),
        min * 1e9 / sat_steps,
        median * 1e9 / sat_steps
    );
    Ok(())
}

/// Mode `montecarlo`: statistics of the final positions to stdout.
fn run_montecarlo(
    runs: usize,
    jobs: usize,
    seed: u64,
    t_final: f64,
    repeat: usize,
) -> Result<(), String> {
    let (finals, times) = timed(repeat, || montecarlo::run_all(runs, jobs, seed, t_final));
    if runs < 2 {
        eprintln!("note: the sample std needs at least 2 runs");
    }
    let (mean, std) = montecarlo::mean_and_std(&finals);
    write_stdout(&format!(
        "mean r = ({:.11e}, {:.11e}, {:.11e}) m\nstd  r = ({:.11e}, {:.11e}, {:.11e}) m\n",
        mean[0], mean[1], mean[2], std[0], std[1], std[2]
    ))?;
    let (min, _) = min_median(&times);
    eprintln!(
        "montecarlo: {runs} runs x {} steps on {jobs} thread(s), {}; {:.1} runs/s (min)",
        ballistic::step_count(t_final, ballistic::DT),
        describe_times(&times),
        runs as f64 / min
    );
    Ok(())
}

fn main() -> ExitCode {
    let cli = match parse_args(std::env::args().skip(1)) {
        Ok(Some(cli)) => cli,
        Ok(None) => {
            return match write_stdout(&format!("{USAGE}\n")) {
                Ok(()) => ExitCode::SUCCESS,
                Err(_) => ExitCode::FAILURE,
            };
        }
        Err(message) => {
            eprintln!("error: {message}\n\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    let outcome = match cli.mode {
        Mode::Ballistic { t_final, csv } => run_ballistic(t_final, csv, cli.repeat),
        Mode::Constellation {
            satellites,
            t_final,
        } => run_constellation(satellites, t_final, cli.repeat),
        Mode::MonteCarlo {
            runs,
            jobs,
            seed,
            t_final,
        } => run_montecarlo(runs, jobs, seed, t_final, cli.repeat),
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(line: &str) -> Result<Option<Cli>, String> {
        parse_args(line.split_whitespace().map(String::from))
    }

    #[test]
    fn parses_each_mode_with_defaults() {
        assert_eq!(
            parse("ballistic"),
            Ok(Some(Cli {
                mode: Mode::Ballistic {
                    t_final: 60.0,
                    csv: None
                },
                repeat: 1
            }))
        );
        assert_eq!(
            parse("constellation --n 10 --repeat 3"),
            Ok(Some(Cli {
                mode: Mode::Constellation {
                    satellites: 10,
                    t_final: 86_400.0
                },
                repeat: 3
            }))
        );
        assert_eq!(
            parse("montecarlo --jobs 2 --bench"),
            Ok(Some(Cli {
                mode: Mode::MonteCarlo {
                    runs: 1000,
                    jobs: 2,
                    seed: 42,
                    t_final: 10.0
                },
                repeat: 1
            }))
        );
    }

    #[test]
    fn rejects_bad_input_without_panicking() {
        for line in [
            "",
            "orbit",
            "ballistic --t-final",
            "ballistic --t-final abc",
            "ballistic --t-final -1",
            "ballistic --t-final inf",
            "ballistic --n 3",
            "constellation",
            "constellation --n 0",
            "montecarlo --jobs x",
            "montecarlo --repeat 0",
            "montecarlo --csv out.csv",
        ] {
            assert!(parse(line).is_err(), "accepted {line:?}");
        }
        assert_eq!(parse("ballistic --help"), Ok(None));
    }

    #[test]
    fn median_of_even_count_is_mid_average() {
        let times = [3, 1, 4, 2].map(Duration::from_millis);
        let (min, median) = min_median(&times);
        assert_eq!(min, 0.001);
        assert!((median - 0.0025).abs() < 1e-12);
    }
}
