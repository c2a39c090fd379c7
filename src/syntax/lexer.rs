//! Tokens: logos cuts the text, then one pass over the raw tokens shapes them for the
//! grammar. That pass decides where statements end (newlines outside brackets, unless the
//! line plainly continues), folds units (`9.81 m/s^2`, `: vec3<kg*m^2>`) into single tokens
//! so the grammar stays conflict-free, collects `//!` docs and comments, and enforces the
//! nesting limits by replacing a too-deep statement tail with one `Poison` token.

use logos::Logos;

use super::ast::{Doc, Ident, UnitExpr, UnitFactor};
use crate::base::{Code, Diagnostic, FileId, Span};

/// Deepest nesting of brackets, `if`s, prefix operators and postfix chains in a statement.
pub const MAX_NESTING: usize = 96;

/// Errors logos reports through its error type.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum LexError {
    /// A character that starts no token.
    #[default]
    Invalid,
    /// `"` without a closing `"` on the line.
    UnterminatedString,
    /// `/*` without `*/`.
    UnterminatedComment,
}

#[derive(Logos, Clone, Copy, Debug, PartialEq)]
#[logos(skip r"[ \t\r\f\u{feff}]+")]
#[logos(error = LexError)]
enum Raw {
    #[token("\n")]
    Newline,
    #[regex(r"//[^\n]*", allow_greedy = true)]
    LineComment,
    #[regex(r"///[^\n]*", priority = 10, allow_greedy = true)]
    DocOuter,
    #[regex(r"//![^\n]*", priority = 10, allow_greedy = true)]
    DocInner,
    #[token("/*", block_comment)]
    BlockComment,
    #[regex(r#"""#, string_literal)]
    Str,
    #[regex(r"[0-9][0-9_]*")]
    Integer,
    #[regex(r"[0-9][0-9_]*\.[0-9][0-9_]*([eE][+-]?[0-9]+)?")]
    #[regex(r"[0-9][0-9_]*[eE][+-]?[0-9]+")]
    Float,
    #[regex(r"[\p{XID_Start}_\u{2126}\u{212B}][\p{XID_Continue}]*")]
    Ident,
    #[token("(")]
    LParen,
    #[token(")")]
    RParen,
    #[token("[")]
    LBracket,
    #[token("]")]
    RBracket,
    #[token("{")]
    LBrace,
    #[token("}")]
    RBrace,
    #[token(",")]
    Comma,
    #[token(";")]
    Semi,
    #[token(":")]
    Colon,
    #[token("::")]
    ColonColon,
    #[token(".")]
    Dot,
    #[token("..")]
    DotDot,
    #[token("=")]
    Assign,
    #[token("==")]
    EqEq,
    #[token("!=")]
    NotEq,
    #[token("<")]
    Lt,
    #[token("<=")]
    Le,
    #[token(">")]
    Gt,
    #[token(">=")]
    Ge,
    #[token("+")]
    Plus,
    #[token("-")]
    Minus,
    #[token("*")]
    Star,
    #[token("/")]
    Slash,
    #[token("^")]
    Caret,
    #[token("~")]
    Tilde,
}

fn block_comment(lex: &mut logos::Lexer<Raw>) -> Result<(), LexError> {
    let rest = lex.remainder().as_bytes();
    let mut depth = 1usize;
    let mut index = 0;
    while index < rest.len() {
        match (rest[index], rest.get(index + 1)) {
            (b'*', Some(b'/')) => {
                depth -= 1;
                index += 2;
                if depth == 0 {
                    lex.bump(index);
                    return Ok(());
                }
            }
            (b'/', Some(b'*')) => {
                depth += 1;
                index += 2;
            }
            _ => index += 1,
        }
    }
    lex.bump(rest.len());
    Err(LexError::UnterminatedComment)
}

fn string_literal(lex: &mut logos::Lexer<Raw>) -> Result<(), LexError> {
    let rest = lex.remainder().as_bytes();
    let mut index = 0;
    while index < rest.len() {
        match rest[index] {
            b'"' => {
                lex.bump(index + 1);
                return Ok(());
            }
            b'\\' => index += 2,
            b'\n' => break,
            _ => index += 1,
        }
    }
    lex.bump(index.min(rest.len()));
    Err(LexError::UnterminatedString)
}

/// Tokens as the grammar sees them.
#[derive(Clone, Debug, PartialEq)]
pub enum Tok {
    /// End of a statement or item (a newline outside brackets, or `;`).
    Sep,
    /// A name.
    Ident(String),
    /// A number literal.
    Number(NumberLit),
    /// A string literal, escapes processed.
    Str(String),
    /// A `///` comment line.
    Doc(String),
    /// A unit, folded from its tokens by the lexer.
    Unit(UnitExpr),
    /// A statement tail that broke a limit (already reported); parses as an error expression.
    Poison,
    /// A character that starts no token (already reported).
    Error,
    /// A reserved word.
    Keyword(Keyword),
    /// An operator or bracket.
    Punct(Punct),
}

