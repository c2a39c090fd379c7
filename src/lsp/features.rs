//! The language features, as pure functions of one analysis: a request's position in,
//! protocol values out. No IO except writing the stdlib cache (through [`Files`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use tower_lsp_server::ls_types::{
    CompletionItem, CompletionItemKind, Diagnostic as LspDiagnostic, DiagnosticRelatedInformation,
    DiagnosticSeverity, DocumentSymbol, Hover, HoverContents, InlayHint, InlayHintKind,
    InlayHintLabel, Location, MarkupContent, MarkupKind, NumberOrString, ParameterInformation,
    ParameterLabel, Position, Range, SignatureHelp, SignatureInformation, SymbolKind, TextEdit,
    Uri,
};

use super::position::{Positions, offset_in, position_in, range_in};
use crate::base::{Diagnostic, FileId, Severity, SourceFile, SourceOrigin, Span};
use crate::check::types::show_ty;
use crate::front::Analysis;
use crate::resolve::hir::{BlockId, Def, ItemRef, LocalId, LocalKind, Program};
use crate::resolve::query;
use crate::syntax::lexer::{self, Tok};
use crate::units::UnitVar;

/// How files of an analysis become URIs: disk files by path, stdlib modules through a
/// read-only copy written once to a cache folder.
#[derive(Clone, Debug)]
pub struct Files {
    /// Where stdlib modules are written for go-to-definition.
    pub stdlib_dir: PathBuf,
}

impl Files {
    /// The URI of a loaded file.
    pub fn uri(&self, source: &SourceFile) -> Option<Uri> {
        match &source.origin {
            SourceOrigin::Path(path) => Uri::from_file_path(path),
            SourceOrigin::Stdlib(module) => Uri::from_file_path(self.stdlib_file(module)?),
            SourceOrigin::Memory => source.name.parse().ok(),
        }
    }

    /// The cached copy of a stdlib module, written (read-only) on first use.
    fn stdlib_file(&self, module: &str) -> Option<PathBuf> {
        let text = crate::resolve::stdlib::module(module)?;
        let path = self.stdlib_dir.join(format!("{module}.blk"));
        let current = std::fs::read_to_string(&path).is_ok_and(|existing| existing == text);
        if !current {
            std::fs::create_dir_all(&self.stdlib_dir).ok()?;
            if let Ok(metadata) = std::fs::metadata(&path) {
                let mut permissions = metadata.permissions();
                #[expect(
                    clippy::permissions_set_readonly_false,
                    reason = "our own stale cache file, made writable only to replace it"
                )]
                permissions.set_readonly(false);
                std::fs::set_permissions(&path, permissions).ok()?;
            }
            std::fs::write(&path, text).ok()?;
            let mut permissions = std::fs::metadata(&path).ok()?.permissions();
            permissions.set_readonly(true);
            std::fs::set_permissions(&path, permissions).ok()?;
        }
        Some(path)
    }
}

/// The default stdlib cache folder: `$XDG_CACHE_HOME/blk` or `~/.cache/blk`, one
/// sub-folder per version so an upgrade never serves an old text.
pub fn default_stdlib_dir() -> PathBuf {
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|home| Path::new(&home).join(".cache")))
        .unwrap_or_else(std::env::temp_dir);
    base.join("blk")
        .join(format!("stdlib-{}", env!("CARGO_PKG_VERSION")))
}

/// The protocol form of the diagnostics of `file`: the same code, message, notes and help
/// as `blk check`; every label with a message becomes related information.
pub fn diagnostics(analysis: &Analysis, files: &Files, file: FileId) -> Vec<LspDiagnostic> {
    let sources = analysis.sources();
    analysis
        .diagnostics
        .iter()
        .filter(|diagnostic| diagnostic.span().file == file)
        .filter_map(|diagnostic| {
            let source = sources.get(file)?;
            Some(convert_diagnostic(analysis, files, source, diagnostic))
        })
        .collect()
}

