//! Rendering diagnostics: miette for terminals, JSON for tools.

use std::fmt;

use miette::{GraphicalReportHandler, GraphicalTheme, LabeledSpan, NamedSource, SourceSpan};
use serde::Serialize;

use crate::base::{Diagnostic, FileId, LineCol, Severity, SourceMap, Span};

/// A diagnostic in the form miette renders: labels in one file, other files as related
/// reports.
#[derive(Debug)]
struct Report {
    message: String,
    code: String,
    severity: miette::Severity,
    source: NamedSource<std::sync::Arc<str>>,
    labels: Vec<LabeledSpan>,
    help: Option<String>,
    related: Vec<Report>,
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Report {}

impl miette::Diagnostic for Report {
    fn code<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        if self.code.is_empty() {
            None
        } else {
            Some(Box::new(&self.code))
        }
    }
    fn severity(&self) -> Option<miette::Severity> {
        Some(self.severity)
    }
    fn help<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        self.help
            .as_ref()
            .map(|help| Box::new(help) as Box<dyn fmt::Display>)
    }
    fn source_code(&self) -> Option<&dyn miette::SourceCode> {
        Some(&self.source)
    }
    fn labels(&self) -> Option<Box<dyn Iterator<Item = LabeledSpan> + '_>> {
        Some(Box::new(self.labels.iter().cloned()))
    }
    fn related<'a>(&'a self) -> Option<Box<dyn Iterator<Item = &'a dyn miette::Diagnostic> + 'a>> {
        if self.related.is_empty() {
            return None;
        }
        Some(Box::new(
            self.related
                .iter()
                .map(|report| report as &dyn miette::Diagnostic),
        ))
    }
}

/// The file's text, shared: 50 000 diagnostics on one big file must not copy it 50 000 times.
fn named_source(sources: &SourceMap, file: FileId) -> NamedSource<std::sync::Arc<str>> {
    match sources.get(file) {
        Some(source) => NamedSource::new(source.name.clone(), source.text.clone()),
        None => NamedSource::new("<unknown>", std::sync::Arc::from("")),
    }
}

/// Lines longer than this are not shown as snippets (the renderer cannot lay them out);
/// the diagnostic names the position instead.
const MAX_SNIPPET_LINE: usize = 2_000;

fn line_too_long(sources: &SourceMap, span: Span) -> bool {
    let Some(file) = sources.get(span.file) else {
        return false;
    };
    let text = file.text.as_bytes();
    let start = (span.start as usize).min(text.len());
    let line_start = text[..start]
        .iter()
        .rposition(|byte| *byte == b'\n')
        .map_or(0, |index| index + 1);
    let line_end = text[start..]
        .iter()
        .position(|byte| *byte == b'\n')
        .map_or(text.len(), |index| start + index);
    line_end - line_start > MAX_SNIPPET_LINE
}

/// "file:line:column" (one-based), for diagnostics shown without a snippet.
fn position(sources: &SourceMap, span: Span) -> String {
    match sources.get(span.file) {
        Some(file) => {
            let at = file.line_col(span.start);
            format!("{}:{}:{}", file.name, at.line + 1, at.column + 1)
        }
        None => String::new(),
    }
}

fn source_span(sources: &SourceMap, span: Span) -> SourceSpan {
    let length = sources
        .get(span.file)
        .map(|file| file.text.len())
        .unwrap_or(0);
    let start = (span.start as usize).min(length);
    let end = (span.end as usize).clamp(start, length);
    SourceSpan::new(start.into(), end - start)
}

fn to_report(sources: &SourceMap, diagnostic: &Diagnostic) -> Report {
    let file = diagnostic.span().file;
    if diagnostic
        .labels
        .iter()
        .any(|label| line_too_long(sources, label.span))
    {
        return plain_report(sources, diagnostic);
    }
    let mut labels = Vec::new();
    let mut related = Vec::new();
    for label in &diagnostic.labels {
        let text = if label.message.is_empty() {
            None
        } else {
            Some(label.message.clone())
        };
        if label.span.file == file {
            let span = source_span(sources, label.span);
            labels.push(if label.primary {
                LabeledSpan::new_primary_with_span(text, span)
            } else {
                LabeledSpan::new_with_span(text, span)
            });
        } else {
            let span = source_span(sources, label.span);
            related.push(Report {
                message: label.message.clone(),
                code: String::new(),
                severity: miette::Severity::Advice,
                source: named_source(sources, label.span.file),
                labels: vec![LabeledSpan::new_with_span(None, span)],
                help: None,
                related: Vec::new(),
            });
        }
    }
    let mut help_lines: Vec<String> = diagnostic
        .notes
        .iter()
        .map(|note| format!("note: {note}"))
        .collect();
    if let Some(help) = &diagnostic.help {
        help_lines.push(help.clone());
    }
    Report {
        message: diagnostic.message.clone(),
        code: diagnostic.code.as_str().to_string(),
        severity: match diagnostic.severity {
            Severity::Error => miette::Severity::Error,
            Severity::Warning => miette::Severity::Warning,
        },
        source: named_source(sources, file),
        labels,
        help: if help_lines.is_empty() {
            None
        } else {
            Some(help_lines.join("\n"))
        },
        related,
    }
}

