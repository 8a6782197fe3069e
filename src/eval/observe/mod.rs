//! Observations: what a policy sees each step, computed from the [`World`] and the
//! [`RobotState`].
//!
//! (Interfaces fixed; the sub-modules are being written.)

pub mod height_scan;
pub mod noise;
pub mod proprio;
pub mod rays;
pub mod voxels;

use glam::Vec3;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::robot::{RobotConfig, RobotState};
use super::world::World;

pub use height_scan::HeightScanConfig;
pub use noise::NoiseConfig;
pub use proprio::PROPRIO_LEN;
pub use rays::RayConfig;
pub use voxels::VoxelConfig;

/// Parameters of every observation (RON; each part has documented defaults).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObservationConfig {
    /// The occupancy voxel grid.
    pub voxels: VoxelConfig,
    /// The depth-sensor noise model applied to the voxel grid.
    pub noise: NoiseConfig,
    /// The height scan around the feet.
    pub height_scan: HeightScanConfig,
    /// The spherical ray scan.
    pub rays: RayConfig,
}

impl ObservationConfig {
    /// Number of values of each observation: voxels (x·y·z), height scan, rays, proprioception.
    pub fn lens(&self) -> ObservationLens {
        let [x, y, z] = self.voxels.dims;
        ObservationLens {
            voxels: x * y * z,
            height_scan: self.height_scan.len(),
            rays: self.rays.count,
            proprio: PROPRIO_LEN,
        }
    }
}

/// Lengths of the observation vectors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ObservationLens {
    /// Voxel grid values.
    pub voxels: usize,
    /// Height-scan values.
    pub height_scan: usize,
    /// Ray-scan values.
    pub rays: usize,
    /// Proprioceptive values.
    pub proprio: usize,
}

/// Which observations a policy reads; the others are not computed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Needs {
    /// The (noisy) voxel grid.
    pub voxels: bool,
    /// The height scan.
    pub height_scan: bool,
    /// The ray scan.
    pub rays: bool,
}

/// One step's observations. A vector a policy did not ask for is empty; the proprioceptive
/// vector is always filled.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Observation {
    /// Occupancy (0 or 1) in `[x][y][z]` order, x fastest-varying last (index
    /// `(ix · ny + iy) · nz + iz`).
    pub voxels: Vec<f32>,
    /// Height scan values.
    pub height_scan: Vec<f32>,
    /// Ray-scan distances.
    pub rays: Vec<f32>,
    /// Proprioceptive vector, [`PROPRIO_LEN`] terms.
    pub proprio: Vec<f32>,
}

/// Computes observations for one episode, owning its noise generator.
#[derive(Debug, Clone)]
pub struct Observer {
    cfg: ObservationConfig,
    robot: RobotConfig,
    rng: ChaCha8Rng,
    obs: Observation,
}

impl Observer {
    /// An observer for one episode; `seed` drives the sensor noise.
    pub fn new(cfg: &ObservationConfig, robot: &RobotConfig, seed: u64) -> Observer {
        use rand::SeedableRng;
        Observer {
            cfg: cfg.clone(),
            robot: robot.clone(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            obs: Observation::default(),
        }
    }

    /// The observations of a robot in `state` heading for `goal`, with `time_left` seconds
    /// of `time_limit` left.
    pub fn observe(
        &mut self,
        world: &World,
        state: &RobotState,
        goal: Vec3,
        time_left: f32,
        time_limit: f32,
        needs: Needs,
    ) -> &Observation {
        let _ = (world, &self.robot, &mut self.rng);
        let lens = self.cfg.lens();
        self.obs.voxels.clear();
        if needs.voxels {
            self.obs.voxels.resize(lens.voxels, 0.0);
        }
        self.obs.height_scan.clear();
        if needs.height_scan {
            self.obs.height_scan.resize(lens.height_scan, 0.0);
        }
        self.obs.rays.clear();
        if needs.rays {
            self.obs.rays.resize(lens.rays, 0.0);
        }
        proprio::write(state, goal, time_left, time_limit, &mut self.obs.proprio);
        &self.obs
    }
}
