//! The formatter of `blk fmt` and of the language server: text in, text out.
//!
//! In: the text of one file. Out: the same tokens and comments, laid out in the house
//! style — four spaces per open bracket, one space around binary operators and after
//! commas and colons, none inside brackets or around `.`, `::` and `..`, at most one blank
//! line in a row (none just inside braces), no trailing spaces, one final newline. It keeps
//! the line structure the author chose, every comment and doc comment, and a multi-line
//! block comment's inner lines as written. A file with syntax errors is refused rather than
//! guessed at. Formatting formatted text changes nothing.
//!
//! It must not change what the file means: it only moves whitespace between tokens, and it
//! never joins two tokens that would lex as one.

use super::lexer::{self, Tok};
use crate::base::{Diagnostic, FileId};

/// Format a whole file; `Err` holds the syntax errors that stop it.
pub fn format(text: &str) -> Result<String, Vec<Diagnostic>> {
    let parsed = super::parse(FileId(0), text);
    let errors: Vec<Diagnostic> = parsed
        .diagnostics
        .into_iter()
        .filter(Diagnostic::is_error)
        .collect();
    if !errors.is_empty() {
        return Err(errors);
    }
    let lexed = lexer::lex(FileId(0), text);
    let mut pieces: Vec<Piece> = lexed
        .tokens
        .iter()
        .filter_map(|(start, token, end)| {
            let kind = match token {
                Tok::Sep if &text[*start..*end] == ";" => Kind::Semi,
                Tok::Sep => Kind::Newline,
                // Doc lines come with the comments (the lexer drops those documenting
                // nothing from its tokens).
                Tok::Doc(_) => return None,
                Tok::Ident(_) | Tok::Number(_) | Tok::Str(_) | Tok::Unit(_) => Kind::Operand,
                Tok::Keyword(keyword) if keyword.is_literal() => Kind::Operand,
                Tok::Keyword(_) => Kind::Word,
                Tok::Punct(_) => Kind::Punct,
                Tok::Poison | Tok::Error => return None,
            };
            Some(Piece {
                start: *start,
                end: *end,
                kind,
            })
        })
        .collect();
    pieces.extend(lexed.comments.iter().map(|span| Piece {
        start: span.start as usize,
        end: span.end as usize,
        kind: Kind::Comment,
    }));
    pieces.sort_by_key(|piece| (piece.start, piece.end));
    Ok(Layout::new(text).run(&pieces))
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    /// A name, number, string, unit, `true` or `false`.
    Operand,
    /// A keyword.
    Word,
    /// Punctuation or an operator.
    Punct,
    /// A comment (`//`, `/* */`, `///`, `//!`).
    Comment,
    /// `;`
    Semi,
    /// The end of a statement at a newline (not written; it is the newline).
    Newline,
}

#[derive(Clone, Copy, Debug)]
struct Piece {
    start: usize,
    end: usize,
    kind: Kind,
}

struct Layout<'t> {
    text: &'t str,
    line_starts: Vec<usize>,
    out: String,
    /// Open brackets, innermost last.
    open: Vec<u8>,
    /// The last piece written (not a newline separator).
    last: Option<Piece>,
    /// The last token written (not a comment).
    last_token: Option<Piece>,
    /// The token before `last_token`, to tell a unary minus from a binary one.
    token_before_last: Option<Piece>,
    /// A statement ended since the last token.
    statement_ended: bool,
}

impl<'t> Layout<'t> {
    fn new(text: &'t str) -> Layout<'t> {
        let mut line_starts = vec![0];
        line_starts.extend(
            text.bytes()
                .enumerate()
                .filter(|(_, byte)| *byte == b'\n')
                .map(|(index, _)| index + 1),
        );
        Layout {
            text,
            line_starts,
            out: String::new(),
            open: Vec::new(),
            last: None,
            last_token: None,
            token_before_last: None,
            statement_ended: true,
        }
    }

    fn line(&self, offset: usize) -> usize {
        self.line_starts.partition_point(|start| *start <= offset) - 1
    }

    fn slice(&self, piece: Piece) -> &'t str {
        let text = &self.text[piece.start..piece.end];
        match piece.kind {
            Kind::Comment if text.starts_with("/*") => text,
            _ => text.trim_end(),
        }
    }

    fn run(mut self, pieces: &[Piece]) -> String {
        for piece in pieces {
            if piece.kind == Kind::Newline {
                self.statement_ended = true;
                continue;
            }
            self.place(*piece);
            let text = self.slice(*piece);
            self.out.push_str(text);
            self.after(*piece, text);
        }
        let mut result: String = self
            .out
            .lines()
            .map(str::trim_end)
            .collect::<Vec<_>>()
            .join("\n");
        if !result.is_empty() {
            result.push('\n');
        }
        result
    }

