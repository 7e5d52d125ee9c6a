//! Profile of a short case: callgrind (instructions, exact and insensitive
//! to the other load on a shared machine) on the release build, whose
//! line tables give file names. perf is tried for hardware counters first
//! only to report whether they work here (on a VM they usually do not).

use crate::child::{run_child, CaseSpec};
use isph_harness::table::Table;
use isph_solver::KernelKind;
use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

#[derive(Clone, Debug, PartialEq)]
pub struct ProfileEntry {
    /// Self instructions (Ir).
    pub instructions: u64,
    pub percent: f64,
    /// "file:function", "file:line", or a file.
    pub what: String,
    /// The source text of a line entry.
    pub source: Option<String>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    pub tool: String,
    pub case: String,
    pub total_instructions: u64,
    pub functions: Vec<ProfileEntry>,
    pub lines: Vec<ProfileEntry>,
    /// Lines with inlined library code charged to the project line that called it.
    pub own_lines: Vec<ProfileEntry>,
    pub files: Vec<ProfileEntry>,
    pub perf_note: String,
}

fn tool_works(cmd: &str, args: &[&str]) -> Option<String> {
    let o = Command::new(cmd).args(args).output().ok()?;
    o.status.success().then(|| {
        format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        )
    })
}

/// Whether perf's hardware instruction counter works on this machine.
pub fn perf_note() -> String {
    match tool_works("perf", &["stat", "-e", "instructions", "true"]) {
        None => "perf: not installed or not permitted".into(),
        Some(out) if out.contains("<not supported>") || out.contains("<not counted>") => {
            "perf is installed but its hardware counters are not supported here (`perf stat -e instructions` reports <not supported>, a VM); callgrind counts instructions instead".into()
        }
        Some(_) => "perf hardware counters work here; the table is callgrind's (exact instruction counts, unaffected by other load)".into(),
    }
}

/// Self cost (first event, Ir) of a callgrind output file, by function
/// and by source line (inlined code counts at its own file and line).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CallgrindCosts {
    pub total: u64,
    /// ((file, function), Ir)
    pub by_function: Vec<((String, String), u64)>,
    /// ((file, line), Ir)
    pub by_line: Vec<((String, u64), u64)>,
    /// (file, Ir)
    pub by_file: Vec<(String, u64)>,
    /// ((file, line), Ir) with the cost of inlined standard-library and
    /// dependency code charged to the last line of the project's own code
    /// before it in the same function (a heuristic: callgrind records no
    /// inline stack); line 0 when no own line came first.
    pub by_own_line: Vec<((String, u64), u64)>,
}

/// A source path of the project itself (not the standard library, a
/// registry crate or a system library).
pub fn is_own(path: &str) -> bool {
    path.contains("crates/") && !path.contains("/registry/") && !path.starts_with("/rustc/")
}

