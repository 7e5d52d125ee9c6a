//! Verification of the whole solver on cases with known answers. These are
//! real simulations: run them optimised (`cargo test --release`).

use isph_solver::{run, KernelKind, Observer, ParticleKind, RunSettings, Sample, Scene, Snapshot};

fn scene(name: &str) -> Scene {
    let path = format!(
        "{}/../../studies/scenes/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    toml::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

#[derive(Default)]
struct Keep {
    snapshots: Vec<Snapshot>,
}
impl Observer for Keep {
    fn on_snapshot(&mut self, s: &Snapshot) {
        self.snapshots.push(s.clone());
    }
}

fn column(names: &[String], samples: &[Sample], name: &str) -> Vec<(f64, f64)> {
    let k = names.iter().position(|n| n == name).unwrap();
    samples.iter().map(|s| (s.t_s, s.values[k])).collect()
}

#[test]
fn hydrostatic_tank_holds_still_water() {
    // Still water H = 0.1 m at dr = 0.004 for 1 s. Bounds:
    // - bottom pressure (sensor on the bottom face, mid-tank): median over
    //   0.5 .. 1 s and mean over 0.2 .. 1 s within 3% of rho0 g H; at least
    //   90% of the samples after 0.1 s within 10% (the density-invariant
    //   source term makes isolated pressure spikes of up to ~40%);
    // - no particle crosses a wall: no fault, and no fluid particle ever got
    //   half a spacing behind a wall face (as far as the wall particle row);
    // - spurious velocity at 1 s: RMS over the fluid below 5% of sqrt(g H)
    //   (~0.05 m/s; measured 3.2%), the fastest particle below the free
    //   surface under 20% (measured 10-14%), the 99th percentile of all
    //   under 15% (measured 10-11%); the fastest of all, a jittering surface
    //   particle, is chaotic (13-40%) and left to `cargo xtask stress`;
    // - the free surface at mid-tank: its mean over the run within one
    //   spacing of H, every sample within four: the start-up transient
    //   leaves spurious surface waves of up to ~1.5 cm (3.5 spacings) by
    //   0.6 s, a known weakness of the density-invariant scheme that
    //   `cargo xtask stress` follows over 10 s.
    let mut s = scene("hydrostatic_tank");
    s.snapshots.times_s = vec![1.0];
    let settings = RunSettings {
        spacing_m: 0.004,
        kernel: KernelKind::Cubic,
        end_time_s: None,
    };
    let mut keep = Keep::default();
    let out = run(&s, &settings, &mut keep).unwrap();
    assert!(out.fault.is_none(), "{:?}", out.fault);
    assert!(
        out.summary.max_wall_penetration_m < 0.5 * 0.004,
        "{} reflections, deepest {} m",
        out.summary.wall_reflections,
        out.summary.max_wall_penetration_m
    );
    assert_eq!(out.summary.particles_left_tank, 0);
    let (rho0, g, depth) = (1000.0, 9.81, 0.1);
    let expected = rho0 * g * depth;
    let p = column(&out.probe_names, &out.samples, "pressure_bottom_centre_pa");
    let mut late: Vec<f64> = p
        .iter()
        .filter(|(t, _)| *t >= 0.5)
        .map(|(_, v)| *v)
        .collect();
    late.sort_by(f64::total_cmp);
    let median = late[late.len() / 2];
    assert!(
        (median - expected).abs() / expected < 0.03,
        "bottom pressure median {median:.1} Pa vs rho0 g H = {expected:.1} Pa"
    );
    let settled: Vec<f64> = p
        .iter()
        .filter(|(t, _)| *t >= 0.2)
        .map(|(_, v)| *v)
        .collect();
    let mean = settled.iter().sum::<f64>() / settled.len() as f64;
    assert!(
        (mean - expected).abs() / expected < 0.03,
        "bottom pressure mean {mean:.1} Pa vs {expected:.1} Pa"
    );
    let after: Vec<f64> = p
        .iter()
        .filter(|(t, _)| *t > 0.1)
        .map(|(_, v)| *v)
        .collect();
    let close = after
        .iter()
        .filter(|v| (*v - expected).abs() / expected < 0.10)
        .count();
    assert!(
        close as f64 >= 0.9 * after.len() as f64,
        "only {close} of {} samples within 10%",
        after.len()
    );
    let snap = &keep.snapshots[0];
    let speeds: Vec<f64> = (0..snap.x.len())
        .filter(|&i| snap.kind[i] == ParticleKind::Fluid)
        .map(|i| snap.vx[i].hypot(snap.vy[i]))
        .collect();
    // The fastest particle overall is a surface particle jittering at the
    // p = 0 boundary, and its speed at one instant is chaotic: runs whose
    // PPE solves all meet the tolerance gave 0.13-0.40 m/s when only the
    // round-off changed. The interior and the bulk are not.
    let umax = (0..snap.x.len())
        .filter(|&i| snap.kind[i] == ParticleKind::Fluid && !snap.free_surface[i])
        .map(|i| snap.vx[i].hypot(snap.vy[i]))
        .fold(0.0, f64::max);
    let mut sorted = speeds.clone();
    sorted.sort_by(f64::total_cmp);
    let p99 = sorted[sorted.len() * 99 / 100];
    let urms = (speeds.iter().map(|u| u * u).sum::<f64>() / speeds.len() as f64).sqrt();
    let scale = (g * depth).sqrt();
    assert!(
        urms < 0.05 * scale,
        "RMS spurious velocity {urms:.4} m/s vs sqrt(gH) = {scale:.3}"
    );
    assert!(
        umax < 0.2 * scale,
        "spurious velocity below the surface {umax:.4} m/s vs sqrt(gH) = {scale:.3}"
    );
    assert!(
        p99 < 0.15 * scale,
        "99th percentile of the speed {p99:.4} m/s vs sqrt(gH) = {scale:.3}"
    );
    let surface = column(&out.probe_names, &out.samples, "gauge_x0.100_height_m");
    for (t, h) in &surface {
        assert!((h - depth).abs() <= 4.0 * 0.004, "t = {t}: surface at {h}");
    }
    let mean_surface = surface.iter().map(|(_, h)| h).sum::<f64>() / surface.len() as f64;
    assert!(
        (mean_surface - depth).abs() <= 0.004,
        "mean surface at {mean_surface}"
    );
}

#[test]
fn short_dam_break_front_matches_koshizuka_and_oka() {
    // Experiment 1, dr = 0.008, to T = t sqrt(2g/L) = 2.5; front MRE against
    // Koshizuka & Oka's measured points (T <= 2.5) below 25%.
    let s = scene("koshizuka_oka_1996");
    let l: f64 = 0.146;
    let t_scale = (2.0 * 9.81 / l).sqrt();
    let settings = RunSettings {
        spacing_m: 0.008,
        kernel: KernelKind::Cubic,
        end_time_s: Some(2.5 / t_scale),
    };
    let out = run(&s, &settings, &mut isph_solver::Quiet).unwrap();
    assert!(out.fault.is_none(), "{:?}", out.fault);
    let front = column(&out.probe_names, &out.samples, "front_x_m");
    let reference = [
        (0.0, 1.000),
        (0.381, 1.111),
        (0.769, 1.252),
        (1.153, 1.505),
        (1.537, 1.892),
        (1.935, 2.241),
        (2.323, 2.615),
    ]; // reference_data/koshizuka_oka_1996_front_exp.csv, T <= 2.5
    let model = |tt: f64| {
        let t = tt / t_scale;
        let k = front
            .partition_point(|(ts, _)| *ts < t)
            .clamp(1, front.len() - 1);
        let ((t0, x0), (t1, x1)) = (front[k - 1], front[k]);
        (x0 + (x1 - x0) * (t - t0) / (t1 - t0)) / l
    };
    let mre = reference
        .iter()
        .map(|(tt, z)| (z - model(*tt)).abs() / z)
        .sum::<f64>()
        / reference.len() as f64
        * 100.0;
    assert!(mre < 25.0, "front MRE {mre:.1}%");
    // The front only advances, and starts at the column face.
    assert!((front[0].1 - 0.144).abs() < 0.009);
    assert!(front.last().unwrap().1 > 2.0 * l);
}

#[test]
fn same_case_gives_identical_time_series_with_one_and_two_threads() {
    // Experiment 2 (moving gate) at dr = 0.008 to 0.12 s.
    let s = scene("cruchaga_2007");
    let settings = RunSettings {
        spacing_m: 0.008,
        kernel: KernelKind::Cubic,
        end_time_s: Some(0.12),
    };
    let go = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| run(&s, &settings, &mut isph_solver::Quiet).unwrap())
    };
    let (a, b, c) = (go(1), go(2), go(2));
    assert!(a.fault.is_none());
    assert_eq!(a.summary.steps, b.summary.steps);
    assert_eq!(a.samples, b.samples, "1 vs 2 threads");
    assert_eq!(b.samples, c.samples, "two runs with 2 threads");
    assert_eq!(a.steps, b.steps);
}

