//! The JSON-RPC transport of the language server: frames in, messages to the service, frames
//! out.
//!
//! In: the editor's byte stream (`Content-Length` framed JSON-RPC). Out: every valid message
//! handed to tower-lsp-server's [`LspService`] (client responses to its [`ClientSocket`]),
//! every answer and server-to-client message framed on the output. A malformed frame or
//! message is answered here with the JSON-RPC error (parse error -32700 with id null, invalid
//! request -32600 with the message's id when it has a usable one) and a line on stderr, and
//! the server goes on; only the end of the input (or `exit`) ends it. It must not read
//! without bound: a header is at most [`MAX_HEADER`] bytes, a body at most [`MAX_BODY`].
//!
//! Requests are handled one at a time, in the order they came, so edits apply in order; the
//! input is read meanwhile, so a `$/cancelRequest` reaches the service while the request it
//! names runs (a queued one is answered "cancelled" here), and a `didChange` or `didClose` of
//! a document answers the requests on that document sent before it, queued or running, with
//! "content modified" (-32801): their results would describe a text that is gone.
//!
//! Framing: a header block is lines of `Name: value` ended by an empty line (`\r\n` or
//! `\n`), with one `Content-Length`; other headers are ignored. A header that cannot be read
//! is skipped up to the next `Content-Length`. A declared length longer than the body is
//! found when the next frame's `Content-Length` line starts inside it (a JSON body cannot
//! hold one); a shorter one leaves a tail that is skipped as above.

use std::collections::VecDeque;
use std::future::Future;
use std::pin::Pin;
use std::task::Poll;

use futures::{SinkExt, StreamExt};
use serde_json::{Value, json};
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::sync::mpsc;
use tower_lsp_server::jsonrpc::{Error, ErrorCode, Id, Request, Response};
use tower_lsp_server::{ClientSocket, ExitedError, LanguageServer, LspService};
use tower_service::Service;

/// The longest header block read, in bytes.
pub const MAX_HEADER: usize = 8 * 1024;
/// The longest body read, in bytes.
pub const MAX_BODY: usize = 256 << 20;

const CONTENT_LENGTH: &[u8] = b"Content-Length";

/// One frame cut from the input.
#[derive(Debug, PartialEq)]
pub enum Frame {
    /// A body, as its header announced it.
    Body(Vec<u8>),
    /// Bytes that are not a frame, and why; `salvaged` is the body of a frame whose declared
    /// length ran into the next frame (it may still name the id to answer).
    Bad {
        /// What was wrong, for the error message.
        why: String,
        /// The body before the next frame, when the length was too long.
        salvaged: Option<Vec<u8>>,
    },
}

/// Cuts frames from a byte stream, resynchronising after bad ones.
#[derive(Debug, Default)]
pub struct Framer {
    buffer: Vec<u8>,
    /// The body length announced by the header just read, while its body is awaited.
    body_length: Option<usize>,
    /// How much of the awaited body has been searched for a next frame's header.
    scanned: usize,
    /// Garbage is being skipped: it has been reported once already.
    skipping: bool,
}

