//! The height scan around each foot.
//!
//! **Points.** Around each of the four nominal feet (yaw frame, relative to the trunk centre),
//! ring `r` of radius `radii[r]` carries `points[r]` points, evenly spaced counter-clockwise
//! seen from above starting at +x: point `k` of `n` is at
//! `foot + radius · (cos 2πk/n, sin 2πk/n)`. The feet are `feet` if given, else derived from
//! the trunk footprint: `(±0.425 · length, ±width/2)`, which is (±0.34, ±0.20) m for the
//! default 0.80 × 0.40 m trunk. Defaults: radii 0.08, 0.16, 0.26, 0.36, 0.48 m with 6, 8, 10,
//! 12, 16 points (52 a foot, 208 in all).
//!
//! **Values.** Each value is the trunk centre's height above the ground at that point:
//! `position.z − floor(x, y)`, where `floor` is the exact top of the ground solids on the
//! vertical line through the point ([`SolidIndex::floor`]; overhangs are ignored), clamped to
//! `[0, max_height]` metres. Where there is no ground (off the terrain) the value is
//! `max_height` (default 2.0 m).
//!
//! **Order.** Foot LF (+x, +y), RF (+x, −y), LH (−x, +y), RH (−x, −y); within a foot ring by
//! ring, inner to outer; within a ring point by point, counter-clockwise from +x.

use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

use crate::eval::robot::{RobotConfig, RobotState};
use crate::maps::SolidIndex;

/// Height scan parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HeightScanConfig {
    /// Ring radii around each foot, metres.
    pub radii: Vec<f32>,
    /// Points on each ring (as many entries as `radii`).
    pub points: Vec<usize>,
    /// Nominal feet LF, RF, LH, RH in the yaw frame relative to the trunk centre (x, y),
    /// metres; `None` (default): `(±0.425 · trunk length, ±trunk width / 2)`.
    pub feet: Option<[Vec2; 4]>,
    /// Largest value reported, and the value where there is no ground, metres. Default 2.0.
    pub max_height: f32,
}

impl Default for HeightScanConfig {
    fn default() -> Self {
        HeightScanConfig {
            radii: vec![0.08, 0.16, 0.26, 0.36, 0.48],
            points: vec![6, 8, 10, 12, 16],
            feet: None,
            max_height: 2.0,
        }
    }
}

/// Most values a height scan may have (four feet × all ring points).
pub const MAX_SCAN_POINTS: usize = 1 << 16;

impl HeightScanConfig {
    /// Number of values: four feet × all ring points.
    pub fn len(&self) -> usize {
        4 * self.points.iter().sum::<usize>()
    }

    /// Whether the scan has no points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Checks that there is one radius per ring, at most [`MAX_SCAN_POINTS`] values in all,
    /// radii are finite and ≥ 0 and `max_height` is finite and > 0.
    pub fn validate(&self) -> crate::Result<()> {
        let values = self
            .points
            .iter()
            .try_fold(0usize, |n, &p| n.checked_add(p))
            .and_then(|n| n.checked_mul(4));
        if values.is_none_or(|n| n > MAX_SCAN_POINTS) {
            return Err(crate::Error::TooLarge {
                what: "observations.height_scan.points".into(),
                value: format!("{:?}", self.points),
                needed: values.map_or_else(
                    || "more than 2^64 values".into(),
                    |n| format!("{n} values (4 feet × the ring points)"),
                ),
                limit: format!("{MAX_SCAN_POINTS} values"),
            });
        }
        if self.radii.len() != self.points.len() {
            return Err(crate::Error::config(
                "observations.height_scan.radii",
                format!("{} radii for {} rings", self.radii.len(), self.points.len()),
                "one radius per entry of points",
            ));
        }
        if let Some(r) = self.radii.iter().find(|r| !(r.is_finite() && **r >= 0.0)) {
            return Err(crate::Error::config(
                "observations.height_scan.radii",
                r,
                "finite metres, at least 0",
            ));
        }
        crate::config::positive("observations.height_scan.max_height", self.max_height)
    }

    /// The four nominal feet for `robot` (see the module docs).
    pub fn feet(&self, robot: &RobotConfig) -> [Vec2; 4] {
        self.feet.unwrap_or_else(|| {
            let (x, y) = (0.425 * robot.trunk.0, 0.5 * robot.trunk.1);
            [
                Vec2::new(x, y),
                Vec2::new(x, -y),
                Vec2::new(-x, y),
                Vec2::new(-x, -y),
            ]
        })
    }

    /// Every scan point in the yaw frame (x, y), in output order. A ring without a radius
    /// (a config that fails [`validate`](Self::validate)) has radius 0.
    pub fn points_in_yaw_frame(&self, feet: [Vec2; 4]) -> impl Iterator<Item = Vec2> + '_ {
        feet.into_iter().flat_map(move |foot| {
            self.points.iter().enumerate().flat_map(move |(r, &n)| {
                let radius = self.radii.get(r).copied().unwrap_or(0.0);
                (0..n).map(move |k| {
                    let a = std::f32::consts::TAU * k as f32 / n as f32;
                    foot + radius * Vec2::from_angle(a)
                })
            })
        })
    }
}

/// Writes the height scan of a robot in `state` into `out` (cleared first).
pub fn write(
    index: &SolidIndex,
    state: &RobotState,
    cfg: &HeightScanConfig,
    feet: [Vec2; 4],
    out: &mut Vec<f32>,
) {
    out.clear();
    let max = cfg.max_height;
    for p in cfg.points_in_yaw_frame(feet) {
        let w = state.from_yaw_frame(Vec3::new(p.x, p.y, 0.0)).truncate();
        let h = index
            .floor(w)
            .map_or(max, |f| (state.position.z - f).clamp(0.0, max));
        out.push(h);
    }
}
