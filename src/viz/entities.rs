//! The names the recording and its layout share: the entity paths the bridge logs to (the default
//! blueprint's views are rooted at them) and the timelines.

pub const CYLINDER: &str = "cylinder";
pub const PROFILE_MERIDIAN: &str = "profile/meridian";
pub const PROFILE_STRETCH: &str = "profile/stretch";
pub const LOOP_TENSION: &str = "loop/tension";
pub const LOOP_AMPLITUDE: &str = "loop/amplitude";
/// Load control: stretch against the imposed tension, with the theory's Z-loop and Maxwell plateau.
pub const LOOP_LOAD: &str = "loop/load";
pub const SERIES: &str = "series";
pub const SOLVER_ITERATIONS: &str = "solver/newton_iterations";
pub const SOLVER_RESIDUAL: &str = "solver/residual";
pub const SOLVER_TIME: &str = "solver/solve_time_ms";
/// The answers' estimated discretisation errors (`tension`, `amplitude` below it; absolute).
pub const ERROR_ESTIMATE: &str = "error_estimate";
pub const ERRORS: &str = "log/errors";

/// The command's `seq`.
pub const TIMELINE_SEQ: &str = "seq";
/// The imposed stretch in thousandths (Rerun timelines are integers or times).
pub const TIMELINE_STRETCH: &str = "stretch_x1000";