/// Parse the callgrind format (name compression "(id) name", absolute or
/// relative "+n"/"-n"/"*" positions; the cost line after `calls=` is an
/// inclusive call cost and is not self cost).
pub fn parse_callgrind(text: &str) -> CallgrindCosts {
    use std::collections::HashMap;
    let mut files: HashMap<String, String> = HashMap::new();
    let mut fns: HashMap<String, String> = HashMap::new();
    let resolve = |map: &mut HashMap<String, String>, v: &str| -> String {
        let v = v.trim();
        if let Some(rest) = v.strip_prefix('(') {
            if let Some((id, name)) = rest.split_once(')') {
                let name = name.trim();
                if !name.is_empty() {
                    map.insert(id.to_string(), name.to_string());
                    return name.to_string();
                }
                return map.get(id).cloned().unwrap_or_else(|| format!("({id})"));
            }
        }
        v.to_string()
    };
    let mut fn_file = String::new();
    let mut file = String::new();
    let mut func = String::new();
    let mut last_line: u64 = 0;
    let mut skip_next = false;
    let mut total = 0u64;
    let mut by_fn: HashMap<(String, String), u64> = HashMap::new();
    let mut by_line: HashMap<(String, u64), u64> = HashMap::new();
    let mut by_own: HashMap<(String, u64), u64> = HashMap::new();
    let mut own: Option<(String, u64)> = None;
    for line in text.lines() {
        if let Some(v) = line.strip_prefix("fl=") {
            fn_file = resolve(&mut files, v);
            file = fn_file.clone();
        } else if let Some(v) = line
            .strip_prefix("fi=")
            .or_else(|| line.strip_prefix("fe="))
        {
            file = resolve(&mut files, v);
        } else if let Some(v) = line.strip_prefix("fn=") {
            // as callgrind_annotate: a function belongs to the file in effect
            func = resolve(&mut fns, v);
            fn_file = file.clone();
            own = None;
        } else if let Some(v) = line
            .strip_prefix("cfi=")
            .or_else(|| line.strip_prefix("cfl="))
        {
            resolve(&mut files, v);
        } else if let Some(v) = line.strip_prefix("cfn=") {
            resolve(&mut fns, v);
        } else if line.starts_with("calls=") {
            skip_next = true;
        } else if line.starts_with(|c: char| c.is_ascii_digit() || c == '+' || c == '-' || c == '*')
        {
            let mut it = line.split_whitespace();
            let pos = it.next().unwrap_or("*");
            // the same line, a line relative to the last, or a line
            let n = |d: &str| d.parse::<u64>().unwrap_or(0);
            let ln = match pos.split_at(1) {
                ("*", _) => last_line,
                ("+", d) => last_line + n(d),
                ("-", d) => last_line.saturating_sub(n(d)),
                _ => n(pos),
            };
            last_line = ln;
            let cost: u64 = it.next().and_then(|c| c.parse().ok()).unwrap_or(0);
            if skip_next {
                skip_next = false;
                continue;
            }
            total += cost;
            *by_fn.entry((fn_file.clone(), func.clone())).or_default() += cost;
            *by_line.entry((file.clone(), ln)).or_default() += cost;
            if is_own(&file) {
                own = Some((file.clone(), ln));
            }
            let key = own.clone().unwrap_or_else(|| (fn_file.clone(), 0));
            *by_own.entry(key).or_default() += cost;
        }
    }
    let mut by_file: HashMap<String, u64> = HashMap::new();
    for ((f, _), c) in &by_line {
        *by_file.entry(f.clone()).or_default() += c;
    }
    fn sorted<K: Ord + Clone>(m: HashMap<K, u64>) -> Vec<(K, u64)> {
        let mut v: Vec<(K, u64)> = m.into_iter().collect();
        v.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
        v
    }
    CallgrindCosts {
        total,
        by_function: sorted(by_fn),
        by_line: sorted(by_line),
        by_file: sorted(by_file),
        by_own_line: sorted(by_own),
    }
}

/// A recorded source path made short: the workspace's own paths stay,
/// the standard library becomes `std:...`, registry crates `<crate-x.y>/...`.
pub fn short_path(p: &str) -> String {
    if let Some(k) = p.find("/library/") {
        if p.starts_with("/rustc/") {
            return format!("std:{}", &p[k + "/library/".len()..]);
        }
    }
    if is_own(p) {
        if let Some(k) = p.find("crates/") {
            return p[k..].to_string();
        }
    }
    if let Some(k) = p.find("/registry/src/") {
        let rest = &p[k + "/registry/src/".len()..];
        if let Some((_, krate)) = rest.split_once('/') {
            return krate.to_string();
        }
    }
    p.to_string()
}

