//! Run one case and print its summary and front: a developer's quick look.
//! `cargo run --release -p isph-solver --example one_case -- SCENE.toml 0.008 cubic [end]`
use isph_solver::{run, KernelKind, Quiet, RunSettings, Scene};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let text = std::fs::read_to_string(&args[1]).expect("scene file");
    let scene: Scene = toml::from_str(&text).expect("scene");
    let settings = RunSettings {
        spacing_m: args[2].parse().unwrap(),
        kernel: args[3].parse::<KernelKind>().unwrap(),
        end_time_s: args.get(4).map(|s| s.parse().unwrap()),
    };
    let out = run(&scene, &settings, &mut Quiet).expect("valid scene");
    println!("{:#?}", out.summary);
    if let Some(f) = &out.fault {
        println!("FAULT: {f}");
    }
    let every = (out.samples.len() / 25).max(1);
    println!("t_s {}", out.probe_names.join(" "));
    for s in out.samples.iter().step_by(every) {
        let v: Vec<String> = s.values.iter().map(|v| format!("{v:.4}")).collect();
        println!("{:.3} {}", s.t_s, v.join(" "));
    }
}
