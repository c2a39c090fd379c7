//! The standard library, embedded in the binary. This is the one place that knows which
//! library modules exist; everything else asks here.

/// (module name, source text) of every library module.
pub const MODULES: &[(&str, &str)] = &[
    ("core", include_str!("../../stdlib/core.blk")),
    ("ag", include_str!("../../stdlib/ag.blk")),
    ("grv", include_str!("../../stdlib/grv.blk")),
    ("atm", include_str!("../../stdlib/atm.blk")),
    ("earth", include_str!("../../stdlib/earth.blk")),
    ("srb", include_str!("../../stdlib/srb.blk")),
    ("fcs", include_str!("../../stdlib/fcs.blk")),
];

/// The source of a library module.
pub fn module(name: &str) -> Option<&'static str> {
    MODULES
        .iter()
        .find(|(module, _)| *module == name)
        .map(|(_, text)| *text)
}

/// The names of every module.
pub fn module_names() -> impl Iterator<Item = &'static str> {
    MODULES.iter().map(|(name, _)| *name)
}

/// A param or port of a library block, as `blk lib` and `docs/stdlib.md` show it.
#[derive(Clone, Debug, PartialEq)]
pub struct PortSummary {
    /// `param`, `in` or `out`.
    pub kind: &'static str,
    /// Its name.
    pub name: String,
    /// Its type as written (`vec3<m>`).
    pub ty: String,
    /// Its `///` documentation, on one line.
    pub doc: String,
}

/// A block of a library module, from its source.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockSummary {
    /// The block's name.
    pub name: String,
    /// Declared `native block`.
    pub native: bool,
    /// Its `///` documentation lines.
    pub doc: Vec<String>,
    /// Params, inputs and outputs, in declaration order.
    pub ports: Vec<PortSummary>,
}

impl BlockSummary {
    /// The first sentence of the documentation's first paragraph (what `blk lib` shows).
    pub fn summary(&self) -> String {
        first_sentence(&self.doc)
    }
}

fn first_sentence(lines: &[String]) -> String {
    let paragraph: Vec<&str> = lines
        .iter()
        .map(|l| l.trim())
        .take_while(|l| !l.is_empty())
        .collect();
    let text = paragraph.join(" ");
    for (at, _) in text.match_indices(". ") {
        // A period ends the sentence unless it ends an abbreviation: a word with another
        // period inside (`U.S.`, `e.g.`, `i.e.`).
        let word_start = text[..at].rfind(' ').map_or(0, |space| space + 1);
        if !text[word_start..at].contains('.') {
            return text[..=at].to_string();
        }
    }
    text
}

/// A library module: its name, its `//!` lines and its blocks in source order.
#[derive(Clone, Debug, PartialEq)]
pub struct ModuleSummary {
    /// The module name (`use NAME::…`).
    pub name: &'static str,
    /// The `//!` lines.
    pub doc: Vec<String>,
    /// Its blocks.
    pub blocks: Vec<BlockSummary>,
}

