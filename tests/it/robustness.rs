//! Robustness (docs/design.md §9): no input, however malformed, makes the front end or
//! `blk check` panic, hang, or report a span outside its file; limits (nesting, sizes,
//! recursion, instance counts) end in clear errors.
//!
//! Every in-process analysis runs on a fresh thread with the *default* stack size and a
//! generous wall limit, so a hang shows as a failure of the test that caused it; the edge
//! cases run in a child process ([`isolated`]), so a stack overflow, which aborts the whole
//! process, fails only its own test. Timing is only checked loosely ([`WALL_LIMIT`]).

use std::collections::BTreeSet;
use std::ffi::OsStr;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use blk::base::{Diagnostic, FileId};
use blk::front::{Analysis, analyze_text};
use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::TestCaseError;

/// How long one analysis or one run of the binary may take before it counts as a hang.
const WALL_LIMIT: Duration = Duration::from_secs(20);

/// How long an isolated test (several analyses, each within [`WALL_LIMIT`]) may take.
const CHILD_LIMIT: Duration = Duration::from_secs(180);

// ------------------------------------------------------------------------------ seeds

/// Seed: one of every kind of statement, a unit-generic block and both kinds of study.
const SEED_LAG: &str = r#"//! Seed: a unit-generic block with every kind of statement, and a study.
use core::Lag
const G0: m/s^2 = 9.80665 m/s^2

/// A block with one of everything.
block Name<U> {
    param k: 1 = 2
    param tau: s = 0.5 s
    in u: U
    in v: vec3<m/s> = [0, 0, 0] m/s
    out y: U
    out speed: m/s
    state x: U = 0 U
    state p: vec3<m> = [0, 0, 0] m
    der x = (u - x) / tau
    der p = v
    let s = norm(v)
    let big = if s > 3 m/s then s * k else -s^2 / (1 m/s)
    lag = Lag(tau = 2 * tau)          // child instance with named args
    lag.u = x
    arr = [Lag(tau = i * 1 s) for i in 1..3]
    arr[1].u = u
    arr[2].u = u
    arr[3].u = u
    y = lag.y + arr[2].y
    speed = s + 0 * big
}

native block Hold<U> { param T: s = 1 s
    in u: U
    out y: U from [] }

block Top {
    param k: 1 = 1
    out y: m
    n = Name(k = k)
    n.u = 1 m
    y = n.y
}

sim run1 {
    model = Top(k = 3)
    solver = rk4(dt = 1 ms)
    stop = 10 s
    stop when model.y > 2 m
    log model.y, model.n.lag.y as lagged: ft every 10 ms
}

dispersion mc {
    sim = run1
    runs = 100
    seed = 42
    vary model.k ~ normal(3, 0.1)
}
"#;

/// Seed: vectors, matrices, quaternions, block comments and a small hierarchy.
const SEED_GRAV: &str = r#"//! Seed: vectors, matrices, quaternions and a hierarchy.

/// Spherical 1/r² gravity.
block GrvSpherical {
    param g0: m/s^2 = 9.80665 m/s^2
    param re: m = 6378137 m
    in r: vec3<m>
    out g: vec3<m/s^2>
    let rm = norm(r)
    g = -g0 * (re / rm)^2 * r / rm
}

/* A point mass; /* comments nest */ */
block PointMass {
    param mass: kg = 50 kg
    param inertia: mat3<kg*m^2> = diag([0.5, 2, 2]) kg*m^2
    param r0: vec3<m> = [6379137, 0, 0] m
    param v0: vec3<m/s> = [250, 0, 400] m/s
    in g: vec3<m/s^2>
    out pos: vec3<m>
    out att: quat
    state r: vec3<m> = r0
    state v: vec3<m/s> = v0
    der r = v
    der v = g
    let m2 = [1, 2; 3, 4]
    let t = transpose(m2) * inv(m2)
    let d = det(t) + m2[1, 2] + dot(r, r) / (1 m^2) + cross(r, v).x / (1 m^2/s)
    let q = quat_xyzw(0, 0, 0, 1)
    att = qmul(q, qconj(q))
    pos = r + d * [0, 0, 0] m
}

block Ballistic {
    out pos: vec3<m>
    body = PointMass(mass = 60 kg)
    grav = GrvSpherical()
    grav.r = body.pos
    body.g = grav.g
    pos = body.pos
}

sim ballistic {
    model = Ballistic()
    solver = rk4(dt = 1 ms)
    stop = 60 s
    stop when model.pos.z < 0 m
    log model.pos every 10 ms
}
"#;

/// Seed: glob imports, `;`, two unit parameters, continuation lines, built-ins.
const SEED_MISC: &str = r#"use core::*
const K: 1 = 2; const W: rad/s = 30 deg / 1 s

block Gen<A, B> {
    param a: A = 1 A
    param b: B = 2 B
    in u: A
    out y: A*B
    state x: A = 0 A
    der x = (u - x) / (1 s)
    let z = if not (x > a) and u != a or u <= a then x * b else a*b
    y = z
}

block Chain {
    out y: m
    i = Integrator(y0 = 1 m)
    i.u = 1 m/s
    g = Gen(a = 1 m, b = sqrt(4) kg^(1/2))
    g.u = i.y
    y = g.y / (1 kg^(1/2)) + min(1, max(2, abs(-3))) * 1e-3 m
        - atan2(1 m, 2 m) * 1 m / (1 rad)
}
"#;

const SEEDS: &[&str] = &[SEED_LAG, SEED_GRAV, SEED_MISC];

/// Tokens, keywords, units, built-ins and separators of the language, for token soups.
const VOCAB: &[&str] = &[
    "use",
    "const",
    "block",
    "native",
    "param",
    "in",
    "out",
    "let",
    "state",
    "der",
    "sim",
    "dispersion",
    "if",
    "then",
    "else",
    "and",
    "or",
    "not",
    "true",
    "false",
    "for",
    "when",
    "every",
    "as",
    "from",
    "model",
    "solver",
    "stop",
    "log",
    "runs",
    "seed",
    "vary",
    "rk4",
    "normal",
    "(",
    ")",
    "[",
    "]",
    "{",
    "}",
    ",",
    ";",
    ":",
    "::",
    ".",
    "..",
    "=",
    "==",
    "!=",
    "<",
    "<=",
    ">",
    ">=",
    "+",
    "-",
    "*",
    "/",
    "^",
    "~",
    "//",
    "///",
    "//!",
    "/*",
    "*/",
    "\"",
    "\n",
    "\n",
    "\n",
    "m",
    "s",
    "kg",
    "m/s",
    "m/s^2",
    "kg*m^2",
    "deg",
    "ms",
    "ft",
    "1",
    "U",
    "m^(1/2)",
    "s^-1",
    "vec3<m>",
    "mat3<1>",
    "mat2x3<m>",
    "vec1000000000<m>",
    "quat",
    "bool",
    "core",
    "Lag",
    "Integrator",
    "tau",
    "y0",
    "u",
    "y",
    "x",
    "A",
    "sqrt",
    "exp",
    "log",
    "sin",
    "atan2",
    "abs",
    "min",
    "max",
    "norm",
    "dot",
    "cross",
    "transpose",
    "inv",
    "det",
    "diag",
    "eye",
    "qmul",
    "qconj",
    "qrot",
    "dcm",
    "interp",
    "pi",
    "0",
    "2.5",
    "1e-3",
    "1e999",
    "9.80665",
    "1_000",
    "\u{feff}",
    "é",
    "Ω",
    "@",
    "$",
    "\t",
    "\r\n",
    "\"str\"",
];

