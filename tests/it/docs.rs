//! The examples in `docs/language.md` are checked: ```` ```blk ```` blocks must be clean,
//! ```` ```blk,error ```` blocks must give at least one error.

use blk::cli::render_human;
use blk::front;

#[test]
fn language_reference_examples() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/language.md");
    let text = std::fs::read_to_string(path).expect("docs/language.md is readable");
    let mut examples = 0;
    let mut lines = text.lines().enumerate();
    while let Some((line_number, line)) = lines.next() {
        let fence = line.trim();
        let expect_error = match fence {
            "```blk" => false,
            "```blk,error" => true,
            _ => continue,
        };
        let mut code = String::new();
        for (_, line) in lines.by_ref() {
            if line.trim() == "```" {
                break;
            }
            code.push_str(line);
            code.push('\n');
        }
        examples += 1;
        let name = format!("docs/language.md:{}", line_number + 1);
        let analysis = front::analyze_text(&name, &code);
        let rendered = render_human(analysis.sources(), &analysis.diagnostics, 80);
        if expect_error {
            assert!(analysis.has_errors(), "{name}: expected an error");
        } else {
            assert!(
                analysis.diagnostics.is_empty(),
                "{name}: expected no diagnostics:\n{rendered}"
            );
        }
    }
    assert!(
        examples >= 8,
        "found only {examples} examples in docs/language.md"
    );
}
