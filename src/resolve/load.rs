//! Loading: read the roots, follow `use`, parse every file once, find import cycles, read
//! the CSV tables that `table("file.csv", "column")` names.
//!
//! In: roots and a [`SourceLoader`], the only door to the outside. Out: [`Loaded`]. Paths:
//! a `use "…"` or `table("…")` path is joined to the directory of the file that names it
//! (that file's canonical path, so `..` means what the operating system means by it, links
//! included), then made canonical through the loader; the canonical path is the file's
//! identity (one `FileId` each) and what [`SourceLoader::read`] is given. Messages name a
//! path as the user wrote it, and a file by its name: the naming file's name joined with
//! the path as written.
//!
//! What it must not do: show the contents of a file that is not blk source. A `use` of a
//! file whose name (or whose target, through links) does not end in `.blk`, or whose bytes
//! are not text, is refused (R016) without its text entering the source map; cells and
//! column names of a table are quoted only as short, sanitized excerpts ([`excerpt`]).
//! Reading outside the folders of the roots is allowed and named (W007).

use std::collections::HashMap;
use std::path::{Component, Path, PathBuf};
use std::sync::Arc;

use sha2::Digest as _;

use super::stdlib;
use crate::base::{Code, Diagnostic, FileId, SourceFile, SourceMap, SourceOrigin, Span};
use crate::syntax::{self, ast};

/// Largest source file accepted, in bytes.
pub const MAX_FILE_BYTES: usize = 64 * 1024 * 1024;

/// How the front end reads files: the CLI reads the disk, the language server its open
/// buffers first.
///
/// The loader calls [`read`](SourceLoader::read) only with paths that
/// [`canonicalize`](SourceLoader::canonicalize) returned, so an implementation can decide
/// there what it is willing to read (the language server, only its workspace).
pub trait SourceLoader {
    /// The bytes of a file.
    fn read(&self, path: &Path) -> std::io::Result<Vec<u8>>;

    /// The file's identity: the path with `.`, `..` and links resolved (on a disk,
    /// absolute). Two paths name the same file when their canonical forms are equal. An
    /// error means there is no such file (or it may not be read).
    ///
    /// The default is lexical ([`normalize`]): right for loaders with no links and no
    /// working directory (texts in memory), which answer `read` for the normalized path.
    fn canonicalize(&self, path: &Path) -> std::io::Result<PathBuf> {
        Ok(normalize(path))
    }
}

/// A loader with no files behind it: texts given as roots are all there is, and every
/// `use` or `table()` of a file fails (tests, benchmarks, fuzzing, `front::analyze_text`).
pub struct NoFiles;

impl SourceLoader for NoFiles {
    fn read(&self, path: &Path) -> std::io::Result<Vec<u8>> {
        Err(std::io::Error::new(
            std::io::ErrorKind::NotFound,
            format!("no file system here ({})", path.display()),
        ))
    }
}

/// A file read through the loader (a root, an imported file or a table), as the provenance
/// of an output lists it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct InputFile {
    /// The name messages give it: the path as the user wrote it, joined to the naming
    /// file's name.
    pub name: String,
    /// Its canonical path.
    pub path: PathBuf,
    /// SHA-256 of the bytes read.
    pub sha256: [u8; 32],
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
    /// Every file read through the loader, in the order read (the first root first), each
    /// once.
    pub inputs: Vec<InputFile>,
}

impl Loaded {
    /// Add a text that is no file of the program (a `--set` argument, whose expressions
    /// a caller parses on its own and puts into a study): in the source map, so that
    /// messages can show it, with no items.
    pub fn add_detached_text(&mut self, name: String, text: String) -> FileId {
        let length = text.len();
        let id = self
            .sources
            .add(SourceFile::new(name, SourceOrigin::Memory, Arc::from(text)));
        self.files.push(ast::File {
            doc: ast::Doc::default(),
            items: Vec::new(),
            span: Span::new(id, 0, length),
        });
        self.comments.push(Vec::new());
        self.imports.push(Vec::new());
        id
    }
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
    /// The canonical folders of the roots read from paths: a file elsewhere is named in a
    /// W007 note.
    folders: Vec<PathBuf>,
    /// Tables by canonical path: each file is read and parsed once, however often named.
    table_files: HashMap<PathBuf, Result<TableFile, String>>,
}

