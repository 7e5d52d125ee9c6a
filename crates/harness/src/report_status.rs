//! Which committed reports are current: each report names the solver source
//! hash it was written at; one written at another hash must say so at its
//! top (a "> **Stale" banner), or a reader would take its numbers for the
//! current solver's (`cargo xtask reports`, run by CI).

use std::path::{Path, PathBuf};

/// What a report says about the solver it was written at.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Status {
    /// Written at the current solver.
    Current,
    /// Written at another solver and labelled stale.
    LabelledStale { written_at: String },
    /// Written at another solver and not labelled: an error.
    Unlabelled { written_at: String },
    /// No solver hash found in the report.
    NoHash,
}

/// The first 16-hex-digit word after "source hash" in `text` (the form
/// every report writer uses: "source hash `x`", "(source hash x, ...").
pub fn written_at(text: &str) -> Option<String> {
    let lower = text.to_ascii_lowercase();
    let mut from = 0;
    while let Some(k) = lower[from..].find("source hash") {
        let start = from + k + "source hash".len();
        let tail = &lower[start..lower.len().min(start + 60)];
        // the hash follows within a few characters (a colon, a backtick,
        // a parenthesised remark of the writer)
        let words = tail.split(|c: char| !c.is_ascii_hexdigit());
        if let Some(h) = words.into_iter().find(|w| w.len() == 16) {
            return Some(h.to_string());
        }
        from = start;
    }
    None
}

/// A report is labelled stale by a bold block quote that says so ("> **Stale
/// since ...", "> **Partly stale since ...") in its first 40 lines.
pub fn labelled_stale(text: &str) -> bool {
    text.lines().take(40).any(|l| {
        let l = l.trim_start();
        l.starts_with("> **")
            && l[4..]
                .split("**")
                .next()
                .is_some_and(|b| b.to_ascii_lowercase().contains("stale"))
    })
}

/// The status of one report's text against the current source hash.
pub fn status(text: &str, current: &str) -> Status {
    match written_at(text) {
        None => Status::NoHash,
        Some(h) if current.starts_with(&h) || h.starts_with(current) => Status::Current,
        Some(h) if labelled_stale(text) => Status::LabelledStale { written_at: h },
        Some(h) => Status::Unlabelled { written_at: h },
    }
}

/// Every Markdown file under `reports/` (sorted), skipping the `-quick`
/// folders, which are not committed.
pub fn report_files(reports: &Path) -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let p = e.path();
            let name = e.file_name().to_string_lossy().to_string();
            if p.is_dir() {
                if !name.ends_with("-quick") && name != "cases" && name != "figures" {
                    walk(&p, out);
                }
            } else if name.ends_with(".md") {
                out.push(p);
            }
        }
    }
    let mut out = Vec::new();
    walk(reports, &mut out);
    out.sort();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const NOW: &str = "87a4191ebb42e622";

    #[test]
    fn finds_the_hash_in_each_writers_form() {
        for text in [
            "solver source hash `87a4191ebb42e622` (the source on disk)",
            "| solver | isph-solver 0.1.0 (source hash 87a4191ebb42e622, part of every case id) |",
            "- solver source hash (built into the binary that ran): `87a4191ebb42e622`",
        ] {
            assert_eq!(written_at(text).as_deref(), Some(NOW), "{text}");
            assert_eq!(status(text, NOW), Status::Current);
        }
        assert_eq!(written_at("configuration hash `08597bd7ce1ff0a9`"), None);
        assert_eq!(status("no hash here", NOW), Status::NoHash);
    }

    #[test]
    fn an_older_report_must_say_it_is_stale() {
        let old = "# Bench\n\nsolver source hash `b56c46fcf36a7503`\n";
        assert_eq!(
            status(old, NOW),
            Status::Unlabelled {
                written_at: "b56c46fcf36a7503".into()
            }
        );
        let labelled = format!("# Bench\n\n> **Stale since issue 29.** ...\n\n{old}");
        assert_eq!(
            status(&labelled, NOW),
            Status::LabelledStale {
                written_at: "b56c46fcf36a7503".into()
            }
        );
        let partly = format!("# Study\n\n> **Partly stale since issue 27.** ...\n\n{old}");
        assert!(matches!(status(&partly, NOW), Status::LabelledStale { .. }));
        // a quote that only mentions the word in its body is not a label
        let mention = format!("# Study\n\n> **Note.** nothing here is stale\n\n{old}");
        assert!(matches!(status(&mention, NOW), Status::Unlabelled { .. }));
        // a banner far down the page is not a label
        let buried = format!("{old}{}> **Stale\n", "line\n".repeat(50));
        assert!(matches!(status(&buried, NOW), Status::Unlabelled { .. }));
    }
}