impl Framer {
    /// Add bytes read from the input.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buffer.extend_from_slice(bytes);
    }

    /// The next complete frame, or `None` until more bytes come.
    pub fn next_frame(&mut self) -> Option<Frame> {
        loop {
            match self.body_length {
                Some(length) => return self.body(length),
                None => {
                    let skip = self
                        .buffer
                        .iter()
                        .take_while(|byte| byte.is_ascii_whitespace())
                        .count();
                    self.buffer.drain(..skip);
                    if self.buffer.is_empty() {
                        return None;
                    }
                    match self.header()? {
                        Ok(length) => {
                            self.skipping = false;
                            self.body_length = Some(length);
                            self.scanned = 0;
                        }
                        Err(why) => {
                            let reported = !self.skipping;
                            self.resynchronise();
                            if reported {
                                return Some(Frame::Bad {
                                    why,
                                    salvaged: None,
                                });
                            }
                        }
                    }
                }
            }
        }
    }

    /// At the end of the input: what is left, as a bad frame.
    pub fn finish(&mut self) -> Option<Frame> {
        let rest = std::mem::take(&mut self.buffer);
        let awaited = self.body_length.take();
        if (rest.iter().all(u8::is_ascii_whitespace) && awaited.is_none()) || self.skipping {
            return None;
        }
        let why = match awaited {
            Some(length) => format!(
                "the input ended {} bytes into a body of {length}",
                rest.len()
            ),
            None => "the input ended inside a header".to_string(),
        };
        Some(Frame::Bad {
            why,
            salvaged: None,
        })
    }

    /// Read a header block at the start of the buffer: `None` while it is incomplete, else
    /// its body length or why it cannot be used (then it is still in the buffer).
    fn header(&mut self) -> Option<Result<usize, String>> {
        let mut length: Option<usize> = None;
        let mut problem: Option<String> = None;
        let mut at = 0;
        loop {
            let Some(newline) = self.buffer[at..].iter().position(|byte| *byte == b'\n') else {
                if self.buffer.len() > MAX_HEADER {
                    return Some(Err(format!("no header ends in {MAX_HEADER} bytes")));
                }
                return None;
            };
            let line = &self.buffer[at..at + newline];
            let line = line.strip_suffix(b"\r").unwrap_or(line);
            at += newline + 1;
            if at > MAX_HEADER {
                return Some(Err(format!("a header longer than {MAX_HEADER} bytes")));
            }
            if line.is_empty() {
                break;
            }
            if problem.is_some() {
                continue;
            }
            match header_line(line) {
                Ok(Some(value)) if length.is_some_and(|old| old != value) => {
                    problem = Some("two different `Content-Length` headers".to_string());
                }
                Ok(Some(value)) => length = Some(value),
                Ok(None) => {}
                Err(why) => problem = Some(why),
            }
        }
        if let Some(why) = problem {
            return Some(Err(why));
        }
        match length {
            Some(length) => {
                self.buffer.drain(..at);
                Some(Ok(length))
            }
            None => Some(Err("a header without `Content-Length`".to_string())),
        }
    }

    /// Skip to the next `Content-Length` after the start of the buffer (or keep only a tail
    /// that could begin one).
    fn resynchronise(&mut self) {
        match find(&self.buffer[1.min(self.buffer.len())..], CONTENT_LENGTH) {
            Some(offset) => {
                self.buffer.drain(..offset + 1);
                self.skipping = false;
            }
            None => {
                // Keep only a tail that could be the start of `Content-Length` (it holds no
                // newline, so the next attempt waits for more bytes instead of looping).
                let keep = (1..CONTENT_LENGTH.len().min(self.buffer.len() + 1))
                    .rev()
                    .find(|length| self.buffer.ends_with(&CONTENT_LENGTH[..*length]))
                    .unwrap_or(0);
                self.buffer.drain(..self.buffer.len() - keep);
                self.skipping = true;
            }
        }
    }

    /// The body of `length` bytes, once it is all here, or the part of it before a next
    /// frame's `Content-Length` header line, when one starts inside it (the declared length
    /// was wrong). Such a line cannot be part of a JSON body: `Content-Length` could only be
    /// inside a string there, and a string cannot hold a raw line break.
    fn body(&mut self, length: usize) -> Option<Frame> {
        let complete = self.buffer.len() >= length;
        let limit = self.buffer.len().min(length);
        let mut search = self.scanned;
        while search < limit {
            let Some(offset) = find(&self.buffer[search..], CONTENT_LENGTH) else {
                // Only the last bytes can still begin an occurrence.
                let tail = self.buffer.len().saturating_sub(CONTENT_LENGTH.len() - 1);
                search = limit.min(tail).max(search);
                break;
            };
            let start = search + offset;
            if start >= limit {
                search = limit;
                break;
            }
            match header_line_at(&self.buffer[start + CONTENT_LENGTH.len()..]) {
                Some(true) => {
                    let salvaged: Vec<u8> = self.buffer.drain(..start).collect();
                    self.body_length = None;
                    return Some(Frame::Bad {
                        why: format!(
                            "`Content-Length: {length}`, but the next frame starts after {start} bytes"
                        ),
                        salvaged: Some(salvaged),
                    });
                }
                Some(false) => search = start + 1,
                // Not decidable yet: look again when more bytes came (unless the body is
                // all here, then it is taken as it is).
                None if complete => search = start + 1,
                None => break,
            }
        }
        self.scanned = search.min(limit);
        if !complete {
            return None;
        }
        self.body_length = None;
        Some(Frame::Body(self.buffer.drain(..length).collect()))
    }
}