/// Load the roots and everything they import.
pub fn load(source_loader: &dyn SourceLoader, roots: &[RootSource]) -> Loaded {
    let mut loader = Loader {
        source_loader,
        loaded: Loaded::default(),
        visits: Vec::new(),
        stack: Vec::new(),
        folders: Vec::new(),
        table_files: HashMap::new(),
    };
    // Every root's folder is known before any import is followed, so a file that one
    // root imports from another root's folder is not "outside".
    let canonical: Vec<Option<std::io::Result<PathBuf>>> = roots
        .iter()
        .map(|root| match root {
            RootSource::Path(path) => Some(source_loader.canonicalize(path)),
            RootSource::Text { .. } => None,
        })
        .collect();
    for path in canonical.iter().flatten().flatten() {
        if let Some(folder) = path.parent() {
            loader.folders.push(folder.to_path_buf());
        }
    }
    for (root, canonical) in roots.iter().zip(canonical) {
        let id = match (root, canonical) {
            (RootSource::Path(path), Some(canonical)) => loader.load_root(path, canonical),
            (RootSource::Text { name, text }, _) => {
                loader.add_text(name.clone(), SourceOrigin::Memory, text.clone())
            }
            (RootSource::Path(path), None) => {
                loader.load_root(path, source_loader.canonicalize(path))
            }
        };
        loader.loaded.roots.push(id);
        if loader.visits[id.0 as usize] == Visit::Unvisited {
            loader.visit(id);
        }
    }
    loader.load_tables();
    loader.loaded
}