fn convert_diagnostic(
    analysis: &Analysis,
    files: &Files,
    source: &SourceFile,
    diagnostic: &Diagnostic,
) -> LspDiagnostic {
    let mut message = diagnostic.message.clone();
    for note in &diagnostic.notes {
        message.push_str("\nnote: ");
        message.push_str(note);
    }
    if let Some(help) = &diagnostic.help {
        message.push_str("\nhelp: ");
        message.push_str(help);
    }
    let related: Vec<DiagnosticRelatedInformation> = diagnostic
        .labels
        .iter()
        .filter(|label| !label.message.is_empty())
        .filter_map(|label| {
            let label_source = analysis.sources().get(label.span.file)?;
            Some(DiagnosticRelatedInformation {
                location: Location::new(
                    files.uri(label_source)?,
                    range_in(label_source, label.span),
                ),
                message: label.message.clone(),
            })
        })
        .collect();
    LspDiagnostic {
        range: range_in(source, diagnostic.span()),
        severity: Some(match diagnostic.severity {
            Severity::Error => DiagnosticSeverity::ERROR,
            Severity::Warning => DiagnosticSeverity::WARNING,
        }),
        code: Some(NumberOrString::String(diagnostic.code.as_str().to_string())),
        source: Some("blk".to_string()),
        message,
        related_information: (!related.is_empty()).then_some(related),
        ..LspDiagnostic::default()
    }
}

/// The type of a local as the checker knows it (lets inferred), in the block's unit names.
pub fn local_type(analysis: &Analysis, block: BlockId, local: LocalId) -> Option<String> {
    let ty = analysis
        .checked
        .block_types
        .get(block.index())?
        .locals
        .get(local.index())?
        .as_ref()?;
    let unit_params = &analysis.program.blocks.get(block.index())?.unit_params;
    let names = |var: UnitVar| {
        unit_params
            .get(var.0 as usize)
            .map_or_else(|| "?".to_string(), |param| param.name.clone())
    };
    Some(show_ty(ty, &names))
}

fn local_keyword(kind: LocalKind) -> &'static str {
    match kind {
        LocalKind::Param => "param",
        LocalKind::Input => "in",
        LocalKind::Output => "out",
        LocalKind::State => "state",
        LocalKind::Let => "let",
        LocalKind::LoopVar => "for",
    }
}

fn local_line(analysis: &Analysis, block: BlockId, local: LocalId) -> String {
    let declared = analysis.program.block(block).local(local);
    let ty = local_type(analysis, block, local).unwrap_or_else(|| "?".to_string());
    format!(
        "{} {}: {ty}",
        local_keyword(declared.kind),
        declared.name.name
    )
}

/// The signature of a block: its header, then its params and ports with their units.
pub fn block_signature(analysis: &Analysis, block: BlockId) -> String {
    let declared = analysis.program.block(block);
    let mut text = String::new();
    if declared.native {
        text.push_str("native ");
    }
    text.push_str("block ");
    text.push_str(&declared.name.name);
    if !declared.unit_params.is_empty() {
        let names: Vec<&str> = declared
            .unit_params
            .iter()
            .map(|param| param.name.as_str())
            .collect();
        text.push_str(&format!("<{}>", names.join(", ")));
    }
    for kind in [LocalKind::Param, LocalKind::Input, LocalKind::Output] {
        for (local, _) in declared.locals_of(kind) {
            text.push_str("\n    ");
            text.push_str(&local_line(analysis, block, local));
        }
    }
    text
}

fn markdown(code: &str, doc: &str) -> Hover {
    let mut value = format!("```blk\n{code}\n```");
    if !doc.is_empty() {
        value.push_str("\n\n");
        value.push_str(doc);
    }
    Hover {
        contents: HoverContents::Markup(MarkupContent {
            kind: MarkupKind::Markdown,
            value,
        }),
        range: None,
    }
}

