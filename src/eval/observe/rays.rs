//! The spherical ray scan (being written).

use serde::{Deserialize, Serialize};

/// Ray scan parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RayConfig {
    /// Number of rays.
    pub count: usize,
    /// Longest distance reported, metres.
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