impl Loader<'_> {
    /// A root named by a path: read as given (the user chose it), whatever its name.
    fn load_root(&mut self, path: &Path, canonical: std::io::Result<PathBuf>) -> FileId {
        let name = path.display().to_string();
        let read = canonical.and_then(|canonical| {
            if let Some(id) = self.find_path(&canonical) {
                return Ok(Err(id));
            }
            let bytes = self.source_loader.read(&canonical)?;
            Ok(Ok((canonical, bytes)))
        });
        match read {
            Ok(Err(id)) => id,
            Ok(Ok((canonical, bytes))) => {
                self.record_input(&name, &canonical, &bytes);
                self.add_bytes(name, SourceOrigin::Path(canonical), bytes)
            }
            Err(error) => {
                // A root that cannot be read is a usage problem the CLI reports before
                // analysis; here it becomes a diagnostic on an empty file.
                let id = self.add_text(
                    name.clone(),
                    SourceOrigin::Path(normalize(path)),
                    String::new(),
                );
                self.loaded.diagnostics.push(Diagnostic::new(
                    Code::FileNotFound,
                    format!("cannot read `{name}`: {error}"),
                    Span::new(id, 0, 0),
                    "this file",
                ));
                id
            }
        }
    }

    /// Keep the name, canonical path and hash of a file read (once per file).
    fn record_input(&mut self, name: &str, canonical: &Path, bytes: &[u8]) {
        if self
            .loaded
            .inputs
            .iter()
            .any(|input| input.path == canonical)
        {
            return;
        }
        self.loaded.inputs.push(InputFile {
            name: name.to_string(),
            path: canonical.to_path_buf(),
            sha256: sha2::Sha256::digest(bytes).into(),
        });
    }

    /// Whether a canonical path lies in the folder (or below) of a root read from a path.
    /// With no such root (texts in memory), every file is inside: there is no model folder
    /// to leave.
    fn inside_folders(&self, canonical: &Path) -> bool {
        self.folders.is_empty()
            || self.folders.iter().any(|folder| {
                canonical.strip_prefix(folder).is_ok_and(|rest| {
                    rest.components()
                        .all(|component| matches!(component, Component::Normal(_)))
                })
            })
    }

    /// W007 at `span` for a file read outside the roots' folders.
    fn note_outside(&mut self, written: &str, canonical: &Path, span: Span) {
        if self.inside_folders(canonical) {
            return;
        }
        let folders: Vec<String> = self
            .folders
            .iter()
            .map(|folder| format!("`{}`", folder.display()))
            .collect();
        self.loaded.diagnostics.push(
            Diagnostic::new(
                Code::ReadOutsideFolder,
                format!("`{written}` is read from outside the model's folder"),
                span,
                "read from here",
            )
            .with_note(format!(
                "it is `{}`; the model's folder: {}",
                canonical.display(),
                folders.join(", ")
            ))
            .with_help("blk reads it; move it under the model's folder to silence this note"),
        );
    }

    /// The folder that paths written in `file` are relative to (its canonical folder;
    /// the working directory for a text in memory), and the name of that folder as
    /// messages give it; `None` for a library module, which reads nothing.
    fn base_of(&self, file: FileId) -> Option<(PathBuf, PathBuf)> {
        let source = self.loaded.sources.get(file)?;
        match &source.origin {
            SourceOrigin::Path(canonical) => Some((
                canonical
                    .parent()
                    .map(Path::to_path_buf)
                    .unwrap_or_default(),
                Path::new(&source.name)
                    .parent()
                    .map(Path::to_path_buf)
                    .unwrap_or_default(),
            )),
            SourceOrigin::Memory => Some((PathBuf::new(), PathBuf::new())),
            SourceOrigin::Stdlib(_) => None,
        }
    }

    /// Read every CSV table the files name (`table("f.csv", …)`), relative to the file.
    fn load_tables(&mut self) {
        let mut wanted: Vec<(FileId, String, Span)> = Vec::new();
        for (index, file) in self.loaded.files.iter().enumerate() {
            file.for_each_expr(&mut |expr| {
                if let ast::ExprKind::Call { callee, args } = &expr.kind
                    && callee.name == "table"
                    && let Some(arg) = args.first()
                    && let ast::ExprKind::Str(path) = &arg.value.kind
                {
                    wanted.push((FileId(index as u32), path.clone(), arg.value.span));
                }
            });
        }
        for (file, written, span) in wanted {
            let key = (file, written.clone());
            if self.loaded.tables.contains_key(&key) {
                continue;
            }
            let table = self.read_table(file, &written, span);
            self.loaded.tables.insert(key, table);
        }
    }

    fn read_table(&mut self, file: FileId, written: &str, span: Span) -> Result<TableFile, String> {
        let Some((base, name_base)) = self.base_of(file) else {
            return Err("library modules cannot read tables".to_string());
        };
        let canonical = self
            .source_loader
            .canonicalize(&base.join(written))
            .map_err(|error| format!("cannot read `{written}`: {error}"))?;
        if let Some(table) = self.table_files.get(&canonical) {
            return table.clone();
        }
        let table = match self.source_loader.read(&canonical) {
            Err(error) => Err(format!("cannot read `{written}`: {error}")),
            Ok(bytes) if bytes.len() > MAX_FILE_BYTES => Err(format!(
                "`{written}` is larger than {} MiB",
                MAX_FILE_BYTES >> 20
            )),
            Ok(bytes) => {
                self.note_outside(written, &canonical, span);
                self.record_input(&name_of(&name_base, written), &canonical, &bytes);
                match first_non_text(&bytes) {
                    Some(at) => Err(format!(
                        "`{written}` is not a text table: byte {at} is not UTF-8 text"
                    )),
                    None => {
                        TableFile::parse(&bytes).map_err(|error| format!("`{written}`: {error}"))
                    }
                }
            }
        };
        self.table_files.insert(canonical, table.clone());
        table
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

    /// Add a file read from bytes. Invalid UTF-8 is read one `?` per invalid byte, so
    /// that every byte offset of the text (and of its diagnostics) is the offset of the
    /// same byte in the file.
    fn add_bytes(&mut self, name: String, origin: SourceOrigin, bytes: Vec<u8>) -> FileId {
        let too_large = bytes.len() > MAX_FILE_BYTES;
        let (text, invalid_at) = if too_large {
            (String::new(), None)
        } else {
            decode(bytes)
        };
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
                    Span::new(id, at, at + 1),
                    "first invalid byte here",
                )
                .with_help("save the file as UTF-8; each invalid byte was read as `?`"),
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
            ast::UseSource::File { path, span } => self.import_file(importer, path, *span),
        }
    }

    /// `use "path"`: the file, canonical, read once; refused (R016, nothing of it shown)
    /// when it is not blk source.
    fn import_file(&mut self, importer: FileId, written: &str, span: Span) -> Option<FileId> {
        let Some((base, name_base)) = self.base_of(importer) else {
            self.loaded.diagnostics.push(Diagnostic::new(
                Code::FileNotFound,
                "library modules cannot import files",
                span,
                "not allowed here",
            ));
            return None;
        };
        if !has_blk_extension(Path::new(written)) {
            self.not_source(written, span, "its name does not end in `.blk`".to_string());
            return None;
        }
        let canonical = match self.source_loader.canonicalize(&base.join(written)) {
            Ok(canonical) => canonical,
            Err(error) => {
                self.cannot_read(written, span, &error);
                return None;
            }
        };
        if let Some(id) = self.find_path(&canonical) {
            return Some(id);
        }
        if !has_blk_extension(&canonical) {
            self.not_source(
                written,
                span,
                format!(
                    "it leads to `{}`, which is not a `.blk` file",
                    canonical.display()
                ),
            );
            return None;
        }
        let bytes = match self.source_loader.read(&canonical) {
            Ok(bytes) => bytes,
            Err(error) => {
                self.cannot_read(written, span, &error);
                return None;
            }
        };
        if bytes.len() <= MAX_FILE_BYTES
            && let Some(at) = first_non_text(&bytes)
        {
            self.not_source(written, span, format!("byte {at} is not UTF-8 text"));
            return None;
        }
        self.note_outside(written, &canonical, span);
        let name = name_of(&name_base, written);
        self.record_input(&name, &canonical, &bytes);
        Some(self.add_bytes(name, SourceOrigin::Path(canonical), bytes))
    }

    fn cannot_read(&mut self, written: &str, span: Span, error: &std::io::Error) {
        self.loaded.diagnostics.push(
            Diagnostic::new(
                Code::FileNotFound,
                format!("cannot read `{written}`: {error}"),
                span,
                "imported here",
            )
            .with_help("paths in `use \"…\"` are relative to the importing file"),
        );
    }

    fn not_source(&mut self, written: &str, span: Span, why: String) {
        self.loaded.diagnostics.push(
            Diagnostic::new(
                Code::NotSource,
                format!("`{written}` is not blk source: {why}"),
                span,
                "imported here",
            )
            .with_help(
                "`use \"file.blk\"` imports blk source, UTF-8 text in a `.blk` file; a table of numbers is read with `table(\"file.csv\", \"column\")`",
            ),
        );
    }
}