/// Declares a closed set of tokens written as fixed text: the enum, its `ALL` members in
/// order and `text()`, so that "which token is this" is asked of a type and the text is
/// written once.
macro_rules! fixed_tokens {
    ($(#[$meta:meta])* $name:ident { $($variant:ident => $text:literal,)* }) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum $name {
            $(#[doc = concat!("`", $text, "`")] $variant,)*
        }

        impl $name {
            /// Every member, in the order of the language reference.
            pub const ALL: &'static [$name] = &[$($name::$variant,)*];

            /// The text the token is written as.
            pub fn text(self) -> &'static str {
                match self {
                    $($name::$variant => $text,)*
                }
            }
        }
    };
}

fixed_tokens! {
    /// The words the grammar reserves (editors complete them).
    Keyword {
        Use => "use",
        Const => "const",
        Block => "block",
        Native => "native",
        Param => "param",
        In => "in",
        Out => "out",
        Let => "let",
        State => "state",
        Der => "der",
        Sim => "sim",
        Dispersion => "dispersion",
        If => "if",
        Then => "then",
        Else => "else",
        And => "and",
        Or => "or",
        Not => "not",
        True => "true",
        False => "false",
        For => "for",
        When => "when",
        Every => "every",
        As => "as",
        From => "from",
    }
}

fixed_tokens! {
    /// Operators, brackets and separators.
    Punct {
        LParen => "(",
        RParen => ")",
        LBracket => "[",
        RBracket => "]",
        LBrace => "{",
        RBrace => "}",
        Comma => ",",
        Semi => ";",
        Colon => ":",
        ColonColon => "::",
        Dot => ".",
        DotDot => "..",
        Assign => "=",
        EqEq => "==",
        NotEq => "!=",
        Lt => "<",
        Le => "<=",
        Gt => ">",
        Ge => ">=",
        Plus => "+",
        Minus => "-",
        Star => "*",
        Slash => "/",
        Caret => "^",
        Tilde => "~",
    }
}

impl Keyword {
    /// The keyword written `word`, if it is one.
    pub fn from_text(word: &str) -> Option<Keyword> {
        Keyword::ALL
            .iter()
            .copied()
            .find(|keyword| keyword.text() == word)
    }

    /// Keywords that can only begin an item or a statement: seeing one inside brackets
    /// means a bracket was left open, and the lexer closes the statement there so recovery
    /// can go on.
    fn starts_statement(self) -> bool {
        use Keyword::*;
        matches!(
            self,
            Use | Const | Block | Native | Param | Out | Let | State | Der | Sim | Dispersion
        )
    }

    /// A literal value (`true`, `false`) rather than a word of the grammar's structure.
    pub fn is_literal(self) -> bool {
        matches!(self, Keyword::True | Keyword::False)
    }
}

/// A number literal's value and whether it was written as an integer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NumberLit {
    /// The value (finite; an out-of-range literal was reported and reads as 0).
    pub value: f64,
    /// Written without `.` or exponent.
    pub integer: bool,
}

/// What the lexer hands to the parser.
#[derive(Debug, Default)]
pub struct Lexed {
    /// Tokens with byte offsets.
    pub tokens: Vec<(usize, Tok, usize)>,
    /// Every comment (`//`, `/* */`, `///` and `//!`), for the formatter.
    pub comments: Vec<Span>,
    /// `//!` lines before the first item.
    pub module_doc: Doc,
    /// Lexical errors and limit violations.
    pub diagnostics: Vec<Diagnostic>,
}

/// True for words the grammar reserves.
pub fn is_keyword(word: &str) -> bool {
    Keyword::from_text(word).is_some()
}

fn punct_of(raw: Raw) -> Option<Punct> {
    Some(match raw {
        Raw::LParen => Punct::LParen,
        Raw::RParen => Punct::RParen,
        Raw::LBracket => Punct::LBracket,
        Raw::RBracket => Punct::RBracket,
        Raw::LBrace => Punct::LBrace,
        Raw::RBrace => Punct::RBrace,
        Raw::Comma => Punct::Comma,
        Raw::Colon => Punct::Colon,
        Raw::ColonColon => Punct::ColonColon,
        Raw::Dot => Punct::Dot,
        Raw::DotDot => Punct::DotDot,
        Raw::Assign => Punct::Assign,
        Raw::EqEq => Punct::EqEq,
        Raw::NotEq => Punct::NotEq,
        Raw::Lt => Punct::Lt,
        Raw::Le => Punct::Le,
        Raw::Gt => Punct::Gt,
        Raw::Ge => Punct::Ge,
        Raw::Plus => Punct::Plus,
        Raw::Minus => Punct::Minus,
        Raw::Star => Punct::Star,
        Raw::Slash => Punct::Slash,
        Raw::Caret => Punct::Caret,
        Raw::Tilde => Punct::Tilde,
        _ => return None,
    })
}

