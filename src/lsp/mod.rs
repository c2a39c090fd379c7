//! The language server: `blk lsp`, LSP over stdio on `tower-lsp-server`.
//!
//! In: protocol messages. Out: diagnostics (exactly those of `blk check`, through the same
//! [`crate::front::analyze`]), hover, definitions, references, completion, symbols,
//! signature help, rename, inlay hints and formatting (the formatter of `blk fmt`). This is
//! the editor edge: the only module that knows LSP types. It must not duplicate any front
//! end logic; positions are converted to UTF-16 here and nowhere else.
//!
//! Ordering: the server handles one message at a time, in the order sent, so edits apply
//! in order ([`transport`] frames the stream, answers malformed messages and cancels stale
//! requests); every change bumps a generation counter, and an analysis finished after
//! a newer change is dropped instead of published. Every handler runs on the blocking pool,
//! so a panic inside one becomes an error response (and a log message) and the server keeps
//! serving.

mod documents;
pub mod features;
pub mod position;
pub mod transport;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use tokio::io::{AsyncRead, AsyncWrite};
use tokio::sync::Notify;
use tower_lsp_server::jsonrpc::{Error, ErrorCode, Result};
use tower_lsp_server::ls_types::*;
use tower_lsp_server::{Client, LanguageServer, LspService};

use crate::front::Analysis;
use documents::{Document, Documents};
use features::Files;

/// How the server is set up.
#[derive(Clone, Debug)]
pub struct Options {
    /// Where stdlib modules are written, read-only, for go-to-definition.
    pub stdlib_dir: PathBuf,
    /// Serve `blk/testPanic`, a request that panics on purpose (tests of the panic guard),
    /// and `blk/testSleep` (`{"ms": n}`: a request that takes that long, for tests of
    /// cancellation). `blk lsp` serves them when `BLK_LSP_TEST_HOOKS` is set.
    pub test_hooks: bool,
    /// Sleep this long in every diagnostics round (tests of dropping stale rounds).
    pub analysis_delay: std::time::Duration,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            stdlib_dir: features::default_stdlib_dir(),
            test_hooks: false,
            analysis_delay: std::time::Duration::ZERO,
        }
    }
}

/// Serve LSP on stdin and stdout until the client says `exit`.
pub fn run_stdio() -> std::process::ExitCode {
    let runtime = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(runtime) => runtime,
        Err(error) => {
            eprintln!("error: cannot start the language server: {error}");
            return std::process::ExitCode::from(2);
        }
    };
    let options = Options {
        test_hooks: std::env::var_os("BLK_LSP_TEST_HOOKS").is_some(),
        ..Options::default()
    };
    runtime.block_on(serve(tokio::io::stdin(), tokio::io::stdout(), options));
    // Handlers still running (a cancelled request's analysis) and the blocked read of stdin
    // must not hold the process.
    runtime.shutdown_background();
    std::process::ExitCode::SUCCESS
}

/// Serve LSP on any pair of streams (stdio, or in-process pipes in tests).
pub async fn serve<I, O>(input: I, output: O, options: Options)
where
    I: AsyncRead + Unpin,
    O: AsyncWrite,
{
    let (service, socket) = LspService::build(|client| Backend::new(client, options))
        .custom_method("blk/testPanic", Backend::test_panic)
        .custom_method("blk/testSleep", Backend::test_sleep)
        .custom_method("blk/droppedAnalyses", Backend::dropped_analyses)
        .finish();
    transport::serve(input, output, service, socket).await;
}

struct Shared {
    documents: Mutex<Documents>,
    files: Files,
    wake: Notify,
    dropped: AtomicU64,
    test_hooks: bool,
    analysis_delay: std::time::Duration,
}

impl Shared {
    fn documents(&self) -> MutexGuard<'_, Documents> {
        self.documents
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
    }

    /// The current analysis of an open document, made now if the cache is stale.
    fn analysis(&self, uri: &str) -> Option<Arc<Analysis>> {
        let (generation, overlay, document) = {
            let documents = self.documents();
            if let Some(analysis) = documents.cached(uri) {
                return Some(analysis);
            }
            (
                documents.generation,
                documents.overlay(),
                documents.open.get(uri)?.clone(),
            )
        };
        let analysis = Arc::new(documents::analyze(&overlay, uri, &document));
        self.documents().store(uri, generation, analysis.clone());
        Some(analysis)
    }

    fn open_uris(&self) -> Vec<String> {
        self.documents().open.keys().cloned().collect()
    }
}

