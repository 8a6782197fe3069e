//! The occupancy voxel grid in the robot's yaw-aligned frame (being written).

use serde::{Deserialize, Serialize};

/// Voxel grid parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VoxelConfig {
    /// Cells along x (forward), y (left), z (up).
    pub dims: [usize; 3],
    /// Cell edge, metres.
    pub size: f32,
}

impl Default for VoxelConfig {
    fn default() -> Self {
        VoxelConfig {
            dims: [32, 32, 32],
            size: 0.08,
        }
    }
}
