// FNV-1a 64 over crates/solver/src/**/*.rs and crates/solver/Cargo.toml
// (relative path, NUL, bytes, in path order). Kept outside src/ so that it
// is not part of what it hashes. Included by the build scripts of isph-study
// (case ids) and isph-bench, and by isph-bench's library at run time, so a
// report can tell whether the binary's solver is the one on disk.

pub fn solver_source_hash(solver: &std::path::Path) -> u64 {
    fn files(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
        let Ok(rd) = std::fs::read_dir(dir) else {
            return;
        };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                files(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    let mut list = Vec::new();
    files(&solver.join("src"), &mut list);
    list.push(solver.join("Cargo.toml"));
    list.sort();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in &list {
        let rel = p
            .strip_prefix(solver)
            .unwrap_or(p)
            .to_string_lossy()
            .replace('\\', "/");
        let bytes = std::fs::read(p).unwrap_or_default();
        for b in rel
            .as_bytes()
            .iter()
            .chain([0u8].iter())
            .chain(bytes.iter())
        {
            h ^= *b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}
