//! `isph-io`: scene files in, run folders out. No physics: the formats the
//! solver's inputs and outputs take on disk, and the errors that point a user
//! at the exact file, line and field that is wrong.

pub mod atomic;
pub mod error;
pub mod locate;
pub mod run_dir;
pub mod scene_file;

pub use atomic::{publish_dir, write_atomic, PartialDir};
pub use error::{InputError, OutputError, Problem};

pub use run_dir::{
    read_run_output, read_snapshot, read_snapshots, read_steps, read_summary, read_summary_lenient,
    read_summary_value, read_timeseries, write_run_dir, CsvSampleWriter, Fanout, FaultRecord,
    SnapshotWriter, SummaryFile,
};
pub use scene_file::{
    apply_overrides, load_scene, load_scene_source, load_scene_value, load_scene_with_overrides,
    parse_override, scene_from_value, scene_from_value_with_overrides,
};