struct Backend {
    client: Client,
    shared: Arc<Shared>,
}

/// One analysis of every open document, made at one generation.
type Round = Vec<(Uri, i32, Arc<Analysis>, Vec<Diagnostic>)>;

impl Backend {
    fn new(client: Client, options: Options) -> Backend {
        let shared = Arc::new(Shared {
            documents: Mutex::new(Documents::default()),
            files: Files {
                stdlib_dir: options.stdlib_dir,
            },
            wake: Notify::new(),
            dropped: AtomicU64::new(0),
            test_hooks: options.test_hooks,
            analysis_delay: options.analysis_delay,
        });
        tokio::spawn(diagnostics_worker(client.clone(), shared.clone()));
        Backend { client, shared }
    }

    /// Run a handler on the blocking pool; a panic becomes an error response.
    async fn guarded<T, F>(&self, what: &'static str, job: F) -> Result<T>
    where
        T: Send + 'static,
        F: FnOnce(&Shared) -> T + Send + 'static,
    {
        let shared = self.shared.clone();
        match tokio::task::spawn_blocking(move || job(&shared)).await {
            Ok(value) => Ok(value),
            Err(error) => {
                let message = panic_text(error);
                self.client
                    .log_message(
                        MessageType::ERROR,
                        format!("blk lsp: {what} failed: {message}"),
                    )
                    .await;
                Err(Error {
                    code: ErrorCode::InternalError,
                    message: format!("{what} failed: {message}").into(),
                    data: None,
                })
            }
        }
    }

    /// Run a query on the analysis of the document at `uri`.
    async fn query<T, F>(&self, what: &'static str, uri: &Uri, job: F) -> Result<Option<T>>
    where
        T: Send + 'static,
        F: FnOnce(&Analysis, &Files, crate::base::FileId) -> Option<T> + Send + 'static,
    {
        let uri = uri.as_str().to_string();
        self.guarded(what, move |shared| {
            let analysis = shared.analysis(&uri)?;
            let file = documents::root(&analysis)?;
            job(&analysis, &shared.files, file)
        })
        .await
    }

    fn changed(&self) {
        self.shared.documents().changed();
        self.shared.wake.notify_one();
    }

    async fn test_panic(&self) -> Result<()> {
        if !self.shared.test_hooks {
            return Err(Error::method_not_found());
        }
        self.guarded("blk/testPanic", |_| -> () {
            panic!("a panic on purpose, to test the guard")
        })
        .await
    }

    async fn test_sleep(&self, params: serde_json::Value) -> Result<()> {
        if !self.shared.test_hooks {
            return Err(Error::method_not_found());
        }
        let pause = std::time::Duration::from_millis(params["ms"].as_u64().unwrap_or(0));
        self.guarded("blk/testSleep", move |_| std::thread::sleep(pause))
            .await
    }

    async fn dropped_analyses(&self) -> Result<u64> {
        Ok(self.shared.dropped.load(Ordering::Relaxed))
    }
}

fn panic_text(error: tokio::task::JoinError) -> String {
    match error.try_into_panic() {
        Ok(payload) => payload
            .downcast_ref::<&str>()
            .map(|text| text.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic".to_string()),
        Err(error) => error.to_string(),
    }
}

/// Analyse the open documents whenever something changed and publish their diagnostics,
/// unless another change arrived meanwhile (then the round is dropped and redone). Files
/// that are imported but not open get the diagnostics `blk check` reports in them too
/// (without a version), and an empty list once those are gone.
async fn diagnostics_worker(client: Client, shared: Arc<Shared>) {
    let mut published_imports: BTreeMap<String, Uri> = BTreeMap::new();
    loop {
        shared.wake.notified().await;
        let (generation, overlay, open) = {
            let documents = shared.documents();
            let open: Vec<(String, Document)> = documents
                .open
                .iter()
                .map(|(uri, document)| (uri.clone(), document.clone()))
                .collect();
            (documents.generation, documents.overlay(), open)
        };
        let open_uris: Vec<String> = open.iter().map(|(uri, _)| uri.clone()).collect();
        let worker_shared = shared.clone();
        let round = tokio::task::spawn_blocking(move || -> (Round, Imports) {
            std::thread::sleep(worker_shared.analysis_delay);
            let mut imports = Imports::new();
            let round = open
                .iter()
                .filter_map(|(uri_text, document)| {
                    let uri: Uri = uri_text.parse().ok()?;
                    let analysis = Arc::new(documents::analyze(&overlay, uri_text, document));
                    let file = documents::root(&analysis)?;
                    let diagnostics = features::diagnostics(&analysis, &worker_shared.files, file);
                    for (other, source) in analysis.sources().iter() {
                        let is_disk_file =
                            matches!(source.origin, crate::base::SourceOrigin::Path(_));
                        let Some(other_uri) = worker_shared.files.uri(source) else {
                            continue;
                        };
                        let is_open = open
                            .iter()
                            .any(|(open_uri, _)| open_uri == other_uri.as_str());
                        if other != file && is_disk_file && !is_open {
                            let found =
                                features::diagnostics(&analysis, &worker_shared.files, other);
                            imports
                                .entry(other_uri.as_str().to_string())
                                .or_insert((other_uri, found));
                        }
                    }
                    Some((uri, document.version, analysis, diagnostics))
                })
                .collect();
            (round, imports)
        })
        .await;
        let (round, imports) = match round {
            Ok(round) => round,
            Err(error) => {
                client
                    .log_message(
                        MessageType::ERROR,
                        format!("blk lsp: analysis failed: {}", panic_text(error)),
                    )
                    .await;
                continue;
            }
        };
        let mut publish = Vec::new();
        let mut stale = false;
        {
            let mut documents = shared.documents();
            for (uri, version, analysis, diagnostics) in round {
                if documents.store(uri.as_str(), generation, analysis) {
                    publish.push((uri, version, diagnostics));
                } else {
                    stale = true;
                    shared.dropped.fetch_add(1, Ordering::Relaxed);
                }
            }
            stale |= documents.generation != generation;
        }
        for (uri, version, diagnostics) in publish {
            client
                .publish_diagnostics(uri, diagnostics, Some(version))
                .await;
        }
        if stale {
            continue;
        }
        let gone: Vec<(String, Uri)> = published_imports
            .iter()
            .filter(|(key, _)| !imports.contains_key(*key))
            // A file opened since has its own diagnostics, published above.
            .filter(|(key, _)| !open_uris.contains(key))
            .map(|(key, uri)| (key.clone(), uri.clone()))
            .collect();
        for (key, uri) in gone {
            published_imports.remove(&key);
            client.publish_diagnostics(uri, Vec::new(), None).await;
        }
        for (key, (uri, diagnostics)) in imports {
            published_imports.insert(key, uri.clone());
            client.publish_diagnostics(uri, diagnostics, None).await;
        }
    }
}

/// Diagnostics of imported files that are not open, by URI text.
type Imports = BTreeMap<String, (Uri, Vec<Diagnostic>)>;

fn capabilities() -> ServerCapabilities {
    ServerCapabilities {
        text_document_sync: Some(TextDocumentSyncCapability::Options(
            TextDocumentSyncOptions {
                open_close: Some(true),
                change: Some(TextDocumentSyncKind::INCREMENTAL),
                save: Some(TextDocumentSyncSaveOptions::Supported(true)),
                ..TextDocumentSyncOptions::default()
            },
        )),
        hover_provider: Some(HoverProviderCapability::Simple(true)),
        definition_provider: Some(OneOf::Left(true)),
        references_provider: Some(OneOf::Left(true)),
        completion_provider: Some(CompletionOptions {
            trigger_characters: Some(vec![".".to_string(), "(".to_string(), " ".to_string()]),
            ..CompletionOptions::default()
        }),
        document_symbol_provider: Some(OneOf::Left(true)),
        signature_help_provider: Some(SignatureHelpOptions {
            trigger_characters: Some(vec!["(".to_string(), ",".to_string()]),
            ..SignatureHelpOptions::default()
        }),
        rename_provider: Some(OneOf::Left(true)),
        document_formatting_provider: Some(OneOf::Left(true)),
        inlay_hint_provider: Some(OneOf::Left(true)),
        ..ServerCapabilities::default()
    }
}

/// The folders of the workspace: its folders, else the root URI, else the root path.
fn workspace_folders(params: &InitializeParams) -> Vec<PathBuf> {
    let folders: Vec<PathBuf> = params
        .workspace_folders
        .iter()
        .flatten()
        .filter_map(|folder| folder.uri.to_file_path().map(|path| path.into_owned()))
        .collect();
    if !folders.is_empty() {
        return folders;
    }
    #[expect(
        deprecated,
        reason = "clients that send no workspace folders still send the root"
    )]
    let root = params
        .root_uri
        .as_ref()
        .and_then(|uri| uri.to_file_path().map(|path| path.into_owned()))
        .or_else(|| params.root_path.as_ref().map(PathBuf::from));
    root.into_iter().collect()
}

impl LanguageServer for Backend {
    async fn initialize(&self, params: InitializeParams) -> Result<InitializeResult> {
        let folders = workspace_folders(&params);
        let canonical = tokio::task::spawn_blocking(move || {
            folders
                .iter()
                .map(|folder| documents::workspace_folder(folder))
                .collect::<Vec<PathBuf>>()
        })
        .await
        .unwrap_or_default();
        self.shared.documents().workspace = canonical;
        Ok(InitializeResult {
            capabilities: capabilities(),
            server_info: Some(ServerInfo {
                name: "blk".to_string(),
                version: Some(env!("CARGO_PKG_VERSION").to_string()),
            }),
            offset_encoding: None,
        })
    }

