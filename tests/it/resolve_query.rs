//! `resolve::query` on a resolved program: the name at an offset, its declaration and its
//! uses. It lives here, not beside `query.rs`, because it builds the program through
//! `front::analyze_text`, and `resolve` must never name `front`, the stage above it.

use blk::front::analyze_text;
use blk::resolve::query::{declaration_span, name_at, uses_of};

const TEXT: &str =
    "block Gain {\n    param k: 1 = 2\n    in u: m\n    out y: m\n    y = k * u\n}\n";

fn offset_of(needle: &str, nth: usize) -> u32 {
    TEXT.match_indices(needle)
        .nth(nth)
        .map(|(index, _)| index as u32)
        .unwrap_or(u32::MAX)
}

#[test]
fn a_use_finds_its_declaration_and_the_declaration_its_uses() {
    let analysis = analyze_text("t.blk", TEXT);
    let program = &analysis.program;
    let file = analysis.loaded.roots[0];
    let at_use = name_at(program, file, offset_of("* u", 0) + 3).expect("a name at the use");
    assert!(!at_use.is_declaration);
    let declared = declaration_span(program, at_use.def).expect("declared");
    assert_eq!(declared.start, offset_of("in u", 0) + 3);
    let at_declaration = name_at(program, file, declared.start).expect("a name");
    assert!(at_declaration.is_declaration);
    assert_eq!(at_declaration.def, at_use.def);
    assert_eq!(uses_of(program, at_use.def).count(), 1);
    assert!(name_at(program, file, offset_of("= k", 0) + 1).is_none());
}
