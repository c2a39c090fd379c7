//! Tidy checks on the source tree itself (in the spirit of rust-analyzer's `tidy.rs`): the
//! stage graph of ARCHITECTURE.md as a written matrix, no import circles between sibling
//! modules at any level, editor-protocol types only in `src/lsp`, file-system access only
//! at the edges that may do IO, no glob imports of the crate's modules, and a `//!` header
//! on every file. In: the text of every
//! `.rs` file under `src/`. Out: one failure listing every violation with its file and line.
//! It reads code only: comments and string literals are blanked before anything is matched,
//! so a doc comment may name any stage.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The stages, lowest first, and what each may import besides itself. The pipeline reads
/// `syntax ← resolve ← check ← elab ← eval ← solve ← output ← cli/lsp`, with `base` and
/// `units` below all and the pure libraries (`astro`, `decks`) just above them; `front` is
/// the front half the two edges share. A stage may import only stages listed for it: this
/// is what keeps data flowing one way and every stage testable without the ones above it.
const STAGES: &[(&str, &[&str])] = &[
    ("base", &[]),
    ("units", &["base"]),
    ("astro", &["base", "units"]),
    ("decks", &["base", "units"]),
    ("syntax", &["base", "units"]),
    ("resolve", &["base", "units", "syntax"]),
    ("check", &["base", "units", "syntax", "resolve"]),
    (
        "elab",
        &["base", "units", "astro", "syntax", "resolve", "check"],
    ),
    (
        "eval",
        &[
            "base", "units", "astro", "syntax", "resolve", "check", "elab",
        ],
    ),
    (
        "solve",
        &[
            "base", "units", "astro", "syntax", "resolve", "check", "elab", "eval",
        ],
    ),
    (
        "output",
        &[
            "base", "units", "astro", "syntax", "resolve", "check", "elab", "eval", "solve",
        ],
    ),
    (
        "front",
        &[
            "base", "units", "astro", "decks", "syntax", "resolve", "check",
        ],
    ),
    // The language server is an edge: it may use the whole front half, never the CLI.
    (
        "lsp",
        &[
            "base", "units", "astro", "decks", "syntax", "resolve", "check", "elab", "front",
        ],
    ),
    // The CLI is the other edge; it names `lsp` only to start the server (`blk lsp`).
    (
        "cli",
        &[
            "base", "units", "astro", "decks", "syntax", "resolve", "check", "elab", "eval",
            "solve", "output", "front", "lsp",
        ],
    ),
];

/// Files that may touch the file system (`std::fs`): the loader of sources (`front/disk`),
/// the writers of results (`output`), the CLI, and the language server's copy of the
/// stdlib for go-to-definition. Everything else is pure and gets its text or its sink from
/// these, which is what lets the same front end serve a terminal, an editor and tests.
const IO_EDGES: &[&str] = &["src/front/disk.rs", "src/output/", "src/cli/", "src/lsp/"];

/// Names of the editor-protocol crates, allowed only under `src/lsp/` so that nothing else
/// learns the protocol's types (positions in UTF-16, URIs) and the CLI stays independent
/// of them.
const LSP_CRATES: &[&str] = &["tower_lsp_server", "ls_types", "lsp_types"];

/// One source file: its path from the project root, its module path (`check::infer`) and
/// its text with comments and string literals blanked to spaces (lines kept).
struct SourceFile {
    path: String,
    module: Vec<String>,
    code: String,
    text: String,
}

#[test]
fn the_source_tree_keeps_its_rules() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let files = read_sources(&root.join("src"), root);
    assert!(
        files.len() > 50,
        "the tidy walk found only {} files",
        files.len()
    );
    let mut violations = Vec::new();
    stage_matrix(&files, &mut violations);
    sibling_circles(&files, &mut violations);
    lsp_types_stay_in_lsp(&files, &mut violations);
    file_system_only_at_edges(&files, &mut violations);
    headers(&files, &mut violations);
    no_module_globs(&files, &mut violations);
    assert!(
        violations.is_empty(),
        "{} tidy violation(s):\n{}",
        violations.len(),
        violations.join("\n")
    );
}

