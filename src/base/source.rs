//! Source files and positions: `FileId`, byte `Span`s, a `SourceFile` with its line
//! index, and the `SourceMap` of every file a run loaded. In: text already read by a loader.
//! Out: spans and line/column lookups that every stage and both edges share. It must not
//! read files or know about UTF-16 (the language server converts positions itself).

use std::sync::Arc;

/// Index of a file in a [`SourceMap`]. Printed `file3` in dumps.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct FileId(pub u32);

/// A half-open byte range `[start, end)` in one file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct Span {
    /// The file the range lies in.
    pub file: FileId,
    /// First byte.
    pub start: u32,
    /// One past the last byte.
    pub end: u32,
}

impl Span {
    /// A span from byte offsets (saturating at `u32::MAX`, which the loader's size limit
    /// keeps out of reach).
    pub fn new(file: FileId, start: usize, end: usize) -> Span {
        let clamp = |offset: usize| u32::try_from(offset).unwrap_or(u32::MAX);
        Span {
            file,
            start: clamp(start),
            end: clamp(end.max(start)),
        }
    }

    /// The smallest span covering both (they must be in the same file; otherwise `self`).
    pub fn to(self, other: Span) -> Span {
        if self.file != other.file {
            return self;
        }
        Span {
            file: self.file,
            start: self.start.min(other.start),
            end: self.end.max(other.end),
        }
    }

    /// Length in bytes.
    pub fn len(self) -> usize {
        (self.end - self.start) as usize
    }

    /// True for an empty range (an insertion point).
    pub fn is_empty(self) -> bool {
        self.start == self.end
    }

    /// True when `other` lies inside `self`.
    pub fn contains(self, other: Span) -> bool {
        self.file == other.file && self.start <= other.start && other.end <= self.end
    }
}

/// Where a file came from; decides how paths are shown and how `use "./x.blk"` resolves.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SourceOrigin {
    /// A file of the embedded standard library, by module name (`grv`).
    Stdlib(String),
    /// A file on disk (or an editor buffer standing for one).
    Path(std::path::PathBuf),
    /// Text with no file behind it (tests, fuzzing).
    Memory,
}

/// One source text with its line index.
#[derive(Clone, Debug)]
pub struct SourceFile {
    /// Name shown in messages (`examples/ballistic.blk`, `<stdlib>/grv.blk`).
    pub name: String,
    /// Where the text came from.
    pub origin: SourceOrigin,
    /// The text itself (invalid UTF-8 has been replaced by the loader, with a diagnostic).
    pub text: Arc<str>,
    line_starts: Vec<u32>,
}

/// Zero-based line and column; the column counts bytes (UTF-16 conversion is the editor
/// edge's business).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct LineCol {
    /// Zero-based line.
    pub line: u32,
    /// Zero-based byte column within the line.
    pub column: u32,
}

impl SourceFile {
    /// Index a text.
    pub fn new(name: impl Into<String>, origin: SourceOrigin, text: Arc<str>) -> SourceFile {
        let mut line_starts = vec![0u32];
        line_starts.extend(
            text.bytes()
                .enumerate()
                .filter(|(_, byte)| *byte == b'\n')
                .map(|(index, _)| u32::try_from(index + 1).unwrap_or(u32::MAX)),
        );
        SourceFile {
            name: name.into(),
            origin,
            text,
            line_starts,
        }
    }

    /// Line and column of a byte offset (offsets past the end map to the end).
    pub fn line_col(&self, offset: u32) -> LineCol {
        let offset = offset.min(u32::try_from(self.text.len()).unwrap_or(u32::MAX));
        let line = self
            .line_starts
            .partition_point(|start| *start <= offset)
            .saturating_sub(1);
        let start = self.line_starts.get(line).copied().unwrap_or(0);
        LineCol {
            line: line as u32,
            column: offset - start,
        }
    }

    /// Byte offset of the start of a zero-based line, if it exists.
    pub fn line_start(&self, line: u32) -> Option<u32> {
        self.line_starts.get(line as usize).copied()
    }

    /// The text of a span (empty if the span does not lie on character boundaries).
    pub fn slice(&self, span: Span) -> &str {
        self.text
            .get(span.start as usize..span.end as usize)
            .unwrap_or("")
    }
}

/// Every file of one analysis, addressed by [`FileId`].
#[derive(Clone, Debug, Default)]
pub struct SourceMap {
    files: Vec<SourceFile>,
}

impl SourceMap {
    /// An empty map.
    pub fn new() -> SourceMap {
        SourceMap::default()
    }

    /// Add a file and return its id.
    pub fn add(&mut self, file: SourceFile) -> FileId {
        self.files.push(file);
        FileId(u32::try_from(self.files.len() - 1).unwrap_or(u32::MAX))
    }

    /// A file by id.
    pub fn get(&self, id: FileId) -> Option<&SourceFile> {
        self.files.get(id.0 as usize)
    }

    /// All files with their ids.
    pub fn iter(&self) -> impl Iterator<Item = (FileId, &SourceFile)> {
        self.files
            .iter()
            .enumerate()
            .map(|(index, file)| (FileId(index as u32), file))
    }

    /// Number of files.
    pub fn len(&self) -> usize {
        self.files.len()
    }

    /// True when no file has been added.
    pub fn is_empty(&self) -> bool {
        self.files.is_empty()
    }
}
