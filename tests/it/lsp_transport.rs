//! The language server's transport through the real binary: `blk lsp` on pipes.
//!
//! `fuzzed_frames_never_stop_the_server`: seeded random malformed frames and bodies (bad
//! headers, bad lengths, non-JSON, batches, `{}`, wrong types, huge ids), each followed by a
//! valid request that must be answered; deterministic (fixed seeds) and bounded in time.
//! The others: each kind of malformed input gets its JSON-RPC error; a cancelled request,
//! running or queued, is answered "cancelled" at once, and one about a document changed
//! since "content modified"; the end of the input ends the server with status 0.

use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};

/// `blk lsp` in a child process, with its output read on a thread.
pub struct Server {
    child: Child,
    stdin: Option<ChildStdin>,
    messages: mpsc::Receiver<Value>,
    stderr: Option<std::thread::JoinHandle<String>>,
}

const WAIT: Duration = Duration::from_secs(20);

impl Server {
    /// Start `blk lsp` (its stdlib cache in a fresh folder) and initialize it with
    /// `workspace_folders` (none: no root either).
    pub fn start(workspace_folders: &[&std::path::Path]) -> Server {
        Server::start_with(workspace_folders, false)
    }

    /// The same, with the test hooks (`blk/testSleep`) on or off.
    pub fn start_with(workspace_folders: &[&std::path::Path], test_hooks: bool) -> Server {
        let folders: Vec<Value> = workspace_folders
            .iter()
            .map(|folder| json!({ "uri": format!("file://{}", folder.display()), "name": "w" }))
            .collect();
        let params = if folders.is_empty() {
            json!({ "capabilities": {}, "processId": null })
        } else {
            json!({ "capabilities": {}, "processId": null, "workspaceFolders": folders })
        };
        Server::spawn(params, test_hooks)
    }

    /// Start `blk lsp` and initialize it with `params`.
    pub fn start_with_params(params: Value) -> Server {
        Server::spawn(params, false)
    }

    fn spawn(params: Value, test_hooks: bool) -> Server {
        let cache = std::env::temp_dir().join(format!("blk-lsp-transport-{}", std::process::id()));
        let mut command = Command::new(env!("CARGO_BIN_EXE_blk"));
        if test_hooks {
            command.env("BLK_LSP_TEST_HOOKS", "1");
        }
        let mut child = command
            .arg("lsp")
            .env("XDG_CACHE_HOME", &cache)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("blk lsp starts");
        let stdout = child.stdout.take().expect("a stdout");
        let mut stderr = child.stderr.take().expect("a stderr");
        let (sender, messages) = mpsc::channel();
        std::thread::spawn(move || {
            let mut reader = BufReader::new(stdout);
            while let Some(message) = read_frame(&mut reader) {
                if sender.send(message).is_err() {
                    return;
                }
            }
        });
        let stderr = std::thread::spawn(move || {
            let mut text = String::new();
            let _ = stderr.read_to_string(&mut text);
            text
        });
        let mut server = Server {
            stdin: child.stdin.take(),
            child,
            messages,
            stderr: Some(stderr),
        };
        let answer = server.request(0, "initialize", params);
        assert!(answer.get("result").is_some(), "initialize: {answer}");
        server.send_message(&json!({ "jsonrpc": "2.0", "method": "initialized", "params": {} }));
        server
    }

    /// Write raw bytes to the server.
    pub fn send_raw(&mut self, bytes: &[u8]) {
        let stdin = self.stdin.as_mut().expect("stdin open");
        stdin.write_all(bytes).expect("the server reads");
        stdin.flush().expect("the server reads");
    }

    /// Send one message in a well-formed frame.
    pub fn send_message(&mut self, message: &Value) {
        self.send_raw(&frame(message.to_string().as_bytes()));
    }

    /// The next message from the server.
    pub fn receive(&mut self) -> Value {
        self.messages
            .recv_timeout(WAIT)
            .expect("the server answers in time")
    }