/// The hover text of what is at `position` in `file`: a name, or a unit.
pub fn hover(analysis: &Analysis, file: FileId, position: Position) -> Option<Hover> {
    let source = analysis.sources().get(file)?;
    let offset = offset_in(source, position);
    let program = &analysis.program;
    let Some(found) = query::name_at(program, file, offset) else {
        return unit_hover(source, file, offset);
    };
    let mut hover = match found.def {
        Def::Item(ItemRef::Block(block)) => markdown(
            &block_signature(analysis, block),
            &program.block(block).doc.text(),
        ),
        Def::Item(ItemRef::Const(id)) => {
            let constant = program.consts.get(id.index())?;
            let ty = analysis
                .checked
                .const_types
                .get(id.index())
                .and_then(Option::as_ref)
                .map_or_else(|| "?".to_string(), |ty| show_ty(ty, &|_| "?".to_string()));
            markdown(
                &format!("const {}: {ty}", constant.name.name),
                &constant.doc.text(),
            )
        }
        Def::Item(ItemRef::Study(id)) => {
            let study = program.studies.get(id.index())?;
            let keyword = match study.kind {
                crate::syntax::ast::StudyKind::Sim => "sim",
                crate::syntax::ast::StudyKind::Dispersion => "dispersion",
            };
            markdown(&format!("{keyword} {}", study.name.name), &study.doc.text())
        }
        Def::Local(block, local) => {
            let owner = program.block(block);
            let declared = owner.local(local);
            let mut doc = format!("in block `{}`", owner.name.name);
            if !declared.doc.lines.is_empty() {
                doc.push_str("\n\n");
                doc.push_str(&declared.doc.text());
            }
            markdown(&local_line(analysis, block, local), &doc)
        }
        Def::Instance(block, instance) => {
            let declared = program.block(block).instances.get(instance.index())?;
            let code = format!("{} = {}(…)", declared.name.name, declared.block_name.name);
            let mut doc = declared.doc.text();
            if let Some(child) = declared.block {
                if !doc.is_empty() {
                    doc.push_str("\n\n");
                }
                doc.push_str(&format!(
                    "```blk\n{}\n```",
                    block_signature(analysis, child)
                ));
            }
            markdown(&code, &doc)
        }
        Def::Builtin(builtin) => markdown(
            crate::check::builtins::signature(builtin),
            &format!("built-in: {}", builtin.doc()),
        ),
    };
    hover.range = Some(range_in(source, found.span));
    Some(hover)
}

/// Hover over a unit name: what it is and its value in SI.
fn unit_hover(source: &SourceFile, file: FileId, offset: u32) -> Option<Hover> {
    let lexed = lexer::lex(file, &source.text);
    let unit = lexed
        .tokens
        .iter()
        .find_map(|(start, token, end)| match token {
            Tok::Unit(unit) if (*start as u32) <= offset && offset <= *end as u32 => Some(unit),
            _ => None,
        })?;
    let factor = unit
        .factors
        .iter()
        .find(|factor| factor.name.span.start <= offset && offset <= factor.name.span.end)?;
    let name = &factor.name.name;
    let info = crate::units::lookup(name).ok()?;
    // An entry by its name, else a prefixed one (`µs`: a prefix on `s`).
    let description = crate::units::catalog()
        .find(|entry| entry.name == name.as_str())
        .map(|entry| entry.description.to_string())
        .or_else(|| {
            crate::units::catalog()
                .filter(|entry| entry.takes_prefixes && name.len() > entry.name.len())
                .filter(|entry| name.ends_with(entry.name))
                .max_by_key(|entry| entry.name.len())
                .map(|entry| {
                    let prefix = &name[..name.len() - entry.name.len()];
                    format!("`{prefix}` × {}", entry.description)
                })
        });
    let si = info.dimension.describe();
    let mut doc = format!("1 {name} = {} {si}", info.scale);
    if let Some(description) = description {
        doc = format!("{description}\n\n{doc}");
    }
    let mut hover = markdown(&format!("unit {name}"), &doc);
    hover.range = Some(range_in(source, factor.name.span));
    Some(hover)
}

/// Where the name at `position` is declared.
pub fn definition(
    analysis: &Analysis,
    files: &Files,
    file: FileId,
    position: Position,
) -> Option<Location> {
    let source = analysis.sources().get(file)?;
    let found = query::name_at(&analysis.program, file, offset_in(source, position))?;
    let span = query::declaration_span(&analysis.program, found.def)?;
    location(analysis, files, span)
}

