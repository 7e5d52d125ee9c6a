//! Markdown tables, one way for every report: a header, rows of cells,
//! rendered as `| a | b |` lines under a `|---|---|` rule. Cells are text;
//! numbers are formatted by the caller (`format::fixed`, or the column's
//! own rule), so a report's table is a list of columns and a loop of rows.

use std::fmt::Write;

/// A Markdown table under construction.
#[derive(Clone, Debug, Default)]
pub struct Table {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    /// A table with these column headings.
    pub fn new<S: Into<String>>(header: impl IntoIterator<Item = S>) -> Self {
        Table {
            header: header.into_iter().map(Into::into).collect(),
            rows: Vec::new(),
        }
    }

    /// Append a row; it must have one cell per column.
    pub fn row<S: Into<String>>(&mut self, cells: impl IntoIterator<Item = S>) -> &mut Self {
        let cells: Vec<String> = cells.into_iter().map(Into::into).collect();
        assert_eq!(
            cells.len(),
            self.header.len(),
            "a table row needs one cell per column ({:?})",
            self.header
        );
        self.rows.push(cells);
        self
    }

    /// Rows so far.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Append the table to `out`, each line ended by a newline.
    pub fn write_to(&self, out: &mut String) {
        line(out, &self.header);
        out.push('|');
        for _ in &self.header {
            out.push_str("---|");
        }
        out.push('\n');
        for r in &self.rows {
            line(out, r);
        }
    }

    /// The table as Markdown, each line ended by a newline.
    pub fn render(&self) -> String {
        let mut s = String::new();
        self.write_to(&mut s);
        s
    }
}

fn line(out: &mut String, cells: &[String]) {
    out.push('|');
    for c in cells {
        let _ = write!(out, " {c} |");
    }
    out.push('\n');
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_table_renders_header_rule_and_rows() {
        let mut t = Table::new(["case", "wall s"]);
        t.row(["a", "1.00"])
            .row(["b".to_string(), format!("{:.2}", 2.5)]);
        assert_eq!(t.len(), 2);
        assert_eq!(
            t.render(),
            "| case | wall s |\n|---|---|\n| a | 1.00 |\n| b | 2.50 |\n"
        );
        assert_eq!(Table::new(["x"]).render(), "| x |\n|---|\n");
    }

    #[test]
    #[should_panic(expected = "one cell per column")]
    fn a_short_row_is_refused() {
        Table::new(["a", "b"]).row(["only one"]);
    }
}
