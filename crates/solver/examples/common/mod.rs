//! What the PPE examples share: their `dr@t1,t2` arguments, experiment 1's
//! scene and the real systems of a run at given times.
use isph_solver::amg::AmgBiCgStab;
use isph_solver::kernel::CubicSpline;
use isph_solver::scene::SchemePreset;
use isph_solver::solver::Simulation;
use isph_solver::team::Team;
use isph_solver::{KernelKind, RunSettings, Scene};
use sprs::CsMat;
use std::time::Instant;

pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// An iteration count as the reports print it.
pub fn its(n: usize, converged: bool) -> String {
    if converged {
        n.to_string()
    } else {
        format!("{n} (not converged)")
    }
}

/// `reps` times: set `amg` up for `a` and solve A x = b from `x0` on
/// `team`; the median set-up and solve times (ms) and the last solve's
/// iterations (`its`).
#[allow(clippy::too_many_arguments)]
pub fn time_amg(
    amg: &mut AmgBiCgStab,
    team: &Team,
    a: &CsMat<f64>,
    b: &[f64],
    x0: &[f64],
    tol: f64,
    max_iter: usize,
    reps: usize,
) -> (f64, f64, String) {
    let (mut set, mut sol) = (Vec::new(), Vec::new());
    let mut iterations = String::new();
    for _ in 0..reps {
        let mut x = x0.to_vec();
        let t0 = Instant::now();
        amg.setup(a);
        let t1 = Instant::now();
        let rep = amg.solve(team, b, &mut x, tol, max_iter);
        sol.push(t1.elapsed().as_secs_f64() * 1e3);
        set.push((t1 - t0).as_secs_f64() * 1e3);
        iterations = its(rep.iterations, rep.converged);
    }
    (median(set), median(sol), iterations)
}

/// `dr@t1,t2 ...` arguments: each spacing with the times of its systems.
pub fn cases(args: &[String]) -> Vec<(f64, Vec<f64>)> {
    args.iter()
        .map(|c| {
            let (dr, ts) = c.split_once('@').expect("dr@t1,t2");
            (
                dr.parse().unwrap(),
                ts.split(',').map(|t| t.parse().unwrap()).collect(),
            )
        })
        .collect()
}

/// Experiment 1 (`koshizuka_oka_1996.toml`) with the given scheme preset.
pub fn experiment_1(scheme: SchemePreset) -> Scene {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../studies/scenes/koshizuka_oka_1996.toml"
    );
    let mut scene: Scene = toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    scene.numerics.scheme = scheme;
    scene
}

/// Runs `scene` (cubic spline) at each spacing to each of its times and
/// hands the PPE system of the step reached to `f` as (dr, t, A, b, the
/// solver's warm start).
pub fn for_each_system(
    scene: &Scene,
    cases: &[(f64, Vec<f64>)],
    mut f: impl FnMut(f64, f64, &CsMat<f64>, &[f64], &[f64]),
) {
    for (dr, times) in cases {
        let settings = RunSettings {
            spacing_m: *dr,
            kernel: KernelKind::Cubic,
            end_time_s: None,
        };
        let mut sim = Simulation::<CubicSpline>::new(scene, &settings);
        sim.keep_system = true;
        for &t_probe in times {
            while sim.t < t_probe {
                let dt = sim.time_step();
                sim.step(dt).expect("no fault");
            }
            let (a, b, warm) = sim.last_system.as_ref().unwrap();
            f(*dr, sim.t, a, b, warm);
        }
    }
}
