//! CSV tables read back as text (bench.csv, a study's results.csv): quoted
//! fields, a header, rows; `#` lines skipped. Reference CSVs of numbers,
//! with their provenance, are `reference`.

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