/// Whether the bytes after `Content-Length` make a header line (`: 123\r\n`): `None` when
/// they run out before that is known.
fn header_line_at(rest: &[u8]) -> Option<bool> {
    let mut bytes = rest.iter().copied();
    if bytes.next()? != b':' {
        return Some(false);
    }
    let mut digits = 0;
    loop {
        match bytes.next()? {
            b' ' | b'\t' if digits == 0 => {}
            byte if byte.is_ascii_digit() => digits += 1,
            b'\r' | b'\n' => return Some(digits > 0),
            _ => return Some(false),
        }
        if digits > 20 {
            return Some(false);
        }
    }
}

/// The `Content-Length` of a header line, `None` for another header, or why it is bad.
fn header_line(line: &[u8]) -> Result<Option<usize>, String> {
    let Some(colon) = line.iter().position(|byte| *byte == b':') else {
        return Err(format!("not a header: `{}`", excerpt(line)));
    };
    let (name, value) = (&line[..colon], &line[colon + 1..]);
    let is_token = |byte: &u8| byte.is_ascii_alphanumeric() || b"!#$%&'*+-.^_`|~".contains(byte);
    if name.is_empty() || !name.iter().all(is_token) {
        return Err(format!("not a header: `{}`", excerpt(line)));
    }
    if !name.eq_ignore_ascii_case(CONTENT_LENGTH) {
        return Ok(None);
    }
    let value = value.trim_ascii();
    if value.is_empty() || !value.iter().all(u8::is_ascii_digit) {
        return Err(format!(
            "`Content-Length: {}` is not a length in bytes",
            excerpt(value)
        ));
    }
    match std::str::from_utf8(value)
        .ok()
        .and_then(|text| text.parse::<usize>().ok())
    {
        Some(length) if length <= MAX_BODY => Ok(Some(length)),
        _ => Err(format!(
            "`Content-Length: {}` is more than the {MAX_BODY} bytes allowed",
            excerpt(value)
        )),
    }
}

/// A short printable excerpt of bytes, for a message.
fn excerpt(bytes: &[u8]) -> String {
    let text = String::from_utf8_lossy(&bytes[..bytes.len().min(40)]);
    let mut shown: String = text
        .chars()
        .map(|character| {
            if character.is_control() {
                '?'
            } else {
                character
            }
        })
        .collect();
    if bytes.len() > 40 {
        shown.push('…');
    }
    shown
}

fn find(haystack: &[u8], needle: &[u8]) -> Option<usize> {
    haystack
        .windows(needle.len())
        .position(|window| window == needle)
}

/// What a frame's body is.
#[derive(Debug)]
pub enum Message {
    /// A request or notification for the service.
    Request(Request),
    /// A response to a request the server sent.
    Response(Response),
    /// Not a usable message: the error response to send (a JSON body) and a line for the log.
    Invalid {
        /// The response body.
        answer: String,
        /// Why.
        why: String,
    },
    /// An invalid response: never answered, only logged.
    Ignored(String),
}

