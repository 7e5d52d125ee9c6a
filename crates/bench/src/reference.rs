//! Reference CSVs of reference_data/: `# ` comment lines, a header, numbers.

use std::path::Path;

/// Columns of a simple numeric CSV (comment lines start with '#').
pub fn read_columns(path: &Path, cols: &[&str]) -> Result<Vec<Vec<f64>>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    parse_columns(&text, cols).map_err(|e| format!("{}: {e}", path.display()))
}

pub fn parse_columns(text: &str, cols: &[&str]) -> Result<Vec<Vec<f64>>, String> {
    let mut lines = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'));
    let header: Vec<&str> = lines
        .next()
        .ok_or("no header")?
        .split(',')
        .map(str::trim)
        .collect();
    let idx: Vec<usize> = cols
        .iter()
        .map(|c| {
            header
                .iter()
                .position(|h| h == c)
                .ok_or(format!("no column {c} in {header:?}"))
        })
        .collect::<Result<_, _>>()?;
    let mut out = vec![Vec::new(); cols.len()];
    for (n, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        for (k, &i) in idx.iter().enumerate() {
            let v = f.get(i).and_then(|s| s.parse::<f64>().ok()).ok_or(format!(
                "data row {}: column {} is not a number",
                n + 1,
                cols[k]
            ))?;
            out[k].push(v);
        }
    }
    Ok(out)
}

/// Split one CSV line, honouring double quotes ("" inside quotes is a quote).
pub fn split_csv_line(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// A CSV with a header as rows of (column -> text).
pub fn parse_table(text: &str) -> Result<(Vec<String>, Vec<Vec<String>>), String> {
    let mut lines = text
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'));
    let header = split_csv_line(lines.next().ok_or("empty CSV")?);
    let rows: Vec<Vec<String>> = lines.map(split_csv_line).collect();
    for (n, r) in rows.iter().enumerate() {
        if r.len() != header.len() {
            return Err(format!(
                "row {} has {} fields, the header {}",
                n + 1,
                r.len(),
                header.len()
            ));
        }
    }
    Ok((header, rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numeric_columns_and_quoted_fields() {
        let t = "# c\nT,Z\n0.0,1.0\n0.5, 1.2\n";
        let c = parse_columns(t, &["Z", "T"]).unwrap();
        assert_eq!(c, vec![vec![1.0, 1.2], vec![0.0, 0.5]]);
        assert!(parse_columns(t, &["X"]).is_err());
        assert_eq!(
            split_csv_line(r#"a,"b, c","d ""q""",,e"#),
            vec!["a", "b, c", "d \"q\"", "", "e"]
        );
        let (h, rows) = parse_table("x,y\n1,\"2,3\"\n").unwrap();
        assert_eq!(h, vec!["x", "y"]);
        assert_eq!(rows[0], vec!["1", "2,3"]);
        assert!(parse_table("x,y\n1\n").is_err());
    }
}