fn location(analysis: &Analysis, files: &Files, span: Span) -> Option<Location> {
    let source = analysis.sources().get(span.file)?;
    Some(Location::new(files.uri(source)?, range_in(source, span)))
}

/// A definition named independently of one analysis: the declaring file's name and the
/// offset of the declaration, so that analyses of different roots can be matched.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct DefKey {
    file: String,
    start: u32,
}

/// The definition at `position`, with the span of the name there.
pub fn def_key_at(analysis: &Analysis, file: FileId, position: Position) -> Option<(DefKey, Span)> {
    let source = analysis.sources().get(file)?;
    let found = query::name_at(&analysis.program, file, offset_in(source, position))?;
    let span = query::declaration_span(&analysis.program, found.def)?;
    let declaring = analysis.sources().get(span.file)?;
    Some((
        DefKey {
            file: declaring.name.clone(),
            start: span.start,
        },
        found.span,
    ))
}

/// True when a definition lies in the read-only stdlib.
pub fn is_stdlib(analysis: &Analysis, file: FileId, position: Position) -> bool {
    let Some(source) = analysis.sources().get(file) else {
        return false;
    };
    query::name_at(&analysis.program, file, offset_in(source, position))
        .and_then(|found| query::declaration_span(&analysis.program, found.def))
        .and_then(|span| analysis.sources().get(span.file))
        .is_some_and(|declaring| matches!(declaring.origin, SourceOrigin::Stdlib(_)))
}

/// Every place (declaration first) that names the definition `key` in one analysis.
pub fn occurrences(analysis: &Analysis, files: &Files, key: &DefKey) -> Vec<Location> {
    let program = &analysis.program;
    let Some((declaration, def)) = query::declarations(program).find(|(span, _)| {
        span.start == key.start
            && analysis
                .sources()
                .get(span.file)
                .is_some_and(|source| source.name == key.file)
    }) else {
        return Vec::new();
    };
    std::iter::once(declaration)
        .chain(query::uses_of(program, def))
        .filter_map(|span| location(analysis, files, span))
        .collect()
}

/// Rename edits from the occurrences found in every analysis, each place once.
pub fn rename_edits(
    occurrences: impl IntoIterator<Item = Location>,
    new_name: &str,
) -> BTreeMap<String, (Uri, Vec<TextEdit>)> {
    let mut edits: BTreeMap<String, (Uri, Vec<TextEdit>)> = BTreeMap::new();
    for found in occurrences {
        let entry = edits
            .entry(found.uri.as_str().to_string())
            .or_insert_with(|| (found.uri.clone(), Vec::new()));
        if !entry.1.iter().any(|edit| edit.range == found.range) {
            entry
                .1
                .push(TextEdit::new(found.range, new_name.to_string()));
        }
    }
    for (_, list) in edits.values_mut() {
        list.sort_by_key(|edit| (edit.range.start.line, edit.range.start.character));
    }
    edits
}

/// True when `name` can be a block, port, param or let name.
pub fn is_valid_name(name: &str) -> bool {
    let lexed = lexer::lex(FileId(0), name);
    lexed.diagnostics.is_empty()
        && lexed.comments.is_empty()
        && matches!(lexed.tokens.as_slice(), [(0, Tok::Ident(word), end)] if *end == name.len() && word == name)
}

fn enclosing_block(program: &Program, file: FileId, offset: u32) -> Option<BlockId> {
    program
        .blocks
        .iter()
        .enumerate()
        .filter(|(_, block)| {
            block.file == file && block.span.start <= offset && offset <= block.span.end
        })
        .min_by_key(|(_, block)| block.span.len())
        .map(|(index, _)| BlockId(index as u32))
}

/// An open instantiation `Name(…` around the cursor: the block, and how many commas
/// precede the cursor at its level (the active argument).
struct OpenCall {
    block: BlockId,
    commas: usize,
    in_value: bool,
}