/// One raw token with its text range.
#[derive(Clone, Copy, Debug)]
struct RawToken {
    kind: Result<Raw, LexError>,
    start: usize,
    end: usize,
}

/// Lex a whole file.
pub fn lex(file: FileId, text: &str) -> Lexed {
    let mut raw_tokens = Vec::new();
    let mut comments = Vec::new();
    let mut lexer = Raw::lexer(text);
    while let Some(kind) = lexer.next() {
        let range = lexer.span();
        match kind {
            Ok(Raw::LineComment) | Ok(Raw::BlockComment) => {
                comments.push(Span::new(file, range.start, range.end))
            }
            // Doc lines are both: documentation for the grammar and text the formatter
            // keeps (even where they document nothing and the grammar never sees them).
            Ok(Raw::DocInner) | Ok(Raw::DocOuter) => {
                comments.push(Span::new(file, range.start, range.end));
                raw_tokens.push(RawToken {
                    kind,
                    start: range.start,
                    end: range.end,
                });
            }
            _ => raw_tokens.push(RawToken {
                kind,
                start: range.start,
                end: range.end,
            }),
        }
    }
    let mut shaper = Shaper::new(file, text, raw_tokens);
    shaper.run();
    Lexed {
        tokens: shaper.out,
        comments,
        module_doc: shaper.module_doc,
        diagnostics: shaper.diagnostics,
    }
}

/// The shaping pass over raw tokens.
struct Shaper<'t> {
    file: FileId,
    text: &'t str,
    raw: Vec<RawToken>,
    position: usize,
    out: Vec<(usize, Tok, usize)>,
    module_doc: Doc,
    diagnostics: Vec<Diagnostic>,
    /// A newline seen at bracket depth 0 and not yet emitted (its offset).
    pending_newline: Option<usize>,
    /// Per open bracket, the length of the postfix chain (`.f`, `[i]`) at that level.
    postfix_runs: Vec<usize>,
    /// `if`s since the start of the statement.
    ifs: usize,
    /// Consecutive prefix operators.
    prefix_run: usize,
    /// The next tokens form a type (after `:`).
    type_position: bool,
    /// The last unit read had an error (reported): it stands in as `Poison`.
    unit_failed: bool,
}

impl<'t> Shaper<'t> {
    fn new(file: FileId, text: &'t str, raw: Vec<RawToken>) -> Shaper<'t> {
        Shaper {
            file,
            text,
            raw,
            position: 0,
            out: Vec::new(),
            module_doc: Doc::default(),
            diagnostics: Vec::new(),
            pending_newline: None,
            postfix_runs: vec![0],
            ifs: 0,
            prefix_run: 0,
            type_position: false,
            unit_failed: false,
        }
    }

    fn depth(&self) -> usize {
        self.postfix_runs.len() - 1
    }

    fn span(&self, start: usize, end: usize) -> Span {
        Span::new(self.file, start, end)
    }

    fn slice(&self, token: &RawToken) -> &'t str {
        self.text.get(token.start..token.end).unwrap_or("")
    }

    fn peek_kind(&self, offset: usize) -> Option<Result<Raw, LexError>> {
        self.raw.get(self.position + offset).map(|token| token.kind)
    }

    fn last_out(&self) -> Option<&Tok> {
        self.out.last().map(|(_, tok, _)| tok)
    }

    fn last_is_operand_end(&self) -> bool {
        matches!(
            self.last_out(),
            Some(Tok::Ident(_) | Tok::Number(..) | Tok::Str(_) | Tok::Unit(_) | Tok::Poison)
                | Some(Tok::Punct(Punct::RParen | Punct::RBracket))
                | Some(Tok::Keyword(Keyword::True | Keyword::False))
        )
    }

    /// Whether a pending newline ends the statement before the token `next`.
    fn newline_ends_statement(&self, next: &Tok) -> bool {
        use Punct::*;
        // `>` right after a unit closes a type (`vec3<m>`), it is no comparison.
        let closes_type = self.out.len() >= 2
            && matches!(self.last_out(), Some(Tok::Punct(Gt)))
            && matches!(self.out[self.out.len() - 2].1, Tok::Unit(_));
        // `*` right after `::` is a glob import, not a multiplication.
        let glob = self.out.len() >= 2
            && matches!(self.last_out(), Some(Tok::Punct(Star)))
            && matches!(self.out[self.out.len() - 2].1, Tok::Punct(ColonColon));
        let continues_after = match self.last_out() {
            None | Some(Tok::Sep) | Some(Tok::Doc(_)) => true,
            Some(Tok::Punct(Gt)) if closes_type => false,
            Some(Tok::Punct(Star)) if glob => false,
            Some(Tok::Punct(punct)) => !matches!(punct, RParen | RBracket | RBrace),
            Some(Tok::Keyword(keyword)) => !keyword.is_literal(),
            _ => false,
        };
        let continues_before = match next {
            Tok::Keyword(keyword) => matches!(
                keyword,
                Keyword::Then
                    | Keyword::Else
                    | Keyword::And
                    | Keyword::Or
                    | Keyword::Every
                    | Keyword::As
                    | Keyword::From
            ),
            Tok::Punct(punct) => matches!(
                punct,
                Plus | Minus
                    | Star
                    | Slash
                    | Caret
                    | EqEq
                    | NotEq
                    | Lt
                    | Le
                    | Gt
                    | Ge
                    | Dot
                    | DotDot
                    | Tilde
                    | RBrace
                    | RParen
                    | RBracket
                    | Comma
            ),
            _ => false,
        };
        !(continues_after || continues_before)
    }