#[test]
fn lifted_gate_is_dropped_once_clear_and_mass_is_kept() {
    let s = scene("cruchaga_2007");
    let settings = RunSettings {
        spacing_m: 0.008,
        kernel: KernelKind::Cubic,
        end_time_s: Some(0.3),
    };
    let mut keep = Keep::default();
    let mut s2 = s.clone();
    s2.snapshots.times_s = vec![0.3];
    let out = run(&s2, &settings, &mut keep).unwrap();
    assert!(out.fault.is_none(), "{:?}", out.fault);
    // At 0.86 m/s the plate's foot passes the 0.114 m column top at 0.13 s;
    // the water sinks as it leaves, so it clears a little earlier or later.
    let dropped = out.summary.gate_dropped_at_s.expect("gate dropped");
    assert!(
        dropped > 0.05 && dropped < 0.25,
        "gate dropped at {dropped}"
    );
    let snap = &keep.snapshots[0];
    assert!(snap.kind.iter().all(|k| *k != ParticleKind::Gate));
    let fluid_now = snap
        .kind
        .iter()
        .filter(|k| **k == ParticleKind::Fluid)
        .count();
    assert_eq!(
        fluid_now + out.summary.particles_left_tank,
        out.summary.particles.fluid,
        "every fluid particle is in the tank or counted as gone"
    );
}

