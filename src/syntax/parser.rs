//! The only door to the generated lalrpop parser: nothing else names its types.

use lalrpop_util::{ErrorRecovery, ParseError, lalrpop_mod};

use super::ast;
use super::lexer::{Keyword, Punct, Tok};
use crate::base::suggest::closest;
use crate::base::{Code, Diagnostic, FileId, Span};

lalrpop_mod!(
    #[allow(
        clippy::all,
        clippy::pedantic,
        clippy::unwrap_used,
        unused_parens,
        unused_imports,
        dead_code
    )]
    // generated code: lalrpop's output is not ours to lint (it copies the grammar's `use`s into every module)
    grammar,
    "/blk.rs"
);

/// Parse shaped tokens into items, recovering from syntax errors.
pub fn parse_tokens(
    file: FileId,
    tokens: Vec<(usize, Tok, usize)>,
    end_of_file: usize,
    diagnostics: &mut Vec<Diagnostic>,
) -> Vec<ast::Item> {
    let unclosed = unclosed_brackets(&tokens, end_of_file);
    let mut recovered: Vec<ErrorRecovery<usize, Tok, ()>> = Vec::new();
    let result =
        grammar::FileParser::new().parse(file, &mut recovered, tokens.into_iter().map(Ok::<_, ()>));
    let context = ErrorContext {
        file,
        end_of_file,
        unclosed: &unclosed,
    };
    for recovery in recovered {
        context.push(recovery.error, diagnostics);
    }
    match result {
        Ok(items) => items,
        Err(error) => {
            context.push(error, diagnostics);
            Vec::new()
        }
    }
}

/// Parse shaped tokens as exactly one expression (a `--set` value): anything more or less
/// is a diagnostic and no expression.
pub fn parse_expr_tokens(
    file: FileId,
    tokens: Vec<(usize, Tok, usize)>,
    end_of_file: usize,
    diagnostics: &mut Vec<Diagnostic>,
) -> Option<ast::Expr> {
    let unclosed = unclosed_brackets(&tokens, end_of_file);
    let mut recovered: Vec<ErrorRecovery<usize, Tok, ()>> = Vec::new();
    let result =
        grammar::ExprParser::new().parse(file, &mut recovered, tokens.into_iter().map(Ok::<_, ()>));
    let clean = recovered.is_empty();
    let context = ErrorContext {
        file,
        end_of_file,
        unclosed: &unclosed,
    };
    for recovery in recovered {
        context.push(recovery.error, diagnostics);
    }
    match result {
        Ok(expr) => clean.then_some(expr),
        Err(error) => {
            context.push(error, diagnostics);
            None
        }
    }
}

/// A bracket opened and not closed before its statement (or the file) ended.
struct Unclosed {
    /// The opening bracket's byte range.
    open: (usize, usize),
    /// Which one.
    bracket: Punct,
    /// Where its statement ended without closing it.
    ended: usize,
}

/// The brackets left open in `tokens`: `(` and `[` still open at the end of their
/// statement (where the lexer ended it), and any bracket still open at the end of the file.
fn unclosed_brackets(tokens: &[(usize, Tok, usize)], end_of_file: usize) -> Vec<Unclosed> {
    let mut open: Vec<(usize, usize, Punct)> = Vec::new();
    let mut unclosed = Vec::new();
    for (start, token, end) in tokens {
        match token {
            Tok::Punct(bracket @ (Punct::LParen | Punct::LBracket | Punct::LBrace)) => {
                open.push((*start, *end, *bracket));
            }
            Tok::Punct(close @ (Punct::RParen | Punct::RBracket | Punct::RBrace)) => {
                let opener = match close {
                    Punct::RParen => Punct::LParen,
                    Punct::RBracket => Punct::LBracket,
                    _ => Punct::LBrace,
                };
                if let Some(at) = open.iter().rposition(|(_, _, bracket)| *bracket == opener) {
                    // Whatever opened after it and is still open was left unclosed inside.
                    for (open_start, open_end, bracket) in open.drain(at..).skip(1) {
                        unclosed.push(Unclosed {
                            open: (open_start, open_end),
                            bracket,
                            ended: *start,
                        });
                    }
                }
            }
            Tok::Sep => {
                while let Some(&(open_start, open_end, bracket)) = open.last() {
                    if bracket == Punct::LBrace {
                        break;
                    }
                    open.pop();
                    unclosed.push(Unclosed {
                        open: (open_start, open_end),
                        bracket,
                        ended: *start,
                    });
                }
            }
            _ => {}
        }
    }
    for (open_start, open_end, bracket) in open {
        unclosed.push(Unclosed {
            open: (open_start, open_end),
            bracket,
            ended: end_of_file,
        });
    }
    unclosed
}