    fn push(&mut self, start: usize, tok: Tok, end: usize) {
        if let Some(offset) = self.pending_newline.take()
            && self.newline_ends_statement(&tok)
        {
            self.out.push((offset, Tok::Sep, offset + 1));
            self.ifs = 0;
        }
        if matches!(tok, Tok::Sep) {
            self.ifs = 0;
        }
        self.out.push((start, tok, end));
    }

    fn report(&mut self, code: Code, message: &str, start: usize, end: usize, label: &str) {
        let span = self.span(start, end);
        self.diagnostics
            .push(Diagnostic::new(code, message, span, label));
    }

    fn run(&mut self) {
        while self.position < self.raw.len() {
            let token = self.raw[self.position];
            self.position += 1;
            let kind = match token.kind {
                Ok(kind) => kind,
                Err(error) => {
                    self.lex_error(error, token);
                    continue;
                }
            };
            match kind {
                Raw::Newline => {
                    if self.depth() == 0 && self.pending_newline.is_none() {
                        self.pending_newline = Some(token.start);
                    }
                }
                Raw::DocInner => self.inner_doc(token),
                Raw::DocOuter => self.outer_doc(token),
                Raw::LineComment | Raw::BlockComment => {}
                _ => self.significant(kind, token),
            }
        }
        if let Some((start, Tok::Doc(_), end)) = self.out.last().cloned() {
            self.dangling_doc(start, end);
        }
    }

    fn lex_error(&mut self, error: LexError, token: RawToken) {
        // A run of invalid characters is one diagnostic, not one per character.
        if error == LexError::Invalid
            && let Some((_, Tok::Error, last_end)) = self.out.last_mut()
            && *last_end == token.start
        {
            *last_end = token.end;
            if let Some(last) = self.diagnostics.last_mut()
                && last.code == Code::InvalidToken
                && let Some(label) = last.labels.first_mut()
                && label.span.end as usize == token.start
            {
                label.span.end = token.end as u32;
                label.message = "these characters start no token".to_string();
            }
            return;
        }
        let (code, message, label) = match error {
            LexError::Invalid => {
                let shown = self.slice(&token).chars().next().map(|c| format!("{c:?}"));
                let label = match shown {
                    Some(shown) => format!("{shown} starts no token"),
                    None => "this starts no token".to_string(),
                };
                (Code::InvalidToken, "invalid character", label)
            }
            LexError::UnterminatedString => (
                Code::UnterminatedString,
                "unterminated string",
                "this string has no closing `\"` on its line".to_string(),
            ),
            LexError::UnterminatedComment => (
                Code::UnterminatedComment,
                "unterminated block comment",
                "this `/*` is never closed".to_string(),
            ),
        };
        let end = if error == LexError::UnterminatedComment {
            token.start + 2
        } else {
            token.end
        };
        self.report(code, message, token.start, end, &label);
        // Invalid characters stay in the stream as one `Error` token so the parser recovers
        // around them; several in a row make one token.
        if error == LexError::Invalid {
            if let Some((_, Tok::Error, last_end)) = self.out.last_mut()
                && *last_end == token.start
            {
                *last_end = token.end;
                return;
            }
            self.push(token.start, Tok::Error, token.end);
        } else if error == LexError::UnterminatedString {
            self.push(token.start, Tok::Poison, token.end);
        }
    }

    fn inner_doc(&mut self, token: RawToken) {
        if self.out.is_empty() {
            let line = doc_line(self.slice(&token), 3);
            self.module_doc.lines.push(line);
        } else {
            let span = self.span(token.start, token.end);
            self.diagnostics.push(
                Diagnostic::new(Code::DanglingDoc, "`//!` after the first item", span, "this documents nothing")
                    .with_help("`//!` documents the file and must come before its first item; use `///` for the next item"),
            );
        }
    }

    fn outer_doc(&mut self, token: RawToken) {
        let line = doc_line(self.slice(&token), 3);
        self.push(token.start, Tok::Doc(line), token.end);
    }

    fn dangling_doc(&mut self, start: usize, end: usize) {
        while matches!(self.out.last(), Some((_, Tok::Doc(_), _))) {
            self.out.pop();
        }
        let span = self.span(start, end);
        self.diagnostics.push(
            Diagnostic::new(Code::DanglingDoc, "doc comment documents nothing", span, "nothing follows this comment")
                .with_help("put `///` comments directly before the item or statement they describe, or use `//`"),
        );
    }