// ------------------------------------------------------------------------------ invariants

/// What one guarded analysis found (the analysis itself stays on its thread).
struct Outcome {
    diagnostics: Vec<Diagnostic>,
    /// `Err` describes the first broken invariant.
    invariants: Result<(), String>,
    elapsed: Duration,
}

impl Outcome {
    fn codes(&self) -> BTreeSet<&'static str> {
        self.diagnostics
            .iter()
            .map(|diagnostic| diagnostic.code.as_str())
            .collect()
    }

    fn has_errors(&self) -> bool {
        self.diagnostics.iter().any(Diagnostic::is_error)
    }

    fn has_code(&self, code: &str) -> bool {
        self.diagnostics
            .iter()
            .any(|diagnostic| diagnostic.code.as_str() == code)
    }

    fn summary(&self) -> String {
        let shown: Vec<String> = self
            .diagnostics
            .iter()
            .take(5)
            .map(|diagnostic| {
                let span = diagnostic.span();
                format!(
                    "{} {} @{}..{}",
                    diagnostic.code.as_str(),
                    shorten(&diagnostic.message, 120),
                    span.start,
                    span.end
                )
            })
            .collect();
        format!(
            "{} diagnostics {:?}, e.g. {shown:?}",
            self.diagnostics.len(),
            self.codes()
        )
    }

    /// Panics unless the invariants hold and an error was reported.
    fn expect_error(&self, what: &str) {
        self.expect_invariants(what);
        assert!(
            self.has_errors(),
            "{what}: expected at least one error, got {}",
            self.summary()
        );
    }

    fn expect_code(&self, what: &str, code: &str) {
        self.expect_error(what);
        assert!(
            self.has_code(code),
            "{what}: expected a {code} diagnostic, got {}",
            self.summary()
        );
    }

    fn expect_invariants(&self, what: &str) {
        if let Err(violation) = &self.invariants {
            panic!("{what}: {violation}");
        }
    }
}

fn shorten(text: &str, max: usize) -> String {
    if text.len() <= max {
        return text.to_string();
    }
    let mut end = max;
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}…", &text[..end])
}

/// Every diagnostic has a code, a message and exactly one primary label; every label lies
/// in a loaded file, on character boundaries; the root file holds the text given.
fn check_invariants(analysis: &Analysis, text: &str) -> Result<(), String> {
    let sources = analysis.sources();
    match sources.get(FileId(0)) {
        Some(root) if &*root.text == text => {}
        Some(root) => {
            return Err(format!(
                "the root file holds {} bytes, the input has {}",
                root.text.len(),
                text.len()
            ));
        }
        None => return Err("no root file in the source map".to_string()),
    }
    for diagnostic in &analysis.diagnostics {
        let shown = || shorten(&format!("{diagnostic:?}"), 600);
        if diagnostic.code.as_str().is_empty() {
            return Err(format!("diagnostic without a code: {}", shown()));
        }
        if diagnostic.message.trim().is_empty() {
            return Err(format!("diagnostic without a message: {}", shown()));
        }
        let primaries = diagnostic
            .labels
            .iter()
            .filter(|label| label.primary)
            .count();
        if primaries != 1 {
            return Err(format!(
                "diagnostic with {primaries} primary labels: {}",
                shown()
            ));
        }
        for label in &diagnostic.labels {
            let span = label.span;
            let Some(file) = sources.get(span.file) else {
                return Err(format!(
                    "label in unknown file {:?}: {}",
                    span.file,
                    shown()
                ));
            };
            let (start, end) = (span.start as usize, span.end as usize);
            if start > end {
                return Err(format!("inverted span {start}..{end}: {}", shown()));
            }
            if end > file.text.len() {
                return Err(format!(
                    "span {start}..{end} past the end of `{}` ({} bytes): {}",
                    file.name,
                    file.text.len(),
                    shown()
                ));
            }
            if !file.text.is_char_boundary(start) || !file.text.is_char_boundary(end) {
                return Err(format!(
                    "span {start}..{end} not on char boundaries of `{}`: {}",
                    file.name,
                    shown()
                ));
            }
        }
    }
    Ok(())
}

/// Analyze `text` on a fresh thread with the default stack size; panics (failing the test)
/// if the front end panics, overflows its stack, or takes longer than [`WALL_LIMIT`].
fn analyze(what: &str, text: String) -> Outcome {
    match try_analyze(text) {
        Ok(outcome) => outcome,
        Err(failure) => panic!("{what}: {failure}"),
    }
}

/// [`analyze`] for property tests: failures as values.
fn try_analyze(text: String) -> Result<Outcome, String> {
    let (sender, receiver) = mpsc::channel();
    let spawned = std::thread::Builder::new()
        .name("analyze".to_string())
        .spawn(move || {
            let start = Instant::now();
            let analysis = analyze_text("input.blk", &text);
            let invariants = check_invariants(&analysis, &text);
            let diagnostics = analysis.diagnostics.clone();
            drop(analysis);
            let elapsed = start.elapsed();
            let _ = sender.send(Outcome {
                diagnostics,
                invariants,
                elapsed,
            });
        });
    if let Err(error) = spawned {
        return Err(format!("cannot spawn the analysis thread: {error}"));
    }
    match receiver.recv_timeout(WALL_LIMIT) {
        Ok(outcome) => Ok(outcome),
        Err(mpsc::RecvTimeoutError::Timeout) => Err(format!(
            "analysis still running after {WALL_LIMIT:?} (hang?)"
        )),
        Err(mpsc::RecvTimeoutError::Disconnected) => {
            Err("the front end panicked (message above)".to_string())
        }
    }
}

// ------------------------------------------------------------------------------ processes

