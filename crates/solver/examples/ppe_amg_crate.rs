//! An existing AMG crate against `amg/` on the same real PPE systems:
//! `nalgebra-sparse-linalg` (0.1.10, MIT, feature `amg`: Ruge-Stueben-style
//! coarsening, V-cycle with Gauss-Seidel, 50 Jacobi sweeps on the coarsest
//! level), used as the crate offers it (stand-alone V-cycles) and as
//! BiCGSTAB's right preconditioner (one V-cycle from zero, BiCGSTAB written
//! here), beside `AmgBiCgStab` W(1,1) on one thread and on the team. Every
//! solve stops on the relative true residual of the scene (1e-6), or at
//! `MAX_CYCLES`. Prints a Markdown table (medians of the repetitions).
//! `cargo run --release -p isph-solver --features nalgebra-sparse-linalg
//!     --example ppe_amg_crate -- [reps] [dr@t1,t2 ...]`
mod common;

use common::{cases, experiment_1, for_each_system, its, median, time_amg};
use isph_solver::amg::{AmgBiCgStab, Cycle};
use isph_solver::scene::SchemePreset;
use isph_solver::team::Team;
use nalgebra_sparse_linalg::iteratives::amg::level::{setup, Hierarchy};
use nalgebra_sparse_linalg::na_sparse::na::DVector;
use nalgebra_sparse_linalg::CsrMatrix;
use std::time::Instant;

/// Stand-alone cycles or BiCGSTAB iterations at most.
const MAX_CYCLES: usize = 300;

fn relative_residual(a: &CsrMatrix<f64>, b: &DVector<f64>, x: &DVector<f64>) -> f64 {
    (b - a * x).norm() / b.norm()
}

/// One V(1,1) cycle of the crate from zero: M^-1 v (tolerance 0: the
/// sweep counts are fixed, so M is a fixed linear operator).
fn cycle(h: &Hierarchy<f64>, v: &DVector<f64>) -> DVector<f64> {
    let mut x = DVector::zeros(v.len());
    let mut buf = DVector::zeros(v.len());
    h.vcycle(0, v, &mut x, &mut buf, 0.0, 1, 1);
    x
}

/// Stand-alone V(1,1) cycles until the tolerance: (cycles, converged).
fn cycles(
    h: &Hierarchy<f64>,
    a: &CsrMatrix<f64>,
    b: &DVector<f64>,
    x: &mut DVector<f64>,
    tol: f64,
) -> (usize, bool) {
    let mut buf = DVector::zeros(b.len());
    for it in 1..=MAX_CYCLES {
        h.vcycle(0, b, x, &mut buf, 0.0, 1, 1);
        if relative_residual(a, b, x) <= tol {
            return (it, true);
        }
    }
    (MAX_CYCLES, false)
}

/// BiCGSTAB right-preconditioned by the crate's cycle (van der Vorst 1992),
/// stopping on the true residual as `amg/` does.
fn bicgstab(
    h: &Hierarchy<f64>,
    a: &CsrMatrix<f64>,
    b: &DVector<f64>,
    x: &mut DVector<f64>,
    tol: f64,
) -> (usize, bool) {
    let b_norm = b.norm();
    let mut r = b - a * &*x;
    if r.norm() / b_norm <= tol {
        return (0, true);
    }
    let r_hat = r.clone();
    let (mut rho_old, mut alpha, mut omega) = (1.0, 1.0, 1.0);
    let mut p = DVector::zeros(b.len());
    let mut v = DVector::zeros(b.len());
    for it in 1..=MAX_CYCLES {
        let rho = r_hat.dot(&r);
        let beta = (rho / rho_old) * (alpha / omega);
        p = &r + beta * (&p - omega * &v);
        let p_hat = cycle(h, &p);
        v = a * &p_hat;
        alpha = rho / r_hat.dot(&v);
        let s = &r - alpha * &v;
        if s.norm() / b_norm <= tol {
            *x += alpha * &p_hat;
            return (it, true);
        }
        let s_hat = cycle(h, &s);
        let t = a * &s_hat;
        omega = t.dot(&s) / t.dot(&t);
        *x += alpha * &p_hat + omega * &s_hat;
        r = &s - omega * &t;
        if relative_residual(a, b, x) <= tol {
            return (it, true);
        }
        rho_old = rho;
    }
    (MAX_CYCLES, false)
}