fn open_call(program: &Program, file: FileId, before: &str) -> Option<OpenCall> {
    let mut depth = 0usize;
    let mut commas = 0usize;
    let mut in_value = false;
    for (index, character) in before.char_indices().rev() {
        match character {
            ')' | ']' => depth += 1,
            '[' if depth > 0 => depth -= 1,
            '(' if depth > 0 => depth -= 1,
            '(' => {
                let name = trailing_word(before[..index].trim_end());
                let scope = program.scopes.get(file.0 as usize)?;
                return match scope.get(name)? {
                    ItemRef::Block(block) => Some(OpenCall {
                        block,
                        commas,
                        in_value,
                    }),
                    _ => None,
                };
            }
            ',' if depth == 0 => {
                commas += 1;
            }
            '=' if depth == 0 && commas == 0 => in_value = true,
            '{' | '}' | '[' => return None,
            _ => {}
        }
    }
    None
}

fn trailing_word(text: &str) -> &str {
    let start = text
        .char_indices()
        .rev()
        .take_while(|(_, c)| c.is_alphanumeric() || *c == '_')
        .last()
        .map_or(text.len(), |(index, _)| index);
    &text[start..]
}

fn item(label: &str, kind: CompletionItemKind, detail: Option<String>) -> CompletionItem {
    CompletionItem {
        label: label.to_string(),
        kind: Some(kind),
        detail,
        ..CompletionItem::default()
    }
}

/// Completion at `position`: ports after `instance.`, units after a number, params and
/// inputs inside an instantiation, else keywords, blocks in scope and the block's names.
pub fn completion(analysis: &Analysis, file: FileId, position: Position) -> Vec<CompletionItem> {
    let Some(source) = analysis.sources().get(file) else {
        return Vec::new();
    };
    let program = &analysis.program;
    let offset = offset_in(source, position);
    let text = &source.text[..offset as usize];
    let line_start = text.rfind('\n').map_or(0, |index| index + 1);
    let line = &text[line_start..];
    let word = trailing_word(line);
    let before_word = &line[..line.len() - word.len()];
    let block = enclosing_block(program, file, offset);

    // `instance.` → the child's ports.
    if let Some(base) = before_word.strip_suffix('.') {
        let base = trailing_word(
            base.trim_end_matches(|c: char| c == ']' || c.is_ascii_digit() || c == '['),
        );
        let child = block.and_then(|block| {
            let parent = program.block(block);
            let instance = parent.find_instance(base)?;
            parent.instances.get(instance.index())?.block
        });
        return match child {
            Some(child) => program
                .block(child)
                .locals
                .iter()
                .enumerate()
                .filter(|(_, local)| matches!(local.kind, LocalKind::Input | LocalKind::Output))
                .map(|(index, local)| {
                    item(
                        &local.name.name,
                        CompletionItemKind::FIELD,
                        Some(local_line(analysis, child, LocalId(index as u32))),
                    )
                })
                .collect(),
            None => Vec::new(),
        };
    }

    // A number, a space, perhaps a started name → units.
    let after_number = before_word
        .strip_suffix(|c: char| c == ' ' || c == '\t')
        .map(str::trim_end)
        .is_some_and(|rest| rest.ends_with(|c: char| c.is_ascii_digit()));
    if after_number {
        return crate::units::catalog()
            .map(|entry| {
                item(
                    entry.name,
                    CompletionItemKind::UNIT,
                    Some(entry.description.to_string()),
                )
            })
            .collect();
    }

    // Inside `Name(…` at an argument name → the child's params and inputs.
    if let Some(call) = open_call(program, file, text)
        && !call.in_value
    {
        let child = program.block(call.block);
        return child
            .locals
            .iter()
            .enumerate()
            .filter(|(_, local)| matches!(local.kind, LocalKind::Param | LocalKind::Input))
            .map(|(index, local)| {
                let mut completion = item(
                    &local.name.name,
                    CompletionItemKind::FIELD,
                    Some(local_line(analysis, call.block, LocalId(index as u32))),
                );
                completion.insert_text = Some(format!("{} = ", local.name.name));
                completion
            })
            .collect();
    }

    let mut items: Vec<CompletionItem> = lexer::Keyword::ALL
        .iter()
        .map(|keyword| item(keyword.text(), CompletionItemKind::KEYWORD, None))
        .collect();
    if let Some(scope) = program.scopes.get(file.0 as usize) {
        for (name, item_ref) in &scope.items {
            let (kind, detail) = match item_ref {
                ItemRef::Block(id) => (
                    CompletionItemKind::CLASS,
                    Some(block_signature(analysis, *id)),
                ),
                ItemRef::Const(_) => (CompletionItemKind::CONSTANT, None),
                ItemRef::Study(_) => continue,
            };
            items.push(item(name, kind, detail));
        }
    }
    if let Some(block) = block {
        let declared = program.block(block);
        for (index, local) in declared.locals.iter().enumerate() {
            if local.kind != LocalKind::LoopVar {
                items.push(item(
                    &local.name.name,
                    CompletionItemKind::VARIABLE,
                    Some(local_line(analysis, block, LocalId(index as u32))),
                ));
            }
        }
        for instance in &declared.instances {
            items.push(item(
                &instance.name.name,
                CompletionItemKind::MODULE,
                Some(instance.block_name.name.clone()),
            ));
        }
    }
    items
}

