//! Loading: read the roots, follow `use`, parse every file once, find import cycles.

use std::collections::HashMap;
use std::path::{Component, Path, PathBuf};
use std::sync::Arc;

use super::stdlib;
use crate::base::{Code, Diagnostic, FileId, SourceFile, SourceMap, SourceOrigin, Span};
use crate::syntax::{self, ast};

/// Largest source file accepted, in bytes.
pub const MAX_FILE_BYTES: usize = 64 * 1024 * 1024;

/// How the front end reads files: the CLI reads the disk, the language server its open
/// buffers first.
pub trait SourceLoader {
    /// The bytes of a file.
    fn read(&self, path: &Path) -> std::io::Result<Vec<u8>>;
}

/// A file to start from.
#[derive(Clone, Debug)]
pub enum RootSource {
    /// A file read through the loader.
    Path(PathBuf),
    /// Text given directly (tests, fuzzing, stdin).
    Text {
        /// Name shown in messages.
        name: String,
        /// The text.
        text: String,
    },
}

/// Every file of an analysis, parsed.
#[derive(Debug, Default)]
pub struct Loaded {
    /// The texts.
    pub sources: SourceMap,
    /// The trees, indexed by `FileId`.
    pub files: Vec<ast::File>,
    /// Comment spans per file (for the formatter).
    pub comments: Vec<Vec<Span>>,
    /// The roots, in order.
    pub roots: Vec<FileId>,
    /// Per file, per `use` item (by item index): the file it imports, if it loaded.
    pub imports: Vec<Vec<(usize, FileId)>>,
    /// Lexer, parser and loading diagnostics.
    pub diagnostics: Vec<Diagnostic>,
    /// CSV tables named by `table("file.csv", "column")`, by (file naming them, path as
    /// written): the table, or why it could not be read.
    pub tables: HashMap<(FileId, String), Result<TableFile, String>>,
}

/// A CSV table: a header of column names, then rows of cells (`#` lines are comments).
#[derive(Clone, Debug, PartialEq)]
pub struct TableFile {
    /// Column names, trimmed.
    pub columns: Vec<String>,
    /// Data rows: (line number, cells trimmed).
    pub rows: Vec<(u64, Vec<String>)>,
}

impl TableFile {
    /// Parse CSV text.
    pub fn parse(bytes: &[u8]) -> Result<TableFile, String> {
        let mut reader = csv::ReaderBuilder::new()
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .flexible(true)
            .from_reader(bytes);
        let columns: Vec<String> = reader
            .headers()
            .map_err(|error| format!("no header line: {error}"))?
            .iter()
            .map(str::to_string)
            .collect();
        if columns.iter().all(String::is_empty) {
            return Err("no header line naming the columns".to_string());
        }
        let mut rows = Vec::new();
        for record in reader.records() {
            let record = record.map_err(|error| format!("malformed CSV: {error}"))?;
            let line = record.position().map_or(0, |position| position.line());
            rows.push((line, record.iter().map(str::to_string).collect()));
        }
        Ok(TableFile { columns, rows })
    }
}

/// A `use` item of a file: its item index, what it imports from, its span.
type UseItem = (usize, ast::UseSource, Span);

#[derive(Clone, Copy, PartialEq, Eq)]
enum Visit {
    Unvisited,
    Active,
    Done,
}

struct Loader<'l> {
    source_loader: &'l dyn SourceLoader,
    loaded: Loaded,
    visits: Vec<Visit>,
    stack: Vec<(FileId, Span)>,
}

/// Load the roots and everything they import.
pub fn load(source_loader: &dyn SourceLoader, roots: &[RootSource]) -> Loaded {
    let mut loader = Loader {
        source_loader,
        loaded: Loaded::default(),
        visits: Vec::new(),
        stack: Vec::new(),
    };
    for root in roots {
        let id = match root {
            RootSource::Path(path) => {
                let path = normalize(path);
                match loader.find_path(&path) {
                    Some(id) => Some(id),
                    None => match source_loader.read(&path) {
                        Ok(bytes) => Some(loader.add_bytes(
                            path.display().to_string(),
                            SourceOrigin::Path(path.clone()),
                            bytes,
                        )),
                        Err(error) => {
                            // A root that cannot be read is a usage problem the CLI reports
                            // before analysis; here it becomes a diagnostic on an empty file.
                            let id = loader.add_text(
                                path.display().to_string(),
                                SourceOrigin::Path(path.clone()),
                                String::new(),
                            );
                            loader.loaded.diagnostics.push(Diagnostic::new(
                                Code::FileNotFound,
                                format!("cannot read `{}`: {error}", path.display()),
                                Span::new(id, 0, 0),
                                "this file",
                            ));
                            Some(id)
                        }
                    },
                }
            }
            RootSource::Text { name, text } => {
                Some(loader.add_text(name.clone(), SourceOrigin::Memory, text.clone()))
            }
        };
        if let Some(id) = id {
            loader.loaded.roots.push(id);
            if loader.visits[id.0 as usize] == Visit::Unvisited {
                loader.visit(id);
            }
        }
    }
    loader.load_tables();
    loader.loaded
}