/// Run `body` in a child process (this test binary, filtered to the one test), so that a
/// stack overflow or an allocation failure, which abort the whole process, fail only the
/// test that caused them, with the signal and the child's last words.
fn isolated(test: &str, body: impl FnOnce()) {
    const KEY: &str = "BLK_ROBUSTNESS_ISOLATED";
    let module = module_path!()
        .split_once("::")
        .map_or(module_path!(), |(_, rest)| rest);
    let name = format!("{module}::{test}");
    if std::env::var(KEY).is_ok_and(|value| value == name) {
        body();
        return;
    }
    let mut command = Command::new(std::env::current_exe().expect("the test binary"));
    command
        .args([name.as_str(), "--exact", "--nocapture", "--test-threads=1"])
        .env(KEY, &name);
    let run = run_within(test, command, CHILD_LIMIT);
    let stderr = run.stderr();
    let mut start = stderr.len().saturating_sub(4000);
    while !stderr.is_char_boundary(start) {
        start += 1;
    }
    let tail = &stderr[start..];
    assert!(
        run.code == Some(0),
        "{test}: the isolated test failed (exit code {:?}, signal {:?}); its output ends:\n{tail}",
        run.code,
        run.signal
    );
}

/// One run of `blk`.
struct Run {
    code: Option<i32>,
    signal: Option<i32>,
    stdout: Vec<u8>,
    stderr: Vec<u8>,
    elapsed: Duration,
}

impl Run {
    fn stderr(&self) -> String {
        String::from_utf8_lossy(&self.stderr).into_owned()
    }

    fn describe(&self) -> String {
        let stderr = self.stderr();
        format!(
            "exit code {:?}, signal {:?}, {:?}, stderr ({} bytes): {}",
            self.code,
            self.signal,
            self.elapsed,
            stderr.len(),
            shorten(&stderr.replace(|c: char| c.is_whitespace(), " "), 800)
        )
    }

    /// The process ended by itself with `code`.
    fn expect_exit(&self, what: &str, allowed: &[i32]) {
        assert!(
            self.signal.is_none(),
            "{what}: blk died by a signal: {}",
            self.describe()
        );
        assert!(
            self.code.is_some_and(|code| allowed.contains(&code)),
            "{what}: expected exit code in {allowed:?}: {}",
            self.describe()
        );
    }
}

#[cfg(unix)]
fn signal_of(status: &std::process::ExitStatus) -> Option<i32> {
    use std::os::unix::process::ExitStatusExt;
    status.signal()
}

#[cfg(not(unix))]
fn signal_of(_status: &std::process::ExitStatus) -> Option<i32> {
    None
}

/// Run a command to completion, killing it after [`WALL_LIMIT`] (which fails the test).
fn run(what: &str, command: Command) -> Run {
    run_within(what, command, WALL_LIMIT)
}

/// Run a command to completion, killing it after `limit` (which fails the test).
fn run_within(what: &str, mut command: Command, limit: Duration) -> Run {
    command
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let start = Instant::now();
    let mut child = command
        .spawn()
        .unwrap_or_else(|error| panic!("{what}: cannot start {command:?}: {error}"));
    let stdout = drain(child.stdout.take());
    let stderr = drain(child.stderr.take());
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait for blk") {
            break status;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what}: {command:?} still running after {limit:?} (hang?); killed");
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let elapsed = start.elapsed();
    Run {
        code: status.code(),
        signal: signal_of(&status),
        stdout: stdout.join().unwrap_or_default(),
        stderr: stderr.join().unwrap_or_default(),
        elapsed,
    }
}

/// Read a pipe to its end on a thread of its own, so a chatty child cannot block on a full
/// pipe while it is being waited for.
fn drain(pipe: Option<impl Read + Send + 'static>) -> std::thread::JoinHandle<Vec<u8>> {
    std::thread::spawn(move || {
        let mut bytes = Vec::new();
        if let Some(mut pipe) = pipe {
            let _ = pipe.read_to_end(&mut bytes);
        }
        bytes
    })
}

fn blk_check(what: &str, file: &Path, extra: &[&str]) -> Run {
    let mut command = Command::new(env!("CARGO_BIN_EXE_blk"));
    command
        .arg("check")
        .arg(file)
        .args(extra.iter().map(OsStr::new));
    run(what, command)
}

/// A file in the temporary directory, removed on drop.
struct TempFile(PathBuf);