/// The blanking itself: code kept, comments and literals gone, line numbers unchanged.
#[test]
fn blanking_keeps_code_and_drops_comments_and_literals() {
    let text = "use crate::a; // crate::b\nlet s = \"crate::c\"; /* crate::d\n */ let r = r#\"crate::e\"#;\nlet c = '\"'; fn f<'a>() {} crate::g";
    let code = blank_comments_and_literals(text);
    assert!(code.contains("crate::a"));
    assert!(code.contains("crate::g"));
    for hidden in ["crate::b", "crate::c", "crate::d", "crate::e"] {
        assert!(!code.contains(hidden), "{hidden} was not blanked: {code}");
    }
    assert_eq!(code.lines().count(), text.lines().count());
    assert_eq!(
        references(&code, &["x".into(), "y".into()]),
        vec![(1, vec!["a".to_string()]), (4, vec!["g".to_string()])]
    );
    let grouped = "use crate::check::{infer::Ty, types};\nuse super::{a, b::C};";
    let found: Vec<Vec<String>> = references(grouped, &["check".into(), "study".into()])
        .into_iter()
        .map(|(_, path)| path)
        .collect();
    let expected: Vec<Vec<String>> = vec![
        vec!["check".into(), "infer".into(), "Ty".into()],
        vec!["check".into(), "types".into()],
        vec!["check".into(), "a".into()],
        vec!["check".into(), "b".into(), "C".into()],
    ];
    assert_eq!(found, expected);
}

/// A circle between siblings is found, a parent naming its child is not one.
#[test]
fn circles_are_found_between_siblings_only() {
    let file = |path: &str, module: &[&str], code: &str| SourceFile {
        path: path.to_string(),
        module: module.iter().map(|s| s.to_string()).collect(),
        code: code.to_string(),
        text: code.to_string(),
    };
    let files = vec![
        file("src/m/mod.rs", &["m"], "pub use a::X;"),
        file("src/m/a.rs", &["m", "a"], "use super::b::Y; use super::Z;"),
        file("src/m/b.rs", &["m", "b"], "use crate::m::a::X;"),
        file("src/m/c.rs", &["m", "c"], "use super::a::X;"),
    ];
    let mut violations = Vec::new();
    sibling_circles(&files, &mut violations);
    assert_eq!(violations.len(), 1, "{violations:?}");
    assert!(
        violations[0].contains("m::a → m::b → m::a"),
        "{violations:?}"
    );
}

fn read_sources(dir: &Path, root: &Path) -> Vec<SourceFile> {
    let mut paths = Vec::new();
    collect_rs(dir, &mut paths);
    paths.sort();
    paths
        .into_iter()
        .map(|path| {
            let text = std::fs::read_to_string(&path)
                .unwrap_or_else(|error| panic!("{}: {error}", path.display()));
            let relative = path
                .strip_prefix(root)
                .unwrap_or(&path)
                .to_string_lossy()
                .replace('\\', "/");
            SourceFile {
                module: module_of(&relative),
                code: blank_comments_and_literals(&text),
                path: relative,
                text,
            }
        })
        .collect()
}

fn collect_rs(dir: &Path, out: &mut Vec<PathBuf>) {
    let entries =
        std::fs::read_dir(dir).unwrap_or_else(|error| panic!("{}: {error}", dir.display()));
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            collect_rs(&path, out);
        } else if path.extension().is_some_and(|ext| ext == "rs") {
            out.push(path);
        }
    }
}

/// `src/check/infer/mod.rs` → `check::infer`; `src/lib.rs` → the crate root (empty).
fn module_of(relative: &str) -> Vec<String> {
    let inner = relative.trim_start_matches("src/").trim_end_matches(".rs");
    let mut parts: Vec<String> = inner.split('/').map(str::to_string).collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        parts.pop();
    }
    parts
}

