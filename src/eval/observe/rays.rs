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

use std::cell::RefCell;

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

thread_local! {
    /// The last direction set this thread computed ([`direction`] for `0..n`), reused while
    /// scans keep the same count.
    static DIRECTIONS: RefCell<Vec<Vec3>> = const { RefCell::new(Vec::new()) };
}

/// Writes the ray scan of a robot in `state` into `out` (cleared first).
pub fn write(world: &World, state: &RobotState, cfg: &RayConfig, out: &mut Vec<f32>) {
    out.clear();
    let heading = Quat::from_rotation_z(state.yaw);
    let max = cfg.max_range;
    DIRECTIONS.with_borrow_mut(|dirs| {
        if dirs.len() != cfg.count {
            *dirs = (0..cfg.count).map(|i| direction(i, cfg.count)).collect();
        }
        out.extend(dirs.iter().map(|&d| {
            let t = world.ray(state.position, heading * d, max).unwrap_or(max);
            t.clamp(0.0, max)
        }));
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{generate, Config, TileLibrary};
    use rand::{Rng, SeedableRng};

    /// A scan is, ray for ray, the world's first hit along [`direction`] turned by the
    /// heading (bit for bit: the cached directions are the same values), capped at the range,
    /// and within 1e-3 m of rapier's query pipeline; changing the count between scans on one
    /// thread changes the directions with it.
    #[test]
    fn scans_follow_the_directions_whatever_the_count() {
        let library = TileLibrary::default();
        let config = Config {
            grid: (6, 4),
            overhangs: Some(crate::overhangs::OverhangConfig::default()),
            ..Config::default()
        };
        let terrain = generate(&library, &config, 2).unwrap();
        let world = World::new(&terrain).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let ext = terrain.extent();
        let mut out = Vec::new();
        let mut hits = 0;
        for (k, count) in [128, 7, 128, 33, 128].into_iter().enumerate() {
            let cfg = RayConfig {
                count,
                max_range: 2.0 + k as f32 * 0.5,
            };
            for _ in 0..20 {
                let state = RobotState {
                    position: Vec3::new(
                        rng.random_range(0.0..ext.x),
                        rng.random_range(0.0..ext.y),
                        rng.random_range(0.0..1.5),
                    ),
                    yaw: rng.random_range(-3.2..3.2),
                    roll: 0.0,
                    pitch: 0.0,
                    velocity: Vec3::ZERO,
                    angular_velocity: Vec3::ZERO,
                    body_height: 0.52,
                    ground: 0.0,
                    planar_velocity: glam::Vec2::ZERO,
                    yaw_rate: 0.0,
                    height_setpoint: 0.52,
                    command: crate::eval::robot::Command::default(),
                    time: 0.0,
                };
                write(&world, &state, &cfg, &mut out);
                assert_eq!(out.len(), count);
                let heading = Quat::from_rotation_z(state.yaw);
                for (i, &v) in out.iter().enumerate() {
                    let d = heading * direction(i, count);
                    let max = cfg.max_range;
                    let want = world.ray(state.position, d, max).unwrap_or(max);
                    assert_eq!(v.to_bits(), want.clamp(0.0, max).to_bits());
                    let old = world.ray_rapier(state.position, d, max).unwrap_or(max);
                    assert!((v - old).abs() <= 1e-3, "ray {i}: {v} vs rapier {old}");
                    hits += usize::from(v < max);
                }
            }
        }
        assert!(hits > 1000, "{hits} hits");
    }
}