/// A report without a snippet: the message with the position of each label.
fn plain_report(sources: &SourceMap, diagnostic: &Diagnostic) -> Report {
    let mut help_lines: Vec<String> = diagnostic
        .labels
        .iter()
        .map(|label| format!("at {}: {}", position(sources, label.span), label.message))
        .collect();
    help_lines.extend(diagnostic.notes.iter().map(|note| format!("note: {note}")));
    help_lines.extend(diagnostic.help.clone());
    Report {
        message: diagnostic.message.clone(),
        code: diagnostic.code.as_str().to_string(),
        severity: match diagnostic.severity {
            Severity::Error => miette::Severity::Error,
            Severity::Warning => miette::Severity::Warning,
        },
        source: NamedSource::new("", std::sync::Arc::from("")),
        labels: Vec::new(),
        help: Some(help_lines.join("\n")),
        related: Vec::new(),
    }
}

/// Render diagnostics for a terminal without colour, at a fixed width.
pub fn render_human(sources: &SourceMap, diagnostics: &[Diagnostic], width: usize) -> String {
    let handler = GraphicalReportHandler::new_themed(GraphicalTheme::unicode_nocolor())
        .with_width(width)
        .with_links(false);
    let mut out = String::new();
    for diagnostic in diagnostics {
        let report = to_report(sources, diagnostic);
        // The renderer is a dependency: should it ever panic on odd input, print the
        // diagnostic plainly rather than crash.
        let mut rendered = String::new();
        let ok = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            handler.render_report(&mut rendered, &report).is_ok()
        }))
        .unwrap_or(false);
        if ok {
            out.push_str(&rendered);
        } else {
            out.push_str(&format!(
                "{}: {}\n",
                diagnostic.code.as_str(),
                diagnostic.message
            ));
        }
    }
    out
}

#[derive(Serialize)]
struct JsonRange {
    start: LineCol,
    end: LineCol,
}

#[derive(Serialize)]
struct JsonLabel {
    file: String,
    byte_start: u32,
    byte_end: u32,
    range: JsonRange,
    message: String,
    primary: bool,
}

#[derive(Serialize)]
struct JsonDiagnostic {
    code: &'static str,
    severity: Severity,
    message: String,
    file: String,
    byte_start: u32,
    byte_end: u32,
    range: JsonRange,
    labels: Vec<JsonLabel>,
    notes: Vec<String>,
    help: Option<String>,
}

fn json_label(sources: &SourceMap, span: Span) -> (String, JsonRange) {
    match sources.get(span.file) {
        Some(file) => (
            file.name.clone(),
            JsonRange {
                start: file.line_col(span.start),
                end: file.line_col(span.end),
            },
        ),
        None => (
            String::new(),
            JsonRange {
                start: LineCol { line: 0, column: 0 },
                end: LineCol { line: 0, column: 0 },
            },
        ),
    }
}

/// Every diagnostic as one JSON document `{"diagnostics": [...]}`; lines and columns are
/// zero-based, columns count bytes.
pub fn render_json(sources: &SourceMap, diagnostics: &[Diagnostic]) -> String {
    let list: Vec<JsonDiagnostic> = diagnostics
        .iter()
        .map(|diagnostic| {
            let span = diagnostic.span();
            let (file, range) = json_label(sources, span);
            JsonDiagnostic {
                code: diagnostic.code.as_str(),
                severity: diagnostic.severity,
                message: diagnostic.message.clone(),
                file,
                byte_start: span.start,
                byte_end: span.end,
                range,
                labels: diagnostic
                    .labels
                    .iter()
                    .map(|label| {
                        let (file, range) = json_label(sources, label.span);
                        JsonLabel {
                            file,
                            byte_start: label.span.start,
                            byte_end: label.span.end,
                            range,
                            message: label.message.clone(),
                            primary: label.primary,
                        }
                    })
                    .collect(),
                notes: diagnostic.notes.clone(),
                help: diagnostic.help.clone(),
            }
        })
        .collect();
    serde_json::to_string_pretty(&serde_json::json!({ "diagnostics": list }))
        .unwrap_or_else(|_| "{\"diagnostics\": []}".to_string())
}