/// Signature help inside `Name(…`: the block's params and inputs, the active one marked.
pub fn signature_help(
    analysis: &Analysis,
    file: FileId,
    position: Position,
) -> Option<SignatureHelp> {
    let source = analysis.sources().get(file)?;
    let offset = offset_in(source, position);
    let call = open_call(&analysis.program, file, &source.text[..offset as usize])?;
    let child = analysis.program.block(call.block);
    let arguments: Vec<String> = child
        .locals
        .iter()
        .enumerate()
        .filter(|(_, local)| matches!(local.kind, LocalKind::Param | LocalKind::Input))
        .map(|(index, local)| {
            let ty = local_type(analysis, call.block, LocalId(index as u32))
                .unwrap_or_else(|| "?".to_string());
            format!("{}: {ty}", local.name.name)
        })
        .collect();
    let label = format!("{}({})", child.name.name, arguments.join(", "));
    let mut parameters = Vec::new();
    let mut at = child.name.name.encode_utf16().count() as u32 + 1;
    for argument in &arguments {
        let length = argument.encode_utf16().count() as u32;
        parameters.push(ParameterInformation {
            label: ParameterLabel::LabelOffsets([at, at + length]),
            documentation: None,
        });
        at += length + 2;
    }
    Some(SignatureHelp {
        signatures: vec![SignatureInformation {
            label,
            documentation: (!child.doc.lines.is_empty())
                .then(|| tower_lsp_server::ls_types::Documentation::String(child.doc.text())),
            parameters: Some(parameters),
            active_parameter: None,
        }],
        active_signature: Some(0),
        active_parameter: Some(call.commas.min(arguments.len().saturating_sub(1)) as u32),
    })
}

#[expect(
    deprecated,
    reason = "DocumentSymbol's deprecated field must still be written; it is set to None"
)]
fn symbol(
    name: &str,
    detail: Option<String>,
    kind: SymbolKind,
    range: Range,
    selection: Range,
    children: Option<Vec<DocumentSymbol>>,
) -> DocumentSymbol {
    DocumentSymbol {
        name: name.to_string(),
        detail,
        kind,
        tags: None,
        deprecated: None,
        range,
        selection_range: selection,
        children,
    }
}

