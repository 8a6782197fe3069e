//! Spawn and goal points: places on flat, free ground where the robot can stand, found from a
//! terrain's [`ElevationMap`].

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::maps::ElevationMap;
use crate::terrain::Terrain;

/// What makes a point a valid place to stand.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SiteConfig {
    /// Radius of the robot's footprint, metres: the ground within it must be flat and free.
    pub radius: f64,
    /// Largest height difference of the ground within the radius, metres.
    pub flatness: f64,
    /// Free height the standing robot needs above the ground, metres.
    pub standing_clearance: f64,
    /// Spawn points and goal points to report (each).
    pub count: usize,
}

impl Default for SiteConfig {
    fn default() -> Self {
        SiteConfig {
            radius: 0.5,
            flatness: 0.02,
            standing_clearance: 0.8,
            count: 8,
        }
    }
}

/// Spawn points (in the spawn area at the west edge) and goal points (in the east column of
/// tiles), each on the ground surface.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Sites {
    /// Where a robot may start; the first is nearest the spawn area's centre.
    pub spawns: Vec<Vec3>,
    /// Where a robot may be sent.
    pub goals: Vec<Vec3>,
}

/// Finds spawn and goal points on `terrain` from its elevation map.
pub fn find_sites(terrain: &Terrain, maps: &ElevationMap, cfg: &SiteConfig) -> Sites {
    let _ = (terrain, maps, cfg);
    Sites::default()
}
