//! Helpers shared by the crate's unit tests.

use crate::output::StepRecord;

/// Assert that every step's PPE solve converged to `tolerance` and, given
/// `max_iterations`, took at most that many iterations; `label` names the
/// case at the start of each message.
pub(crate) fn assert_each_ppe_solve_converged(
    steps: &[StepRecord],
    tolerance: f64,
    max_iterations: Option<usize>,
    label: &str,
) {
    for s in steps {
        assert!(
            s.ppe_converged && s.ppe_residual <= tolerance,
            "{label}, step {}: {} iterations, residual {:e}",
            s.step,
            s.ppe_iterations,
            s.ppe_residual
        );
        if let Some(max) = max_iterations {
            assert!(
                s.ppe_iterations <= max,
                "{label}, step {}: {}",
                s.step,
                s.ppe_iterations
            );
        }
    }
}
