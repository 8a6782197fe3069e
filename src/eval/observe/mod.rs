//! Observations: what a policy sees each step, computed from the [`World`] and the
//! [`RobotState`].
//!
//! Each observation is documented exactly in its module: [`voxels`] (the occupancy grid in
//! the yaw-aligned frame, exact from the solids), [`noise`] (the depth-sensor noise applied to
//! it), [`height_scan`] (ground heights around the feet), [`rays`] (a spherical ray scan) and
//! [`proprio`] (the 19-term proprioceptive vector). An [`Observer`] belongs to one episode: it
//! owns the noise generator (seeded per episode), draws the episode's grid offset when it is
//! made, and reuses its buffers, so a step allocates nothing once the first one is done.

pub mod height_scan;
pub mod noise;
pub mod proprio;
pub mod rays;
pub mod voxels;

#[cfg(test)]
mod tests;

use glam::Vec3;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::robot::{RobotConfig, RobotState};
use super::world::World;

pub use height_scan::HeightScanConfig;
pub use noise::{NoiseConfig, Visibility};
pub use proprio::PROPRIO_LEN;
pub use rays::RayConfig;
pub use voxels::{OccupancyGrid, VoxelConfig};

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
    /// Checks every part's ranges (cell size and count, probabilities, radii, ranges).
    pub fn validate(&self) -> crate::Result<()> {
        self.voxels.validate()?;
        self.noise.validate()?;
        self.height_scan.validate()?;
        self.rays.validate()
    }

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
    /// The episode's grid offset (yaw frame, metres).
    offset: Vec3,
    /// Sensor point in grid units (offset from the grid's minimum corner / cell size).
    sensor: Vec3,
    feet: [glam::Vec2; 4],
    exact: OccupancyGrid,
    noisy: OccupancyGrid,
}

impl Observer {
    /// An observer for one episode; `seed` drives the sensor noise (the episode's grid offset
    /// is drawn here).
    pub fn new(cfg: &ObservationConfig, robot: &RobotConfig, seed: u64) -> Observer {
        use rand::SeedableRng;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let offset = noise::uniform_offset(cfg.noise.offset, &mut rng);
        let sensor =
            (cfg.noise.sensor_point(robot.half_extents()) - cfg.voxels.origin) / cfg.voxels.size;
        Observer {
            cfg: cfg.clone(),
            robot: robot.clone(),
            rng,
            obs: Observation::default(),
            offset,
            sensor,
            feet: cfg.height_scan.feet(robot),
            exact: OccupancyGrid::default(),
            noisy: OccupancyGrid::default(),
        }
    }

    /// The configuration in use.
    pub fn config(&self) -> &ObservationConfig {
        &self.cfg
    }

    /// The robot the observer was made for.
    pub fn robot(&self) -> &RobotConfig {
        &self.robot
    }

    /// The episode's grid offset drawn at creation (yaw frame, metres; zero without noise).
    pub fn episode_offset(&self) -> Vec3 {
        self.offset
    }

    /// The grid of the last [`observe`](Self::observe) that asked for voxels, before
    /// (`exact = true`; sampled at the offset of that step) or after the noise.
    pub fn grid(&self, exact: bool) -> &OccupancyGrid {
        if exact || self.cfg.noise.is_none() {
            &self.exact
        } else {
            &self.noisy
        }
    }

    /// The observations of a robot in `state` heading for `goal`, with `time_left` seconds
    /// of `time_limit` left. Only what `needs` asks for is computed; the other vectors are
    /// empty. The proprioceptive vector is always filled.
    pub fn observe(
        &mut self,
        world: &World,
        state: &RobotState,
        goal: Vec3,
        time_left: f32,
        time_limit: f32,
        needs: Needs,
    ) -> &Observation {
        self.obs.voxels.clear();
        if needs.voxels {
            self.voxels(world, state);
        }
        self.obs.height_scan.clear();
        if needs.height_scan {
            height_scan::write(
                world.index(),
                state,
                &self.cfg.height_scan,
                self.feet,
                &mut self.obs.height_scan,
            );
        }
        self.obs.rays.clear();
        if needs.rays {
            rays::write(world, state, &self.cfg.rays, &mut self.obs.rays);
        }
        proprio::write(state, goal, time_left, time_limit, &mut self.obs.proprio);
        &self.obs
    }

    /// The voxel grid with the noise model, in the order of the [`noise`] module docs.
    fn voxels(&mut self, world: &World, state: &RobotState) {
        let noise = &self.cfg.noise;
        let offset = self.offset + noise::uniform_offset(noise.jitter, &mut self.rng);
        voxels::sample(
            world.index(),
            state,
            &self.cfg.voxels,
            offset,
            &mut self.exact,
        );
        if noise.is_none() {
            self.exact.write_f32(&mut self.obs.voxels);
            return;
        }
        if noise.occlusion {
            noise::occlude(&self.exact, self.sensor, noise.visibility, &mut self.noisy);
        } else {
            self.noisy.copy_from(&self.exact);
        }
        noise::dropout(&mut self.noisy, noise.dropout, &mut self.rng);
        noise::flip(&mut self.noisy, noise.flip, &mut self.rng);
        self.noisy.write_f32(&mut self.obs.voxels);
    }
}