/// Read one frame's body as a JSON-RPC message.
pub fn message(body: &[u8]) -> Message {
    let value: Value = match std::str::from_utf8(body) {
        Err(error) => return parse_error(format!("the body is not UTF-8: {error}")),
        Ok(text) => match serde_json::from_str(text) {
            Ok(value) => value,
            Err(error) => return parse_error(format!("the body is not JSON: {error}")),
        },
    };
    let object = match value {
        Value::Object(object) => object,
        Value::Array(items) => {
            let ids: Vec<Value> = items
                .iter()
                .filter_map(|item| item.get("id").and_then(usable_id))
                .collect();
            let why = "a batch: the Language Server Protocol sends one message per frame";
            return invalid(ids.into_iter().next().unwrap_or(Value::Null), why);
        }
        other => {
            return invalid(
                Value::Null,
                &format!("a JSON {} is not a message", json_kind(&other)),
            );
        }
    };
    let id = object.get("id");
    let answer_id = id.and_then(usable_id).unwrap_or(Value::Null);
    if object.get("jsonrpc") != Some(&json!("2.0")) {
        return invalid(answer_id, "`jsonrpc` must be \"2.0\"");
    }
    if let Some(id) = id
        && usable_id(id).is_none()
    {
        return invalid(
            Value::Null,
            "`id` must be a string or an integer of 64 bits (or null)",
        );
    }
    match object.get("method") {
        Some(Value::String(_)) => {}
        Some(other) => {
            return invalid(
                answer_id,
                &format!("`method` must be a string, not a {}", json_kind(other)),
            );
        }
        None if object.contains_key("result") || object.contains_key("error") => {
            return match serde_json::from_value::<Response>(Value::Object(object)) {
                Ok(response) => Message::Response(response),
                Err(error) => Message::Ignored(format!("ignored an invalid response: {error}")),
            };
        }
        None => return invalid(answer_id, "no `method` (nor `result` or `error`)"),
    }
    match object.get("params") {
        None | Some(Value::Null | Value::Object(_) | Value::Array(_)) => {}
        Some(other) => {
            return invalid(
                answer_id,
                &format!(
                    "`params` must be an object, an array or null, not a {}",
                    json_kind(other)
                ),
            );
        }
    }
    match serde_json::from_value::<Request>(Value::Object(object)) {
        Ok(request) => Message::Request(request),
        Err(error) => invalid(answer_id, &format!("not a request: {error}")),
    }
}

/// An id the answer can carry: a string, an integer that fits in 64 bits, or null.
fn usable_id(id: &Value) -> Option<Value> {
    match id {
        Value::String(_) | Value::Null => Some(id.clone()),
        Value::Number(number) if number.is_i64() => Some(id.clone()),
        _ => None,
    }
}

fn json_kind(value: &Value) -> &'static str {
    match value {
        Value::Null => "null",
        Value::Bool(_) => "boolean",
        Value::Number(_) => "number",
        Value::String(_) => "string",
        Value::Array(_) => "array",
        Value::Object(_) => "object",
    }
}

fn parse_error(why: String) -> Message {
    Message::Invalid {
        answer: error_body(&Value::Null, ErrorCode::ParseError, &why),
        why,
    }
}

fn invalid(id: Value, why: &str) -> Message {
    Message::Invalid {
        answer: error_body(&id, ErrorCode::InvalidRequest, why),
        why: why.to_string(),
    }
}

/// A JSON-RPC error response.
pub fn error_body(id: &Value, code: ErrorCode, message: &str) -> String {
    json!({
        "jsonrpc": "2.0",
        "id": id,
        "error": { "code": code.code(), "message": message },
    })
    .to_string()
}

/// The answer to a frame that is not one, with the id of its salvaged body if it has one.
fn bad_frame_answer(why: &str, salvaged: Option<&[u8]>) -> String {
    let id = salvaged
        .and_then(|body| serde_json::from_slice::<Value>(body).ok())
        .and_then(|value| value.get("id").and_then(usable_id));
    match id {
        Some(id) if !id.is_null() => error_body(&id, ErrorCode::InvalidRequest, why),
        _ => error_body(&Value::Null, ErrorCode::ParseError, why),
    }
}

/// What the reader hands the dispatcher.
enum Incoming {
    Request(Request),
    Response(Response),
}

/// Serve `service` on a pair of streams until the input ends or the client says `exit`.
pub async fn serve<I, O, S>(input: I, output: O, service: LspService<S>, socket: ClientSocket)
where
    I: AsyncRead + Unpin,
    O: AsyncWrite,
    S: LanguageServer,
{
    let (out_tx, out_rx) = mpsc::unbounded_channel::<String>();
    let (in_tx, in_rx) = mpsc::unbounded_channel::<Incoming>();
    let reading = read_frames(input, in_tx, out_tx.clone());
    let dispatching = dispatch(service, socket, in_rx, out_tx);
    let front = async {
        tokio::select! {
            () = dispatching => {}
            // The end of the input ends the dispatcher once it has answered what came before.
            () = async { reading.await; std::future::pending::<()>().await } => {}
        }
    };
    tokio::join!(front, write_frames(output, out_rx));
}