impl TempFile {
    fn new(tag: &str, bytes: &[u8]) -> TempFile {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let unique = COUNTER.fetch_add(1, Ordering::Relaxed);
        let path = std::env::temp_dir().join(format!(
            "blk-robustness-{}-{unique}-{tag}.blk",
            std::process::id()
        ));
        std::fs::write(&path, bytes).expect("write a temporary file");
        TempFile(path)
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

// ------------------------------------------------------------------------------ generated inputs

#[derive(Clone, Debug)]
enum Mutation {
    Delete { at: Index, len: usize },
    InsertBytes { at: Index, bytes: Vec<u8> },
    InsertToken { at: Index, token: &'static str },
    Duplicate { from: Index, len: usize, to: Index },
    Swap { a: Index, b: Index, len: usize },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<Index>(), 1..64usize).prop_map(|(at, len)| Mutation::Delete { at, len }),
        (any::<Index>(), prop::collection::vec(any::<u8>(), 1..12))
            .prop_map(|(at, bytes)| Mutation::InsertBytes { at, bytes }),
        (any::<Index>(), prop::sample::select(VOCAB))
            .prop_map(|(at, token)| Mutation::InsertToken { at, token }),
        (any::<Index>(), 1..256usize, any::<Index>())
            .prop_map(|(from, len, to)| Mutation::Duplicate { from, len, to }),
        (any::<Index>(), any::<Index>(), 1..64usize).prop_map(|(a, b, len)| Mutation::Swap {
            a,
            b,
            len
        }),
    ]
}

/// A position in `0..=len`.
fn position(index: &Index, len: usize) -> usize {
    index.index(len + 1)
}

fn apply(bytes: &mut Vec<u8>, mutation: &Mutation) {
    let len = bytes.len();
    match mutation {
        Mutation::Delete { at, len: count } => {
            let start = position(at, len);
            let end = (start + count).min(len);
            bytes.drain(start..end);
        }
        Mutation::InsertBytes {
            at,
            bytes: inserted,
        } => {
            let at = position(at, len);
            bytes.splice(at..at, inserted.iter().copied());
        }
        Mutation::InsertToken { at, token } => {
            let at = position(at, len);
            bytes.splice(at..at, token.bytes());
        }
        Mutation::Duplicate {
            from,
            len: count,
            to,
        } => {
            let start = position(from, len);
            let end = (start + count).min(len);
            let copy: Vec<u8> = bytes[start..end].to_vec();
            let to = position(to, len);
            bytes.splice(to..to, copy);
        }
        Mutation::Swap { a, b, len: count } => {
            let (a, b) = (position(a, len), position(b, len));
            let (first, second) = (a.min(b), a.max(b));
            let count = (*count).min(second - first).min(len - second);
            if count > 0 {
                let (head, tail) = bytes.split_at_mut(second);
                head[first..first + count].swap_with_slice(&mut tail[..count]);
            }
        }
    }
}

fn mutated_seed() -> impl Strategy<Value = String> {
    (0..SEEDS.len(), prop::collection::vec(mutation(), 1..8)).prop_map(|(seed, mutations)| {
        let mut bytes = SEEDS[seed].as_bytes().to_vec();
        for mutation in &mutations {
            apply(&mut bytes, mutation);
        }
        String::from_utf8_lossy(&bytes).into_owned()
    })
}

fn token_soup() -> impl Strategy<Value = String> {
    let glue = prop::sample::select(&[" ", " ", "", "\n", "  ", "\t", ";"][..]);
    prop::collection::vec((prop::sample::select(VOCAB), glue), 0..300).prop_map(|parts| {
        parts
            .into_iter()
            .flat_map(|(token, glue)| [token, glue])
            .collect()
    })
}

/// Token soups wrapped in a block or a study, so the statement and expression grammar is
/// reached more often than from the item level.
fn wrapped_soup() -> impl Strategy<Value = String> {
    (0..4usize, token_soup()).prop_map(|(wrapper, soup)| match wrapper {
        0 => format!("block A<U> {{\n    in u: U\n    out y: U\n    {soup}\n}}\n"),
        1 => format!("block A {{\n    out y: m\n    let x = {soup}\n    y = x\n}}\n"),
        2 => format!("{SEED_LAG}\nsim s2 {{\n    model = Top()\n    {soup}\n}}\n"),
        _ => format!("use core::Lag\nblock B {{\n    l = Lag({soup})\n}}\n"),
    })
}

fn random_bytes() -> impl Strategy<Value = String> {
    prop::collection::vec(any::<u8>(), 0..1024)
        .prop_map(|bytes| String::from_utf8_lossy(&bytes).into_owned())
}

fn property(text: String) -> Result<(), TestCaseError> {
    let outcome = try_analyze(text).map_err(TestCaseError::fail)?;
    outcome.invariants.map_err(TestCaseError::fail)
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 384,
        max_shrink_iters: 512,
        max_shrink_time: 60_000,
        // Failures are printed with the shrunk input; the regression file would land
        // next to this module, outside the files this suite owns.
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn random_bytes_never_break_the_front_end(text in random_bytes()) {
        property(text)?;
    }

    #[test]
    fn token_soups_never_break_the_front_end(text in token_soup()) {
        property(text)?;
    }

    #[test]
    fn wrapped_token_soups_never_break_the_front_end(text in wrapped_soup()) {
        property(text)?;
    }

    #[test]
    fn mutated_seeds_never_break_the_front_end(text in mutated_seed()) {
        property(text)?;
    }
}

/// The mutation seeds are meant to be valid programs; at least the parser must accept them.
#[test]
fn seed_programs_parse_cleanly() {
    for (index, seed) in SEEDS.iter().enumerate() {
        let parsed = blk::syntax::parse(FileId(0), seed);
        let shown: Vec<String> = parsed
            .diagnostics
            .iter()
            .map(|diagnostic| {
                let span = diagnostic.span();
                let line = seed[..span.start as usize].matches('\n').count() + 1;
                format!(
                    "{} line {line}: {}",
                    diagnostic.code.as_str(),
                    diagnostic.message
                )
            })
            .collect();
        assert!(
            shown.is_empty(),
            "seed {index} does not parse cleanly: {shown:#?}"
        );
        analyze(&format!("seed {index}"), seed.to_string())
            .expect_invariants(&format!("seed {index}"));
    }
}

// ------------------------------------------------------------------------------ edge cases

/// `let x = <expr>` in an otherwise valid block.
fn in_block(expr: &str) -> String {
    format!("block A {{\n    in a: 1 = 1\n    out y: 1\n    let x = {expr}\n    y = a\n}}\n")
}

fn repeat_around(open: &str, middle: &str, close: &str, depth: usize) -> String {
    let mut text = String::with_capacity((open.len() + close.len()) * depth + middle.len());
    for _ in 0..depth {
        text.push_str(open);
    }
    text.push_str(middle);
    for _ in 0..depth {
        text.push_str(close);
    }
    text
}

#[test]
fn empty_file_is_clean() {
    isolated("empty_file_is_clean", || {
        let outcome = analyze("empty file", String::new());
        outcome.expect_invariants("empty file");
        assert!(!outcome.has_errors(), "empty file: {}", outcome.summary());
    });
}

#[test]
fn whitespace_and_comments_only_are_clean() {
    isolated("whitespace_and_comments_only_are_clean", || {
        for text in [
            " ",
            "\n\n\n",
            " \t\r\n\u{c}\n  ",
            "\u{feff}\n",
            "// a comment",
            "/* a /* nested */ comment */\n",
            "\r\n\r\n",
        ] {
            let outcome = analyze(&format!("{text:?}"), text.to_string());
            outcome.expect_invariants(&format!("{text:?}"));
            assert!(!outcome.has_errors(), "{text:?}: {}", outcome.summary());
        }
    });
}

#[test]
fn invalid_utf8_through_the_binary() {
    let mut bytes = b"block A {\n    out y: 1\n    let s = 1 \xff\xfe m\n".to_vec();
    bytes.extend_from_slice(b"    // a lone continuation byte \x80 and a cut sequence \xe2\x82\n");
    bytes.extend_from_slice(b"    y = 1\n}\n\xc3");
    let file = TempFile::new("utf8", &bytes);

    let human = blk_check("invalid UTF-8", &file.0, &[]);
    human.expect_exit("invalid UTF-8", &[1]);
    assert!(!human.stderr.is_empty(), "invalid UTF-8: nothing on stderr");
    assert!(
        human.stderr().contains("P008"),
        "invalid UTF-8: no P008 reported: {}",
        human.describe()
    );

    let json = blk_check("invalid UTF-8, JSON", &file.0, &["--format", "json"]);
    json.expect_exit("invalid UTF-8, JSON", &[1]);
    let parsed: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap_or_else(|error| {
        panic!(
            "invalid UTF-8, JSON: stdout is not JSON ({error}): {}",
            json.describe()
        )
    });
    assert!(
        parsed.to_string().contains("P008"),
        "invalid UTF-8, JSON: no P008 in {parsed}"
    );

    // In process, the loader's replacement is what the front end sees.
    let text = String::from_utf8_lossy(&bytes).into_owned();
    analyze("invalid UTF-8 (replaced)", text).expect_error("invalid UTF-8 (replaced)");
}

const DEEP: usize = 100_000;

#[test]
fn deep_nesting_is_limited() {
    isolated("deep_nesting_is_limited", || {
        let cases: Vec<(&str, String)> = vec![
            (
                "nested parentheses",
                in_block(&repeat_around("(", "1", ")", DEEP)),
            ),
            (
                "nested brackets",
                in_block(&repeat_around("[", "1", "]", DEEP)),
            ),
            ("unary minus", in_block(&repeat_around("-", "1", "", DEEP))),
            (
                "unary plus and minus",
                in_block(&repeat_around("+-", "1", "", DEEP / 2)),
            ),
            ("not", in_block(&repeat_around("not ", "true", "", DEEP))),
            (
                "if in then-branches",
                in_block(&repeat_around("if true then ", "1", " else 2", DEEP / 2)),
            ),
            (
                "else-if ladder",
                in_block(&repeat_around("if true then 1 else ", "2", "", DEEP / 2)),
            ),
            (
                "if in conditions",
                in_block(&repeat_around(
                    "if ",
                    "true",
                    " then true else false",
                    DEEP / 2,
                )),
            ),
            (
                "nested calls",
                in_block(&repeat_around("abs(", "1", ")", DEEP)),
            ),
            (
                "mixed nesting",
                in_block(&repeat_around("-(not [abs(", "1", ")])", DEEP / 4)),
            ),
            (
                "nested comprehensions",
                in_block(&repeat_around("[", "1", " for i in 1..2]", DEEP / 2)),
            ),
            (
                "unit exponent parentheses",
                in_block(&format!("1 m^{}", repeat_around("(", "1", ")", DEEP))),
            ),
            (
                "parentheses in a const",
                format!("const C = {}\n", repeat_around("(", "1", ")", DEEP)),
            ),
            (
                "parentheses in named arguments",
                format!(
                    "use core::Lag\nblock A {{\n    l = Lag(tau = {})\n}}\n",
                    repeat_around("(", "1 s", ")", DEEP)
                ),
            ),
            (
                "parentheses in a study",
                format!(
                    "{SEED_LAG}\nsim deep {{\n    model = Top()\n    stop when {}\n}}\n",
                    repeat_around("(", "true", ")", DEEP)
                ),
            ),
            ("unclosed parentheses", in_block(&"(".repeat(DEEP))),
            ("unclosed brackets", in_block(&"[".repeat(DEEP))),
            (
                "unopened parentheses",
                in_block(&format!("1{}", ")".repeat(DEEP))),
            ),
            ("unclosed braces", "{".repeat(DEEP)),
            (
                "nested blocks",
                repeat_around("block A {\n", "", "}\n", DEEP / 4),
            ),
        ];
        for (what, text) in cases {
            let outcome = analyze(what, text);
            outcome.expect_error(what);
            eprintln!("{what}: {:?}, {:?}", outcome.elapsed, outcome.codes());
        }
    });
}

/// Units in type position (after `:`) are parsed by the lexer; their parentheses count too.
#[test]
fn deep_nesting_in_types_is_limited() {
    isolated("deep_nesting_in_types_is_limited", || {
        for depth in [10_000, DEEP] {
            let unit = repeat_around("(", "m", ")", depth);
            let cases = [
                (
                    "a param type",
                    format!("block A {{\n    param p: {unit} = 1 m\n}}\n"),
                ),
                (
                    "a vector type",
                    format!("block A {{\n    in v: vec3<{unit}>\n}}\n"),
                ),
                ("a const type", format!("const C: {unit} = 1 m\n")),
                (
                    "a let type",
                    format!("block A {{\n    let x: {unit} = 1 m\n}}\n"),
                ),
                (
                    "a log unit",
                    format!(
                        "{SEED_LAG}\nsim deep {{\n    model = Top()\n    log model.y: {unit}\n}}\n"
                    ),
                ),
            ];
            for (what, text) in cases {
                let what = format!("{depth} parentheses in {what}");
                analyze(&what, text).expect_error(&what);
            }
        }
    });
    let text = format!(
        "block A {{\n    param p: {} = 1 m\n}}\n",
        repeat_around("(", "m", ")", DEEP)
    );
    let file = TempFile::new("typeparens", text.as_bytes());
    blk_check("parentheses in a type", &file.0, &[]).expect_exit("parentheses in a type", &[1]);
}

#[test]
fn deep_nesting_reports_nesting_too_deep() {
    isolated("deep_nesting_reports_nesting_too_deep", || {
        let cases = [
            (
                "100 000 parentheses",
                in_block(&repeat_around("(", "1", ")", DEEP)),
            ),
            (
                "100 000 brackets",
                in_block(&repeat_around("[", "1", "]", DEEP)),
            ),
            (
                "100 000 unary minus",
                in_block(&repeat_around("-", "1", "", DEEP)),
            ),
            (
                "100 000 not",
                in_block(&repeat_around("not ", "true", "", DEEP)),
            ),
            (
                "50 000 if-then",
                in_block(&repeat_around("if a > 0 then ", "1", " else 2", DEEP / 2)),
            ),
            (
                "200 000 field accesses",
                in_block(&format!("a{}", ".b".repeat(2 * DEEP))),
            ),
            (
                "200 000 indexings",
                in_block(&format!("a{}", "[1]".repeat(2 * DEEP))),
            ),
        ];
        for (what, text) in cases {
            analyze(what, text).expect_code(what, "P006");
        }
    });
}

#[test]
fn deep_nesting_through_the_binary() {
    for (tag, text) in [
        ("parens", in_block(&repeat_around("(", "1", ")", DEEP))),
        ("postfix", in_block(&format!("a{}", ".b".repeat(2 * DEEP)))),
        ("not", in_block(&repeat_around("not ", "true", "", DEEP))),
    ] {
        let file = TempFile::new(tag, text.as_bytes());
        let run = blk_check(tag, &file.0, &[]);
        run.expect_exit(tag, &[1]);
        assert!(
            run.stderr().contains("P006"),
            "{tag}: no P006: {}",
            run.describe()
        );
    }
}

/// Two million terms, flat: no nesting limit applies, and it must simply finish.
#[test]
fn two_million_term_sum_finishes() {
    isolated("two_million_term_sum_finishes", || {
        let mut expr = String::with_capacity(4_000_000);
        expr.push('1');
        for _ in 1..2_000_000 {
            expr.push_str("+1");
        }
        let text = in_block(&expr);
        assert!(text.len() > 4_000_000);
        let outcome = analyze("2M-term sum", text.clone());
        outcome.expect_invariants("2M-term sum");
        eprintln!(
            "2M-term sum in process: {:?}, {}",
            outcome.elapsed,
            outcome.summary()
        );

        let file = TempFile::new("sum", text.as_bytes());
        let run = blk_check("2M-term sum", &file.0, &[]);
        run.expect_exit("2M-term sum", &[0, 1]);
        eprintln!(
            "2M-term sum through blk: {:?}, exit {:?}",
            run.elapsed, run.code
        );

        let products = in_block(&vec!["2"; 500_000].join("*"));
        analyze("500k-factor product", products).expect_invariants("500k-factor product");
        let powers = in_block(&vec!["1"; 500_000].join("^"));
        analyze("500k power chain", powers).expect_invariants("500k power chain");
        let conjunctions = in_block(&vec!["true"; 500_000].join(" and "));
        analyze("500k conjunctions", conjunctions).expect_invariants("500k conjunctions");
        let vector = in_block(&format!("[{}]", vec!["1"; 200_000].join(", ")));
        analyze("200k-element vector literal", vector)
            .expect_invariants("200k-element vector literal");
        let matrix = in_block(&format!("[{}]", vec!["1, 2"; 100_000].join("; ")));
        analyze("100k-row matrix literal", matrix).expect_invariants("100k-row matrix literal");
    });
}

const TEN_MB: usize = 10 * 1024 * 1024;

#[test]
fn ten_megabyte_lines() {
    isolated("ten_megabyte_lines", || {
        let comment = format!(
            "// {}\nblock A {{\n    out y: 1\n    y = 1\n}}\n",
            "x".repeat(TEN_MB)
        );
        let outcome = analyze("10 MB comment", comment);
        outcome.expect_invariants("10 MB comment");
        assert!(
            !outcome.has_errors(),
            "10 MB comment: {}",
            outcome.summary()
        );

        analyze("10 MB identifier", in_block(&"a".repeat(TEN_MB)))
            .expect_code("10 MB identifier", "R001");

        let soup = in_block(&"ab cd ".repeat(TEN_MB / 6));
        analyze("10 MB of identifiers", soup).expect_error("10 MB of identifiers");

        // One run of invalid characters is one token; it should not be a million
        // diagnostics (memory grows with them: ~300 MB per million).
        let invalid = in_block(&"@".repeat(1024 * 1024));
        let outcome = analyze("1 MB of invalid characters", invalid);
        outcome.expect_code("1 MB of invalid characters", "P003");
        assert!(
            outcome.diagnostics.len() <= 1000,
            "1 MB of invalid characters in one run: {} diagnostics",
            outcome.diagnostics.len()
        );

        let string = in_block(&format!("\"{}\"", "s".repeat(TEN_MB)));
        analyze("10 MB string", string).expect_invariants("10 MB string");

        let digits = in_block(&"9".repeat(TEN_MB));
        analyze("10 MB number", digits).expect_invariants("10 MB number");
    });
}

/// The renderer must cope with a fault far to the right on a long line.
#[test]
fn ten_megabyte_line_through_the_binary() {
    let text = format!(
        "block A {{\n    out y: 1\n    let x = 1{})\n    y = 1\n}}\n",
        " ".repeat(TEN_MB)
    );
    let file = TempFile::new("longline", text.as_bytes());
    let run = blk_check("10 MB line with an error at its end", &file.0, &[]);
    run.expect_exit("10 MB line with an error at its end", &[1]);

    let text = format!(
        "block A {{\n    out y: 1\n    y = {}\n}}\n",
        "a".repeat(TEN_MB)
    );
    let file = TempFile::new("longident", text.as_bytes());
    let run = blk_check("10 MB identifier", &file.0, &[]);
    run.expect_exit("10 MB identifier", &[1]);
}

#[test]
fn unterminated_strings_and_comments() {
    isolated("unterminated_strings_and_comments", || {
        analyze("unterminated string", in_block("\"abc"))
            .expect_code("unterminated string", "P004");
        analyze(
            "unterminated string at end of file",
            "const S = \"abc".to_string(),
        )
        .expect_code("unterminated string at end of file", "P004");
        analyze("unterminated block comment", in_block("1 /* no end"))
            .expect_code("unterminated block comment", "P005");
        analyze(
            "unterminated nested comment",
            "/* outer /* inner */ still open\nblock A {}\n".to_string(),
        )
        .expect_code("unterminated nested comment", "P005");
        analyze("lone quote", "\"".to_string()).expect_code("lone quote", "P004");
        analyze("lone comment opener", "/*".to_string()).expect_code("lone comment opener", "P005");
        analyze("100 000 comment openers", "/*".repeat(DEEP))
            .expect_code("100 000 comment openers", "P005");
        analyze("100 000 quotes", "\"\n".repeat(DEEP)).expect_code("100 000 quotes", "P004");
    });
}

#[test]
fn recursive_blocks_are_errors() {
    isolated("recursive_blocks_are_errors", || {
        let direct = "block A {\n    a = A()\n}\n";
        analyze("a block that instantiates itself", direct.to_string())
            .expect_code("a block that instantiates itself", "E004");
        let file = TempFile::new("selfinst", direct.as_bytes());
        blk_check("a block that instantiates itself", &file.0, &[])
            .expect_exit("a block that instantiates itself", &[1]);

        let mutual = "block A {\n    b = B()\n}\nblock B {\n    c = [A() for i in 1..2]\n}\n";
        analyze("mutually recursive blocks", mutual.to_string())
            .expect_code("mutually recursive blocks", "E004");

        let with_sim = format!(
            "{direct}sim s {{\n    model = A()\n    solver = rk4(dt = 1 ms)\n    stop = 1 s\n    log model.a.a.a\n}}\n"
        );
        analyze("a recursive block as a sim model", with_sim)
            .expect_error("a recursive block as a sim model");
    });
}

#[test]
fn huge_shapes_are_errors_without_huge_allocations() {
    isolated("huge_shapes_are_errors_without_huge_allocations", || {
        for ty in [
            "vec1000000000<m>",
            "mat100000<m>",
            "mat1000000x1000000<1>",
            "vec18446744073709551616<m>",
            "mat99999999999999999999x2<m>",
        ] {
            let text = format!("block A {{\n    in v: {ty}\n    out y: 1\n    y = 1\n}}\n");
            let what = format!("type {ty}");
            let start = text.find(ty).expect("type in text");
            let outcome = analyze(&what, text);
            outcome.expect_error(&what);
            let on_type = outcome.diagnostics.iter().any(|diagnostic| {
                let span = diagnostic.span();
                (span.start as usize) < start + ty.len() && start <= span.end as usize
            });
            assert!(
                on_type,
                "{what}: no diagnostic points at the type: {}",
                outcome.summary()
            );
        }
        // Through the binary under a 4 GiB address-space limit: an attempt to allocate the
        // 8 GB vector dies instead of swapping the machine.
        if cfg!(target_os = "linux") && Path::new("/bin/sh").exists() {
            let text = "block A {\n    in v: vec1000000000<m>\n    out y: m\n    y = v[1]\n}\nsim s {\n    model = A()\n    solver = rk4(dt = 1 ms)\n    stop = 1 s\n}\n";
            let file = TempFile::new("bigvec", text.as_bytes());
            let mut command = Command::new("/bin/sh");
            command
                .arg("-c")
                .arg("ulimit -v 4194304 && exec \"$0\" check \"$1\"")
                .arg(env!("CARGO_BIN_EXE_blk"))
                .arg(&file.0);
            run("vec1000000000<m> under ulimit", command)
                .expect_exit("vec1000000000<m> under ulimit", &[1]);
        }
    });
}

#[test]
fn huge_instance_counts_are_errors() {
    isolated("huge_instance_counts_are_errors", || {
        let array = "use core::Lag\nblock A {\n    out y: 1\n    arr = [Lag(tau = 1 s) for i in 1..1000000000]\n    y = 1\n}\n\
                     sim s {\n    model = A()\n    solver = rk4(dt = 1 ms)\n    stop = 1 s\n}\n";
        analyze("a billion-instance array", array.to_string())
            .expect_code("a billion-instance array", "E005");

        // The same with an element block that has no inputs to drive.
        let array = "block B {\n    out y: 1\n    y = 1\n}\n\
                     block A {\n    out y: 1\n    arr = [B() for i in 1..1000000000]\n    y = arr[1].y\n}\n\
                     sim s {\n    model = A()\n    solver = rk4(dt = 1 ms)\n    stop = 1 s\n    log model.y\n}\n";
        analyze(
            "a billion-instance array of an input-less block",
            array.to_string(),
        )
        .expect_code("a billion-instance array of an input-less block", "E005");

        // 2^64 instances through doubling: nothing may enumerate them.
        let mut text = String::from("block D0 {\n    out y: 1\n    y = 1\n}\n");
        for level in 1..=64 {
            let below = level - 1;
            text.push_str(&format!("block D{level} {{\n    out y: 1\n    a = D{below}()\n    b = D{below}()\n    y = a.y + b.y\n}}\n"));
        }
        text.push_str("sim s {\n    model = D64()\n    solver = rk4(dt = 1 ms)\n    stop = 1 s\n    log model.y\n}\n");
        analyze("2^64 instances by doubling", text)
            .expect_code("2^64 instances by doubling", "E005");
    });
}

/// A 10 000-level hierarchy: nothing may recurse per level on a small stack.
#[test]
fn deep_hierarchy_does_not_overflow() {
    isolated("deep_hierarchy_does_not_overflow", || {
        let mut text = String::from("block B0 {\n    out y: 1\n    y = 1\n}\n");
        for level in 1..10_000 {
            text.push_str(&format!(
                "block B{level} {{\n    out y: 1\n    c = B{}()\n    y = c.y\n}}\n",
                level - 1
            ));
        }
        text.push_str("sim s {\n    model = B9999()\n    solver = rk4(dt = 1 ms)\n    stop = 1 s\n    log model.y\n}\n");
        let outcome = analyze("10 000-level hierarchy", text);
        outcome.expect_invariants("10 000-level hierarchy");
        eprintln!(
            "10 000-level hierarchy: {:?}, {}",
            outcome.elapsed,
            outcome.summary()
        );

        let mut path = String::from("model");
        for _ in 0..5_000 {
            path.push_str(".c");
        }
        let text =
            format!("{SEED_LAG}\nsim deep_path {{\n    model = Top()\n    log {path}.y\n}}\n");
        analyze("5 000-step log path", text).expect_error("5 000-step log path");
    });
}

/// Many declarations and many diagnostics must not make the front end or the renderer
/// quadratic enough to look like a hang.
#[test]
fn many_declarations_finish() {
    isolated("many_declarations_finish", || {
        let mut lets = String::from("block A {\n    out y: 1\n");
        for index in 0..100_000 {
            lets.push_str(&format!(
                "    let x{index} = {}\n",
                if index == 0 {
                    "1".to_string()
                } else {
                    format!("x{} + 1", index - 1)
                }
            ));
        }
        lets.push_str("    y = x99999\n}\n");
        analyze("100 000 lets", lets).expect_invariants("100 000 lets");

        let mut blocks = String::new();
        for index in 0..50_000 {
            blocks.push_str(&format!("block B{index} {{\n    out y: 1\n    y = 1\n}}\n"));
        }
        analyze("50 000 blocks", blocks).expect_invariants("50 000 blocks");

        let duplicates = format!(
            "block A {{\n    out y: 1\n{}    y = 1\n}}\n",
            "    let x = 1\n".repeat(100_000)
        );
        analyze("100 000 duplicate lets", duplicates).expect_code("100 000 duplicate lets", "R002");
    });
}

#[test]
fn many_diagnostics_render_through_the_binary() {
    let text = format!(
        "block A {{\n    out y: 1\n{}    y = 1\n}}\n",
        "    let x = nope\n".repeat(50_000)
    );
    let file = TempFile::new("manyerrors", text.as_bytes());
    let run = blk_check("50 000 errors", &file.0, &[]);
    run.expect_exit("50 000 errors", &[1]);
    eprintln!(
        "50 000 errors through blk: {:?}, {} bytes of stderr",
        run.elapsed,
        run.stderr.len()
    );
}

#[test]
fn odd_literals_and_units() {
    isolated("odd_literals_and_units", || {
        let wrong = [
            "1e999",
            "1 m^(1/0)",
            "1 m^(0/0)",
            "1 m^99999999999999999999",
            "1 m^-9223372036854775808",
            "1 m^2147483647 * 1 m^2147483647",
            "1 zorkmid",
            "0x10",
            "1.e5",
            "[1, 2; 3]",
            "[1, 2] m + [1, 2, 3] m",
            "eye(1000000000)",
            "diag([1, 2]) * [1, 2, 3]",
            "norm(1, 2, 3)",
            "sqrt()",
            "a[0]",
            "a[1, 2, 3]",
            "true + 1",
            "if 1 then 2 else 3",
            "x",
        ];
        for expr in wrong {
            analyze(expr, in_block(expr)).expect_error(expr);
        }
        let maybe = [
            "99999999999999999999999999999",
            "1_",
            "1__0",
            "1e308 * 1e308",
            "0 / 0",
            "-0",
            "1 m^0",
            "2^-1074",
            "pi^pi^pi^pi",
        ];
        for expr in maybe {
            analyze(expr, in_block(expr)).expect_invariants(expr);
        }
    });
}

/// A file over the loader's size limit is refused with a diagnostic, not read into the
/// analysis.
#[test]
fn oversized_file_through_the_binary() {
    // The loader's limit (`MAX_FILE_BYTES`, 64 MiB, not exported).
    let limit = 64 * 1024 * 1024;
    let mut bytes = b"// too big\n".to_vec();
    bytes.resize(limit + 1, b' ');
    let file = TempFile::new("oversized", &bytes);
    let run = blk_check("oversized file", &file.0, &[]);
    run.expect_exit("oversized file", &[1]);
    assert!(
        run.stderr().contains("P010"),
        "oversized file: no P010: {}",
        run.describe()
    );
}

/// Files by name, no disk: every path resolves by its last component.
struct MemoryFiles(std::collections::HashMap<String, Vec<u8>>);

impl blk::resolve::SourceLoader for MemoryFiles {
    fn read(&self, path: &Path) -> std::io::Result<Vec<u8>> {
        let name = path
            .file_name()
            .map(|name| name.to_string_lossy().into_owned())
            .unwrap_or_default();
        self.0
            .get(&name)
            .cloned()
            .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::NotFound, name))
    }
}

