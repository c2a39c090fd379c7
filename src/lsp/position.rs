//! Byte offsets (what the front end speaks) to and from LSP positions (zero-based line,
//! column in UTF-16 code units), and incremental edits of a document's text.

use tower_lsp_server::ls_types::{Position, Range};

use crate::base::{SourceFile, Span};

/// Byte offset of the start of each line of a text.
#[derive(Clone, Debug)]
pub struct LineIndex {
    starts: Vec<usize>,
}

impl LineIndex {
    /// Index a text.
    pub fn new(text: &str) -> LineIndex {
        let mut starts = vec![0];
        starts.extend(
            text.bytes()
                .enumerate()
                .filter(|(_, byte)| *byte == b'\n')
                .map(|(index, _)| index + 1),
        );
        LineIndex { starts }
    }

    /// The LSP position of a byte offset (clamped to the text, moved back to a character
    /// boundary).
    pub fn position(&self, text: &str, offset: usize) -> Position {
        let mut offset = offset.min(text.len());
        while !text.is_char_boundary(offset) {
            offset -= 1;
        }
        let line = self.starts.partition_point(|start| *start <= offset) - 1;
        let start = self.starts[line];
        let character = text[start..offset].encode_utf16().count();
        Position::new(line as u32, character as u32)
    }

    /// The byte offset of an LSP position; a column past the end of its line means the end
    /// of the line, a line past the end means the end of the text.
    pub fn offset(&self, text: &str, position: Position) -> usize {
        let Some(&start) = self.starts.get(position.line as usize) else {
            return text.len();
        };
        let end = self
            .starts
            .get(position.line as usize + 1)
            .map_or(text.len(), |next| next - 1);
        let line = &text[start..end];
        let line = line.strip_suffix('\r').unwrap_or(line);
        let mut units = 0u32;
        for (index, character) in line.char_indices() {
            if units >= position.character {
                return start + index;
            }
            units += character.len_utf16() as u32;
        }
        start + line.len()
    }

    /// The LSP range of a byte range.
    pub fn range(&self, text: &str, start: usize, end: usize) -> Range {
        Range::new(self.position(text, start), self.position(text, end))
    }
}

/// The LSP position of a byte offset in a loaded source (its own line index).
pub fn position_in(source: &SourceFile, offset: u32) -> Position {
    let line_col = source.line_col(offset);
    let start = source.line_start(line_col.line).unwrap_or(0) as usize;
    let mut end = (start + line_col.column as usize).min(source.text.len());
    while !source.text.is_char_boundary(end) {
        end -= 1;
    }
    let character = source.text[start..end].encode_utf16().count();
    Position::new(line_col.line, character as u32)
}

/// The LSP range of a span in a loaded source.
pub fn range_in(source: &SourceFile, span: Span) -> Range {
    Range::new(
        position_in(source, span.start),
        position_in(source, span.end),
    )
}

/// The LSP positions of many byte offsets of one source, found in one pass over its text:
/// converting each offset alone costs its column, which on a long line makes an outline
/// quadratic in the line's length.
#[derive(Clone, Debug)]
pub struct Positions {
    offsets: Vec<u32>,
    positions: Vec<Position>,
}

impl Positions {
    /// Convert every offset of `offsets` (any order, repeats allowed).
    pub fn new(source: &SourceFile, mut offsets: Vec<u32>) -> Positions {
        offsets.sort_unstable();
        offsets.dedup();
        let mut positions = Vec::with_capacity(offsets.len());
        // (line, byte offset, UTF-16 column) of the previous offset.
        let mut previous: Option<(u32, usize, u32)> = None;
        for &offset in &offsets {
            let line_col = source.line_col(offset);
            let line_start = source.line_start(line_col.line).unwrap_or(0) as usize;
            let mut end = (line_start + line_col.column as usize).min(source.text.len());
            while !source.text.is_char_boundary(end) {
                end -= 1;
            }
            let (from, units) = match previous {
                Some((line, at, units)) if line == line_col.line && at <= end => (at, units),
                _ => (line_start, 0),
            };
            let units = units + source.text[from..end].encode_utf16().count() as u32;
            previous = Some((line_col.line, end, units));
            positions.push(Position::new(line_col.line, units));
        }
        Positions { offsets, positions }
    }

