//! Measures PPE solvers on real systems: BiCGSTAB with the Jacobi and the
//! SSOR (Eisenstat) preconditioners of `linear_solver`, and sprs' own
//! unpreconditioned BiCGSTAB, on the pressure Poisson systems of
//! experiment 1 at several times, from a zero guess and from the solver's
//! warm start (the last step's pressure).
//! `cargo run --release -p isph-solver --example ppe_solver_compare -- [dr] [reps] [sprs]`
use isph_solver::kernel::CubicSpline;
use isph_solver::linear_solver::{BiCgStab, SolveReport, SsorBiCgStab};
use isph_solver::solver::Simulation;
use isph_solver::{KernelKind, RunSettings, Scene};
use sprs::linalg::bicgstab::BiCGSTAB;
use sprs::CsVec;
use std::time::Instant;

/// A named solve from a given initial guess.
type NamedSolver<'a> = (String, Box<dyn Fn(&mut [f64]) -> SolveReport + 'a>);

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dr: f64 = args.get(1).map_or(0.006, |s| s.parse().unwrap());
    let reps: usize = args.get(2).map_or(5, |s| s.parse().unwrap());
    let with_sprs = args.get(3).is_some_and(|s| s == "sprs");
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
    let team = &isph_solver::team::Team::new(rayon::current_num_threads());
    let mut sim = Simulation::<CubicSpline>::new(&scene, &settings);
    sim.keep_system = true;
    println!("| t (s) | unknowns | nnz | start | solver | iterations | true residual | median ms | ms / Jacobi's |");
    println!("|---|---|---|---|---|---|---|---|---|");
    // How good the warm start is: its distance from the new solution and the
    // residual it leaves, relative to the solution and to b.
    let mut warm_rows = Vec::new();
    for t_probe in [0.05, 0.2, 0.4, 0.8] {
        while sim.t < t_probe {
            let dt = sim.time_step();
            sim.step(dt).expect("no fault");
        }
        let (a, b, warm) = sim.last_system.clone().unwrap();
        let zero = vec![0.0; b.len()];
        let true_res = |x: &[f64]| {
            let mut ax = vec![0.0; b.len()];
            isph_solver::linear_solver::mat_vec(&a, x, &mut ax);
            let r: f64 = ax.iter().zip(&b).map(|(p, q)| (p - q) * (p - q)).sum();
            r.sqrt() / b.iter().map(|v| v * v).sum::<f64>().sqrt()
        };
        let mut exact = warm.clone();
        SsorBiCgStab::default().solve(team, &a, &b, &mut exact, 1e-12, 10_000, 1.4);
        let norm = |v: &[f64]| v.iter().map(|e| e * e).sum::<f64>().sqrt();
        let diff: Vec<f64> = exact.iter().zip(&warm).map(|(p, q)| p - q).collect();
        warm_rows.push((sim.t, norm(&diff) / norm(&exact), true_res(&warm)));
        for (start, x0) in [("zero", &zero), ("warm", &warm)] {
            let mut jacobi_ms = f64::NAN;
            let mut solvers: Vec<NamedSolver> = vec![(
                "Jacobi".into(),
                Box::new(|x: &mut [f64]| BiCgStab::default().solve(&a, &b, x, tol, 10_000)),
            )];
            for omega in [1.0, 1.2, 1.4, 1.6, 1.8] {
                let (a, b) = (&a, &b);
                solvers.push((
                    format!("SSOR omega {omega}"),
                    Box::new(move |x: &mut [f64]| {
                        SsorBiCgStab::default().solve(team, a, b, x, tol, 10_000, omega)
                    }),
                ));
            }
            for (name, solve) in &solvers {
                let (mut ms, mut rep, mut res) = (Vec::new(), None, 0.0);
                for _ in 0..reps {
                    let mut x = x0.clone();
                    let t0 = Instant::now();
                    rep = Some(solve(&mut x));
                    ms.push(t0.elapsed().as_secs_f64() * 1e3);
                    res = true_res(&x);
                }
                let (m, rep) = (median(ms), rep.unwrap());
                if name == "Jacobi" {
                    jacobi_ms = m;
                }
                println!(
                    "| {:.2} | {} | {} | {start} | {name} | {}{} | {res:.1e} | {m:.2} | {:.2} |",
                    sim.t,
                    b.len(),
                    a.nnz(),
                    rep.iterations,
                    if rep.converged {
                        ""
                    } else {
                        " (not converged)"
                    },
                    m / jacobi_ms
                );
            }
            if with_sprs && start == "zero" {
                let b_norm = b.iter().map(|v| v * v).sum::<f64>().sqrt();
                let bv = CsVec::new(b.len(), (0..b.len()).collect(), b.clone());
                let x0 = CsVec::new(b.len(), (0..b.len()).collect(), zero.clone());
                let mut ms = Vec::new();
                let mut its = String::new();
                for _ in 0..reps {
                    let t0 = Instant::now();
                    let res = BiCGSTAB::<'_, f64, _, _>::solve(
                        a.view(),
                        x0.view(),
                        bv.view(),
                        tol * b_norm,
                        10_000,
                    );
                    ms.push(t0.elapsed().as_secs_f64() * 1e3);
                    its = match res {
                        Ok(s) => s.iteration_count().to_string(),
                        Err(s) => format!("{} (not converged)", s.iteration_count()),
                    };
                }
                let m = median(ms);
                println!(
                    "| {:.2} | {} | {} | zero | sprs BiCGSTAB (unpreconditioned) | {its} | - | {m:.2} | {:.2} |",
                    sim.t,
                    b.len(),
                    a.nnz(),
                    m / jacobi_ms
                );
            }
        }
    }
    println!();
    println!("| t (s) | warm start: ||x_warm - x|| / ||x|| | ||b - A x_warm|| / ||b|| |");
    println!("|---|---|---|");
    for (t, d, r) in warm_rows {
        println!("| {t:.2} | {d:.3} | {r:.3} |");
    }
}
