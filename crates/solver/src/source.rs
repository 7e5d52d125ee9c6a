//! The solver's own source, hashed, so that case ids and reports name the
//! code that ran: FNV-1a 64 over Cargo.toml and src/**/*.rs (path relative
//! to the crate, NUL, the bytes; in path order).
//!
//! The bytes are compiled in with `include_bytes!`, which rustc tracks like
//! any source file: the hash is rebuilt with the solver, always. (It used to
//! come from dependants' build scripts watching these files, and cargo was
//! seen to keep such a script fresh after an edit, so case ids named the old
//! solver and stale cached cases were reused.) A test checks that the list
//! holds every file on disk.

use std::path::Path;
use std::sync::OnceLock;

/// Every file hashed, in the order `source_hash_on_disk` sorts them.
const FILES: &[(&str, &[u8])] = &[
    ("Cargo.toml", include_bytes!("../Cargo.toml")),
    (
        "src/amg/aggregation.rs",
        include_bytes!("amg/aggregation.rs"),
    ),
    ("src/amg/bicgstab.rs", include_bytes!("amg/bicgstab.rs")),
    ("src/amg/coarsest.rs", include_bytes!("amg/coarsest.rs")),
    ("src/amg/csr.rs", include_bytes!("amg/csr.rs")),
    ("src/amg/cycle.rs", include_bytes!("amg/cycle.rs")),
    ("src/amg/galerkin.rs", include_bytes!("amg/galerkin.rs")),
    ("src/amg/hierarchy.rs", include_bytes!("amg/hierarchy.rs")),
    ("src/amg/mod.rs", include_bytes!("amg/mod.rs")),
    ("src/geometry.rs", include_bytes!("geometry.rs")),
    ("src/ilu.rs", include_bytes!("ilu.rs")),
    ("src/kernel.rs", include_bytes!("kernel.rs")),
    ("src/lib.rs", include_bytes!("lib.rs")),
    (
        "src/linear_solver/bicgstab.rs",
        include_bytes!("linear_solver/bicgstab.rs"),
    ),
    (
        "src/linear_solver/fused.rs",
        include_bytes!("linear_solver/fused.rs"),
    ),
    (
        "src/linear_solver/jacobi.rs",
        include_bytes!("linear_solver/jacobi.rs"),
    ),
    (
        "src/linear_solver/mod.rs",
        include_bytes!("linear_solver/mod.rs"),
    ),
    (
        "src/linear_solver/ssor.rs",
        include_bytes!("linear_solver/ssor.rs"),
    ),
    (
        "src/linear_solver/sweeps.rs",
        include_bytes!("linear_solver/sweeps.rs"),
    ),
    (
        "src/linear_solver/vector.rs",
        include_bytes!("linear_solver/vector.rs"),
    ),
    ("src/neighbours.rs", include_bytes!("neighbours.rs")),
    ("src/output.rs", include_bytes!("output.rs")),
    ("src/particles.rs", include_bytes!("particles.rs")),
    (
        "src/pressure_poisson.rs",
        include_bytes!("pressure_poisson.rs"),
    ),
    ("src/probes.rs", include_bytes!("probes.rs")),
    ("src/scene/mod.rs", include_bytes!("scene/mod.rs")),
    ("src/scene/numerics.rs", include_bytes!("scene/numerics.rs")),
    ("src/scene/validate.rs", include_bytes!("scene/validate.rs")),
    (
        "src/scheme/boundary.rs",
        include_bytes!("scheme/boundary.rs"),
    ),
    ("src/scheme/density.rs", include_bytes!("scheme/density.rs")),
    (
        "src/scheme/free_surface.rs",
        include_bytes!("scheme/free_surface.rs"),
    ),
    (
        "src/scheme/kernel_correction.rs",
        include_bytes!("scheme/kernel_correction.rs"),
    ),
    ("src/scheme/mod.rs", include_bytes!("scheme/mod.rs")),
    (
        "src/scheme/ppe_laplacian.rs",
        include_bytes!("scheme/ppe_laplacian.rs"),
    ),
    (
        "src/scheme/ppe_source.rs",
        include_bytes!("scheme/ppe_source.rs"),
    ),
    (
        "src/scheme/pressure_gradient.rs",
        include_bytes!("scheme/pressure_gradient.rs"),
    ),
    (
        "src/scheme/shifting.rs",
        include_bytes!("scheme/shifting.rs"),
    ),
    (
        "src/scheme/viscosity.rs",
        include_bytes!("scheme/viscosity.rs"),
    ),
    ("src/solver/checks.rs", include_bytes!("solver/checks.rs")),
    ("src/solver/mod.rs", include_bytes!("solver/mod.rs")),
    (
        "src/solver/pressure.rs",
        include_bytes!("solver/pressure.rs"),
    ),
    (
        "src/solver/run_loop.rs",
        include_bytes!("solver/run_loop.rs"),
    ),
    (
        "src/solver/time_step.rs",
        include_bytes!("solver/time_step.rs"),
    ),
    ("src/source.rs", include_bytes!("source.rs")),
    ("src/team.rs", include_bytes!("team.rs")),
    ("src/test_support.rs", include_bytes!("test_support.rs")),
];