    /// Send a request and wait for its answer; every other message is returned too, in order.
    pub fn request_seeing(&mut self, id: i64, method: &str, params: Value) -> (Value, Vec<Value>) {
        self.send_message(
            &json!({ "jsonrpc": "2.0", "id": id, "method": method, "params": params }),
        );
        let mut others = Vec::new();
        loop {
            let message = self.receive();
            if message.get("id") == Some(&json!(id)) && message.get("method").is_none() {
                return (message, others);
            }
            others.push(message);
        }
    }

    /// Send a request and wait for its answer.
    pub fn request(&mut self, id: i64, method: &str, params: Value) -> Value {
        self.request_seeing(id, method, params).0
    }

    /// Wait for the diagnostics of `uri`.
    pub fn diagnostics(&mut self, uri: &str) -> Value {
        loop {
            let message = self.receive();
            if message["method"] == "textDocument/publishDiagnostics"
                && message["params"]["uri"] == uri
            {
                return message["params"]["diagnostics"].clone();
            }
        }
    }

    /// Close stdin and wait for the exit: (status, stderr).
    pub fn finish(mut self) -> (Option<i32>, String) {
        drop(self.stdin.take());
        let started = Instant::now();
        let status = loop {
            if let Some(status) = self.child.try_wait().expect("a status") {
                break status.code();
            }
            if started.elapsed() > WAIT {
                let _ = self.child.kill();
                break None;
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        let stderr = self
            .stderr
            .take()
            .and_then(|reader| reader.join().ok())
            .unwrap_or_default();
        (status, stderr)
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn frame(body: &[u8]) -> Vec<u8> {
    let mut framed = format!("Content-Length: {}\r\n\r\n", body.len()).into_bytes();
    framed.extend_from_slice(body);
    framed
}

fn read_frame(reader: &mut impl BufRead) -> Option<Value> {
    let mut length = None;
    loop {
        let mut line = String::new();
        if reader.read_line(&mut line).ok()? == 0 {
            return None;
        }
        let line = line.trim_end();
        if line.is_empty() {
            break;
        }
        if let Some(value) = line.strip_prefix("Content-Length: ") {
            length = value.parse().ok();
        }
    }
    let mut body = vec![0u8; length?];
    reader.read_exact(&mut body).ok()?;
    serde_json::from_slice(&body).ok()
}

/// One malformed chunk of input, chosen and filled by `rng`.
fn malformed(rng: &mut ChaCha8Rng) -> Vec<u8> {
    let request = |id: Value| {
        json!({ "jsonrpc": "2.0", "id": id, "method": "textDocument/hover", "params": {} })
            .to_string()
    };
    let random_bytes = |rng: &mut ChaCha8Rng, most: usize| -> Vec<u8> {
        let length = rng.random_range(0..most);
        (0..length).map(|_| rng.random::<u8>()).collect()
    };
    let body_of = |rng: &mut ChaCha8Rng| -> String {
        let bodies = [
            "{}".to_string(),
            "[]".to_string(),
            "null".to_string(),
            "42".to_string(),
            "\"text\"".to_string(),
            "{".to_string(),
            "[1,".to_string(),
            "nul".to_string(),
            "\"unterminated".to_string(),
            format!("[{}]", request(json!("in-a-batch"))),
            format!("[{},{}]", request(json!(-1)), request(json!(-2))),
            "[1,2,3]".to_string(),
            r#"{"jsonrpc":"2.0","id":-3,"method":7}"#.to_string(),
            r#"{"jsonrpc":"2.0","id":{"a":1},"method":"x"}"#.to_string(),
            r#"{"jsonrpc":"2.0","id":[1],"method":"x"}"#.to_string(),
            r#"{"jsonrpc":"2.0","id":true,"method":"x"}"#.to_string(),
            r#"{"jsonrpc":"2.0","id":1.5,"method":"x"}"#.to_string(),
            r#"{"jsonrpc":"2.0","id":-4,"method":"textDocument/hover","params":"p"}"#.to_string(),
            r#"{"jsonrpc":"2.0","id":-5,"method":"textDocument/hover","params":3}"#.to_string(),
            r#"{"jsonrpc":"1.0","id":-6,"method":"x"}"#.to_string(),
            r#"{"jsonrpc":2,"id":-7,"method":"x"}"#.to_string(),
            r#"{"id":-8,"method":"x"}"#.to_string(),
            r#"{"jsonrpc":"2.0","id":-9}"#.to_string(),
            r#"{"jsonrpc":"2.0","id":18446744073709551616,"method":"x"}"#.to_string(),
            r#"{"jsonrpc":"2.0","id":-9223372036854775809,"method":"x"}"#.to_string(),
            r#"{"jsonrpc":"2.0","id":123456789012345678901234567890,"method":"x"}"#.to_string(),
            r#"{"jsonrpc":"2.0","id":1e400,"method":"x"}"#.to_string(),
            format!(
                r#"{{"jsonrpc":"2.0","id":"{}","method":"x"}}"#,
                "i".repeat(100_000)
            ),
            r#"{"jsonrpc":"2.0","id":-10,"method":"no/such/method"}"#.to_string(),
            r#"{"jsonrpc":"2.0","id":-11,"method":"initialize","params":{}}"#.to_string(),
            r#"{"jsonrpc":"2.0","id":-12,"method":"textDocument/hover","params":{"x":1}}"#
                .to_string(),
            r#"{"jsonrpc":"2.0","method":"textDocument/didChange","params":[]}"#.to_string(),
            r#"{"jsonrpc":"2.0","method":"textDocument/didOpen","params":{"textDocument":7}}"#
                .to_string(),
            r#"{"jsonrpc":"2.0","method":"$/cancelRequest","params":{"id":{"x":1}}}"#.to_string(),
            r#"{"jsonrpc":"2.0","id":999999,"result":null}"#.to_string(),
            r#"{"jsonrpc":"2.0","id":999998,"error":{"code":1}}"#.to_string(),
            r#"{"jsonrpc":"2.0","result":{}}"#.to_string(),
        ];
        bodies[rng.random_range(0..bodies.len())].clone()
    };
    match rng.random_range(0..10) {
        // Random bytes, no frame at all.
        0 => random_bytes(rng, 300),
        // A frame of random bytes.
        1 => frame(&random_bytes(rng, 300)),
        // A well-framed bad body.
        2 | 3 => frame(body_of(rng).as_bytes()),
        // A bad length value.
        4 => {
            let values = [
                "abc",
                "-1",
                "",
                "1e3",
                "0x10",
                " 12 x",
                "99999999999999999999999",
                "999999999999",
            ];
            let value = values[rng.random_range(0..values.len())];
            let body = body_of(rng);
            format!("Content-Length: {value}\r\n\r\n{body}").into_bytes()
        }
        // A length too short or too long for its body.
        5 => {
            let body = if rng.random_bool(0.5) {
                request(json!(-20))
            } else {
                body_of(rng)
            };
            let length = if rng.random_bool(0.5) {
                body.len().saturating_sub(rng.random_range(1..10))
            } else {
                body.len() + rng.random_range(1..2000)
            };
            format!("Content-Length: {length}\r\n\r\n{body}").into_bytes()
        }
        // Headers that are not headers.
        6 => {
            let headers = [
                "Content-Type: application/vscode-jsonrpc\r\n\r\n{}".to_string(),
                "X: 1\r\n\r\n".to_string(),
                "no colon here\r\n\r\n".to_string(),
                "Content-Length: 2\r\nContent-Length: 3\r\n\r\n{}".to_string(),
                format!("X-Long: {}\r\n\r\n", "y".repeat(10_000)),
                "\r\n\r\n\r\n".to_string(),
                ": 5\r\n\r\n{}".to_string(),
            ];
            headers[rng.random_range(0..headers.len())]
                .clone()
                .into_bytes()
        }
        // A body that is not UTF-8.
        7 => frame(&[b'{', 0xff, 0xfe, b'}']),
        // A frame cut short by the valid request that follows.
        8 => {
            let body = request(json!(-21));
            let cut = rng.random_range(0..body.len());
            format!("Content-Length: {}\r\n\r\n{}", body.len(), &body[..cut]).into_bytes()
        }
        // Valid headers with LF line ends and a Content-Type, then a bad body.
        _ => {
            let body = body_of(rng);
            format!(
                "Content-Type: application/vscode-jsonrpc; charset=utf-8\nContent-Length: {}\n\n{body}",
                body.len()
            )
            .into_bytes()
        }
    }
}

#[test]
fn fuzzed_frames_never_stop_the_server() {
    let started = Instant::now();
    let mut server = Server::start(&[]);
    let uri = "untitled:fuzz.blk";
    server.send_message(&json!({
        "jsonrpc": "2.0", "method": "textDocument/didOpen",
        "params": { "textDocument": { "uri": uri, "languageId": "blk", "version": 1,
            "text": "block Gain {\n    in u: m\n    out y: m\n    y = 2 * u\n}\n" } }
    }));
    let mut errors = 0;
    let mut id = 1000;
    for seed in [1u64, 2, 3] {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for _ in 0..80 {
            let chunk = malformed(&mut rng);
            server.send_raw(&chunk);
            id += 1;
            let (answer, others) = server.request_seeing(
                id,
                "textDocument/documentSymbol",
                json!({ "textDocument": { "uri": uri } }),
            );
            assert_eq!(
                answer["result"][0]["name"],
                "Gain",
                "after {:?}: {answer}",
                String::from_utf8_lossy(&chunk[..chunk.len().min(200)])
            );
            errors += others
                .iter()
                .filter(|message| message.get("error").is_some())
                .count();
        }
    }
    assert!(errors > 100, "only {errors} error answers");
    let (status, stderr) = server.finish();
    assert_eq!(status, Some(0), "{stderr}");
    assert!(stderr.contains("blk lsp: "), "nothing logged: {stderr}");
    assert!(started.elapsed() < Duration::from_secs(30));
}

/// The answers to one chunk of input followed by a valid request.
fn answers_to(server: &mut Server, chunk: &[u8], id: i64) -> Vec<Value> {
    server.send_raw(chunk);
    let (answer, others) = server.request_seeing(id, "blk/droppedAnalyses", Value::Null);
    assert!(answer.get("result").is_some(), "{answer}");
    others
        .into_iter()
        .filter(|message| message.get("error").is_some())
        .collect()
}

#[test]
fn each_malformed_input_gets_its_json_rpc_error() {
    let mut server = Server::start(&[]);
    let cases: Vec<(Vec<u8>, i64, Value)> = vec![
        (frame(b"not json"), -32700, Value::Null),
        (frame(b"{}"), -32600, Value::Null),
        (b"Content-Length: x\r\n\r\n{}".to_vec(), -32700, Value::Null),
        (
            frame(br#"[{"jsonrpc":"2.0","id":5,"method":"shutdown"}]"#),
            -32600,
            json!(5),
        ),
        (
            frame(br#"{"jsonrpc":"2.0","id":6,"method":["x"]}"#),
            -32600,
            json!(6),
        ),
        (
            frame(br#"{"jsonrpc":"2.0","id":1e30,"method":"x"}"#),
            -32600,
            Value::Null,
        ),
        (
            b"Content-Length: 500\r\n\r\n{\"jsonrpc\":\"2.0\",\"id\":7,\"method\":\"x\"}".to_vec(),
            -32600,
            json!(7),
        ),
    ];
    for (index, (chunk, code, id)) in cases.into_iter().enumerate() {
        let errors = answers_to(&mut server, &chunk, 100 + index as i64);
        assert_eq!(errors.len(), 1, "{index}: {errors:?}");
        assert_eq!(errors[0]["error"]["code"], code, "{index}: {errors:?}");
        assert_eq!(errors[0]["id"], id, "{index}: {errors:?}");
    }
    let (status, _) = server.finish();
    assert_eq!(status, Some(0));
}

/// A request that sleeps `ms` in the server (test hooks on), optionally about `uri`.
fn sleep_request(id: i64, ms: u64, uri: Option<&str>) -> Vec<u8> {
    let mut params = json!({ "ms": ms });
    if let Some(uri) = uri {
        params["textDocument"] = json!({ "uri": uri });
    }
    frame(
        json!({ "jsonrpc": "2.0", "id": id, "method": "blk/testSleep", "params": params })
            .to_string()
            .as_bytes(),
    )
}

fn cancel(id: i64) -> Vec<u8> {
    frame(
        json!({ "jsonrpc": "2.0", "method": "$/cancelRequest", "params": { "id": id } })
            .to_string()
            .as_bytes(),
    )
}

/// Wait for the answers to `ids`, in any order.
fn answers(server: &mut Server, ids: &[i64]) -> Vec<Value> {
    let mut found: Vec<Option<Value>> = vec![None; ids.len()];
    while found.iter().any(Option::is_none) {
        let message = server.receive();
        if message.get("method").is_some() {
            continue;
        }
        if let Some(index) = ids.iter().position(|id| message["id"] == *id) {
            assert!(found[index].is_none(), "answered twice: {message}");
            found[index] = Some(message);
        }
    }
    found.into_iter().flatten().collect()
}

#[test]
fn cancelled_and_outdated_requests_are_answered_at_once() {
    let started = Instant::now();
    let mut server = Server::start_with(&[], true);
    // A running request, cancelled: answered "cancelled", and the next one does not wait
    // for the handler to end.
    server.send_raw(&sleep_request(10, 60_000, None));
    server.send_raw(&cancel(10));
    let answered = answers(&mut server, &[10]);
    assert_eq!(answered[0]["error"]["code"], -32800, "{answered:?}");
    let after = server.request(11, "blk/droppedAnalyses", Value::Null);
    assert!(after.get("result").is_some(), "{after}");
    // A queued one, cancelled before it starts.
    let mut chunk = sleep_request(20, 300, None);
    chunk.extend(sleep_request(21, 60_000, None));
    chunk.extend(cancel(21));
    server.send_raw(&chunk);
    let answered = answers(&mut server, &[20, 21]);
    assert!(answered[0].get("result").is_some(), "{answered:?}");
    assert_eq!(answered[1]["error"]["code"], -32800, "{answered:?}");
    // A request about a document that then changes: "content modified".
    let uri = "untitled:changing.blk";
    server.send_message(&json!({
        "jsonrpc": "2.0", "method": "textDocument/didOpen",
        "params": { "textDocument": { "uri": uri, "languageId": "blk", "version": 1,
            "text": "const a = 1\n" } }
    }));
    let mut chunk = sleep_request(30, 60_000, Some(uri));
    chunk.extend(sleep_request(31, 60_000, Some(uri)));
    chunk.extend(frame(
        json!({ "jsonrpc": "2.0", "method": "textDocument/didChange",
            "params": { "textDocument": { "uri": uri, "version": 2 },
                "contentChanges": [{ "text": "const a = 2\n" }] } })
        .to_string()
        .as_bytes(),
    ));
    server.send_raw(&chunk);
    let answered = answers(&mut server, &[30, 31]);
    for answer in &answered {
        assert_eq!(answer["error"]["code"], -32801, "{answered:?}");
    }
    let after = server.request(32, "blk/droppedAnalyses", Value::Null);
    assert!(after.get("result").is_some(), "{after}");
    assert!(started.elapsed() < Duration::from_secs(20));
    let (status, _) = server.finish();
    assert_eq!(status, Some(0));
}