impl Loader<'_> {
    /// Read every CSV table the files name (`table("f.csv", …)`), relative to the file.
    fn load_tables(&mut self) {
        let mut wanted: Vec<(FileId, String)> = Vec::new();
        for (index, file) in self.loaded.files.iter().enumerate() {
            file.for_each_expr(&mut |expr| {
                if let ast::ExprKind::Call { callee, args } = &expr.kind
                    && callee.name == "table"
                    && let Some(ast::ExprKind::Str(path)) = args.first().map(|arg| &arg.value.kind)
                {
                    wanted.push((FileId(index as u32), path.clone()));
                }
            });
        }
        for key in wanted {
            if self.loaded.tables.contains_key(&key) {
                continue;
            }
            let (file, path) = &key;
            let base = match self.loaded.sources.get(*file).map(|source| &source.origin) {
                Some(SourceOrigin::Path(from)) => from.parent().map(Path::to_path_buf),
                Some(SourceOrigin::Memory) => Some(PathBuf::new()),
                _ => None,
            };
            let table = match base {
                None => Err("library modules cannot read tables".to_string()),
                Some(base) => {
                    let full = normalize(&base.join(path));
                    match self.source_loader.read(&full) {
                        Err(error) => Err(format!("cannot read `{}`: {error}", full.display())),
                        Ok(bytes) if bytes.len() > MAX_FILE_BYTES => Err(format!(
                            "`{}` is larger than {} MiB",
                            full.display(),
                            MAX_FILE_BYTES >> 20
                        )),
                        Ok(bytes) => TableFile::parse(&bytes)
                            .map_err(|error| format!("`{}`: {error}", full.display())),
                    }
                }
            };
            self.loaded.tables.insert(key, table);
        }
    }

    fn find_path(&self, path: &Path) -> Option<FileId> {
        self.loaded
            .sources
            .iter()
            .find(|(_, file)| file.origin == SourceOrigin::Path(path.to_path_buf()))
            .map(|(id, _)| id)
    }

    fn find_module(&self, name: &str) -> Option<FileId> {
        self.loaded
            .sources
            .iter()
            .find(|(_, file)| file.origin == SourceOrigin::Stdlib(name.to_string()))
            .map(|(id, _)| id)
    }

    fn add_bytes(&mut self, name: String, origin: SourceOrigin, bytes: Vec<u8>) -> FileId {
        let too_large = bytes.len() > MAX_FILE_BYTES;
        let (text, invalid_at) = match String::from_utf8(bytes) {
            Ok(text) => (text, None),
            Err(error) => {
                let at = error.utf8_error().valid_up_to();
                (
                    String::from_utf8_lossy(error.as_bytes()).into_owned(),
                    Some(at),
                )
            }
        };
        let text = if too_large { String::new() } else { text };
        let id = self.add_text(name, origin, text);
        if too_large {
            self.loaded.diagnostics.push(Diagnostic::new(
                Code::FileTooLarge,
                format!("file larger than {} MiB", MAX_FILE_BYTES / (1024 * 1024)),
                Span::new(id, 0, 0),
                "not read",
            ));
        } else if let Some(at) = invalid_at {
            self.loaded.diagnostics.push(
                Diagnostic::new(
                    Code::InvalidUtf8,
                    "file is not valid UTF-8",
                    Span::new(id, at, at + char::REPLACEMENT_CHARACTER.len_utf8()),
                    "first invalid byte here",
                )
                .with_help("save the file as UTF-8; invalid bytes were read as U+FFFD"),
            );
        }
        id
    }

    fn add_text(&mut self, name: String, origin: SourceOrigin, text: String) -> FileId {
        let text: Arc<str> = Arc::from(text);
        let id = self
            .loaded
            .sources
            .add(SourceFile::new(name, origin, text.clone()));
        let parsed = syntax::parse(id, &text);
        self.loaded.files.push(parsed.file);
        self.loaded.comments.push(parsed.comments);
        self.loaded.imports.push(Vec::new());
        self.loaded.diagnostics.extend(parsed.diagnostics);
        self.visits.push(Visit::Unvisited);
        id
    }

    /// Depth-first over `use` items; a `use` of a file still on the stack is a cycle.
    /// The `use` items of a loaded file: (item index, source, span).
    fn uses_of(&self, id: FileId) -> Vec<UseItem> {
        self.loaded.files[id.0 as usize]
            .items
            .iter()
            .enumerate()
            .filter_map(|(index, item)| match item {
                ast::Item::Use(use_item) => Some((index, use_item.source.clone(), use_item.span)),
                _ => None,
            })
            .collect()
    }

    /// Depth-first over `use` items, iteratively (an import chain may be long); a `use`
    /// of a file still on the path is a cycle. `self.stack` holds the path: each ancestor
    /// with the span of its `use` that led on.
    fn visit(&mut self, root: FileId) {
        self.visits[root.0 as usize] = Visit::Active;
        let mut frames: Vec<(FileId, Vec<UseItem>, usize)> = vec![(root, self.uses_of(root), 0)];
        while let Some((id, uses, next)) = frames.last_mut() {
            let id = *id;
            let Some((index, source, span)) = uses.get(*next).cloned() else {
                self.visits[id.0 as usize] = Visit::Done;
                frames.pop();
                if !frames.is_empty() {
                    self.stack.pop();
                }
                continue;
            };
            *next += 1;
            let Some(target) = self.import_target(id, &source) else {
                continue;
            };
            self.loaded.imports[id.0 as usize].push((index, target));
            if self.visits[target.0 as usize] == Visit::Active || target == id {
                self.report_cycle(target, span);
                continue;
            }
            if self.visits[target.0 as usize] == Visit::Unvisited {
                self.stack.push((id, span));
                self.visits[target.0 as usize] = Visit::Active;
                let target_uses = self.uses_of(target);
                frames.push((target, target_uses, 0));
            }
        }
    }

    fn report_cycle(&mut self, target: FileId, span: Span) {
        let mut chain: Vec<String> = Vec::new();
        let start = self
            .stack
            .iter()
            .position(|(file, _)| *file == target)
            .unwrap_or(self.stack.len());
        let names = |file: FileId, sources: &SourceMap| {
            sources
                .get(file)
                .map(|f| f.name.clone())
                .unwrap_or_default()
        };
        for (file, _) in &self.stack[start..] {
            chain.push(names(*file, &self.loaded.sources));
        }
        chain.push(names(span.file, &self.loaded.sources));
        chain.push(names(target, &self.loaded.sources));
        chain.dedup();
        let mut diagnostic = Diagnostic::new(
            Code::ImportCycle,
            "import cycle",
            span,
            "this import closes the cycle",
        )
        .with_note(format!("the cycle: {}", chain.join(" → ")))
        .with_help("move the blocks both files need into a third file that both import");
        for (_, use_span) in &self.stack[start..] {
            diagnostic = diagnostic.with_label(*use_span, "imported here");
        }
        self.loaded.diagnostics.push(diagnostic);
    }

    fn import_target(&mut self, importer: FileId, source: &ast::UseSource) -> Option<FileId> {
        match source {
            ast::UseSource::Module(name) => {
                if let Some(id) = self.find_module(&name.name) {
                    return Some(id);
                }
                match stdlib::module(&name.name) {
                    Some(text) => {
                        let id = self.add_text(
                            format!("<stdlib>/{}.blk", name.name),
                            SourceOrigin::Stdlib(name.name.clone()),
                            text.to_string(),
                        );
                        Some(id)
                    }
                    None => {
                        let mut diagnostic = Diagnostic::new(
                            Code::UnknownModule,
                            format!("no library module `{}`", name.name),
                            name.span,
                            "unknown module",
                        );
                        diagnostic =
                            match crate::base::suggest::closest(&name.name, stdlib::module_names())
                            {
                                Some(close) => {
                                    diagnostic.with_help(format!("did you mean `{close}`?"))
                                }
                                None => diagnostic.with_help(format!(
                                    "the modules are: {}",
                                    stdlib::module_names().collect::<Vec<_>>().join(", ")
                                )),
                            };
                        self.loaded.diagnostics.push(diagnostic);
                        None
                    }
                }
            }
            ast::UseSource::File { path, span } => {
                let base = match self
                    .loaded
                    .sources
                    .get(importer)
                    .map(|file| file.origin.clone())
                {
                    Some(SourceOrigin::Path(importer_path)) => importer_path
                        .parent()
                        .map(Path::to_path_buf)
                        .unwrap_or_default(),
                    Some(SourceOrigin::Stdlib(_)) => {
                        self.loaded.diagnostics.push(Diagnostic::new(
                            Code::FileNotFound,
                            "library modules cannot import files",
                            *span,
                            "not allowed here",
                        ));
                        return None;
                    }
                    _ => PathBuf::new(),
                };
                let full = normalize(&base.join(path));
                if let Some(id) = self.find_path(&full) {
                    return Some(id);
                }
                match self.source_loader.read(&full) {
                    Ok(bytes) => {
                        let id = self.add_bytes(
                            full.display().to_string(),
                            SourceOrigin::Path(full),
                            bytes,
                        );
                        Some(id)
                    }
                    Err(error) => {
                        self.loaded.diagnostics.push(
                            Diagnostic::new(
                                Code::FileNotFound,
                                format!("cannot read `{}`: {error}", full.display()),
                                *span,
                                "imported here",
                            )
                            .with_help("paths in `use \"…\"` are relative to the importing file"),
                        );
                        None
                    }
                }
            }
        }
    }
}

/// Lexical normalization: `a/./b/../c` → `a/c`, without touching the disk.
pub fn normalize(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for component in path.components() {
        match component {
            Component::CurDir => {}
            Component::ParentDir => {
                if !out.pop() {
                    out.push("..");
                }
            }
            other => out.push(other.as_os_str()),
        }
    }
    out
}