    /// Write what goes before a piece: a line break and indentation, or spacing.
    fn place(&mut self, piece: Piece) {
        let Some(last) = self.last else {
            self.indent(piece);
            return;
        };
        let text = self.slice(piece);
        let line = self.line(piece.start);
        let last_line = self.line(last.end);
        if line > last_line {
            let after_open = self
                .last_token
                .is_some_and(|token| last.start == token.start && self.slice(token) == "{");
            let before_close = text == "}";
            let blank = line - last_line > 1 && !after_open && !before_close;
            self.out.push_str(if blank { "\n\n" } else { "\n" });
            self.indent(piece);
            return;
        }
        let had_space = last.end < piece.start;
        if piece.kind == Kind::Comment || last.kind == Kind::Comment {
            if had_space {
                self.out.push(' ');
            }
            return;
        }
        if self.space_between(last, piece, had_space) {
            self.out.push(' ');
        }
    }

    fn indent(&mut self, piece: Piece) {
        let text = self.slice(piece);
        let closes = matches!(text, "}" | ")" | "]");
        let mut level = self.open.len();
        if closes {
            level = level.saturating_sub(1);
        }
        let in_parens = matches!(self.open.last(), Some(b'(' | b'['));
        let continues = piece.kind != Kind::Comment
            && !closes
            && !in_parens
            && !self.statement_ended
            && self.last_token.is_some();
        if continues {
            level += 1;
        }
        for _ in 0..level {
            self.out.push_str("    ");
        }
    }

    fn after(&mut self, piece: Piece, text: &str) {
        self.last = Some(piece);
        if piece.kind == Kind::Comment {
            return;
        }
        match text {
            "{" | "(" | "[" => self.open.push(text.as_bytes()[0]),
            "}" | ")" | "]" => {
                self.open.pop();
            }
            _ => {}
        }
        self.token_before_last = self.last_token;
        self.last_token = Some(piece);
        self.statement_ended = piece.kind == Kind::Semi || text == "{" || text == "}";
    }

    /// Whether one space goes between two tokens on one line.
    fn space_between(&self, left: Piece, right: Piece, had_space: bool) -> bool {
        let (a, b) = (self.slice(left), self.slice(right));
        if matches!(b, ")" | "]" | "," | ";" | ":") || matches!(a, "(" | "[") {
            return false;
        }
        if matches!(a, "." | "::" | "..") || matches!(b, "." | "::" | "..") {
            return false;
        }
        if a == "-" && self.is_unary_minus() {
            return false;
        }
        if matches!(b, "(" | "[") {
            if matches!(a, "<" | ">" | "^") {
                // `2^(x)`, `Lag<U>(k = 1)` and `x < (y)` look alike to the formatter: as
                // written.
                return had_space;
            }
            // `Name(…)`, `v[2]`, `f(x)[1]`: no space; after a keyword or an operator, one.
            let callee =
                (left.kind == Kind::Operand && self.is_name(left)) || matches!(a, ")" | "]");
            return !callee;
        }
        if b == "{" {
            return true;
        }
        if a == "{" || b == "}" {
            // `use core::{Lag, Integrator}`: inside braces on one line, as written.
            return had_space;
        }
        if matches!(a, "<" | ">" | "^") || matches!(b, "<" | ">" | "^") {
            return had_space;
        }
        true
    }

    fn is_name(&self, piece: Piece) -> bool {
        self.text[piece.start..piece.end]
            .chars()
            .next()
            .is_some_and(|c| c.is_alphabetic() || c == '_')
    }

    /// The last token is a `-` with no operand before it.
    fn is_unary_minus(&self) -> bool {
        match self.token_before_last {
            None => true,
            Some(before) => match before.kind {
                Kind::Operand => false,
                Kind::Punct => !matches!(self.slice(before), ")" | "]" | "}"),
                _ => true,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::format;

    #[test]
    fn lays_out_spacing_and_indentation_and_keeps_comments() {
        let text = "//! File doc.\n\n\n/// Doc.\nblock  B<U>{\n\n  in u:U   // the input\n out y :U\n  let k=-2*( u+u )\n/* two\n   lines */\n      y=k\n        + u\n\n}\n\n\n";
        let expected = "//! File doc.\n\n/// Doc.\nblock B<U> {\n    in u: U // the input\n    out y: U\n    let k = -2 * (u + u)\n    /* two\n   lines */\n    y = k\n        + u\n}\n";
        let formatted = format(text).expect("formats");
        assert_eq!(formatted, expected);
        assert_eq!(format(&formatted).expect("formats"), formatted);
    }

    #[test]
    fn a_unary_minus_before_a_bracket_keeps_to_it() {
        let text = "block B {\n    in u: m\n    out y: m\n    y = max(u,\n        -(u))\n}\n";
        assert_eq!(format(text).as_deref(), Ok(text));
    }

    #[test]
    fn a_bracket_after_a_caret_or_angle_keeps_its_spacing() {
        let text = "block B {\n    in u: 1\n    out y: 1\n    y = 2^(u) + 2 ^ (u) + (if u < (1) then 1 else 0)\n}\n";
        assert_eq!(format(text).as_deref(), Ok(text));
    }

    #[test]
    fn refuses_syntax_errors() {
        assert!(format("block {").is_err());
    }
}