/// Experiment 1 at dr = 0.006 to t = 0.1 s (quick: dr = 0.008 to 0.05 s),
/// cubic, one thread, under callgrind.
pub fn profile_short_case(root: &Path, work: &Path, quick: bool) -> Result<Profile, String> {
    if tool_works("valgrind", &["--version"]).is_none() {
        return Err(format!(
            "valgrind is not installed (`apt-get install valgrind`); {}",
            perf_note()
        ));
    }
    let (dr, end) = if quick { (0.008, 0.05) } else { (0.006, 0.1) };
    let spec = CaseSpec {
        scene: root.join("studies/scenes/koshizuka_oka_1996.toml"),
        spacing_m: dr,
        kernel: KernelKind::Cubic,
        end_time_s: Some(end),
        overrides: Vec::new(),
    };
    std::fs::create_dir_all(work).map_err(|e| e.to_string())?;
    let out = work.join("callgrind.out");
    let prefix = vec![
        "valgrind".to_string(),
        "--tool=callgrind".to_string(),
        format!("--callgrind-out-file={}", out.display()),
    ];
    let r = run_child(
        None,
        &spec,
        work,
        "profile",
        &prefix,
        &[("RAYON_NUM_THREADS", "1")],
    )?;
    let text = std::fs::read_to_string(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    let costs = parse_callgrind(&text);
    if costs.total == 0 {
        return Err("callgrind recorded no instructions".into());
    }
    // a source line's entry: where it is and its text
    let line =
        |(f, l): &(String, u64)| (format!("{}:{l}", short_path(f)), source_line(root, f, *l));
    Ok(Profile {
        tool: "valgrind --tool=callgrind (self instructions), RAYON_NUM_THREADS=1".into(),
        case: format!(
            "experiment 1, dr = {dr}, cubic, to t = {end} s: {} particles, {} steps",
            r.summary.particles.total, r.summary.steps
        ),
        total_instructions: costs.total,
        functions: top(&costs.by_function, costs.total, 12, |(f, name)| {
            (format!("{}: {}", short_path(f), name), None)
        }),
        lines: top(&costs.by_line, costs.total, 15, line),
        own_lines: top(&costs.by_own_line, costs.total, 15, line),
        files: top(&costs.by_file, costs.total, 10, |f| (short_path(f), None)),
        perf_note: perf_note(),
    })
}

fn source_line(root: &Path, file: &str, line: u64) -> Option<String> {
    let p = Path::new(file);
    let p = if p.is_absolute() {
        p.to_path_buf()
    } else {
        root.join(p)
    };
    let text = std::fs::read_to_string(p).ok()?;
    let l = text.lines().nth(line.checked_sub(1)? as usize)?.trim();
    Some(l.chars().take(110).collect())
}

/// The first `n` of `costs` (sorted, dearest first) as entries, `what`
/// giving each key's name and, for a source line, its text.
fn top<K>(
    costs: &[(K, u64)],
    total: u64,
    n: usize,
    what: impl Fn(&K) -> (String, Option<String>),
) -> Vec<ProfileEntry> {
    costs
        .iter()
        .take(n)
        .map(|(k, ir)| {
            let (what, source) = what(k);
            ProfileEntry {
                instructions: *ir,
                percent: *ir as f64 / total.max(1) as f64 * 100.0,
                what,
                source,
            }
        })
        .collect()
}

fn cell(s: &str, n: usize) -> String {
    let t: String = s.chars().take(n).collect();
    t.replace('|', "\\|").replace('`', "'")
}

pub fn markdown(p: &Profile) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} on {}; {:.3e} instructions in all. {}.\n",
        p.tool, p.case, p.total_instructions as f64, p.perf_note
    );
    s.push_str(
        "Most of the hot code is inlined into closures of parallel loops, so the \
         function names say little: the source lines (inlined code counted at its own file \
         and line) say where the instructions go. The first table charges inlined \
         standard-library and dependency code (iterator adapters, comparisons, sums) to the \
         project's line that called it (the last own line before it in the same function: a \
         heuristic, callgrind keeps no inline stack); the second is the raw count per line.\n\n",
    );
    let tables = [
        (
            "### Top source lines of the project, inlined library code included",
            &p.own_lines,
            "file:line",
            90,
        ),
        ("\n### Top source lines, raw", &p.lines, "file:line", 90),
        ("\n### Top files", &p.files, "file", 120),
        (
            "\n### Top functions (self)",
            &p.functions,
            "file: function",
            160,
        ),
    ];
    for (title, entries, what, width) in tables {
        // line entries have a column of their source text
        let lines = what == "file:line";
        let heads = ["#", "% of instructions", what, "source"];
        let mut t = Table::new(heads.into_iter().take(if lines { 4 } else { 3 }));
        for (k, e) in entries.iter().enumerate() {
            let mut row = vec![
                (k + 1).to_string(),
                format!("{:.2}", e.percent),
                format!("`{}`", cell(&e.what, width)),
            ];
            if lines {
                row.push(format!(
                    "`{}`",
                    cell(e.source.as_deref().unwrap_or(""), 110)
                ));
            }
            t.row(row);
        }
        let _ = write!(s, "{title}\n\n{}", t.render());
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_profile_tables() {
        let e = |what: &str, source: Option<&str>| ProfileEntry {
            instructions: 10,
            percent: 12.345,
            what: what.into(),
            source: source.map(String::from),
        };
        let p = Profile {
            tool: "callgrind".into(),
            case: "a case".into(),
            total_instructions: 1234,
            functions: vec![e("crates/a.rs: f", None)],
            lines: vec![e("crates/a.rs:3", Some("x | `y`")), e("b.rs:1", None)],
            own_lines: vec![e("crates/a.rs:3", Some("x"))],
            files: vec![e("crates/a.rs", None)],
            perf_note: "no perf".into(),
        };
        let md = markdown(&p);
        assert!(md.starts_with("callgrind on a case; 1.234e3 instructions in all. no perf.\n\n"));
        assert!(md.contains(
            "per line.\n\n### Top source lines of the project, inlined library code included\n\n\
             | # | % of instructions | file:line | source |\n|---|---|---|---|\n\
             | 1 | 12.35 | `crates/a.rs:3` | `x` |\n\n### Top source lines, raw\n\n\
             | # | % of instructions | file:line | source |\n|---|---|---|---|\n\
             | 1 | 12.35 | `crates/a.rs:3` | `x \\| 'y'` |\n| 2 | 12.35 | `b.rs:1` | `` |\n\n\
             ### Top files\n\n| # | % of instructions | file |\n|---|---|---|\n\
             | 1 | 12.35 | `crates/a.rs` |\n\n### Top functions (self)\n\n\
             | # | % of instructions | file: function |\n|---|---|---|\n\
             | 1 | 12.35 | `crates/a.rs: f` |\n"
        ));
        assert!(md.ends_with("`crates/a.rs: f` |\n"));
    }

    #[test]
    fn parses_the_callgrind_format() {
        // fn f in a.rs: 10 at line 3, then inlined b.rs line 7: 5 and (+2) line 9: 4,
        // a call to g (inclusive 100, not self cost), back in a.rs (*) line 3: 1;
        // fn g (compressed name reuse): 100 at line 20.
        let text = "\
events: Ir
fl=(1) crates/a.rs
fn=(1) f
3 10
fi=(2) /rustc/x/library/core/src/b.rs
7 5
+2 4
fe=(1)
cfn=(2) g
calls=1 20
9 100
* 1
fn=(2)
20 100
";
        let c = parse_callgrind(text);
        assert_eq!(c.total, 120);
        // g's block starts after `fe=(1)`: the file in effect is a.rs
        assert_eq!(c.by_function[0], (("crates/a.rs".into(), "g".into()), 100));
        assert_eq!(c.by_function[1], (("crates/a.rs".into(), "f".into()), 20));
        let line = |f: &str, l: u64| {
            c.by_line
                .iter()
                .find(|x| x.0 == (f.to_string(), l))
                .map(|x| x.1)
        };
        assert_eq!(line("crates/a.rs", 3), Some(10));
        assert_eq!(line("/rustc/x/library/core/src/b.rs", 7), Some(5));
        assert_eq!(line("/rustc/x/library/core/src/b.rs", 9), Some(4));
        // '*' after the call line 9 is line 9 of a.rs
        assert_eq!(line("crates/a.rs", 9), Some(1));
        assert_eq!(line("crates/a.rs", 20), Some(100));
        assert_eq!(c.by_file[0], ("crates/a.rs".into(), 111));
        // the inlined library lines are charged to a.rs:3, the own line before them
        let own = |l: u64| {
            c.by_own_line
                .iter()
                .find(|x| x.0 == ("crates/a.rs".to_string(), l))
                .map(|x| x.1)
        };
        assert_eq!(own(3), Some(19));
        assert_eq!(own(9), Some(1));
        assert_eq!(own(20), Some(100));
        assert_eq!(c.by_own_line.iter().map(|x| x.1).sum::<u64>(), 120);
        assert!(is_own("/work/main/crates/solver/src/a.rs"));
        assert!(!is_own(
            "/root/.cargo/registry/src/i/sprs-0.11.3/src/crates/x.rs"
        ));
        assert_eq!(
            short_path("/rustc/abc/library/core/src/cmp.rs"),
            "std:core/src/cmp.rs"
        );
        assert_eq!(
            short_path("/root/.cargo/registry/src/index.crates.io-1949/sprs-0.11.3/src/lib.rs"),
            "sprs-0.11.3/src/lib.rs"
        );
    }
}