    async fn shutdown(&self) -> Result<()> {
        Ok(())
    }

    async fn did_open(&self, params: DidOpenTextDocumentParams) {
        let document = params.text_document;
        let path = document.uri.to_file_path().map(|path| path.into_owned());
        self.shared.documents().open.insert(
            document.uri.as_str().to_string(),
            Document {
                text: document.text,
                version: document.version,
                path,
            },
        );
        self.changed();
    }

    async fn did_change(&self, params: DidChangeTextDocumentParams) {
        let uri = params.text_document.uri.as_str().to_string();
        let version = params.text_document.version;
        let applied = {
            let mut documents = self.shared.documents();
            match documents.open.get_mut(&uri) {
                Some(document) if version > document.version => {
                    for change in &params.content_changes {
                        position::apply_change(&mut document.text, change.range, &change.text);
                    }
                    document.version = version;
                    Ok(())
                }
                Some(document) => Err(format!(
                    "ignored change to version {version} of {uri}: already at {}",
                    document.version
                )),
                None => Err(format!("ignored change to {uri}: not open")),
            }
        };
        match applied {
            Ok(()) => self.changed(),
            Err(message) => self.client.log_message(MessageType::WARNING, message).await,
        }
    }

    async fn did_save(&self, _: DidSaveTextDocumentParams) {
        self.changed();
    }

