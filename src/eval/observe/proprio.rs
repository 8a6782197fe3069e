//! The proprioceptive vector (being written).

use glam::Vec3;

use crate::eval::robot::RobotState;

/// Number of terms of the proprioceptive vector.
pub const PROPRIO_LEN: usize = 19;

/// Writes the proprioceptive vector of `state` into `out` (cleared first).
pub fn write(state: &RobotState, goal: Vec3, time_left: f32, time_limit: f32, out: &mut Vec<f32>) {
    let _ = (state, goal, time_left, time_limit);
    out.clear();
    out.resize(PROPRIO_LEN, 0.0);
}
