//! How fresh are the language server's diagnostics after an edit of a large file?
//!
//! `cargo bench --bench lsp_latency` runs `blk lsp` in-process over a pipe (the same
//! `serve` as over stdio, on the same single-threaded runtime), opens a generated model of
//! about 5 000 lines, and then, `RUNS` times, changes one line (alternately adding and
//! removing a unit error) and times the wait from sending `didChange` to receiving the
//! `publishDiagnostics` of that version. It prints min, median, 90th percentile and max.
//!
//! Then start-up in a large folder: `FOLDER_FILES` generated files are written to
//! `target/bench/lsp_folder`, the server is initialized with that folder as its root, and
//! the time to `initialize` and to the first diagnostics of one file are printed (the
//! server reads only open files and what they import, so neither grows with the folder).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use tokio::io::{AsyncBufReadExt, AsyncReadExt, AsyncWriteExt, BufReader, ReadHalf, WriteHalf};

/// Timed edits.
const RUNS: usize = 40;
/// Blocks in the generated model (10 lines each).
const BLOCKS: usize = 500;
/// Files in the large folder.
const FOLDER_FILES: usize = 2_000;

fn main() -> ExitCode {
    let runtime = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(runtime) => runtime,
        Err(error) => {
            eprintln!("lsp_latency: {error}");
            return ExitCode::FAILURE;
        }
    };
    match runtime.block_on(run()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("lsp_latency: {message}");
            ExitCode::FAILURE
        }
    }
}

struct Client {
    reader: BufReader<ReadHalf<tokio::io::DuplexStream>>,
    writer: WriteHalf<tokio::io::DuplexStream>,
    next_id: i64,
}

impl Client {
    async fn start() -> Client {
        let (client_side, server_side) = tokio::io::duplex(1 << 22);
        let (server_read, server_write) = tokio::io::split(server_side);
        let options = blk::lsp::Options {
            stdlib_dir: target_dir().join("bench").join("lsp_stdlib"),
            ..blk::lsp::Options::default()
        };
        tokio::spawn(blk::lsp::serve(server_read, server_write, options));
        let (client_read, client_write) = tokio::io::split(client_side);
        Client {
            reader: BufReader::new(client_read),
            writer: client_write,
            next_id: 1,
        }
    }

    async fn send(&mut self, message: Value) -> Result<(), String> {
        let body = message.to_string();
        let framed = format!("Content-Length: {}\r\n\r\n{body}", body.len());
        self.writer
            .write_all(framed.as_bytes())
            .await
            .map_err(|e| e.to_string())?;
        self.writer.flush().await.map_err(|e| e.to_string())
    }

    async fn receive(&mut self) -> Result<Value, String> {
        let mut length = 0usize;
        loop {
            let mut line = String::new();
            let read = self
                .reader
                .read_line(&mut line)
                .await
                .map_err(|e| e.to_string())?;
            if read == 0 {
                return Err("the server closed the pipe".to_string());
            }
            let line = line.trim_end();
            if line.is_empty() {
                break;
            }
            if let Some(value) = line.strip_prefix("Content-Length: ") {
                length = value.parse().map_err(|_| "a bad length".to_string())?;
            }
        }
        let mut body = vec![0u8; length];
        self.reader
            .read_exact(&mut body)
            .await
            .map_err(|e| e.to_string())?;
        serde_json::from_slice(&body).map_err(|e| e.to_string())
    }

    async fn request(&mut self, method: &str, params: Value) -> Result<Value, String> {
        let id = self.next_id;
        self.next_id += 1;
        self.send(json!({ "jsonrpc": "2.0", "id": id, "method": method, "params": params }))
            .await?;
        loop {
            let message = self.receive().await?;
            if message.get("id") == Some(&json!(id)) {
                return Ok(message);
            }
        }
    }

    async fn notify(&mut self, method: &str, params: Value) -> Result<(), String> {
        self.send(json!({ "jsonrpc": "2.0", "method": method, "params": params }))
            .await
    }

    /// Wait for the diagnostics of `uri` at `version`; returns how many there were.
    async fn diagnostics(&mut self, uri: &str, version: i64) -> Result<usize, String> {
        loop {
            let message = self.receive().await?;
            if message["method"] == "textDocument/publishDiagnostics"
                && message["params"]["uri"] == uri
                && message["params"]["version"] == version
            {
                return Ok(message["params"]["diagnostics"]
                    .as_array()
                    .map_or(0, Vec::len));
            }
        }
    }

    async fn initialize(&mut self, root: Option<&Path>) -> Result<(), String> {
        let root_uri = root.map(|path| format!("file://{}", path.display()));
        let response = self
            .request(
                "initialize",
                json!({ "processId": null, "capabilities": {}, "rootUri": root_uri }),
            )
            .await?;
        if response.get("result").is_none() {
            return Err(format!("initialize failed: {response}"));
        }
        self.notify("initialized", json!({})).await
    }