    fn significant(&mut self, kind: Raw, token: RawToken) {
        let text = self.slice(&token);
        // A doc comment must be followed by something it documents.
        if matches!(kind, Raw::RBrace)
            && let Some((start, Tok::Doc(_), end)) = self.out.last().cloned()
        {
            self.dangling_doc(start, end);
        }
        if kind == Raw::Ident
            && Keyword::from_text(text).is_some_and(Keyword::starts_statement)
            && self.depth() > 0
        {
            // An unclosed bracket: end the statement here so the parser can recover.
            self.postfix_runs.truncate(1);
            if self.pending_newline.is_none() {
                self.pending_newline = Some(token.start);
            }
        }
        if matches!(kind, Raw::LBrace | Raw::RBrace) && self.depth() > 0 {
            self.postfix_runs.truncate(1);
        }
        if self.type_position {
            self.type_position = false;
            if let Some(unit) = self.type_unit(token) {
                self.push_unit(unit);
                return;
            }
        }
        match kind {
            Raw::Ident => self.word(token, text),
            Raw::Integer | Raw::Float => self.number(kind, token, text),
            Raw::Str => {
                let value = unescape(text);
                self.operand_token();
                self.push(token.start, Tok::Str(value), token.end);
            }
            // `;` ends a statement, except inside brackets where it separates matrix rows.
            Raw::Semi if self.depth() > 0 => {
                self.push(token.start, Tok::Punct(Punct::Semi), token.end)
            }
            Raw::Semi => self.push(token.start, Tok::Sep, token.end),
            _ => {
                if let Some(punct) = punct_of(kind) {
                    self.punct(kind, punct, token);
                }
            }
        }
    }

    /// Push a unit token, or `Poison` if reading it failed (so no silent default unit).
    fn push_unit(&mut self, unit: UnitExpr) {
        let (start, end) = (unit.span.start as usize, unit.span.end as usize);
        let tok = if std::mem::take(&mut self.unit_failed) {
            Tok::Poison
        } else {
            Tok::Unit(unit)
        };
        self.push(start, tok, end);
    }

    fn operand_token(&mut self) {
        self.prefix_run = 0;
        if let Some(run) = self.postfix_runs.last_mut() {
            // An operand right after `.` continues a chain; otherwise it starts one.
            if !matches!(self.out.last(), Some((_, Tok::Punct(Punct::Dot), _))) {
                *run = 0;
            }
        }
    }

    fn word(&mut self, token: RawToken, text: &str) {
        if let Some(keyword) = Keyword::from_text(text) {
            let prefix = keyword == Keyword::Not;
            if keyword == Keyword::If {
                self.ifs += 1;
            }
            if prefix {
                self.prefix_run += 1;
            } else {
                self.prefix_run = 0;
            }
            if let Some(run) = self.postfix_runs.last_mut() {
                *run = 0;
            }
            self.push(token.start, Tok::Keyword(keyword), token.end);
            self.check_nesting(token.start, token.end);
            return;
        }
        // `2 m/s`, `[1, 2] m`, `f(x) kg`: a name right after a literal or a closing bracket is
        // the start of a unit.
        if self.pending_newline.is_none()
            && matches!(
                self.last_out(),
                Some(Tok::Number(..)) | Some(Tok::Punct(Punct::RParen | Punct::RBracket))
            )
        {
            self.position -= 1;
            if let Some(unit) = self.unit(false) {
                self.push_unit(unit);
                return;
            }
            self.position += 1;
        }
        self.operand_token();
        self.push(token.start, Tok::Ident(text.to_string()), token.end);
        // `vec3<` after `:` opens a shaped type whose element unit follows.
        if self.out.len() >= 2
            && matches!(self.out[self.out.len() - 2].1, Tok::Punct(Punct::Colon))
            && matches!(self.peek_kind(0), Some(Ok(Raw::Lt)))
        {
            let lt = self.raw[self.position];
            self.position += 1;
            self.push(lt.start, Tok::Punct(Punct::Lt), lt.end);
            self.type_position = true;
        }
    }

    fn number(&mut self, kind: Raw, token: RawToken, text: &str) {
        let digits: String = text.chars().filter(|c| *c != '_').collect();
        let value = digits.parse::<f64>().unwrap_or(f64::INFINITY);
        if !value.is_finite() {
            self.report(
                Code::InvalidNumber,
                "number out of range",
                token.start,
                token.end,
                "this is not a finite number",
            );
        }
        self.operand_token();
        let value = if value.is_finite() { value } else { 0.0 };
        self.push(
            token.start,
            Tok::Number(NumberLit {
                value,
                integer: kind == Raw::Integer,
            }),
            token.end,
        );
    }

