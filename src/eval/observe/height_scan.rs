//! The height scan around each foot (being written).

use serde::{Deserialize, Serialize};

/// Height scan parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HeightScanConfig {
    /// Ring radii around each foot, metres.
    pub radii: Vec<f32>,
    /// Points on each ring.
    pub points: Vec<usize>,
}

impl Default for HeightScanConfig {
    fn default() -> Self {
        HeightScanConfig {
            radii: vec![0.08, 0.16, 0.26, 0.36, 0.48],
            points: vec![6, 8, 10, 12, 16],
        }
    }
}

impl HeightScanConfig {
    /// Number of values: four feet × all ring points.
    pub fn len(&self) -> usize {
        4 * self.points.iter().sum::<usize>()
    }

    /// Whether the scan has no points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}