/// Analyze `root` of `files` on a fresh default-stack thread, within [`WALL_LIMIT`].
fn analyze_files(what: &str, files: Vec<(String, String)>, root: &str) -> Outcome {
    let (sender, receiver) = mpsc::channel();
    let root = PathBuf::from(root);
    std::thread::Builder::new()
        .name("analyze-files".to_string())
        .spawn(move || {
            let start = Instant::now();
            let loader = MemoryFiles(
                files
                    .into_iter()
                    .map(|(name, text)| (name, text.into_bytes()))
                    .collect(),
            );
            let analysis = blk::front::analyze(&loader, &[blk::resolve::RootSource::Path(root)]);
            let text = analysis
                .sources()
                .get(FileId(0))
                .map(|file| file.text.to_string())
                .unwrap_or_default();
            let invariants = check_invariants(&analysis, &text);
            let diagnostics = analysis.diagnostics.clone();
            drop(analysis);
            let _ = sender.send(Outcome {
                diagnostics,
                invariants,
                elapsed: start.elapsed(),
            });
        })
        .expect("spawn the analysis thread");
    match receiver.recv_timeout(WALL_LIMIT) {
        Ok(outcome) => outcome,
        Err(mpsc::RecvTimeoutError::Timeout) => {
            panic!("{what}: analysis still running after {WALL_LIMIT:?} (hang?)")
        }
        Err(mpsc::RecvTimeoutError::Disconnected) => {
            panic!("{what}: the front end panicked (message above)")
        }
    }
}