    async fn open(&mut self, uri: &str, text: &str) -> Result<(), String> {
        self.notify(
            "textDocument/didOpen",
            json!({ "textDocument": { "uri": uri, "languageId": "blk", "version": 1, "text": text } }),
        )
        .await
    }
}

async fn run() -> Result<(), String> {
    let model = model();
    let lines = model.lines().count();
    let edit_line = model
        .lines()
        .position(|line| line.contains("EDIT HERE"))
        .ok_or("no edit line")?;
    let uri = "file:///nonexistent/lsp_bench.blk";

    let mut client = Client::start().await;
    client.initialize(None).await?;
    let started = Instant::now();
    client.open(uri, &model).await?;
    let first = client.diagnostics(uri, 1).await?;
    println!(
        "model: {lines} lines; first diagnostics after open: {:.1} ms ({first} diagnostics)",
        ms(started.elapsed())
    );

    let mut times = Vec::with_capacity(RUNS);
    let mut counts = Vec::with_capacity(RUNS);
    for run in 0..RUNS {
        let version = run as i64 + 2;
        // Alternately a unit error (`+ 1 s` on a length) and the clean line.
        let text = if run % 2 == 0 {
            "    let edited = u + 1 s // EDIT HERE"
        } else {
            "    let edited = u + 1 m // EDIT HERE"
        };
        let change = json!({
            "textDocument": { "uri": uri, "version": version },
            "contentChanges": [{
                "range": { "start": { "line": edit_line, "character": 0 },
                           "end": { "line": edit_line + 1, "character": 0 } },
                "text": format!("{text}\n"),
            }],
        });
        let sent = Instant::now();
        client.notify("textDocument/didChange", change).await?;
        counts.push(client.diagnostics(uri, version).await?);
        times.push(sent.elapsed());
    }
    if !counts.windows(2).all(|pair| pair[0] != pair[1]) {
        return Err(format!(
            "the edits did not toggle the diagnostics: {counts:?}"
        ));
    }
    times.sort();
    println!(
        "edit → fresh diagnostics, {lines}-line file, {RUNS} edits: min {:.1} ms, median {:.1} ms, p90 {:.1} ms, max {:.1} ms",
        ms(times[0]),
        ms(times[RUNS / 2]),
        ms(times[RUNS * 9 / 10]),
        ms(times[RUNS - 1])
    );

    // Start-up in a large folder.
    let folder = target_dir().join("bench").join("lsp_folder");
    write_folder(&folder)?;
    let mut client = Client::start().await;
    let started = Instant::now();
    client.initialize(Some(&folder)).await?;
    let initialized = started.elapsed();
    let file = folder.join("file_0.blk");
    let text = std::fs::read_to_string(&file).map_err(|e| e.to_string())?;
    let file_uri = format!("file://{}", file.display());
    client.open(&file_uri, &text).await?;
    client.diagnostics(&file_uri, 1).await?;
    println!(
        "start-up in a folder of {FOLDER_FILES} files: initialize {:.1} ms, first diagnostics of one file {:.1} ms after start",
        ms(initialized),
        ms(started.elapsed())
    );
    Ok(())
}

/// About 5 000 lines: generic leaves, stages instantiating them, one line to edit.
fn model() -> String {
    let mut out =
        String::from("//! A generated model for timing the language server.\n\nuse core::Lag\n\n");
    for index in 0..BLOCKS {
        let _ = write!(
            out,
            "/// Stage {index}.\n\
             block Stage{index}<U> {{\n\
             \x20   param gain: 1 = {}\n\
             \x20   in u: U\n\
             \x20   out y: U\n\
             \x20   lag = Lag(tau = 10 ms, u = u)\n\
             \x20   let scaled = gain * lag.y\n\
             \x20   y = scaled + u\n\
             }}\n\n",
            1 + index % 3
        );
    }
    out.push_str(
        "block Top {\n    in u: m\n    out y: m\n    first = Stage0(u = u)\n    y = first.y\n    let edited = u + 1 m // EDIT HERE\n    let _kept = edited\n}\n",
    );
    out
}

fn write_folder(folder: &Path) -> Result<(), String> {
    std::fs::create_dir_all(folder).map_err(|e| e.to_string())?;
    for index in 0..FOLDER_FILES {
        let path = folder.join(format!("file_{index}.blk"));
        if path.exists() {
            continue;
        }
        let text = format!(
            "/// File {index}.\nblock B{index} {{\n    in u: m\n    out y: m\n    y = 2 * u\n}}\n"
        );
        std::fs::write(&path, text).map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("target"))
}

fn ms(duration: Duration) -> f64 {
    duration.as_secs_f64() * 1000.0
}