async fn read_frames<I>(
    mut input: I,
    messages: mpsc::UnboundedSender<Incoming>,
    answers: mpsc::UnboundedSender<String>,
) where
    I: AsyncRead + Unpin,
{
    let mut framer = Framer::default();
    let mut chunk = vec![0u8; 64 * 1024];
    let mut at_end = false;
    while !at_end {
        match input.read(&mut chunk).await {
            Ok(0) | Err(_) => at_end = true,
            Ok(read) => framer.push(&chunk[..read]),
        }
        loop {
            let frame = if at_end {
                framer.next_frame().or_else(|| framer.finish())
            } else {
                framer.next_frame()
            };
            let Some(frame) = frame else {
                break;
            };
            let answer = match frame {
                Frame::Bad { why, salvaged } => {
                    let answer = bad_frame_answer(&why, salvaged.as_deref());
                    log(&format!("bad frame: {why}"));
                    Some(answer)
                }
                Frame::Body(body) => match message(&body) {
                    Message::Request(request) => {
                        let _ = messages.send(Incoming::Request(request));
                        None
                    }
                    Message::Response(response) => {
                        let _ = messages.send(Incoming::Response(response));
                        None
                    }
                    Message::Invalid { answer, why } => {
                        log(&format!("invalid message: {why}"));
                        Some(answer)
                    }
                    Message::Ignored(why) => {
                        log(&why);
                        None
                    }
                },
            };
            if let Some(answer) = answer {
                let _ = answers.send(answer);
            }
        }
    }
}

fn log(line: &str) {
    eprintln!("blk lsp: {line}");
}

async fn write_frames<O>(output: O, mut bodies: mpsc::UnboundedReceiver<String>)
where
    O: AsyncWrite,
{
    let mut output = std::pin::pin!(output);
    while let Some(body) = bodies.recv().await {
        let header = format!("Content-Length: {}\r\n\r\n", body.len());
        let written = async {
            output.write_all(header.as_bytes()).await?;
            output.write_all(body.as_bytes()).await?;
            output.flush().await
        };
        if written.await.is_err() {
            // Nobody reads any more; the dispatcher ends with the input.
            return;
        }
    }
}

/// A request on its way through the service (its future is kept apart, so that polling it
/// borrows nothing else).
struct Running {
    id: Option<Id>,
    document: Option<String>,
    method: String,
    /// Cancelled because its document changed: answer "content modified".
    moot: bool,
}

type Answer = Pin<Box<dyn Future<Output = Result<Option<Response>, ExitedError>> + Send>>;

/// What woke the dispatcher.
enum Event {
    Finished(Result<Option<Response>, ExitedError>),
    Incoming(Option<Incoming>),
    ToClient(Option<Request>),
}

/// The document a request is about (`params.textDocument.uri`).
fn document_of(request: &Request) -> Option<String> {
    request
        .params()?
        .get("textDocument")?
        .get("uri")?
        .as_str()
        .map(str::to_string)
}

fn serialize(value: &impl serde::Serialize) -> Option<String> {
    serde_json::to_string(value).ok()
}

/// Whether the service takes calls: `Err` once it has exited. Polled once, never awaited
/// (the service is only ever busy while `initialize` runs, and then nothing else is called).
fn service_ready<S: LanguageServer>(service: &mut LspService<S>) -> Result<(), ExitedError> {
    let mut context = std::task::Context::from_waker(std::task::Waker::noop());
    match service.poll_ready(&mut context) {
        Poll::Ready(Err(exited)) => Err(exited),
        Poll::Ready(Ok(())) | Poll::Pending => Ok(()),
    }
}