/// What a parse error is reported with: the file, its end, and the brackets left open.
struct ErrorContext<'u> {
    file: FileId,
    end_of_file: usize,
    unclosed: &'u [Unclosed],
}

impl ErrorContext<'_> {
    /// With a secondary label at the innermost bracket left open whose statement ended at
    /// or after `location`: an error there is most likely the missing close.
    fn with_unclosed(&self, diagnostic: Diagnostic, location: usize) -> Diagnostic {
        let innermost = self
            .unclosed
            .iter()
            .filter(|unclosed| unclosed.open.0 < location && location <= unclosed.ended)
            .max_by_key(|unclosed| unclosed.open.0);
        match innermost {
            Some(unclosed) => diagnostic.with_label(
                Span::new(self.file, unclosed.open.0, unclosed.open.1),
                format!("this `{}` is never closed", unclosed.bracket.text()),
            ),
            None => diagnostic,
        }
    }

    fn push(&self, error: ParseError<usize, Tok, ()>, diagnostics: &mut Vec<Diagnostic>) {
        let file = self.file;
        match error {
            ParseError::UnrecognizedToken {
                token: (start, token, end),
                expected,
            } => {
                // Invalid characters and poisoned statements were reported by the lexer.
                if matches!(token, Tok::Error | Tok::Poison) {
                    return;
                }
                let found = describe(&token);
                let span = Span::new(file, start, end);
                let mut diagnostic = Diagnostic::new(
                    Code::UnexpectedToken,
                    format!("unexpected {found}"),
                    span,
                    format!("unexpected {found}"),
                );
                if let Some(help) =
                    misspelled_keyword(&token, &expected).or_else(|| expected_help(&expected))
                {
                    diagnostic = diagnostic.with_help(help);
                }
                diagnostics.push(self.with_unclosed(diagnostic, start));
            }
            ParseError::UnrecognizedEof { location, expected } => {
                let span = Span::new(file, location.min(self.end_of_file), self.end_of_file);
                let mut diagnostic = Diagnostic::new(
                    Code::UnexpectedEof,
                    "unexpected end of file",
                    span,
                    "the file ends here",
                );
                if let Some(help) = expected_help(&expected) {
                    diagnostic = diagnostic.with_help(help);
                }
                diagnostics.push(self.with_unclosed(diagnostic, location));
            }
            ParseError::ExtraToken {
                token: (start, token, end),
            } => {
                let found = describe(&token);
                diagnostics.push(Diagnostic::new(
                    Code::UnexpectedToken,
                    format!("unexpected {found}"),
                    Span::new(file, start, end),
                    "nothing may follow here",
                ));
            }
            ParseError::InvalidToken { location } => {
                diagnostics.push(Diagnostic::new(
                    Code::InvalidToken,
                    "invalid token",
                    Span::new(file, location, location),
                    "here",
                ));
            }
            ParseError::User { .. } => {}
        }
    }
}

/// "did you mean `block`?" for a name where a keyword was expected and one is close to it.
fn misspelled_keyword(token: &Tok, expected: &[String]) -> Option<String> {
    let Tok::Ident(name) = token else {
        return None;
    };
    let keywords = expected
        .iter()
        .filter_map(|terminal| Keyword::from_text(terminal.trim_matches('"')))
        .map(Keyword::text);
    closest(name, keywords).map(|keyword| format!("did you mean `{keyword}`?"))
}

/// How a token is named in a message.
fn describe(token: &Tok) -> String {
    match token {
        Tok::Sep => "end of line".to_string(),
        Tok::Ident(name) => format!("name `{name}`"),
        Tok::Number(_) => "number".to_string(),
        Tok::Str(_) => "string".to_string(),
        Tok::Doc(_) => "doc comment".to_string(),
        Tok::Unit(_) => "unit".to_string(),
        Tok::Poison | Tok::Error => "invalid text".to_string(),
        Tok::Keyword(keyword) => format!("keyword `{}`", keyword.text()),
        Tok::Punct(punct) => format!("`{}`", punct.text()),
    }
}

/// "expected one of …", in terms a user knows, at most eight entries.
fn expected_help(expected: &[String]) -> Option<String> {
    let mut names: Vec<String> = expected
        .iter()
        .map(|terminal| match terminal.trim_matches('"') {
            "sep" => "end of line".to_string(),
            "ident" => "a name".to_string(),
            "number" => "a number".to_string(),
            "string" => "a string".to_string(),
            "doc" => "a doc comment".to_string(),
            "unit" => "a unit".to_string(),
            "poison" | "invalid" => String::new(),
            other => format!("`{other}`"),
        })
        .filter(|name| !name.is_empty())
        .collect();
    names.dedup();
    if names.is_empty() {
        return None;
    }
    if names.len() > 8 {
        names.truncate(8);
        names.push("…".to_string());
    }
    Some(format!("expected {}", names.join(", ")))
}
