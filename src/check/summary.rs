//! What the checker inferred, as text: for each block of the given files (the roots, not
//! the stdlib), each param, port, state and `let` with its type, shape and unit as a user
//! would write them, one block per line, in declaration order:
//! `block Ball: param g: scalar<m/s^2>; state v: scalar<m/s>; out h: scalar<m>`.
//! In: the program, what checking found, the files to describe. Out: a deterministic
//! string (for snapshots). It checks nothing and reports nothing.

use crate::base::FileId;
use crate::check::Checked;
use crate::check::types::{Shape, Ty};
use crate::resolve::hir;
use crate::units::UnitVar;

/// Describe what was inferred for every block defined in `files`, in program order.
/// A local whose type could not be found (an error was reported) shows `?`.
pub fn describe(program: &hir::Program, checked: &Checked, files: &[FileId]) -> String {
    let mut text = String::new();
    for (index, block) in program.blocks.iter().enumerate() {
        if !files.contains(&block.file) {
            continue;
        }
        let types = checked.block_types.get(index);
        let names = |var: UnitVar| {
            block
                .unit_params
                .get(var.0 as usize)
                .map(|param| param.name.clone())
                .unwrap_or_else(|| "?".to_string())
        };
        let mut entries = Vec::new();
        for (local_index, local) in block.locals.iter().enumerate() {
            let keyword = match local.kind {
                hir::LocalKind::Param => "param",
                hir::LocalKind::Input => "in",
                hir::LocalKind::Output => "out",
                hir::LocalKind::State => "state",
                hir::LocalKind::Let => "let",
                hir::LocalKind::LoopVar => continue,
            };
            let ty = types
                .and_then(|types| types.locals.get(local_index))
                .cloned()
                .flatten();
            let shown = match ty {
                Some(ty) => show(&ty, &names),
                None => "?".to_string(),
            };
            entries.push(format!("{keyword} {}: {shown}", local.name.name));
        }
        let generics = if block.unit_params.is_empty() {
            String::new()
        } else {
            let params: Vec<&str> = block
                .unit_params
                .iter()
                .map(|param| param.name.as_str())
                .collect();
            format!("<{}>", params.join(", "))
        };
        let native = if block.native { "native " } else { "" };
        text.push_str(&format!("{native}block {}{generics}:", block.name.name));
        if !entries.is_empty() {
            text.push(' ');
            text.push_str(&entries.join("; "));
        }
        text.push('\n');
    }
    text
}

/// `scalar<m/s>`, `vec3<m>`, `mat3x3<1>`, `quat<1>`, `bool`.
fn show(ty: &Ty, names: &dyn Fn(UnitVar) -> String) -> String {
    match ty.shape {
        Shape::Bool | Shape::Str => ty.shape.to_string(),
        Shape::Vector(0) => format!("vec<{}>", ty.unit.display(names)),
        shape => format!("{shape}<{}>", ty.unit.display(names)),
    }
}

#[cfg(test)]
mod tests {
    use super::describe;

    #[test]
    fn describes_ports_lets_and_generics_of_the_root_only() {
        let (loaded, program, checked) = analyze(
            "ball.blk",
            "block Lag<U> {\n    param tau: s = 1 s\n    param x0: U\n    in u: U\n    \
             state x: U = x0\n    out y: U\n    der x = (u - x) / tau\n    y = x\n}\n\n\
             block Ball {\n    param g: m/s^2 = 9.81 m/s^2\n    state v: m/s = 0 m/s\n    \
             state h: m = 10 m\n    let drag = v / (10 s)\n    let low = h < 1 m\n    \
             out pos: vec3<m>\n    lag = Lag(u = h, x0 = 0 m)\n    \
             der v = if low then 0 m/s^2 else -g - drag\n    der h = v\n    \
             pos = [0 m, 0 m, lag.y]\n}\n",
        );
        assert!(
            !checked.diagnostics.iter().any(|d| d.is_error()),
            "{:?}",
            checked.diagnostics
        );
        let text = describe(&program, &checked, &loaded.roots);
        assert_eq!(
            text,
            "block Lag<U>: param tau: scalar<s>; param x0: scalar<U>; in u: scalar<U>; \
             state x: scalar<U>; out y: scalar<U>\n\
             block Ball: param g: scalar<m/s^2>; state v: scalar<m/s>; state h: scalar<m>; \
             let drag: scalar<m/s^2>; let low: bool; out pos: vec3<m>\n"
        );
        // The same again: nothing in it depends on hashing or addresses.
        assert_eq!(describe(&program, &checked, &loaded.roots), text);
    }

    /// Load, resolve and check one text with no files behind it.
    fn analyze(
        name: &str,
        text: &str,
    ) -> (
        crate::resolve::Loaded,
        crate::resolve::hir::Program,
        crate::check::Checked,
    ) {
        let loaded = crate::resolve::load(
            &crate::resolve::NoFiles,
            &[crate::resolve::RootSource::Text {
                name: name.to_string(),
                text: text.to_string(),
            }],
        );
        assert!(loaded.diagnostics.is_empty(), "{:?}", loaded.diagnostics);
        let (program, diagnostics) = crate::resolve::resolve(&loaded);
        assert!(diagnostics.is_empty(), "{diagnostics:?}");
        let checked = crate::check::check(&program);
        (loaded, program, checked)
    }
}