/// Every library module with its blocks, read from the embedded sources.
pub fn catalog() -> Vec<ModuleSummary> {
    use crate::syntax::ast::{DeclKind, Item, Stmt};
    MODULES
        .iter()
        .map(|(name, text)| {
            let parsed = crate::syntax::parse(crate::base::FileId(0), text);
            let slice = |span: crate::base::Span| {
                text.get(span.start as usize..span.end as usize)
                    .unwrap_or("")
            };
            let blocks = parsed
                .file
                .items
                .iter()
                .filter_map(|item| match item {
                    Item::Block(block) => Some(block),
                    _ => None,
                })
                .map(|block| BlockSummary {
                    name: block.name.name.clone(),
                    native: block.native,
                    doc: block
                        .doc
                        .lines
                        .iter()
                        .map(|l| l.trim().to_string())
                        .collect(),
                    ports: block
                        .body
                        .iter()
                        .filter_map(|stmt| match stmt {
                            Stmt::Decl(decl) => {
                                let kind = match decl.kind {
                                    DeclKind::Param => "param",
                                    DeclKind::Input => "in",
                                    DeclKind::Output => "out",
                                    _ => return None,
                                };
                                // `kind name: TYPE [= default] [from […]]`
                                let written = slice(decl.span);
                                let after = written.split_once(':').map_or("", |(_, t)| t);
                                let ty = after
                                    .split(" = ")
                                    .next()
                                    .unwrap_or("")
                                    .split(" from ")
                                    .next()
                                    .unwrap_or("")
                                    .trim()
                                    .to_string();
                                let doc = decl
                                    .doc
                                    .lines
                                    .iter()
                                    .map(|l| l.trim())
                                    .collect::<Vec<_>>()
                                    .join(" ");
                                Some(PortSummary {
                                    kind,
                                    name: decl.name.name.clone(),
                                    ty,
                                    doc,
                                })
                            }
                            _ => None,
                        })
                        .collect(),
                })
                .collect();
            ModuleSummary {
                name,
                doc: parsed
                    .file
                    .doc
                    .lines
                    .iter()
                    .map(|l| l.trim().to_string())
                    .collect(),
                blocks,
            }
        })
        .collect()
}

/// The text of `blk lib [LIBRARY]`: with no library, every module and its blocks; one block
/// per line, name first, then the first sentence of its documentation. `None` when the
/// library does not exist.
pub fn listing(library: Option<&str>) -> Option<String> {
    let modules: Vec<ModuleSummary> = catalog()
        .into_iter()
        .filter(|module| library.is_none_or(|wanted| wanted == module.name))
        .collect();
    if modules.is_empty() {
        return None;
    }
    let mut out = String::new();
    for module in &modules {
        let first = first_sentence(&module.doc);
        if first.starts_with(module.name) {
            out += &format!("{first}\n");
        } else {
            out += &format!("{} — {first}\n", module.name);
        }
        let width = module
            .blocks
            .iter()
            .map(|b| b.name.len())
            .max()
            .unwrap_or(0);
        for block in &module.blocks {
            out += &format!("  {:width$}  {}\n", block.name, block.summary());
        }
    }
    Some(out)
}

/// `docs/stdlib.md`: the reference of every library block, generated from the sources
/// (a test keeps the committed file equal to this).
pub fn markdown() -> String {
    let mut out = String::from(
        "# The standard library\n\nGenerated from the `///` documentation of `stdlib/*.blk` \
         (`cargo run -- lib --markdown > docs/stdlib.md`); a test keeps it in sync. \
         Import with `use MODULE::Name` or `use MODULE::*`.\n",
    );
    for module in catalog() {
        out += &format!("\n## `{}`\n\n", module.name);
        for line in &module.doc {
            out += line;
            out.push('\n');
        }
        for block in &module.blocks {
            let native = if block.native {
                "native block"
            } else {
                "block"
            };
            out += &format!("\n### `{}` ({native})\n\n", block.name);
            for line in &block.doc {
                out += line;
                out.push('\n');
            }
            if !block.ports.is_empty() {
                out += "\n| | name | type | meaning |\n|---|---|---|---|\n";
                for port in &block.ports {
                    out += &format!(
                        "| {} | `{}` | `{}` | {} |\n",
                        port.kind,
                        port.name,
                        port.ty.replace('|', "\\|"),
                        port.doc.replace('|', "\\|")
                    );
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::first_sentence;

    fn lines(text: &str) -> Vec<String> {
        text.lines().map(str::to_string).collect()
    }

    #[test]
    fn a_summary_ends_at_the_first_full_stop_that_ends_no_abbreviation() {
        assert_eq!(
            first_sentence(&lines("U.S. Standard Atmosphere 1976, closed form. More.")),
            "U.S. Standard Atmosphere 1976, closed form."
        );
        assert_eq!(
            first_sentence(&lines("Gain, e.g. of a loop.\nSecond sentence.")),
            "Gain, e.g. of a loop."
        );
        assert_eq!(
            first_sentence(&lines("One line only\n\nNext paragraph.")),
            "One line only"
        );
    }
}