    async fn did_close(&self, params: DidCloseTextDocumentParams) {
        self.shared
            .documents()
            .open
            .remove(params.text_document.uri.as_str());
        self.changed();
        self.client
            .publish_diagnostics(params.text_document.uri, Vec::new(), None)
            .await;
    }

    async fn hover(&self, params: HoverParams) -> Result<Option<Hover>> {
        let at = params.text_document_position_params;
        self.query("hover", &at.text_document.uri, move |analysis, _, file| {
            features::hover(analysis, file, at.position)
        })
        .await
    }

    async fn goto_definition(
        &self,
        params: GotoDefinitionParams,
    ) -> Result<Option<GotoDefinitionResponse>> {
        let at = params.text_document_position_params;
        self.query(
            "definition",
            &at.text_document.uri,
            move |analysis, files, file| {
                features::definition(analysis, files, file, at.position)
                    .map(GotoDefinitionResponse::Scalar)
            },
        )
        .await
    }

    async fn references(&self, params: ReferenceParams) -> Result<Option<Vec<Location>>> {
        let at = params.text_document_position;
        let include_declaration = params.context.include_declaration;
        let uri = at.text_document.uri.as_str().to_string();
        self.guarded("references", move |shared| {
            let analysis = shared.analysis(&uri)?;
            let file = documents::root(&analysis)?;
            let (key, _) = features::def_key_at(&analysis, file, at.position)?;
            let mut found: Vec<Location> = Vec::new();
            let mut declaration = None;
            for open in std::iter::once(uri.clone()).chain(shared.open_uris()) {
                let Some(other) = shared.analysis(&open) else {
                    continue;
                };
                let mut occurrences = features::occurrences(&other, &shared.files, &key);
                if !occurrences.is_empty() {
                    declaration.get_or_insert_with(|| occurrences.remove(0));
                    occurrences.retain(|location| Some(location) != declaration.as_ref());
                }
                for location in occurrences {
                    if !found.contains(&location) {
                        found.push(location);
                    }
                }
            }
            if include_declaration && let Some(declaration) = declaration {
                found.insert(0, declaration);
            }
            Some(found)
        })
        .await
    }