/// Whether a path's last component ends in `.blk`.
fn has_blk_extension(path: &Path) -> bool {
    path.extension().is_some_and(|extension| extension == "blk")
}

/// The name of a file named by `written` in a file whose folder is named `base`: the two
/// joined, `.` components dropped, `..` kept (through a link, `a/b/..` need not be `a`).
fn name_of(base: &Path, written: &str) -> String {
    let joined = base.join(written);
    let mut name = PathBuf::new();
    for component in joined.components() {
        if component != Component::CurDir {
            name.push(component.as_os_str());
        }
    }
    name.display().to_string()
}

/// The offset of the first byte that makes `bytes` not text: not UTF-8, or a control
/// character other than tab, line feed, form feed and carriage return (a NUL says binary).
pub fn first_non_text(bytes: &[u8]) -> Option<usize> {
    let mut offset = 0;
    for chunk in bytes.utf8_chunks() {
        let valid = chunk.valid();
        if let Some(at) = valid
            .bytes()
            .position(|byte| byte < 0x20 && !matches!(byte, b'\t' | b'\n' | 0x0c | b'\r'))
        {
            return Some(offset + at);
        }
        if !chunk.invalid().is_empty() {
            return Some(offset + valid.len());
        }
        offset += valid.len();
    }
    None
}

/// Bytes as text, each invalid byte read as `?` (so offsets are kept), and the offset of
/// the first invalid one.
fn decode(bytes: Vec<u8>) -> (String, Option<usize>) {
    match String::from_utf8(bytes) {
        Ok(text) => (text, None),
        Err(error) => {
            let bytes = error.into_bytes();
            let mut text = String::with_capacity(bytes.len());
            let mut first = None;
            for chunk in bytes.utf8_chunks() {
                text.push_str(chunk.valid());
                if !chunk.invalid().is_empty() {
                    first.get_or_insert(text.len());
                    text.extend(std::iter::repeat_n('?', chunk.invalid().len()));
                }
            }
            (text, first)
        }
    }
}

/// A short, sanitized excerpt of text read from a file that is not blk source (a table's
/// cell): at most 8 characters, anything but ASCII letters, digits and `.+-_` shown as
/// `?`, `…` when cut. Enough to recognise a typo in a number, too little to carry a
/// file's secrets into a log.
pub fn excerpt(text: &str) -> String {
    const MAX: usize = 8;
    let mut out: String = text
        .chars()
        .take(MAX)
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '+' | '-' | '_') {
                c
            } else {
                '?'
            }
        })
        .collect();
    if text.chars().count() > MAX {
        out.push('…');
    }
    out
}

/// Whether a table's column name may be shown as it is: a plain name of at most 24
/// characters (letters, digits, spaces and `_.-/^*()[]`), as a real table's header has;
/// a header that is some other file's first line is not shown.
pub fn plain_name(name: &str) -> bool {
    name.chars().count() <= 24
        && name.chars().all(|c| {
            c.is_ascii_alphanumeric()
                || matches!(
                    c,
                    ' ' | '_' | '.' | '-' | '/' | '^' | '*' | '(' | ')' | '[' | ']'
                )
        })
}

/// Lexical normalization: `a/./b/../c` → `a/c`, without touching the disk (so without
/// knowing links: the default identity of [`SourceLoader::canonicalize`]). A `..` cancels
/// only a name before it: `../../x` stays as it is, and `/..` is `/`.
pub fn normalize(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for component in path.components() {
        match component {
            Component::CurDir => {}
            Component::ParentDir => match out.components().next_back() {
                Some(Component::Normal(_)) => {
                    out.pop();
                }
                Some(Component::RootDir | Component::Prefix(_)) => {}
                _ => out.push(".."),
            },
            other => out.push(other.as_os_str()),
        }
    }
    out
}