#[test]
fn bad_spacing_and_end_time_are_refused_before_any_step() {
    let s = scene("koshizuka_oka_1996");
    for (spacing, end) in [
        (0.0, None),
        (-0.004, None),
        (0.05, None),
        (0.006, Some(-1.0)),
    ] {
        let settings = RunSettings {
            spacing_m: spacing,
            kernel: KernelKind::Cubic,
            end_time_s: end,
        };
        let errs = run(&s, &settings, &mut isph_solver::Quiet).unwrap_err();
        assert!(!errs.is_empty());
        assert!(errs[0].field == "spacing" || errs[0].field == "end_time");
    }
}

/// Still water to `end` s at dr = 0.004 with the stabilised preset and
/// `surface` as its free-surface gradient: (worst bottom-pressure sample
/// error after 0.1 s, RMS and fastest fluid speed over sqrt(gH), closest
/// fluid pair over dr, the top row's mean sinking over dr) at the end.
fn stabilised_still_water(
    surface: isph_solver::scene::FreeSurfaceGradient,
    end: f64,
) -> (f64, f64, f64, f64, f64) {
    let dr = 0.004;
    let mut s = scene("hydrostatic_tank");
    s.numerics.scheme = isph_solver::scene::SchemePreset::Stabilised;
    s.numerics.free_surface_gradient = Some(surface);
    s.snapshots.times_s = vec![0.0, end];
    let settings = RunSettings {
        spacing_m: dr,
        kernel: KernelKind::Cubic,
        end_time_s: Some(end),
    };
    let mut keep = Keep::default();
    let out = run(&s, &settings, &mut keep).unwrap();
    assert!(out.fault.is_none(), "{:?}", out.fault);
    let expected = 1000.0 * 9.81 * 0.1;
    let p = column(&out.probe_names, &out.samples, "pressure_bottom_centre_pa");
    let worst = p
        .iter()
        .filter(|(t, _)| *t >= 0.1)
        .map(|(_, v)| (v - expected).abs() / expected)
        .fold(0.0, f64::max);
    let (first, last) = (&keep.snapshots[0], &keep.snapshots[1]);
    let fluid = |snap: &Snapshot| -> Vec<usize> {
        (0..snap.x.len())
            .filter(|&i| snap.kind[i] == ParticleKind::Fluid)
            .collect()
    };
    let speeds: Vec<f64> = fluid(last)
        .iter()
        .map(|&i| last.vx[i].hypot(last.vy[i]))
        .collect();
    let c = (9.81f64 * 0.1).sqrt();
    let rms = (speeds.iter().map(|u| u * u).sum::<f64>() / speeds.len() as f64).sqrt();
    let fastest = speeds.iter().cloned().fold(0.0, f64::max);
    let pts = fluid(last);
    let mut closest = f64::INFINITY;
    for (a, &i) in pts.iter().enumerate() {
        for &j in &pts[a + 1..] {
            closest = closest.min((last.x[i] - last.x[j]).hypot(last.y[i] - last.y[j]));
        }
    }
    // The top row at t = 0 (its lattice height), followed by id.
    let top = fluid(first)
        .iter()
        .map(|&i| first.y[i])
        .fold(f64::MIN, f64::max);
    let row: Vec<u32> = fluid(first)
        .into_iter()
        .filter(|&i| first.y[i] > top - 0.25 * dr)
        .map(|i| first.id[i])
        .collect();
    let now: Vec<f64> = (0..last.x.len())
        .filter(|&i| row.contains(&last.id[i]))
        .map(|i| last.y[i])
        .collect();
    let sinking = (top - now.iter().sum::<f64>() / now.len() as f64) / dr;
    (worst, rms / c, fastest / c, closest / dr, sinking)
}