async fn dispatch<S: LanguageServer>(
    mut service: LspService<S>,
    socket: ClientSocket,
    mut incoming: mpsc::UnboundedReceiver<Incoming>,
    answers: mpsc::UnboundedSender<String>,
) {
    let (mut to_client, mut from_client) = socket.split();
    let mut queue: VecDeque<Request> = VecDeque::new();
    let mut running: Option<Running> = None;
    let mut answer: Option<Answer> = None;
    let mut input_open = true;
    let mut client_open = true;
    loop {
        if answer.is_none() {
            match queue.pop_front() {
                Some(request) => {
                    if service_ready(&mut service).is_err() {
                        return;
                    }
                    running = Some(Running {
                        id: request.id().cloned(),
                        document: document_of(&request),
                        method: request.method().to_string(),
                        moot: false,
                    });
                    answer = Some(Box::pin(service.call(request)));
                }
                None if !input_open => return,
                None => {}
            }
        }
        let event = std::future::poll_fn(|context| {
            if let Some(future) = answer.as_mut()
                && let Poll::Ready(outcome) = future.as_mut().poll(context)
            {
                return Poll::Ready(Event::Finished(outcome));
            }
            if input_open && let Poll::Ready(message) = incoming.poll_recv(context) {
                return Poll::Ready(Event::Incoming(message));
            }
            if client_open && let Poll::Ready(request) = to_client.poll_next_unpin(context) {
                return Poll::Ready(Event::ToClient(request));
            }
            Poll::Pending
        })
        .await;
        match event {
            Event::Finished(outcome) => {
                answer = None;
                let done = running.take();
                let response = match outcome {
                    Ok(response) => response,
                    Err(_) => return,
                };
                if let Some(response) = response {
                    let response = match &done {
                        Some(Running {
                            id: Some(id),
                            moot: true,
                            ..
                        }) if response.is_error() => {
                            Response::from_error(id.clone(), content_modified())
                        }
                        _ => response,
                    };
                    if let Some(body) = serialize(&response) {
                        let _ = answers.send(body);
                    }
                    // Freeing a large answer's JSON tree (an outline of 100 000 symbols is
                    // millions of allocations) takes seconds: not on the thread that reads
                    // the input and answers cancellations.
                    tokio::task::spawn_blocking(move || drop(response));
                }
                if done.is_some_and(|done| done.method == "exit") {
                    return;
                }
            }
            Event::Incoming(None) => input_open = false,
            Event::Incoming(Some(Incoming::Response(response))) => {
                let _ = from_client.send(response).await;
            }
            Event::Incoming(Some(Incoming::Request(request))) => {
                arrive(
                    request,
                    &mut service,
                    &mut queue,
                    running.as_mut(),
                    &answers,
                );
            }
            Event::ToClient(Some(request)) => {
                if let Some(body) = serialize(&request) {
                    let _ = answers.send(body);
                }
            }
            Event::ToClient(None) => client_open = false,
        }
    }
}

fn content_modified() -> Error {
    Error {
        code: ErrorCode::ContentModified,
        message: "the document changed: this answer would be about the old text".into(),
        data: None,
    }
}

/// A request or notification has arrived: queue it, or act on it at once (cancellation, and
/// the requests a change makes moot).
fn arrive<S: LanguageServer>(
    request: Request,
    service: &mut LspService<S>,
    queue: &mut VecDeque<Request>,
    running: Option<&mut Running>,
    answers: &mpsc::UnboundedSender<String>,
) {
    let answer = |id: Id, error: Error| {
        if let Some(body) = serialize(&Response::from_error(id, error)) {
            let _ = answers.send(body);
        }
    };
    match request.method() {
        "$/cancelRequest" => {
            let Some(target) = request
                .params()
                .and_then(|params| params.get("id"))
                .and_then(|id| serde_json::from_value::<Id>(id.clone()).ok())
            else {
                return;
            };
            if let Some(index) = queue.iter().position(|queued| queued.id() == Some(&target)) {
                queue.remove(index);
                answer(target, Error::request_cancelled());
            } else if running.is_some_and(|running| running.id.as_ref() == Some(&target)) {
                // The service's own bookkeeping aborts the running handler.
                cancel_running(service, request);
            }
        }
        "textDocument/didChange" | "textDocument/didClose" => {
            if let Some(changed) = document_of(&request) {
                let is_moot = |id: Option<&Id>, document: Option<&String>| {
                    id.is_some() && document == Some(&changed)
                };
                queue.retain(|queued| {
                    if is_moot(queued.id(), document_of(queued).as_ref()) {
                        if let Some(id) = queued.id() {
                            answer(id.clone(), content_modified());
                        }
                        false
                    } else {
                        true
                    }
                });
                if let Some(running) = running
                    && is_moot(running.id.as_ref(), running.document.as_ref())
                    && let Some(id) = running.id.clone()
                {
                    running.moot = true;
                    let cancel = Request::build("$/cancelRequest")
                        .params(json!({ "id": id }))
                        .finish();
                    cancel_running(service, cancel);
                }
            }
            queue.push_back(request);
        }
        _ => queue.push_back(request),
    }
}

