//! Syntax: text in, syntax tree out.
//!
//! In: a `FileId` and its text. Out: an [`ast::File`] whose every node has a span, plus the
//! diagnostics of lexing and parsing. The parse never fails: recovery at item, statement
//! and expression level leaves `Error` nodes, so the later stages still see the rest of the
//! file. This module knows nothing of names, types or files on disk.

pub mod ast;
pub mod format;
pub mod lexer;
mod parser;

use crate::base::{Diagnostic, FileId, Span};

/// Result of parsing one file.
#[derive(Debug)]
pub struct Parsed {
    /// The tree.
    pub file: ast::File,
    /// Comment spans, for the formatter.
    pub comments: Vec<Span>,
    /// Lexer and parser diagnostics, in source order.
    pub diagnostics: Vec<Diagnostic>,
}

/// Parse a whole file.
pub fn parse(file: FileId, text: &str) -> Parsed {
    let lexed = lexer::lex(file, text);
    let mut diagnostics = lexed.diagnostics;
    let items = parser::parse_tokens(file, lexed.tokens, text.len(), &mut diagnostics);
    diagnostics.sort_by_key(|diagnostic| (diagnostic.span().start, diagnostic.span().end));
    Parsed {
        file: ast::File {
            doc: lexed.module_doc,
            items,
            span: Span::new(file, 0, text.len()),
        },
        comments: lexed.comments,
        diagnostics,
    }
}
