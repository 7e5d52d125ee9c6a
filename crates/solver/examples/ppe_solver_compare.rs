//! Measures PPE solvers on real systems: the Jacobi-preconditioned BiCGSTAB
//! of `linear_solver` against sprs' own (unpreconditioned) BiCGSTAB, on the
//! pressure Poisson systems of experiment 1 at several times.
//! `cargo run --release -p isph-solver --example ppe_solver_compare -- [dr] [reps]`
use isph_solver::kernel::CubicSpline;
use isph_solver::linear_solver::BiCgStab;
use isph_solver::solver::Simulation;
use isph_solver::{KernelKind, RunSettings, Scene};
use sprs::linalg::bicgstab::BiCGSTAB;
use sprs::CsVec;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dr: f64 = args.get(1).map_or(0.006, |s| s.parse().unwrap());
    let reps: usize = args.get(2).map_or(5, |s| s.parse().unwrap());
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../studies/scenes/koshizuka_oka_1996.toml"
    );
    let scene: Scene = toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let tol = scene.numerics.ppe_tolerance;
    let settings = RunSettings {
        spacing_m: dr,
        kernel: KernelKind::Cubic,
        end_time_s: None,
    };
    let mut sim = Simulation::<CubicSpline>::new(&scene, &settings);
    sim.keep_system = true;
    println!("| t (s) | unknowns | nnz | ours: iterations | ours: median ms | sprs: iterations | sprs: median ms | ratio sprs/ours |");
    println!("|---|---|---|---|---|---|---|---|");
    for t_probe in [0.05, 0.2, 0.4, 0.8] {
        while sim.t < t_probe {
            let dt = sim.time_step();
            sim.step(dt).expect("no fault");
        }
        let (a, b) = sim.last_system.clone().unwrap();
        let b_norm = b.iter().map(|v| v * v).sum::<f64>().sqrt();
        let (mut ours_ms, mut ours_it) = (Vec::new(), 0);
        for _ in 0..reps {
            let mut x = vec![0.0; b.len()];
            let t0 = Instant::now();
            let rep = BiCgStab::default().solve(&a, &b, &mut x, tol, 10_000);
            ours_ms.push(t0.elapsed().as_secs_f64() * 1e3);
            ours_it = rep.iterations;
        }
        let (mut sprs_ms, mut sprs_it) = (Vec::new(), String::new());
        let bv = CsVec::new(b.len(), (0..b.len()).collect(), b.clone());
        let x0 = CsVec::new(b.len(), (0..b.len()).collect(), vec![0.0; b.len()]);
        for _ in 0..reps {
            let t0 = Instant::now();
            let res = BiCGSTAB::<'_, f64, _, _>::solve(
                a.view(),
                x0.view(),
                bv.view(),
                tol * b_norm,
                10_000,
            );
            sprs_ms.push(t0.elapsed().as_secs_f64() * 1e3);
            sprs_it = match res {
                Ok(s) => s.iteration_count().to_string(),
                Err(s) => format!("{} (not converged)", s.iteration_count()),
            };
        }
        let (mo, ms) = (median(ours_ms), median(sprs_ms));
        println!(
            "| {:.2} | {} | {} | {} | {:.2} | {} | {:.2} | {:.1} |",
            sim.t,
            b.len(),
            a.nnz(),
            ours_it,
            mo,
            sprs_it,
            ms,
            ms / mo
        );
    }
}