    fn punct(&mut self, kind: Raw, punct: Punct, token: RawToken) {
        let operand_before = self.last_is_operand_end();
        match kind {
            Raw::LParen | Raw::LBracket => {
                if kind == Raw::LBracket
                    && operand_before
                    && let Some(run) = self.postfix_runs.last_mut()
                {
                    *run += 1;
                }
                self.prefix_run = 0;
                self.push(token.start, Tok::Punct(punct), token.end);
                self.postfix_runs.push(0);
            }
            Raw::RParen | Raw::RBracket => {
                if self.postfix_runs.len() > 1 {
                    self.postfix_runs.pop();
                }
                self.push(token.start, Tok::Punct(punct), token.end);
            }
            Raw::Dot if operand_before => {
                if let Some(run) = self.postfix_runs.last_mut() {
                    *run += 1;
                }
                self.push(token.start, Tok::Punct(punct), token.end);
            }
            Raw::Minus | Raw::Plus if !operand_before => {
                self.prefix_run += 1;
                self.push(token.start, Tok::Punct(punct), token.end);
            }
            _ => {
                self.prefix_run = 0;
                if let Some(run) = self.postfix_runs.last_mut() {
                    *run = 0;
                }
                self.push(token.start, Tok::Punct(punct), token.end);
                if kind == Raw::Colon {
                    self.type_position = true;
                }
            }
        }
        if matches!(kind, Raw::LBrace | Raw::RBrace) {
            self.ifs = 0;
        }
        self.check_nesting(token.start, token.end);
    }

    fn nesting(&self) -> usize {
        self.depth() + self.ifs + self.prefix_run + self.postfix_runs.last().copied().unwrap_or(0)
    }

    /// Past the limit: report once, swallow the rest of the statement, stand a `Poison` in.
    fn check_nesting(&mut self, start: usize, end: usize) {
        if self.nesting() <= MAX_NESTING {
            return;
        }
        self.diagnostics.push(
            Diagnostic::new(
                Code::NestingTooDeep,
                "expression nested too deeply",
                self.span(start, end),
                format!("nesting exceeds {MAX_NESTING} levels here"),
            )
            .with_help("split the expression into `let` bindings"),
        );
        // Drop what was emitted of the statement after the last `=` or separator-ish token,
        // so that the statement reads `target = <poison>`.
        let mut cut = self.out.len();
        while cut > 0 {
            match &self.out[cut - 1].1 {
                Tok::Sep
                | Tok::Keyword(Keyword::When)
                | Tok::Punct(
                    Punct::Assign
                    | Punct::LBrace
                    | Punct::RBrace
                    | Punct::Comma
                    | Punct::Colon
                    | Punct::Tilde,
                ) if self.depth_at(cut) == 0 => {
                    break;
                }
                _ => cut -= 1,
            }
        }
        let poison_start = self
            .out
            .get(cut)
            .map(|(start, _, _)| *start)
            .unwrap_or(start);
        self.out.truncate(cut);
        let mut depth = 0usize;
        let mut poison_end = end;
        while self.position < self.raw.len() {
            let token = self.raw[self.position];
            match token.kind {
                Ok(Raw::LParen | Raw::LBracket) => depth += 1,
                Ok(Raw::RParen | Raw::RBracket) => depth = depth.saturating_sub(1),
                Ok(Raw::Newline | Raw::Semi | Raw::RBrace) if depth == 0 => break,
                Ok(Raw::LBrace) => break,
                _ => {}
            }
            poison_end = token.end;
            self.position += 1;
        }
        self.postfix_runs.truncate(1);
        if let Some(run) = self.postfix_runs.last_mut() {
            *run = 0;
        }
        self.ifs = 0;
        self.prefix_run = 0;
        self.out
            .push((poison_start, Tok::Poison, poison_end.max(poison_start)));
    }

    /// Bracket depth just before output token `index` (recomputed; only used on the rare
    /// limit path).
    fn depth_at(&self, index: usize) -> usize {
        let mut depth = 0usize;
        for (_, tok, _) in &self.out[..index.saturating_sub(1)] {
            match tok {
                Tok::Punct(Punct::LParen | Punct::LBracket) => depth += 1,
                Tok::Punct(Punct::RParen | Punct::RBracket) => depth = depth.saturating_sub(1),
                Tok::Sep | Tok::Punct(Punct::LBrace | Punct::RBrace) => depth = 0,
                _ => {}
            }
        }
        depth
    }

    /// A unit in type position starts at `token` (already consumed): `m/s`, `1`, `U`, or
    /// the element unit inside `vec3<…>`. Not a unit when the name is followed by `<`.
    fn type_unit(&mut self, token: RawToken) -> Option<UnitExpr> {
        let starts_unit = match token.kind {
            Ok(Raw::Ident) => {
                !is_keyword(self.slice(&token)) && !matches!(self.peek_kind(0), Some(Ok(Raw::Lt)))
            }
            Ok(Raw::Integer) => true,
            Ok(Raw::LParen) => true,
            _ => false,
        };
        if !starts_unit {
            return None;
        }
        self.position -= 1;
        let unit = self.unit(true);
        if unit.is_none() {
            self.position += 1;
        }
        unit
    }

