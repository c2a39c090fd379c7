//! The open documents and the analyses made of them.
//!
//! Each open document is analysed as the root of its own [`front::analyze`] run, through a
//! loader that reads open buffers first and the disk second, so an unsaved edit of an
//! imported file is seen at once. Nothing is read before a document is opened (start-up
//! does no work in a large folder); the stdlib comes embedded in the binary.
//!
//! Nothing outside the workspace is read: a `use` or `table()` path that leads out of the
//! workspace folders (or the root the client gave; with neither, the folder of the
//! document analysed) is refused by the loader, and the front end's diagnostic for a file it
//! cannot read says why. Paths are made canonical by the disk (links followed) before they
//! are compared, so a link inside the workspace cannot lead out of it.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::base::FileId;
use crate::front::{self, Analysis};
use crate::resolve::{RootSource, SourceLoader};

/// One open document.
#[derive(Clone, Debug)]
pub struct Document {
    /// Its text, with every change applied in order.
    pub text: String,
    /// The version the client gave with the last change.
    pub version: i32,
    /// The file it stands for, when the URI is a `file:` URI.
    pub path: Option<PathBuf>,
}

/// The open documents, by URI text, and a counter bumped on every change of any of them.
#[derive(Debug, Default)]
pub struct Documents {
    /// URI text → document.
    pub open: HashMap<String, Document>,
    /// Bumped on every open, change and close: analyses made at an older generation are
    /// out of date.
    pub generation: u64,
    /// URI text → (generation it was made at, analysis).
    cache: HashMap<String, (u64, Arc<Analysis>)>,
    /// The workspace folders, canonical; empty when the client named none.
    pub workspace: Vec<PathBuf>,
}

impl Documents {
    /// Note a change: every cached analysis is now stale.
    pub fn changed(&mut self) {
        self.generation += 1;
        self.cache.clear();
    }

    /// A snapshot of the open buffers, for analysing without holding the lock.
    pub fn overlay(&self) -> Overlay {
        Overlay {
            buffers: Arc::new(
                self.open
                    .values()
                    .filter_map(|document| {
                        Some((document.path.clone()?, document.text.clone().into_bytes()))
                    })
                    .collect(),
            ),
            workspace: Arc::new(self.workspace.clone()),
        }
    }

    /// The cached analysis of a document, if it is current.
    pub fn cached(&self, uri: &str) -> Option<Arc<Analysis>> {
        self.cache
            .get(uri)
            .filter(|(generation, _)| *generation == self.generation)
            .map(|(_, analysis)| analysis.clone())
    }

    /// Keep an analysis made at `generation` (ignored when that is no longer current).
    pub fn store(&mut self, uri: &str, generation: u64, analysis: Arc<Analysis>) -> bool {
        if generation != self.generation || !self.open.contains_key(uri) {
            return false;
        }
        self.cache.insert(uri.to_string(), (generation, analysis));
        true
    }
}

/// Reads open buffers first, the disk second, and nothing outside the workspace.
#[derive(Clone, Debug, Default)]
pub struct Overlay {
    buffers: Arc<HashMap<PathBuf, Vec<u8>>>,
    /// The folders files may be read from (canonical); empty: none but open buffers.
    workspace: Arc<Vec<PathBuf>>,
}

impl Overlay {
    /// The same buffers, reading from `folders` instead of the workspace.
    fn within(&self, folders: Vec<PathBuf>) -> Overlay {
        Overlay {
            buffers: self.buffers.clone(),
            workspace: Arc::new(folders),
        }
    }

    fn inside_workspace(&self, path: &Path) -> bool {
        self.workspace.iter().any(|folder| {
            path.strip_prefix(folder).is_ok_and(|rest| {
                rest.components()
                    .all(|component| matches!(component, std::path::Component::Normal(_)))
            })
        })
    }
}

impl SourceLoader for Overlay {
    fn read(&self, path: &Path) -> std::io::Result<Vec<u8>> {
        if let Some(bytes) = self.buffers.get(path) {
            return Ok(bytes.clone());
        }
        if !self.inside_workspace(path) {
            let folders: Vec<String> = self
                .workspace
                .iter()
                .map(|folder| format!("`{}`", folder.display()))
                .collect();
            let workspace = if folders.is_empty() {
                "no workspace folder".to_string()
            } else {
                folders.join(", ")
            };
            return Err(std::io::Error::new(
                std::io::ErrorKind::PermissionDenied,
                format!(
                    "`{}` is outside the workspace ({workspace}); the language server reads no file outside it",
                    path.display()
                ),
            ));
        }
        crate::front::DiskLoader.read(path)
    }

    /// An open buffer is its own identity (it may not exist on disk yet); any other path is
    /// the disk's canonical path, so that `..` and links are followed as the system would.
    fn canonicalize(&self, path: &Path) -> std::io::Result<PathBuf> {
        let lexical = crate::resolve::normalize(path);
        if self.buffers.contains_key(&lexical) {
            return Ok(lexical);
        }
        crate::front::DiskLoader.canonicalize(path)
    }
}

/// A workspace folder as the loader compares it: canonical where the disk knows it.
pub fn workspace_folder(path: &Path) -> PathBuf {
    std::fs::canonicalize(path).unwrap_or_else(|_| crate::resolve::normalize(path))
}

/// Analyse one document as a root: the same front end `blk check` runs. Without a
/// workspace, a document on disk may read from its own folder.
pub fn analyze(overlay: &Overlay, uri: &str, document: &Document) -> Analysis {
    match &document.path {
        Some(path) if overlay.workspace.is_empty() => {
            let folder = workspace_folder(path.parent().unwrap_or(Path::new("/")));
            let overlay = overlay.within(vec![folder]);
            front::analyze(&overlay, &[RootSource::Path(path.clone())])
        }
        Some(path) => front::analyze(overlay, &[RootSource::Path(path.clone())]),
        None => front::analyze(
            overlay,
            &[RootSource::Text {
                name: uri.to_string(),
                text: document.text.clone(),
            }],
        ),
    }
}

/// The root file of an analysis of one document.
pub fn root(analysis: &Analysis) -> Option<FileId> {
    analysis.loaded.roots.first().copied()
}