#[test]
fn import_cycles_and_deep_import_chains() {
    isolated("import_cycles_and_deep_import_chains", || {
        let files = vec![(
            "self.blk".to_string(),
            "use \"./self.blk\"\nblock A {}\n".to_string(),
        )];
        analyze_files("a file that imports itself", files, "self.blk")
            .expect_code("a file that imports itself", "R005");

        let files = vec![
            (
                "a.blk".to_string(),
                "use \"./b.blk\"\nblock A {}\n".to_string(),
            ),
            (
                "b.blk".to_string(),
                "use \"./a.blk\"\nblock B {}\n".to_string(),
            ),
        ];
        analyze_files("two files importing each other", files, "a.blk")
            .expect_code("two files importing each other", "R005");

        // A chain longer than any sane import depth, each file importing the next.
        let files: Vec<(String, String)> = (0..1_000)
            .map(|index| {
                (
                    format!("f{index}.blk"),
                    format!("use \"./f{}.blk\"\nblock F{index} {{}}\n", index + 1),
                )
            })
            .collect();
        analyze_files("a 1 000-file import chain", files, "f0.blk")
            .expect_error("a 1 000-file import chain");

        let files = vec![(
            "m.blk".to_string(),
            "use \"./missing.blk\"\nuse \"\"\nuse \"/\"\nuse \"./m.blk/..\"\n".to_string(),
        )];
        analyze_files("missing and odd imports", files, "m.blk")
            .expect_error("missing and odd imports");
    });
}