    /// Parse a unit at the current raw position. `in_type` allows `1` and parentheses
    /// anywhere; after a number only names, `*`, `/`, `^` and groups after `/` and `*`
    /// (tried, and given up if they are not units) take part.
    fn unit(&mut self, in_type: bool) -> Option<UnitExpr> {
        let start_position = self.position;
        let mut parser = UnitParser {
            shaper: self,
            in_type,
            errors: Vec::new(),
            depth: 0,
        };
        let parsed = parser.product();
        let errors = std::mem::take(&mut parser.errors);
        match parsed {
            Some((factors, start, end)) => {
                self.unit_failed = !errors.is_empty();
                self.diagnostics.extend(errors);
                Some(UnitExpr {
                    factors,
                    span: self.span(start, end),
                })
            }
            None => {
                self.position = start_position;
                None
            }
        }
    }
}

/// Recursive descent over raw tokens for units.
struct UnitParser<'s, 't> {
    shaper: &'s mut Shaper<'t>,
    in_type: bool,
    errors: Vec<Diagnostic>,
    /// Open parentheses: bounded, since the parser recurses on them.
    depth: usize,
}

type Factors = (Vec<UnitFactor>, usize, usize);

impl UnitParser<'_, '_> {
    fn peek(&self, offset: usize) -> Option<RawToken> {
        self.shaper.raw.get(self.shaper.position + offset).copied()
    }

    fn error(&mut self, start: usize, end: usize, label: &str) {
        let span = self.shaper.span(start, end);
        self.errors.push(
            Diagnostic::new(
                Code::InvalidUnitSyntax,
                "invalid unit expression",
                span,
                label,
            )
            .with_help("units look like `m/s^2`, `kg*m^2`, `m^(1/2)` or `s^-1`"),
        );
    }

    /// Whether the operator `op` and the token after it continue a unit that ends at
    /// `end`. After a number a unit is written without spaces (`9.81 m/s^2`), so a space
    /// before or after `*`, `/` or `^` ends it and the operator is arithmetic: `1 Hz * time`
    /// multiplies by `time`. In type position spaces may stay (`: kg * m^2`).
    fn continues(&self, end: usize, op: RawToken) -> bool {
        self.in_type || (op.start == end && self.peek(1).is_some_and(|next| next.start == op.end))
    }

    /// product := power (('*' | '/') power)*
    fn product(&mut self) -> Option<Factors> {
        let (mut factors, start, mut end) = self.power()?;
        while let Some(op) = self.peek(0) {
            let divide = match op.kind {
                Ok(Raw::Star) => false,
                Ok(Raw::Slash) => true,
                _ => break,
            };
            if !self.continues(end, op) {
                break;
            }
            let saved = self.shaper.position;
            let saved_errors = self.errors.len();
            self.shaper.position += 1;
            match self.power() {
                Some((mut more, _, more_end)) => {
                    if divide {
                        for factor in &mut more {
                            factor.exp_num = -factor.exp_num;
                        }
                    }
                    factors.extend(more);
                    end = more_end;
                }
                None => {
                    // `2 m / t2` where `t2` is no unit start: the operator is arithmetic.
                    self.shaper.position = saved;
                    self.errors.truncate(saved_errors);
                    break;
                }
            }
        }
        Some((factors, start, end))
    }

    /// power := atom ('^' exponent)?
    fn power(&mut self) -> Option<Factors> {
        let (mut factors, start, mut end) = self.atom()?;
        if let Some(caret) = self
            .peek(0)
            .filter(|token| token.kind == Ok(Raw::Caret) && self.continues(end, *token))
        {
            self.shaper.position += 1;
            match self.exponent() {
                Some((num, den, exp_end)) => {
                    for factor in &mut factors {
                        let scaled = factor
                            .exp_num
                            .checked_mul(num)
                            .zip(factor.exp_den.checked_mul(den))
                            .map(|(n, d)| reduce(n, d));
                        match scaled {
                            Some((n, d)) => {
                                factor.exp_num = n;
                                factor.exp_den = d;
                            }
                            None => self.error(caret.start, exp_end, "exponent too large"),
                        }
                    }
                    end = exp_end;
                }
                None => {
                    if self.in_type {
                        self.error(
                            caret.start,
                            caret.end,
                            "`^` must be followed by an integer or `(p/q)`",
                        );
                    } else {
                        // `2 m^x`: leave `^` to the expression grammar (a checked power).
                        self.shaper.position -= 1;
                    }
                }
            }
        }
        Some((factors, start, end))
    }