fn hierarchy_bytes(h: &Hierarchy<f64>) -> usize {
    let csr = |m: &CsrMatrix<f64>| m.nnz() * 16 + (m.nrows() + 1) * 8;
    h.levels
        .iter()
        .map(|l| csr(&l.a) + csr(&l.p) + csr(&l.r) + csr(&l.diag))
        .sum()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let reps: usize = args.get(1).map_or(3, |s| s.parse().unwrap());
    let cases = if args.len() > 2 {
        cases(&args[2..])
    } else {
        vec![(0.006, vec![0.05]), (0.003, vec![0.05])]
    };
    let scene = experiment_1(SchemePreset::Stabilised);
    let tol = scene.numerics.ppe_tolerance;
    let threads = rayon::current_num_threads();
    let (one, team) = (Team::new(1), Team::new(threads));
    println!("| dr (m) | t (s) | unknowns | nnz | start | solver | iterations | set-up ms | solve ms | total ms | levels | operator complexity | hierarchy MB |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for_each_system(&scene, &cases, |dr, t, a, b, warm| {
        let n = b.len();
        let an = CsrMatrix::try_from_csr_data(
            n,
            n,
            a.indptr().to_proper().to_vec(),
            a.indices().to_vec(),
            a.data().to_vec(),
        )
        .expect("sorted CSR rows");
        let bn = DVector::from_column_slice(b);
        let row = |start: &str, name: &str, its: String, s: f64, v: f64, tail: String| {
            println!(
                    "| {dr} | {:.2} | {n} | {} | {start} | {name} | {its} | {s:.2} | {v:.2} | {:.2} | {tail} |",
                    t,
                    a.nnz(),
                    s + v
                );
        };
        for (start, x0) in [("zero", vec![0.0; n]), ("warm", warm.to_vec())] {
            // The crate: set-up (strength, coarsening, P, R, RAP) once
            // per repetition, then each way of solving.
            let (mut set, mut alone, mut krylov) = (Vec::new(), Vec::new(), Vec::new());
            let (mut alone_its, mut krylov_its) = ((0, false), (0, false));
            let mut shape = String::new();
            for _ in 0..reps {
                let t0 = Instant::now();
                let h = setup(an.clone(), 0.25, 100);
                set.push(t0.elapsed().as_secs_f64() * 1e3);
                let mut x = DVector::from_column_slice(&x0);
                let t1 = Instant::now();
                alone_its = cycles(&h, &an, &bn, &mut x, tol);
                alone.push(t1.elapsed().as_secs_f64() * 1e3);
                let mut x = DVector::from_column_slice(&x0);
                let t2 = Instant::now();
                krylov_its = bicgstab(&h, &an, &bn, &mut x, tol);
                krylov.push(t2.elapsed().as_secs_f64() * 1e3);
                let nnz: usize = h.levels.iter().map(|l| l.a.nnz()).sum();
                shape = format!(
                    "{} | {:.2} | {:.2}",
                    h.levels.len(),
                    nnz as f64 / an.nnz() as f64,
                    hierarchy_bytes(&h) as f64 / 1e6
                );
            }
            let s = median(set);
            let name = "nalgebra-sparse-linalg V(1,1) cycles, 1 thread";
            let v = median(alone);
            row(
                start,
                name,
                its(alone_its.0, alone_its.1),
                s,
                v,
                shape.clone(),
            );
            let name = "BiCGSTAB + nalgebra-sparse-linalg V(1,1), 1 thread";
            let v = median(krylov);
            row(start, name, its(krylov_its.0, krylov_its.1), s, v, shape);
            // amg/ W(1,1) on one thread and on the team.
            for (label, team_of) in [("1 thread", &one), ("team", &team)] {
                let mut amg = AmgBiCgStab::new(Cycle::W, 1);
                let (set, sol, rep_its) =
                    time_amg(&mut amg, team_of, a, b, &x0, tol, MAX_CYCLES, reps);
                let info = amg.info();
                let label = if label == "team" {
                    format!("amg/ W(1,1), {threads} threads")
                } else {
                    format!("amg/ W(1,1), {label}")
                };
                row(
                    start,
                    &label,
                    rep_its,
                    set,
                    sol,
                    format!(
                        "{} | {:.2} | {:.2}",
                        info.rows.len(),
                        info.operator_complexity,
                        info.bytes as f64 / 1e6
                    ),
                );
            }
        }
    });
}
