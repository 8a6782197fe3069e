//! The proprioceptive vector: [`PROPRIO_LEN`] = 19 terms.
//!
//! The yaw frame is the robot's heading frame at the trunk centre (x forward, y left, z up);
//! the trunk frame also applies roll and pitch ([`RobotState::orientation`], yaw · pitch ·
//! roll).
//!
//! | index | term | frame | unit |
//! |---|---|---|---|
//! | 0, 1, 2 | trunk linear velocity (x, y, z) over the last step | yaw frame | m/s |
//! | 3, 4, 5 | roll rate, pitch rate, yaw rate over the last step | — | rad/s |
//! | 6, 7, 8 | gravity direction (0, 0, −1) as a unit vector (x, y, z) | trunk frame | — |
//! | 9 | body height: trunk centre above the ground mean | — | m |
//! | 10, 11 | goal position (x, y) relative to the trunk centre | yaw frame | m |
//! | 12 | fraction of time left, `time_left / time_limit` clamped to [0, 1] (1 at the start, 0 at the limit; 0 if `time_limit ≤ 0`) | — | — |
//! | 13 … 18 | the last command as clamped: vx, vy, yaw rate, roll, pitch, body height | vx, vy in the yaw frame | m/s, m/s, rad/s, rad, rad, m |
//!
//! A level, unrotated trunk has gravity (0, 0, −1); pitched nose-down by θ (positive pitch)
//! it is (sin θ, 0, −cos θ) (gravity points partly forward).

use glam::Vec3;

use crate::eval::robot::RobotState;

/// Number of terms of the proprioceptive vector.
pub const PROPRIO_LEN: usize = 19;

/// Writes the proprioceptive vector of `state` into `out` (cleared first).
pub fn write(state: &RobotState, goal: Vec3, time_left: f32, time_limit: f32, out: &mut Vec<f32>) {
    out.clear();
    let v = state.heading().inverse() * state.velocity;
    let g = state.orientation().inverse() * Vec3::NEG_Z;
    let to_goal = state.to_yaw_frame(goal);
    let left = if time_limit > 0.0 {
        (time_left / time_limit).clamp(0.0, 1.0)
    } else {
        0.0
    };
    out.extend_from_slice(&v.to_array());
    out.extend_from_slice(&state.angular_velocity.to_array());
    out.extend_from_slice(&g.to_array());
    out.push(state.body_height);
    out.extend_from_slice(&[to_goal.x, to_goal.y, left]);
    out.extend_from_slice(&state.command.to_array());
    debug_assert_eq!(out.len(), PROPRIO_LEN);
}
