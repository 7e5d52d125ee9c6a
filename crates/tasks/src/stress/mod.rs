//! `cargo xtask stress`: where the solver's numerics hold and where they
//! fail, measured. Runs the stress cases through the study pipeline (case
//! folders in the shared `reports/cases/`, cached and claimed) and writes
//! `reports/stress/` (`README.md`, `stress.csv`, figures) as one folder that
//! appears complete or not at all.
//!
//! Files: `plan` (the cases of each section, read from
//! `studies/stress.toml`), `run` (running them, the whole task), `measure`
//! (measures shared by sections), `report` (formats, CSV, README assembly)
//! and one file per report section: `hydro`, `cfl`, `energy`, `long_run`,
//! `harder`, `sweeps`.
//!
//! Sections: still water for 10 s; a CFL sweep with a stated stability
//! definition; the energy budget of the dam break; a long run to 5 s; harder
//! scenes (studies/scenes/stress/*.toml); PPE tolerance and free-surface beta
//! sweeps.

mod cfl;
mod energy;
mod harder;
mod hydro;
mod long_run;
mod measure;
mod plan;
mod report;
mod run;
mod sweeps;
#[cfg(test)]
mod tests;

use cfl::*;
use energy::*;
use harder::*;
pub(crate) use hydro::*;
use long_run::*;
pub use measure::*;
pub(crate) use plan::*;
pub(crate) use report::*;
pub use run::*;
use sweeps::*;

use crate::observe::{SnapStats, Watcher};
use crate::plots::{line_panels, Line, Panel};
use isph_harness::table::Table;
use isph_solver::kernel::CubicSpline;
use isph_solver::scene::PressureSensor;
use isph_solver::Observer as _;
use isph_solver::{KernelKind, ParticleKind, RunOutput, RunSettings, Scene, Snapshot};
use isph_study::case::Case;
use isph_study::runner::Outcome;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What `cargo xtask stress` was asked.
#[derive(Clone, Debug, Default)]
pub struct StressOptions {
    /// Shorter end times and fewer sweep points (a minute or two), written to
    /// `reports/stress-quick/`.
    pub quick: bool,
    /// The scheme preset(s) every case runs with.
    pub scheme: SchemeChoice,
    /// `--force`, `--shard K/N`.
    pub run: CaseRun,
}

/// Which presets `cargo xtask stress` runs (`--scheme`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SchemeChoice {
    Paper,
    Stabilised,
    /// Both, the paper's report with a side-by-side table at its top.
    #[default]
    Both,
}

impl SchemeChoice {
    /// "paper", "stabilised" or "both".
    pub fn parse(text: &str) -> Result<SchemeChoice, String> {
        match text {
            "paper" => Ok(SchemeChoice::Paper),
            "stabilised" => Ok(SchemeChoice::Stabilised),
            "both" => Ok(SchemeChoice::Both),
            _ => Err(format!(
                "unknown scheme `{text}`: expected paper, stabilised or both"
            )),
        }
    }
    fn presets(self) -> &'static [&'static str] {
        match self {
            SchemeChoice::Paper => &["paper"],
            SchemeChoice::Stabilised => &["stabilised"],
            SchemeChoice::Both => &["paper", "stabilised"],
        }
    }
}

/// The headline numbers of a stress run of one preset.
#[derive(Clone, Debug)]
pub struct StressReport {
    /// `numerics.scheme` of every case.
    pub preset: String,
    pub out_dir: PathBuf,
    pub readme: PathBuf,
    /// Dam break in the closed (0.6 m walls) tank: largest growth of total
    /// mechanical energy over its initial value (%; negative: it never grew).
    pub energy_max_growth_pct: f64,
    /// The same in the paper's tank, counting the energy of removed water.
    pub energy_max_growth_open_pct: f64,
    /// Harder scenes: (scene, outcome in words).
    pub harder: Vec<(String, String)>,
    /// The side-by-side measures of the "Both presets" table (the largest
    /// stable CFL and the still water's drift and largest error among them).
    pub side: Side,
    pub wall_s: f64,
}

/// The headline measures of one preset, as the "Both presets" table shows them.
#[derive(Clone, Debug, Default)]
pub struct Side {
    pub still_bounded: Option<bool>,
    pub vmax_settled_over_sqrt_gh: f64,
    pub vrms_settled_over_sqrt_gh: f64,
    pub closest_pair_end_dr: f64,
    pub max_sample_error_pct: f64,
    /// Still water: change of the bottom pressure error (percentage points of
    /// rho0 g H) from the first settled window to the last.
    pub drift_pct: f64,
    /// Largest CFL number of the sweep such that it and every CFL from the
    /// reference up are stable (definition in the report); None if none is.
    pub largest_stable_cfl: Option<f64>,
    /// Smallest CFL of the sweep that is stable (by the same definition).
    pub smallest_stable_cfl: Option<f64>,
    pub long_settled: Option<bool>,
    pub fine_outcome: String,
    pub fine_wall_s: f64,
    pub fine_memory_mb: Option<f64>,
}

impl StressReport {
    /// The closing lines `cargo xtask stress` prints.
    pub fn headline(&self) -> String {
        let mut s = format!("preset {}: report {}\n", self.preset, self.readme.display());
        let _ = writeln!(
            s,
            "largest stable CFL: {}",
            self.side
                .largest_stable_cfl
                .map_or("none".to_string(), |c| c.to_string())
        );
        let _ = writeln!(
            s,
            "still water: bottom pressure drift {:.3} percentage points of rho0 g H \
             (largest single-sample error {:.2} %)",
            self.side.drift_pct, self.side.max_sample_error_pct
        );
        let _ = writeln!(
            s,
            "energy budget: max growth of total mechanical energy {:.3e} % (closed tank), \
             {:.3e} % (paper tank, removed water counted)",
            self.energy_max_growth_pct, self.energy_max_growth_open_pct
        );
        for (scene, outcome) in &self.harder {
            let _ = writeln!(s, "  {scene}: {outcome}");
        }
        let _ = write!(s, "{:.0} s", self.wall_s);
        s
    }
}

// ---------------------------------------------------------------------------
// Stated tolerances (the report quotes each).

/// Stable: total mechanical energy never above (1 + this) times its initial value.
pub const ENERGY_TOL: f64 = 0.01;
/// Stable: front within this many spacings of the smallest-CFL run's front.
pub const FRONT_BAND_DR: f64 = 3.0;
/// Stable: water removed over the walls at most this fraction of the fluid
/// particles above the smallest-CFL run's count.
pub const ESCAPE_TOL: f64 = 0.01;
/// Stable: the PPE met its tolerance on at least this fraction of steps.
pub const PPE_CONVERGED_MIN: f64 = 0.99;
/// Still water bounded: the bottom pressure error averaged over every window
/// (1 s; 0.2 s in quick mode) after settling within +- this (%). Single
/// samples spike higher (the density-invariant source), hence windows.
pub const HYDRO_ERR_TOL_PCT: f64 = 5.0;
/// Still water bounded: RMS spurious speed after settling below this fraction of sqrt(g H).
pub const HYDRO_SPEED_TOL: f64 = 0.05;
/// Still water bounded: nearest-neighbour spread (std / dr) at the end below this.
pub const HYDRO_NN_STD_TOL: f64 = 0.2;
/// Long run settled: kinetic energy below this fraction of the initial energy.
pub const SETTLED_KE_TOL: f64 = 0.01;
/// Long run settled: free-surface top heights within this many spacings (max - min).
pub const SETTLED_FLAT_DR: f64 = 4.0;