#[test]
fn stabilised_scheme_keeps_still_water_still() {
    // The stabilised preset on the still-water tank, 1 s at dr = 0.004:
    // every bottom-pressure sample after 0.1 s within 10 % of rho0 g H, the
    // RMS speed under 0.5 % and the fastest particle under 5 % of sqrt(g H)
    // (issue 27's still-water bounds are 1 % and 5 %; measured 0.05 % and
    // 0.9 %), no pair closer than 0.5 dr, and the top row where it started
    // (within 0.1 dr).
    use isph_solver::scene::FreeSurfaceGradient;
    let (worst, rms, fastest, closest, sinking) =
        stabilised_still_water(FreeSurfaceGradient::LiftScaled, 1.0);
    println!(
        "worst {:.2} %, rms {rms:.4}, fastest {fastest:.4} sqrt(gH), closest {closest:.3} dr, top row down {sinking:.3} dr",
        100.0 * worst
    );
    assert!(
        worst < 0.10,
        "worst bottom-pressure sample {:.1} % off",
        100.0 * worst
    );
    assert!(rms < 0.005, "RMS speed {rms:.4} sqrt(gH)");
    assert!(fastest < 0.05, "fastest {fastest:.4} sqrt(gH)");
    assert!(closest > 0.5, "closest pair {closest:.3} dr");
    assert!(sinking.abs() < 0.1, "top row moved down {sinking:.3} dr");
    // Without the flat surface's lift (eq. 15 lifts a p = 0 top row by half
    // of g) the same row sinks into the second within 0.3 s.
    let (_, _, _, _, sunk) = stabilised_still_water(FreeSurfaceGradient::AsInterior, 0.3);
    println!("as_interior: top row down {sunk:.3} dr at 0.3 s");
    assert!(sunk > 0.15, "top row moved down only {sunk:.3} dr");
}

/// Least-squares fit of y = a cos(w t) + b sin(w t) + c over a scan of w
/// (rad/s): the period 2 pi / w of the best fit and its residual RMS over
/// its amplitude sqrt(a^2 + b^2).
fn cosine_fit(series: &[(f64, f64)], w_lo: f64, w_hi: f64) -> (f64, f64) {
    let mut best = (f64::INFINITY, 0.0, 0.0);
    let steps = ((w_hi - w_lo) / 0.005) as usize;
    for k in 0..=steps {
        let w = w_lo + 0.005 * k as f64;
        let mut m = nalgebra::Matrix3::<f64>::zeros();
        let mut v = nalgebra::Vector3::<f64>::zeros();
        for &(t, y) in series {
            let basis = nalgebra::Vector3::new((w * t).cos(), (w * t).sin(), 1.0);
            m += basis * basis.transpose();
            v += basis * y;
        }
        let Some(c) = m.lu().solve(&v) else { continue };
        let res: f64 = series
            .iter()
            .map(|&(t, y)| (y - c[0] * (w * t).cos() - c[1] * (w * t).sin() - c[2]).powi(2))
            .sum();
        if res < best.0 {
            best = (res, w, c[0].hypot(c[1]));
        }
    }
    let (res, w, amplitude) = best;
    (
        2.0 * std::f64::consts::PI / w,
        (res / series.len() as f64).sqrt() / amplitude,
    )
}

