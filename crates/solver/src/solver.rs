//! (in progress: the time-stepping loop)
use crate::output::{Observer, RunOutput, RunSettings};
use crate::scene::{Scene, SceneError};

/// Run one case to its end time (or until a fault, recorded in the output).
/// Errors are problems of the input, found before any step is taken.
pub fn run(
    _scene: &Scene,
    _settings: &RunSettings,
    _observer: &mut dyn Observer,
) -> Result<RunOutput, Vec<SceneError>> {
    unimplemented!("solver loop being written")
}
