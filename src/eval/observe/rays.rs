//! The spherical ray scan.
//!
//! `count` rays leave the trunk centre along a Fibonacci-sphere set of unit directions in the
//! yaw frame (x forward, y left, z up; roll and pitch not applied). For `n = count` and
//! `i = 0 … n − 1`:
//!
//! ```text
//! z_i = 1 − (2i + 1) / n          (from near +z down to near −z)
//! φ_i = i · π · (3 − √5)          (the golden angle, ≈ 2.39996 rad, per ray)
//! d_i = (√(1 − z_i²) cos φ_i,  √(1 − z_i²) sin φ_i,  z_i)
//! ```
//!
//! Each value is the distance in metres to the first solid (ground or overhang) along `d_i`
//! rotated into the world by the heading, by [`World::ray`] (a rapier ray cast against every
//! collider, solid: a start inside a solid gives 0), capped at `max_range`; no hit within
//! `max_range` gives `max_range` (default 3.0 m). Values are in `[0, max_range]`, in ray order.

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

use crate::eval::robot::RobotState;
use crate::eval::world::World;

/// Ray scan parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RayConfig {
    /// Number of rays. Default 128.
    pub count: usize,
    /// Longest distance reported, metres. Default 3.0.
    pub max_range: f32,
}

impl Default for RayConfig {
    fn default() -> Self {
        RayConfig {
            count: 128,
            max_range: 3.0,
        }
    }
}

/// Most rays a scan may have (each is a ray cast per policy step and a value of the `rays`
/// observation).
pub const MAX_RAYS: usize = 1 << 16;

impl RayConfig {
    /// Checks that `count` is at most [`MAX_RAYS`] and `max_range` is finite and > 0.
    pub fn validate(&self) -> crate::Result<()> {
        if self.count > MAX_RAYS {
            return Err(crate::Error::TooLarge {
                what: "observations.rays.count".into(),
                value: self.count.to_string(),
                needed: format!("{} ray casts per step", self.count),
                limit: format!("{MAX_RAYS} rays"),
            });
        }
        crate::config::positive("observations.rays.max_range", self.max_range)
    }
}

/// Direction `i` of `n` on the Fibonacci sphere, in the yaw frame (see the module docs).
pub fn direction(i: usize, n: usize) -> Vec3 {
    let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    let z = 1.0 - (2 * i + 1) as f32 / n as f32;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (sin, cos) = (i as f32 * golden).sin_cos();
    Vec3::new(r * cos, r * sin, z)
}

/// Writes the ray scan of a robot in `state` into `out` (cleared first).
pub fn write(world: &World, state: &RobotState, cfg: &RayConfig, out: &mut Vec<f32>) {
    out.clear();
    let heading = Quat::from_rotation_z(state.yaw);
    let max = cfg.max_range;
    for i in 0..cfg.count {
        let d = heading * direction(i, cfg.count);
        let t = world.ray(state.position, d, max).unwrap_or(max);
        out.push(t.clamp(0.0, max));
    }
}