/// `blk check FILE` under a 2 GiB address-space limit (Linux), so that an unbounded read
/// fails instead of taking the machine with it; `None` where that cannot be arranged.
fn check_with_memory_limit(what: &str, file: &Path) -> Option<Run> {
    if !cfg!(target_os = "linux") || !Path::new("/bin/sh").exists() {
        return None;
    }
    let mut command = Command::new("/bin/sh");
    command
        .arg("-c")
        .arg("ulimit -v 2097152 && exec \"$0\" check \"$1\"")
        .arg(env!("CARGO_BIN_EXE_blk"))
        .arg(file);
    Some(run(what, command))
}

/// An import of a file that never ends must be refused, not read until memory runs out
/// (without a limit, `use "/dev/zero"` grew `blk` to 24 GB before the OOM killer struck).
#[test]
fn import_of_dev_zero_through_the_binary() {
    if !Path::new("/dev/zero").exists() {
        return;
    }
    let file = TempFile::new("devzero", b"use \"/dev/zero\"\nblock A {}\n");
    let Some(run) = check_with_memory_limit("use \"/dev/zero\"", &file.0) else {
        return;
    };
    run.expect_exit("use \"/dev/zero\"", &[1]);
    assert!(
        !run.stderr().contains("out of memory"),
        "use \"/dev/zero\" was read until memory ran out: {}",
        run.describe()
    );
}

/// An import of a FIFO nobody writes to must not block forever.
#[test]
fn import_of_a_fifo_through_the_binary() {
    let fifo = std::env::temp_dir().join(format!("blk-robustness-{}-fifo.blk", std::process::id()));
    let made = Command::new("mkfifo")
        .arg(&fifo)
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|status| status.success());
    if !made {
        return;
    }
    let text = format!("use \"{}\"\nblock A {{}}\n", fifo.display());
    let file = TempFile::new("fifo", text.as_bytes());
    let outcome = std::panic::catch_unwind(|| check_with_memory_limit("use of a FIFO", &file.0));
    let _ = std::fs::remove_file(&fifo);
    match outcome {
        Ok(Some(run)) => run.expect_exit("use of a FIFO", &[1]),
        Ok(None) => {}
        Err(panic) => std::panic::resume_unwind(panic),
    }
}