    /// atom := name | '1' (types) | '(' product ')'
    fn atom(&mut self) -> Option<Factors> {
        let token = self.peek(0)?;
        match token.kind {
            Ok(Raw::Ident) => {
                let text = self.shaper.slice(&token);
                if is_keyword(text) {
                    return None;
                }
                // `1 s * qmul(a, b)`, `2 m * body.pos`, `3 m * v[2]`: a call, a field or an
                // index, not a unit factor.
                if !self.in_type
                    && matches!(
                        self.peek(1).map(|next| next.kind),
                        Some(Ok(Raw::LParen | Raw::Dot | Raw::LBracket))
                    )
                {
                    return None;
                }
                self.shaper.position += 1;
                let name = Ident {
                    name: text.to_string(),
                    span: self.shaper.span(token.start, token.end),
                };
                Some((
                    vec![UnitFactor {
                        name,
                        exp_num: 1,
                        exp_den: 1,
                    }],
                    token.start,
                    token.end,
                ))
            }
            Ok(Raw::Integer) if self.in_type && self.shaper.slice(&token) == "1" => {
                self.shaper.position += 1;
                Some((Vec::new(), token.start, token.end))
            }
            Ok(Raw::LParen)
                if self.in_type || self.shaper.position > 0 && self.after_operator() =>
            {
                if self.depth >= 16 {
                    self.error(token.start, token.end, "unit parentheses nested too deeply");
                    return None;
                }
                let saved = self.shaper.position;
                self.shaper.position += 1;
                self.depth += 1;
                let inner = self.product();
                self.depth -= 1;
                match (inner, self.peek(0)) {
                    (Some((factors, _, _)), Some(close)) if close.kind == Ok(Raw::RParen) => {
                        self.shaper.position += 1;
                        Some((factors, token.start, close.end))
                    }
                    _ => {
                        self.shaper.position = saved;
                        None
                    }
                }
            }
            _ => None,
        }
    }

    fn after_operator(&self) -> bool {
        matches!(
            self.shaper
                .raw
                .get(self.shaper.position.wrapping_sub(1))
                .map(|token| token.kind),
            Some(Ok(Raw::Star | Raw::Slash))
        )
    }

    /// exponent := '-'? int | '(' '-'? int ('/' int)? ')'
    fn exponent(&mut self) -> Option<(i64, i64, usize)> {
        let first = self.peek(0)?;
        if first.kind == Ok(Raw::LParen) {
            let mut offset = 1;
            let negative = self.peek(offset).map(|token| token.kind) == Some(Ok(Raw::Minus));
            if negative {
                offset += 1;
            }
            let num = self.integer_at(offset)?;
            offset += 1;
            let mut den = 1;
            if self.peek(offset).map(|token| token.kind) == Some(Ok(Raw::Slash)) {
                den = self.integer_at(offset + 1)?;
                offset += 2;
            }
            let close = self.peek(offset)?;
            if close.kind != Ok(Raw::RParen) {
                return None;
            }
            self.shaper.position += offset + 1;
            if den == 0 {
                self.error(first.start, close.end, "zero denominator in exponent");
                return Some((0, 1, close.end));
            }
            let (num, den) = reduce(if negative { -num } else { num }, den);
            return Some((num, den, close.end));
        }
        let negative = first.kind == Ok(Raw::Minus);
        let offset = usize::from(negative);
        let num = self.integer_at(offset)?;
        let last = self.peek(offset)?;
        self.shaper.position += offset + 1;
        Some((if negative { -num } else { num }, 1, last.end))
    }

    fn integer_at(&mut self, offset: usize) -> Option<i64> {
        let token = self.peek(offset)?;
        if token.kind != Ok(Raw::Integer) {
            return None;
        }
        let text: String = self
            .shaper
            .slice(&token)
            .chars()
            .filter(|c| *c != '_')
            .collect();
        match text.parse::<i64>() {
            Ok(value) if value <= 1_000_000 => Some(value),
            _ => {
                self.error(token.start, token.end, "exponent too large");
                Some(1)
            }
        }
    }
}

fn reduce(num: i64, den: i64) -> (i64, i64) {
    fn gcd(a: i64, b: i64) -> i64 {
        if b == 0 { a.abs() } else { gcd(b, a % b) }
    }
    let divisor = gcd(num, den).max(1);
    let (num, den) = (num / divisor, den / divisor);
    if den < 0 { (-num, -den) } else { (num, den) }
}

/// The text of a doc comment line without its marker and one leading space.
fn doc_line(text: &str, marker: usize) -> String {
    let body = text.get(marker..).unwrap_or("");
    body.strip_prefix(' ')
        .unwrap_or(body)
        .trim_end()
        .to_string()
}

/// Process the escapes of a string literal (`\"`, `\\`, `\n`, `\t`); the quotes are removed.
fn unescape(literal: &str) -> String {
    let inner = literal.strip_prefix('"').unwrap_or(literal);
    let inner = inner.strip_suffix('"').unwrap_or(inner);
    let mut out = String::with_capacity(inner.len());
    let mut chars = inner.chars();
    while let Some(c) = chars.next() {
        if c == '\\' {
            match chars.next() {
                Some('n') => out.push('\n'),
                Some('t') => out.push('\t'),
                Some(other) => out.push(other),
                None => {}
            }
        } else {
            out.push(c);
        }
    }
    out
}