/// The outline of `file`: blocks with their params, ports, states, lets and instances;
/// constants; sims and dispersions. Linear in the document: spans are gathered first and
/// their positions found in one pass ([`Positions`]).
pub fn document_symbols(analysis: &Analysis, file: FileId) -> Vec<DocumentSymbol> {
    let Some(source) = analysis.sources().get(file) else {
        return Vec::new();
    };
    let program = &analysis.program;
    let mut outline: Vec<Outlined> = Vec::new();
    for (index, block) in program.blocks.iter().enumerate() {
        if block.file != file {
            continue;
        }
        let id = BlockId(index as u32);
        let mut children: Vec<Outlined> = block
            .locals
            .iter()
            .enumerate()
            .filter(|(_, local)| local.kind != LocalKind::LoopVar)
            .map(|(local_index, local)| Outlined {
                name: &local.name.name,
                detail: local_type(analysis, id, LocalId(local_index as u32)),
                kind: match local.kind {
                    LocalKind::Param => SymbolKind::CONSTANT,
                    LocalKind::Input | LocalKind::Output => SymbolKind::FIELD,
                    _ => SymbolKind::VARIABLE,
                },
                span: local.span,
                name_span: local.name.span,
                children: None,
            })
            .collect();
        children.extend(block.instances.iter().map(|instance| Outlined {
            name: &instance.name.name,
            detail: Some(instance.block_name.name.clone()),
            kind: SymbolKind::OBJECT,
            span: instance.span,
            name_span: instance.name.span,
            children: None,
        }));
        children.sort_by_key(|child| child.span.start);
        outline.push(Outlined {
            name: &block.name.name,
            detail: None,
            kind: SymbolKind::CLASS,
            span: block.span,
            name_span: block.name.span,
            children: Some(children),
        });
    }
    for constant in &program.consts {
        if constant.name.span.file == file {
            outline.push(Outlined {
                name: &constant.name.name,
                detail: None,
                kind: SymbolKind::CONSTANT,
                span: constant.span,
                name_span: constant.name.span,
                children: None,
            });
        }
    }
    for study in &program.studies {
        if study.file == file {
            outline.push(Outlined {
                name: &study.name.name,
                detail: None,
                kind: SymbolKind::EVENT,
                span: study.span,
                name_span: study.name.span,
                children: None,
            });
        }
    }
    outline.sort_by_key(|symbol| symbol.span.start);
    let mut offsets = Vec::new();
    let mut stack: Vec<&Outlined> = outline.iter().collect();
    while let Some(symbol) = stack.pop() {
        offsets.extend([
            symbol.span.start,
            symbol.span.end,
            symbol.name_span.start,
            symbol.name_span.end,
        ]);
        stack.extend(symbol.children.iter().flatten());
    }
    let positions = Positions::new(source, offsets);
    outline
        .into_iter()
        .map(|symbol| symbol.into_symbol(source, &positions))
        .collect()
}

/// One entry of an outline before its positions are known.
struct Outlined<'a> {
    name: &'a str,
    detail: Option<String>,
    kind: SymbolKind,
    span: Span,
    name_span: Span,
    children: Option<Vec<Outlined<'a>>>,
}

impl Outlined<'_> {
    fn into_symbol(self, source: &SourceFile, positions: &Positions) -> DocumentSymbol {
        symbol(
            self.name,
            self.detail,
            self.kind,
            positions.range(source, self.span),
            positions.range(source, self.name_span),
            self.children.map(|children| {
                children
                    .into_iter()
                    .map(|child| child.into_symbol(source, positions))
                    .collect()
            }),
        )
    }
}

/// The inferred unit of every `let` written without a type, shown after its name.
pub fn inlay_hints(analysis: &Analysis, file: FileId) -> Vec<InlayHint> {
    let Some(source) = analysis.sources().get(file) else {
        return Vec::new();
    };
    let mut hints = Vec::new();
    for (index, block) in analysis.program.blocks.iter().enumerate() {
        if block.file != file {
            continue;
        }
        for (local, _) in block.locals_of(LocalKind::Let) {
            let declared = block.local(local);
            if declared.ty.is_some() {
                continue;
            }
            let Some(ty) = local_type(analysis, BlockId(index as u32), local) else {
                continue;
            };
            hints.push(InlayHint {
                position: position_in(source, declared.name.span.end),
                label: InlayHintLabel::String(format!(": {ty}")),
                kind: Some(InlayHintKind::TYPE),
                text_edits: None,
                tooltip: None,
                padding_left: None,
                padding_right: None,
                data: None,
            });
        }
    }
    hints.sort_by_key(|hint| (hint.position.line, hint.position.character));
    hints
}
