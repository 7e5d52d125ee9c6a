//! Measures the PPE preconditioners on real systems at several spacings:
//! BiCGSTAB with block SSOR (Eisenstat, omega 1.4, the paper preset's
//! default) and with the aggregation AMG of `amg` (V- and W-cycles, one or
//! two Gauss-Seidel sweeps), on the pressure Poisson systems of
//! experiment 1 at given times, from a zero guess and from the warm start.
//! Prints a Markdown table: iterations, set-up and solve times (medians),
//! hierarchy levels, operator complexity and memory.
//! `cargo run --release -p isph-solver --example ppe_preconditioners --
//!     [scheme paper|stabilised] [reps] [dr@t1,t2 ...]`
mod common;

use common::{cases, experiment_1, for_each_system, median, time_amg};
use isph_solver::amg::{AmgBiCgStab, Cycle};
use isph_solver::ilu::IluBiCgStab;
use isph_solver::linear_solver::SsorBiCgStab;
use isph_solver::scene::SchemePreset;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let scheme = args.get(1).map_or("paper", |s| s.as_str()).to_string();
    let reps: usize = args.get(2).map_or(3, |s| s.parse().unwrap());
    let cases = if args.len() > 3 {
        cases(&args[3..])
    } else {
        vec![(0.006, vec![0.05, 0.4]), (0.003, vec![0.05, 0.4])]
    };
    let scene = experiment_1(match scheme.as_str() {
        "paper" => SchemePreset::Paper,
        "stabilised" => SchemePreset::Stabilised,
        other => panic!("scheme {other}: paper or stabilised"),
    });
    let tol = scene.numerics.ppe_tolerance;
    let team = &isph_solver::team::Team::new(rayon::current_num_threads());
    println!(
        "| dr (m) | t (s) | unknowns | nnz | start | preconditioner | iterations | set-up ms | solve ms | total ms | levels | operator complexity | hierarchy MB |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for_each_system(&scene, &cases, |dr, t, a, b, warm| {
        let zero = vec![0.0; b.len()];
        for (start, x0) in [("zero", &zero[..]), ("warm", warm)] {
            let mut ssor = SsorBiCgStab::default();
            let mut ms = Vec::new();
            let mut its = 0;
            for _ in 0..reps {
                let mut x = x0.to_vec();
                let t0 = Instant::now();
                its = ssor.solve(team, a, b, &mut x, tol, 10_000, 1.4).iterations;
                ms.push(t0.elapsed().as_secs_f64() * 1e3);
            }
            let m = median(ms);
            println!(
                    "| {dr} | {:.2} | {} | {} | {start} | SSOR omega 1.4 | {its} | - | {m:.2} | {m:.2} | - | - | - |",
                    t,
                    b.len(),
                    a.nnz()
                );
            // Block ILU(0): its factorisation is part of every solve.
            let mut ilu = IluBiCgStab::default();
            let mut ms = Vec::new();
            let mut its = 0;
            for _ in 0..reps {
                let mut x = x0.to_vec();
                let t0 = Instant::now();
                its = ilu.solve(a, b, &mut x, tol, 10_000).iterations;
                ms.push(t0.elapsed().as_secs_f64() * 1e3);
            }
            let m = median(ms);
            println!(
                "| {dr} | {:.2} | {} | {} | {start} | block ILU(0) | {its} | (in solve) | {m:.2} | {m:.2} | - | - | - |",
                t,
                b.len(),
                a.nnz()
            );
            for (cycle, sweeps) in [(Cycle::V, 1), (Cycle::V, 2), (Cycle::W, 1), (Cycle::W, 2)] {
                let mut amg = AmgBiCgStab::new(cycle, sweeps);
                let (s, v, its) = time_amg(&mut amg, team, a, b, x0, tol, 10_000, reps);
                let info = amg.info();
                println!(
                        "| {dr} | {:.2} | {} | {} | {start} | AMG {cycle:?}({sweeps},{sweeps}) | {its} | {s:.2} | {v:.2} | {:.2} | {} | {:.2} | {:.2} |",
                        t,
                        b.len(),
                        a.nnz(),
                        s + v,
                        info.rows.len(),
                        info.operator_complexity,
                        info.bytes as f64 / 1e6
                    );
            }
        }
    });
}
