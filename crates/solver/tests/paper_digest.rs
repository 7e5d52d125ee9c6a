//! The paper scheme, bit for bit: experiment 1, dr = 0.006 m, cubic, to
//! t = 1 s, hashed (every sample's time and probe values, every step's dt,
//! PPE iterations, residual, unknowns and free-surface count, as f64 bits)
//! and compared with the digest of the solver before it was split into
//! stages (`tests/data/paper_exp1_dr0.006_cubic_1s.digest`, written by the
//! code of f94c0d8). A change of the paper scheme's arithmetic fails here.

use isph_solver::{run, KernelKind, Quiet, RunSettings, Scene};

fn fnv(h: &mut u64, bits: u64) {
    for b in bits.to_le_bytes() {
        *h ^= b as u64;
        *h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
}

#[test]
fn paper_scheme_is_bit_identical_to_the_solver_before_the_stages() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let path = format!("{dir}/../../studies/scenes/koshizuka_oka_1996.toml");
    let scene: Scene = toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let settings = RunSettings {
        spacing_m: 0.006,
        kernel: KernelKind::Cubic,
        end_time_s: Some(1.0),
    };
    let out = run(&scene, &settings, &mut Quiet).unwrap();
    assert!(out.fault.is_none(), "{:?}", out.fault);
    let (mut hs, mut hl) = (0xcbf2_9ce4_8422_2325u64, 0xcbf2_9ce4_8422_2325u64);
    for s in &out.samples {
        fnv(&mut hs, s.t_s.to_bits());
        for v in &s.values {
            fnv(&mut hs, v.to_bits());
        }
    }
    for r in &out.steps {
        fnv(&mut hl, r.step as u64);
        fnv(&mut hl, r.t_s.to_bits());
        fnv(&mut hl, r.dt_s.to_bits());
        fnv(&mut hl, r.ppe_iterations as u64);
        fnv(&mut hl, r.ppe_residual.to_bits());
        fnv(&mut hl, r.ppe_converged as u64);
        fnv(&mut hl, r.ppe_unknowns as u64);
        fnv(&mut hl, r.free_surface_particles as u64);
    }
    let got = format!(
        "samples {} {hs:016x}\nsteps {} {hl:016x}\n",
        out.samples.len(),
        out.steps.len()
    );
    let file = format!("{dir}/tests/data/paper_exp1_dr0.006_cubic_1s.digest");
    if std::env::var_os("ISPH_WRITE_DIGEST").is_some() {
        std::fs::write(&file, &got).unwrap();
    }
    let want = std::fs::read_to_string(&file).unwrap();
    assert_eq!(
        got, want,
        "the paper scheme's time series or step log changed"
    );
}