    /// The position of an offset given to [`Positions::new`] (others are converted alone).
    pub fn position(&self, source: &SourceFile, offset: u32) -> Position {
        match self.offsets.binary_search(&offset) {
            Ok(index) => self.positions[index],
            Err(_) => position_in(source, offset),
        }
    }

    /// The range of a span whose ends were given to [`Positions::new`].
    pub fn range(&self, source: &SourceFile, span: Span) -> Range {
        Range::new(
            self.position(source, span.start),
            self.position(source, span.end),
        )
    }
}

/// The byte offset of an LSP position in a loaded source.
pub fn offset_in(source: &SourceFile, position: Position) -> u32 {
    let Some(start) = source.line_start(position.line) else {
        return source.text.len() as u32;
    };
    let rest = &source.text[start as usize..];
    let line = rest.split('\n').next().unwrap_or("");
    let line = line.strip_suffix('\r').unwrap_or(line);
    let mut units = 0u32;
    for (index, character) in line.char_indices() {
        if units >= position.character {
            return start + index as u32;
        }
        units += character.len_utf16() as u32;
    }
    start + line.len() as u32
}

/// Apply one change of `textDocument/didChange`: a range and its new text, or (no range)
/// the whole new text.
pub fn apply_change(text: &mut String, range: Option<Range>, new_text: &str) {
    match range {
        None => *text = new_text.to_string(),
        Some(range) => {
            let index = LineIndex::new(text);
            let start = index.offset(text, range.start);
            let end = index.offset(text, range.end).max(start);
            text.replace_range(start..end, new_text);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_count_utf16_units_not_bytes() {
        // `µ` is 2 bytes and 1 unit, `Ω` 3 bytes and 1 unit, `𝛼` 4 bytes and 2 units.
        let text = "let µs_Ω = 1\n// 𝛼 ok\nx";
        let index = LineIndex::new(text);
        let after_omega = text.find(" =").unwrap_or(0);
        assert_eq!(index.position(text, after_omega), Position::new(0, 8));
        assert_eq!(index.offset(text, Position::new(0, 8)), after_omega);
        let ok = text.find("ok").unwrap_or(0);
        assert_eq!(index.position(text, ok), Position::new(1, 6));
        assert_eq!(index.offset(text, Position::new(1, 6)), ok);
        assert_eq!(index.offset(text, Position::new(1, 99)), ok + 2);
        assert_eq!(index.offset(text, Position::new(9, 0)), text.len());
        assert_eq!(index.position(text, text.len()), Position::new(2, 1));
        // Inside a character: moved back to its start.
        assert_eq!(index.position(text, 5), Position::new(0, 4));
    }

    #[test]
    fn changes_apply_in_utf16_coordinates() {
        let mut text = "a µ b\nΩ c\n".to_string();
        apply_change(
            &mut text,
            Some(Range::new(Position::new(0, 2), Position::new(0, 3))),
            "mu",
        );
        assert_eq!(text, "a mu b\nΩ c\n");
        apply_change(
            &mut text,
            Some(Range::new(Position::new(1, 1), Position::new(1, 1))),
            "hm",
        );
        assert_eq!(text, "a mu b\nΩhm c\n");
        apply_change(&mut text, None, "new");
        assert_eq!(text, "new");
    }

    #[test]
    fn positions_in_one_pass_equal_positions_one_by_one() {
        let text = "let µs_Ω = 1 // 𝛼 ok\r\nΩΩ x\n\nlast µ";
        let source = SourceFile::new("t.blk", crate::base::SourceOrigin::Memory, text.into());
        let offsets: Vec<u32> = (0..=text.len() as u32 + 2).rev().collect();
        let positions = Positions::new(&source, offsets.clone());
        for offset in offsets {
            assert_eq!(
                positions.position(&source, offset),
                position_in(&source, offset),
                "at {offset}"
            );
        }
    }

    #[test]
    fn crlf_line_ends_are_not_columns() {
        let text = "ab\r\ncd";
        let index = LineIndex::new(text);
        assert_eq!(index.offset(text, Position::new(0, 10)), 2);
        assert_eq!(index.position(text, 4), Position::new(1, 0));
    }
}