    async fn completion(&self, params: CompletionParams) -> Result<Option<CompletionResponse>> {
        let at = params.text_document_position;
        self.query(
            "completion",
            &at.text_document.uri,
            move |analysis, _, file| {
                Some(CompletionResponse::Array(features::completion(
                    analysis,
                    file,
                    at.position,
                )))
            },
        )
        .await
    }

    async fn signature_help(&self, params: SignatureHelpParams) -> Result<Option<SignatureHelp>> {
        let at = params.text_document_position_params;
        self.query(
            "signature help",
            &at.text_document.uri,
            move |analysis, _, file| features::signature_help(analysis, file, at.position),
        )
        .await
    }

    async fn document_symbol(
        &self,
        params: DocumentSymbolParams,
    ) -> Result<Option<DocumentSymbolResponse>> {
        self.query(
            "document symbols",
            &params.text_document.uri,
            |analysis, _, file| {
                Some(DocumentSymbolResponse::Nested(features::document_symbols(
                    analysis, file,
                )))
            },
        )
        .await
    }

    async fn inlay_hint(&self, params: InlayHintParams) -> Result<Option<Vec<InlayHint>>> {
        let range = params.range;
        self.query(
            "inlay hints",
            &params.text_document.uri,
            move |analysis, _, file| {
                Some(
                    features::inlay_hints(analysis, file)
                        .into_iter()
                        .filter(|hint| range.start <= hint.position && hint.position <= range.end)
                        .collect(),
                )
            },
        )
        .await
    }

    async fn rename(&self, params: RenameParams) -> Result<Option<WorkspaceEdit>> {
        let new_name = params.new_name;
        if !features::is_valid_name(&new_name) {
            return Err(Error::invalid_params(format!(
                "`{new_name}` is not a name (or is a keyword)"
            )));
        }
        let at = params.text_document_position;
        let uri = at.text_document.uri.as_str().to_string();
        let outcome = self
            .guarded("rename", move |shared| -> std::result::Result<_, String> {
                let analysis = shared.analysis(&uri).ok_or("the document is not open")?;
                let file = documents::root(&analysis).ok_or("nothing analysed")?;
                if features::is_stdlib(&analysis, file, at.position) {
                    return Err("the standard library is read-only".to_string());
                }
                let (key, _) = features::def_key_at(&analysis, file, at.position)
                    .ok_or("no name to rename here")?;
                let mut occurrences = Vec::new();
                for open in std::iter::once(uri.clone()).chain(shared.open_uris()) {
                    if let Some(other) = shared.analysis(&open) {
                        occurrences.extend(features::occurrences(&other, &shared.files, &key));
                    }
                }
                let changes = features::rename_edits(occurrences, &new_name)
                    .into_values()
                    .collect();
                Ok(WorkspaceEdit {
                    changes: Some(changes),
                    ..WorkspaceEdit::default()
                })
            })
            .await?;
        outcome.map(Some).map_err(Error::invalid_params)
    }

    async fn formatting(&self, params: DocumentFormattingParams) -> Result<Option<Vec<TextEdit>>> {
        let uri = params.text_document.uri.as_str().to_string();
        self.guarded("formatting", move |shared| {
            let text = shared.documents().open.get(&uri)?.text.clone();
            let formatted = crate::syntax::format::format(&text).ok()?;
            if formatted == text {
                return Some(Vec::new());
            }
            let index = position::LineIndex::new(&text);
            Some(vec![TextEdit::new(
                index.range(&text, 0, text.len()),
                formatted,
            )])
        })
        .await
    }
}
