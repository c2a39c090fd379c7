//! Syntax: text in, syntax tree out.
//!
//! In: a `FileId` and its text. Out: an [`ast::File`] whose every node has a span, plus the
//! diagnostics of lexing and parsing. The parse never fails: recovery at item, statement
//! and expression level leaves `Error` nodes, so the later stages still see the rest of the
//! file. This module knows nothing of names, types or files on disk.

pub mod ast;
pub mod format;
pub mod lexer;
mod limits;
mod parser;

pub use limits::MAX_OPERATOR_DEPTH;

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
    let mut tree = ast::File {
        doc: lexed.module_doc,
        items,
        span: Span::new(file, 0, text.len()),
    };
    limits::bound_file(&mut tree, &mut diagnostics);
    diagnostics.sort_by_key(|diagnostic| (diagnostic.span().start, diagnostic.span().end));
    Parsed {
        file: tree,
        comments: lexed.comments,
        diagnostics,
    }
}

/// Result of parsing a text that must be one expression.
#[derive(Debug)]
pub struct ParsedExpr {
    /// The expression, when the text is exactly one and has no error.
    pub expr: Option<ast::Expr>,
    /// Comment spans (a `--set` value refuses them).
    pub comments: Vec<Span>,
    /// Lexer and parser diagnostics, in source order.
    pub diagnostics: Vec<Diagnostic>,
}

/// Parse a text that must be exactly one expression and nothing else (a value given on
/// the command line): a second statement, an unbalanced bracket or a stray token is a
/// diagnostic, and then there is no expression. Spans are offsets into `text`.
pub fn parse_expr(file: FileId, text: &str) -> ParsedExpr {
    let lexed = lexer::lex(file, text);
    let mut diagnostics = lexed.diagnostics;
    let mut tokens = lexed.tokens;
    // A statement break at the very end is the end of the text, not a second statement.
    while matches!(tokens.last(), Some((_, lexer::Tok::Sep, _))) {
        tokens.pop();
    }
    let mut expr = parser::parse_expr_tokens(file, tokens, text.len(), &mut diagnostics);
    if let Some(expr) = &mut expr {
        limits::bound_expr(expr, &mut diagnostics);
    }
    diagnostics.sort_by_key(|diagnostic| (diagnostic.span().start, diagnostic.span().end));
    ParsedExpr {
        expr: expr.filter(|_| !diagnostics.iter().any(Diagnostic::is_error)),
        comments: lexed.comments,
        diagnostics,
    }
}