/// Hand a `$/cancelRequest` to the service while another request runs. Its handler runs
/// when its future is first polled, and finishes there (it only aborts the running
/// request's handler, whose future then resolves to "cancelled"), so one poll is enough.
fn cancel_running<S: LanguageServer>(service: &mut LspService<S>, cancel: Request) {
    if service_ready(service).is_ok() {
        let mut handled = service.call(cancel);
        let mut context = std::task::Context::from_waker(std::task::Waker::noop());
        let _ = handled.as_mut().poll(&mut context);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames(input: &[u8]) -> Vec<Frame> {
        let mut framer = Framer::default();
        framer.push(input);
        let mut found = Vec::new();
        while let Some(frame) = framer.next_frame() {
            found.push(frame);
        }
        found.extend(framer.finish());
        found
    }

    fn framed(body: &str) -> String {
        format!("Content-Length: {}\r\n\r\n{body}", body.len())
    }

    const VALID: &str = r#"{"jsonrpc":"2.0","id":1,"method":"shutdown"}"#;

    fn is_valid_body(frame: &Frame) -> bool {
        matches!(frame, Frame::Body(body) if body == VALID.as_bytes())
    }

    #[test]
    fn good_frames_pass_whole_even_byte_by_byte() {
        let input = format!("{}{}", framed(VALID), framed(VALID));
        assert!(frames(input.as_bytes()).iter().all(is_valid_body));
        let mut framer = Framer::default();
        let mut found = Vec::new();
        for byte in input.as_bytes() {
            framer.push(&[*byte]);
            found.extend(framer.next_frame());
        }
        assert_eq!(found.len(), 2);
        assert!(found.iter().all(is_valid_body));
    }

    #[test]
    fn bad_headers_are_skipped_to_the_next_frame() {
        for bad in [
            "Content-Length: abc\r\n\r\n{}".to_string(),
            "Content-Length: -5\r\n\r\n".to_string(),
            "Content-Length: 99999999999999999999999\r\n\r\n".to_string(),
            "Content-Type: x\r\n\r\n{}".to_string(),
            "garbage without a newline".to_string(),
            "{\"jsonrpc\":\"2.0\"}".to_string(),
            "Content-Length: 5\r\nContent-Length: 6\r\n\r\n".to_string(),
        ] {
            let input = format!("{bad}{}", framed(VALID));
            let mut found = frames(input.as_bytes());
            let last = found.pop().expect("frames");
            assert!(is_valid_body(&last), "{bad:?}: {last:?}");
            assert!(!found.is_empty(), "{bad:?}");
            assert!(
                found.iter().all(|frame| matches!(frame, Frame::Bad { .. })),
                "{bad:?}: {found:?}"
            );
            assert!(found.len() <= 2, "{bad:?}: {found:?}");
        }
    }

    #[test]
    fn a_length_too_long_is_cut_at_the_next_frame() {
        let body = r#"{"jsonrpc":"2.0","id":7,"method":"x"}"#;
        let input = format!(
            "Content-Length: {}\r\n\r\n{body}{}",
            body.len() + 500,
            framed(VALID)
        );
        let found = frames(input.as_bytes());
        assert_eq!(found.len(), 2, "{found:?}");
        assert!(
            matches!(&found[0], Frame::Bad { salvaged: Some(salvaged), .. } if salvaged == body.as_bytes())
        );
        assert!(is_valid_body(&found[1]));
    }

    #[test]
    fn a_length_running_into_the_next_header_is_cut_there() {
        for (bad, rest) in [
            ("Content-Length: 5\r\n\r\nab", ""),
            ("Content-Length: 900\r\n\r\n{not json", ""),
            ("Content-Length: 3\r\n\r\n", "Content-Type: x\r\n"),
        ] {
            let input = format!("{bad}{rest}{}", framed(VALID));
            let found = frames(input.as_bytes());
            assert!(
                is_valid_body(found.last().expect("frames")),
                "{bad:?}: {found:?}"
            );
            assert_eq!(found.len(), 2, "{bad:?}: {found:?}");
        }
    }

    #[test]
    fn a_body_naming_content_length_is_not_cut() {
        let body = r#"{"jsonrpc":"2.0","method":"x","params":{"text":"Content-Length: 3"}}"#;
        let found = frames(framed(body).as_bytes());
        assert_eq!(found, vec![Frame::Body(body.as_bytes().to_vec())]);
    }

    #[test]
    fn a_length_too_short_costs_one_frame() {
        let input = format!("Content-Length: 10\r\n\r\n{VALID}{}", framed(VALID));
        let found = frames(input.as_bytes());
        assert!(is_valid_body(found.last().expect("frames")), "{found:?}");
        assert!(found.len() <= 3, "{found:?}");
    }

    #[test]
    fn endless_garbage_is_reported_once() {
        let garbage = vec![b'x'; 5 * MAX_HEADER];
        let mut framer = Framer::default();
        let mut bad = 0;
        for chunk in garbage.chunks(1000) {
            framer.push(chunk);
            while let Some(frame) = framer.next_frame() {
                assert!(matches!(frame, Frame::Bad { .. }));
                bad += 1;
            }
        }
        assert_eq!(bad, 1);
        framer.push(framed(VALID).as_bytes());
        assert!(is_valid_body(&framer.next_frame().expect("a frame")));
    }

    #[test]
    fn messages_are_classified() {
        let code = |body: &str| match message(body.as_bytes()) {
            Message::Invalid { answer, .. } => {
                let value: Value = serde_json::from_str(&answer).expect("JSON");
                (value["error"]["code"].as_i64(), value["id"].clone())
            }
            Message::Request(_) => (Some(0), Value::Null),
            Message::Response(_) => (Some(1), Value::Null),
            Message::Ignored(_) => (Some(2), Value::Null),
        };
        assert_eq!(code("{"), (Some(-32700), Value::Null));
        assert_eq!(code("\u{0}"), (Some(-32700), Value::Null));
        assert_eq!(code("{}"), (Some(-32600), Value::Null));
        assert_eq!(code("[]"), (Some(-32600), Value::Null));
        assert_eq!(code("3"), (Some(-32600), Value::Null));
        assert_eq!(
            code(r#"[{"jsonrpc":"2.0","id":4,"method":"x"}]"#),
            (Some(-32600), json!(4))
        );
        assert_eq!(
            code(r#"{"jsonrpc":"2.0","id":5,"method":7}"#),
            (Some(-32600), json!(5))
        );
        assert_eq!(
            code(r#"{"jsonrpc":"2.0","id":1e300,"method":"x"}"#),
            (Some(-32600), Value::Null)
        );
        assert_eq!(
            code(r#"{"jsonrpc":"2.0","id":18446744073709551615,"method":"x"}"#),
            (Some(-32600), Value::Null)
        );
        assert_eq!(
            code(r#"{"jsonrpc":"2.0","id":"a","method":"x","params":3}"#),
            (Some(-32600), json!("a"))
        );
        assert_eq!(
            code(r#"{"jsonrpc":"1.0","id":2,"method":"x"}"#),
            (Some(-32600), json!(2))
        );
        assert_eq!(code(VALID), (Some(0), Value::Null));
        assert_eq!(
            code(r#"{"jsonrpc":"2.0","id":3,"result":null}"#),
            (Some(1), Value::Null)
        );
        assert_eq!(
            code(r#"{"jsonrpc":"2.0","id":{},"result":null}"#),
            (Some(-32600), Value::Null)
        );
    }
}