/// Replaces comments, string literals and char literals by spaces, keeping newlines, so
/// that matching on the result sees code only and reports the right lines.
fn blank_comments_and_literals(text: &str) -> String {
    let chars: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let blank = |c: char| if c == '\n' { '\n' } else { ' ' };
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let next = chars.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < chars.len() && chars[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0usize;
            while i < chars.len() {
                if chars[i] == '/' && chars.get(i + 1) == Some(&'*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if chars[i] == '*' && chars.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(blank(chars[i]));
                    i += 1;
                }
            }
        } else if c == 'r'
            && matches!(next, Some('"' | '#'))
            && !is_ident_char(chars.get(i.wrapping_sub(1)))
        {
            // A raw string: r"…", r#"…"#, with as many hashes closing as opening.
            let mut j = i + 1;
            let mut hashes = 0;
            while chars.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if chars.get(j) != Some(&'"') {
                out.push(c);
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if j >= chars.len() {
                    break;
                }
                if chars[j] == '"' && (0..hashes).all(|k| chars.get(j + 1 + k) == Some(&'#')) {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            for &skipped in &chars[i..j.min(chars.len())] {
                out.push(blank(skipped));
            }
            i = j;
        } else if c == '"' {
            out.push(' ');
            i += 1;
            while i < chars.len() && chars[i] != '"' {
                if chars[i] == '\\' {
                    out.push(' ');
                    i += 1;
                }
                if i < chars.len() {
                    out.push(blank(chars[i]));
                    i += 1;
                }
            }
            out.push(' ');
            i += 1;
        } else if c == '\'' {
            // A char literal ('x', '\n', '\u{1F600}') or a lifetime ('a): a literal closes
            // within a few characters, a lifetime does not close at all.
            let close = if next == Some('\\') {
                (i + 3..chars.len().min(i + 12)).find(|&j| chars[j] == '\'')
            } else if chars.get(i + 2) == Some(&'\'') {
                Some(i + 2)
            } else {
                None
            };
            match close {
                Some(end) => {
                    for _ in i..=end {
                        out.push(' ');
                    }
                    i = end + 1;
                }
                None => {
                    out.push(c);
                    i += 1;
                }
            }
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

fn is_ident_char(c: Option<&char>) -> bool {
    c.is_some_and(|c| c.is_alphanumeric() || *c == '_')
}

/// Every module path the code names, absolute from the crate root, with its line: `crate::a::b`,
/// `super::x` and `self::x` (relative to `module`, the file's own module path), use-groups
/// `{a, b::C}` expanded one level (over several lines too).
fn references(code: &str, module: &[String]) -> Vec<(usize, Vec<String>)> {
    let mut found = Vec::new();
    let line_of = |at: usize| code[..at].matches('\n').count() + 1;
    let mut at = 0;
    while at < code.len() {
        let rest = &code[at..];
        let starts_word = at == 0 || !is_ident_char(code[..at].chars().last().as_ref());
        let prefix = ["crate::", "super::", "self::"]
            .into_iter()
            .find(|prefix| rest.starts_with(prefix));
        let Some(prefix) = prefix.filter(|_| starts_word) else {
            at += rest.chars().next().map_or(1, char::len_utf8);
            continue;
        };
        let mut base: Vec<String> = match prefix {
            "crate::" => Vec::new(),
            "self::" => module.to_vec(),
            _ => module[..module.len().saturating_sub(1)].to_vec(),
        };
        let mut cursor = at + prefix.len();
        // `super::super::` climbs again.
        while code[cursor..].starts_with("super::") {
            base.pop();
            cursor += "super::".len();
        }
        let (mut path, end) = path_segments(code, cursor);
        let mut full = base;
        full.append(&mut path);
        let group_at = if code[end..].starts_with("::{") {
            Some(end + 2)
        } else if end == cursor && code[end..].starts_with('{') {
            Some(end)
        } else {
            None
        };
        match group_at {
            Some(open) => {
                for item in group_items(code, open) {
                    let (mut item_path, _) = path_segments(&item, 0);
                    let mut entry = full.clone();
                    entry.append(&mut item_path);
                    found.push((line_of(at), entry));
                }
            }
            None => found.push((line_of(at), full)),
        }
        at = end.max(at + prefix.len());
    }
    found
}

/// The `::`-separated identifiers from `from`, and where they end.
fn path_segments(text: &str, from: usize) -> (Vec<String>, usize) {
    let mut segments = Vec::new();
    let mut at = from;
    loop {
        let word: String = text[at..]
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        if word.is_empty() {
            break;
        }
        at += word.len();
        segments.push(word);
        if text[at..].starts_with("::") && !text[at + 2..].starts_with('{') {
            at += 2;
        } else {
            break;
        }
    }
    (segments, at)
}

/// The top-level items of the `{…}` group opening at `open`, whitespace removed.
fn group_items(text: &str, open: usize) -> Vec<String> {
    let mut items = Vec::new();
    let mut depth = 0usize;
    let mut current = String::new();
    for c in text[open..].chars() {
        match c {
            '{' => {
                depth += 1;
                if depth > 1 {
                    current.push(c);
                }
            }
            '}' => {
                depth = depth.saturating_sub(1);
                if depth == 0 {
                    break;
                }
                current.push(c);
            }
            ',' if depth == 1 => items.push(std::mem::take(&mut current)),
            c if c.is_whitespace() => {}
            _ => current.push(c),
        }
    }
    items.push(current);
    items
        .into_iter()
        .filter(|item| !item.is_empty() && item != "self" && item != "*")
        .collect()
}

fn stage_matrix(files: &[SourceFile], violations: &mut Vec<String>) {
    let allowed: BTreeMap<&str, &[&str]> = STAGES.iter().copied().collect();
    for file in files {
        let Some(stage) = file.module.first() else {
            continue; // lib.rs and main.rs assemble the stages.
        };
        let Some(may_use) = allowed.get(stage.as_str()) else {
            violations.push(format!(
                "{}: module `{stage}` is in no row of the stage matrix (tests/it/tidy.rs STAGES)",
                file.path
            ));
            continue;
        };
        for (line, path) in references(&file.code, &file.module) {
            let Some(target) = path.first() else { continue };
            if target != stage
                && allowed.contains_key(target.as_str())
                && !may_use.contains(&target.as_str())
            {
                violations.push(format!(
                    "{}:{line}: stage `{stage}` names `{target}` ({}), which it may not import",
                    file.path,
                    path.join("::")
                ));
            }
        }
    }
}

/// No two sibling modules (children of one module) may name each other, directly or around
/// a longer circle: a circle means neither can be read, tested or moved without the other.
/// A parent naming its child, or a child naming its parent, is the folder's own business.
fn sibling_circles(files: &[SourceFile], violations: &mut Vec<String>) {
    let modules: BTreeSet<Vec<String>> = files.iter().map(|f| f.module.clone()).collect();
    // parent module → (child → children it names, with one witness line)
    let mut graphs: BTreeMap<Vec<String>, BTreeMap<String, BTreeMap<String, String>>> =
        BTreeMap::new();
    for file in files {
        for (line, path) in references(&file.code, &file.module) {
            // The longest prefix that is a module of the tree.
            let Some(target) = (1..=path.len())
                .rev()
                .map(|n| path[..n].to_vec())
                .find(|prefix| modules.contains(prefix))
            else {
                continue;
            };
            let common = file
                .module
                .iter()
                .zip(&target)
                .take_while(|(a, b)| a == b)
                .count();
            if common >= file.module.len() || common >= target.len() {
                continue; // one contains the other
            }
            let parent = target[..common].to_vec();
            graphs
                .entry(parent)
                .or_default()
                .entry(file.module[common].clone())
                .or_default()
                .entry(target[common].clone())
                .or_insert_with(|| format!("{}:{line}", file.path));
        }
    }
    for (parent, graph) in &graphs {
        let prefix = if parent.is_empty() {
            String::new()
        } else {
            format!("{}::", parent.join("::"))
        };
        for start in graph.keys() {
            if let Some(circle) = find_circle(graph, start) {
                // Report each circle once, from its smallest member.
                if circle.iter().min() != Some(start) {
                    continue;
                }
                let names: Vec<String> = circle.iter().map(|m| format!("{prefix}{m}")).collect();
                let witnesses: Vec<&str> = circle
                    .windows(2)
                    .filter_map(|pair| graph.get(&pair[0]).and_then(|e| e.get(&pair[1])))
                    .map(String::as_str)
                    .collect();
                violations.push(format!(
                    "import circle {} (at {})",
                    names.join(" → "),
                    witnesses.join(", ")
                ));
            }
        }
    }
}

/// The shortest path from `start` back to itself, as its members with `start` at both ends.
fn find_circle(
    graph: &BTreeMap<String, BTreeMap<String, String>>,
    start: &str,
) -> Option<Vec<String>> {
    let mut previous: BTreeMap<String, String> = BTreeMap::new();
    let mut queue = std::collections::VecDeque::from([start.to_string()]);
    while let Some(node) = queue.pop_front() {
        for next in graph.get(&node).into_iter().flat_map(|edges| edges.keys()) {
            if next == start {
                // Walk back from `node` to `start`, then read the path forwards.
                let mut path = vec![node.clone()];
                while let Some(before) = previous.get(path.last().map_or("", String::as_str)) {
                    path.push(before.clone());
                }
                // The walk back ends on `start` itself (`start` is never in `previous`).
                path.reverse();
                path.push(start.to_string());
                return Some(path);
            }
            if !previous.contains_key(next) {
                previous.insert(next.clone(), node.clone());
                queue.push_back(next.clone());
            }
        }
    }
    None
}

fn lsp_types_stay_in_lsp(files: &[SourceFile], violations: &mut Vec<String>) {
    for file in files.iter().filter(|f| !f.path.starts_with("src/lsp/")) {
        for (index, line) in file.code.lines().enumerate() {
            if let Some(name) = LSP_CRATES.iter().find(|name| contains_word(line, name)) {
                violations.push(format!(
                    "{}:{}: `{name}` outside src/lsp (the protocol's types belong to the language server)",
                    file.path,
                    index + 1
                ));
            }
        }
    }
}

fn file_system_only_at_edges(files: &[SourceFile], violations: &mut Vec<String>) {
    for file in files {
        if IO_EDGES.iter().any(|edge| file.path.starts_with(edge)) {
            continue;
        }
        for (index, line) in file.code.lines().enumerate() {
            let grouped = line.find("std::{").is_some_and(|at| {
                group_items(line, at + "std::".len())
                    .iter()
                    .any(|item| item == "fs" || item.starts_with("fs::"))
            });
            if line.contains("std::fs") || grouped {
                violations.push(format!(
                    "{}:{}: `std::fs` outside the IO edges ({}): take text or a sink from the edge instead",
                    file.path,
                    index + 1,
                    IO_EDGES.join(", ")
                ));
            }
        }
    }
}

/// A file names what it takes from another module of the crate (`hir::Expr`, or a list),
/// never `use crate::resolve::hir::*`: a glob hides where a name comes from and lets a
/// module grow into its neighbour's vocabulary unseen. A test module's `use super::*` is
/// indented and allowed.
fn no_module_globs(files: &[SourceFile], violations: &mut Vec<String>) {
    for file in files {
        for (index, line) in file.code.lines().enumerate() {
            let crate_path = [
                "use crate::",
                "use super::",
                "use self::",
                "pub use crate::",
                "pub use super::",
            ]
            .iter()
            .any(|prefix| line.starts_with(prefix));
            if crate_path && line.trim_end().ends_with("::*;") {
                violations.push(format!(
                    "{}:{}: glob import of a module of the crate; name what is used, or qualify it (`hir::Expr`)",
                    file.path,
                    index + 1
                ));
            }
        }
    }
}

fn headers(files: &[SourceFile], violations: &mut Vec<String>) {
    for file in files {
        let first = file.text.lines().find(|line| !line.trim().is_empty());
        if !first.is_some_and(|line| line.starts_with("//!")) {
            violations.push(format!(
                "{}:1: no `//!` header (say what comes in, what goes out, what it must not do)",
                file.path
            ));
        }
    }
}

fn contains_word(line: &str, word: &str) -> bool {
    line.match_indices(word).any(|(at, _)| {
        let before = line[..at].chars().last();
        let after = line[at + word.len()..].chars().next();
        !is_ident_char(before.as_ref()) && !is_ident_char(after.as_ref())
    })
}