#[test]
fn stabilised_standing_wave_stays_in_the_tank_at_forty_spacings_deep() {
    // The standing wave of the verification study (d = 0.1 m, L = 0.2 m,
    // a = 5 mm) at d/dr = 40 with the stabilised preset: linear theory's
    // period T0 = 2 pi / sqrt(g k tanh(k d)) = 0.5285 s. Without the
    // gravity-wave bound, at CFL 0.4 and the scene's 2 ms cap, the wall
    // contact line jets: 33 particles thrown out of the tank, the left-wall
    // record noise four times the wave (fit residual / amplitude 2.9); with
    // the preset's bound, none, period -3.7 % and residual 0.06
    // (docs/stabilisation.md).
    let mut s = scene("standing_wave");
    s.numerics.scheme = isph_solver::scene::SchemePreset::Stabilised;
    let settings = RunSettings {
        spacing_m: 0.0025,
        kernel: KernelKind::Cubic,
        end_time_s: None,
    };
    let out = run(&s, &settings, &mut isph_solver::Quiet).unwrap();
    assert!(out.fault.is_none(), "{:?}", out.fault);
    assert_eq!(
        out.summary.particles_left_tank, 0,
        "water thrown out of the tank"
    );
    let k = std::f64::consts::PI / 0.2;
    let t0 = 2.0 * std::f64::consts::PI / (9.81 * k * (k * 0.1f64).tanh()).sqrt();
    let left = column(&out.probe_names, &out.samples, "left_wall_height_m");
    let (period, residual) = cosine_fit(&left, 4.0, 20.0);
    println!("period {period:.4} s (exact {t0:.4}), residual / amplitude {residual:.3}");
    assert!(
        (period / t0 - 1.0).abs() < 0.08,
        "period {period:.4} s against {t0:.4} s"
    );
    assert!(
        residual < 0.5,
        "left-wall record residual / amplitude {residual:.3}"
    );
}

/// The air-ghost free surface puts p = 0 beyond the surface particles: the
/// top row of still water carries a pressure of the order of rho0 g dr / 2
/// (the water ends half a spacing above it; 19.6 Pa at dr = 4 mm) instead
/// of eq. 17's zero, and the bottom stays hydrostatic.
#[test]
fn air_ghost_free_surface_carries_the_top_rows_pressure() {
    let dr = 0.004;
    let top_row = |free_surface_pressure: &str| {
        let mut s = scene("hydrostatic_tank");
        s.numerics.scheme = isph_solver::SchemePreset::Stabilised;
        s.numerics.free_surface_pressure = Some(match free_surface_pressure {
            "zero" => isph_solver::FreeSurfacePressure::Zero,
            _ => isph_solver::FreeSurfacePressure::AirGhost,
        });
        s.snapshots.times_s = vec![0.02];
        let settings = RunSettings {
            spacing_m: dr,
            kernel: KernelKind::Cubic,
            end_time_s: Some(0.02),
        };
        let mut keep = Keep::default();
        let out = run(&s, &settings, &mut keep).unwrap();
        assert!(out.fault.is_none(), "{:?}", out.fault);
        let snap = &keep.snapshots[0];
        let marked: Vec<f64> = (0..snap.x.len())
            .filter(|&i| snap.kind[i] == ParticleKind::Fluid && snap.free_surface[i])
            .map(|i| snap.pressure[i])
            .collect();
        assert!(marked.len() >= 40, "{} marked", marked.len());
        let bottom = column(&out.probe_names, &out.samples, "pressure_bottom_centre_pa");
        let mean = marked.iter().sum::<f64>() / marked.len() as f64;
        (mean, bottom.last().unwrap().1)
    };
    let rho_g = 1000.0 * 9.81;
    let (zero, zero_bottom) = top_row("zero");
    let (ghost, ghost_bottom) = top_row("air_ghost");
    assert_eq!(zero, 0.0);
    assert!(
        ghost > 0.1 * rho_g * dr && ghost < 1.5 * rho_g * dr,
        "mean top-row pressure {ghost:.1} Pa vs rho0 g dr = {:.1} Pa",
        rho_g * dr
    );
    for b in [zero_bottom, ghost_bottom] {
        assert!(
            (b - rho_g * 0.1).abs() < 0.1 * rho_g * 0.1,
            "bottom {b:.1} Pa"
        );
    }
}
