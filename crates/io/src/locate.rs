//! Finding the line of a dotted field path (`numerics.cfl`,
//! `probes.pressure[1].x_m`) in TOML source text. A line scanner, not a
//! parser: it only has to be right for files that parse, and it tracks
//! strings, comments, multi-line values and `[[array]]` counts for that.

use std::collections::HashMap;

/// One step of a field path.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Seg {
    Key(String),
    Index(usize),
}

/// Split `a.b[2].c` into segments; `None` if it is not such a path.
pub fn parse_path(path: &str) -> Option<Vec<Seg>> {
    let mut segs = Vec::new();
    for part in path.split('.') {
        let (name, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        let name = name.trim();
        if name.is_empty() {
            return None;
        }
        segs.push(Seg::Key(name.to_string()));
        while !rest.is_empty() {
            let close = rest.find(']')?;
            let index = rest[1..close].trim().parse().ok()?;
            segs.push(Seg::Index(index));
            rest = &rest[close + 1..];
            if !rest.is_empty() && !rest.starts_with('[') {
                return None;
            }
        }
    }
    Some(segs)
}

/// Inverse of [`parse_path`].
pub fn format_path(segs: &[Seg]) -> String {
    let mut s = String::new();
    for seg in segs {
        match seg {
            Seg::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Seg::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// Every key line and table header of the source with its full path.
fn entries(source: &str) -> Vec<(Vec<Seg>, usize)> {
    let mut out = Vec::new();
    let mut header: Vec<Seg> = Vec::new();
    let mut array_counts: HashMap<Vec<Seg>, usize> = HashMap::new();
    let mut scan = Scanner::default();
    for (k, line) in source.lines().enumerate() {
        let number = k + 1;
        let continued = scan.continued();
        let trimmed = line.trim_start();
        if !continued && trimmed.starts_with('[') {
            let array = trimmed.starts_with("[[");
            let inner = strip_comment(trimmed);
            let inner = inner.trim().trim_start_matches('[').trim_end_matches(']');
            let mut path = split_key(inner);
            if array {
                let count = array_counts.entry(path.clone()).or_insert(0);
                path.push(Seg::Index(*count));
                *count += 1;
            }
            header = path;
            out.push((header.clone(), number));
            continue;
        }
        let eq = scan.feed(line);
        if continued {
            continue;
        }
        if let Some(eq) = eq {
            let mut path = header.clone();
            path.extend(split_key(&line[..eq]));
            out.push((path, number));
        }
    }
    out
}

/// Line of `field` in `source`: its key line; else (a missing field, an
/// element of an inline array) the line of the nearest enclosing key or
/// table header that is there.
pub fn find_line(source: &str, field: &str) -> Option<usize> {
    let mut target = parse_path(field)?;
    let entries = entries(source);
    while !target.is_empty() {
        if let Some((_, line)) = entries.iter().find(|(p, _)| *p == target) {
            return Some(*line);
        }
        target.pop();
    }
    None
}

/// Dotted path of the key defined on `line`, if that line holds a key.
pub fn field_at_line(source: &str, line: usize) -> Option<String> {
    entries(source)
        .into_iter()
        .find(|(_, l)| *l == line)
        .map(|(p, _)| format_path(&p))
}

/// 1-based line of a byte offset.
pub fn line_of_offset(source: &str, offset: usize) -> usize {
    let end = offset.min(source.len());
    source.as_bytes()[..end]
        .iter()
        .filter(|b| **b == b'\n')
        .count()
        + 1
}

/// `a."b.c" . d` -> [a, b.c, d].
fn split_key(key: &str) -> Vec<Seg> {
    let mut segs = Vec::new();
    let mut cur = String::new();
    let mut quote: Option<char> = None;
    for ch in key.chars() {
        match quote {
            Some(q) if ch == q => quote = None,
            Some(_) => cur.push(ch),
            None if ch == '"' || ch == '\'' => quote = Some(ch),
            None if ch == '.' => segs.push(Seg::Key(std::mem::take(&mut cur).trim().to_string())),
            None => cur.push(ch),
        }
    }
    segs.push(Seg::Key(cur.trim().to_string()));
    segs
}

fn strip_comment(line: &str) -> String {
    let mut scan = Scanner::default();
    scan.feed(line);
    line[..scan.code_end].to_string()
}

/// Carries string and bracket state from line to line.
#[derive(Default)]
struct Scanner {
    multiline: Option<&'static str>,
    depth: i32,
    code_end: usize,
}

impl Scanner {
    fn continued(&self) -> bool {
        self.multiline.is_some() || self.depth > 0
    }

    /// Walk one line; returns the byte index of its key's `=` (if the line
    /// starts outside any value and has one).
    fn feed(&mut self, line: &str) -> Option<usize> {
        let starts_inside = self.continued();
        let bytes = line.as_bytes();
        let mut eq = None;
        let mut i = 0;
        self.code_end = line.len();
        while i < bytes.len() {
            if let Some(delim) = self.multiline {
                match line[i..].find(delim) {
                    Some(j) => {
                        i += j + 3;
                        self.multiline = None;
                        continue;
                    }
                    None => return eq,
                }
            }
            match bytes[i] {
                b'#' => {
                    self.code_end = i;
                    return eq;
                }
                q @ (b'"' | b'\'') => {
                    let triple = if q == b'"' { "\"\"\"" } else { "'''" };
                    if line[i..].starts_with(triple) {
                        self.multiline = Some(triple);
                        i += 3;
                        continue;
                    }
                    i += 1;
                    while i < bytes.len() && bytes[i] != q {
                        if q == b'"' && bytes[i] == b'\\' {
                            i += 1;
                        }
                        i += 1;
                    }
                    i += 1;
                    continue;
                }
                b'[' | b'{' => self.depth += 1,
                b']' | b'}' => self.depth -= 1,
                b'=' if eq.is_none() && !starts_inside && self.depth == 0 => eq = Some(i),
                _ => {}
            }
            i += 1;
        }
        eq
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SRC: &str = r#"# a comment with = and [brackets]
name = "x = [1"
end_time_s = 1.0

[tank]
length_m = 0.584 # trailing = comment
height_m = 0.3

[probes]
gauges_x_m = [
  0.3,
  0.5,
]
front = true

[[probes.pressure]]
name = "a"
x_m = 0.1

[[probes.pressure]]
name = """multi
y_m = 3
"""
x_m = 0.2

[numerics]
"cfl" = 0.3
snapshots.times_s = [0.1]
"#;

    #[test]
    fn finds_keys_in_their_tables() {
        assert_eq!(find_line(SRC, "name"), Some(2));
        assert_eq!(find_line(SRC, "end_time_s"), Some(3));
        assert_eq!(find_line(SRC, "tank.length_m"), Some(6));
        assert_eq!(find_line(SRC, "tank.height_m"), Some(7));
        assert_eq!(find_line(SRC, "probes.gauges_x_m[1]"), Some(10));
        assert_eq!(find_line(SRC, "probes.front"), Some(14));
        assert_eq!(find_line(SRC, "probes.pressure[0].x_m"), Some(18));
        assert_eq!(find_line(SRC, "probes.pressure[1].x_m"), Some(24));
        assert_eq!(find_line(SRC, "numerics.cfl"), Some(27));
        assert_eq!(find_line(SRC, "numerics.snapshots.times_s"), Some(28));
    }

    #[test]
    fn falls_back_to_the_enclosing_table() {
        assert_eq!(find_line(SRC, "tank.outflow"), Some(5));
        assert_eq!(find_line(SRC, "probes.pressure[1].y_m"), Some(20));
        assert_eq!(find_line(SRC, "probes.pressure[1]"), Some(20));
        assert_eq!(find_line(SRC, "column.width_m"), None);
    }

    #[test]
    fn key_at_line_and_offsets() {
        assert_eq!(field_at_line(SRC, 27).as_deref(), Some("numerics.cfl"));
        assert_eq!(field_at_line(SRC, 11), None);
        assert_eq!(line_of_offset("a\nb\nc", 0), 1);
        assert_eq!(line_of_offset("a\nb\nc", 2), 2);
        assert_eq!(line_of_offset("a\nb\nc", 99), 3);
    }

    #[test]
    fn paths_parse_and_print() {
        let p = parse_path("probes.pressure[1].x_m").unwrap();
        assert_eq!(
            p,
            vec![
                Seg::Key("probes".into()),
                Seg::Key("pressure".into()),
                Seg::Index(1),
                Seg::Key("x_m".into())
            ]
        );
        assert_eq!(format_path(&p), "probes.pressure[1].x_m");
        assert!(parse_path("a..b").is_none());
        assert!(parse_path("a[x]").is_none());
        assert!(parse_path("").is_none());
    }
}