fn fnv1a64<'a>(files: impl Iterator<Item = (String, std::borrow::Cow<'a, [u8]>)>) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for (name, bytes) in files {
        for b in name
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

/// The hash of the source this solver was compiled from.
pub fn source_hash() -> u64 {
    static HASH: OnceLock<u64> = OnceLock::new();
    *HASH.get_or_init(|| fnv1a64(FILES.iter().map(|(n, b)| (n.to_string(), (*b).into()))))
}

/// `source_hash` as 16 hex digits, as case ids and reports print it.
pub fn source_hash_hex() -> &'static str {
    static HEX: OnceLock<String> = OnceLock::new();
    HEX.get_or_init(|| format!("{:016x}", source_hash()))
}

/// The same hash of the solver's files as they are on disk now, given the
/// crate's folder (`crates/solver`): a report can say whether the binary's
/// solver is the one in the checkout.
pub fn source_hash_on_disk(solver: &Path) -> u64 {
    fn rs_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
        let Ok(rd) = std::fs::read_dir(dir) else {
            return;
        };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                rs_files(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    let mut list = Vec::new();
    rs_files(&solver.join("src"), &mut list);
    list.push(solver.join("Cargo.toml"));
    list.sort();
    fnv1a64(list.iter().map(|p| {
        let rel = p.strip_prefix(solver).unwrap_or(p);
        let name = rel.to_string_lossy().replace('\\', "/");
        (name, std::fs::read(p).unwrap_or_default().into())
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_compiled_in_list_is_every_source_file_on_disk() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
        fn walk(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
            for e in std::fs::read_dir(dir).unwrap().flatten() {
                let p = e.path();
                if p.is_dir() {
                    walk(&p, out);
                } else if p.extension().is_some_and(|x| x == "rs") {
                    out.push(p);
                }
            }
        }
        let mut paths = vec![dir.join("Cargo.toml")];
        walk(&dir.join("src"), &mut paths);
        paths.sort();
        let on_disk: Vec<String> = paths
            .iter()
            .map(|p| {
                p.strip_prefix(dir)
                    .unwrap()
                    .to_string_lossy()
                    .replace('\\', "/")
            })
            .collect();
        let listed: Vec<String> = FILES.iter().map(|(n, _)| n.to_string()).collect();
        assert_eq!(
            listed, on_disk,
            "source.rs FILES must list every file, in order"
        );
        assert_eq!(source_hash(), source_hash_on_disk(dir));
        assert_eq!(source_hash_hex().len(), 16);
    }

    #[test]
    fn any_byte_changes_the_hash() {
        let base = fnv1a64([("a".to_string(), b"xy".as_slice().into())].into_iter());
        let edited = fnv1a64([("a".to_string(), b"xz".as_slice().into())].into_iter());
        let renamed = fnv1a64([("b".to_string(), b"xy".as_slice().into())].into_iter());
        assert!(base != edited && base != renamed && edited != renamed);
    }
}
