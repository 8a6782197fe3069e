//! The depth-sensor noise model of the voxel grid (being written).

use serde::{Deserialize, Serialize};

/// Noise parameters.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseConfig {}
