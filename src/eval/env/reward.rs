//! The environment's reward: documented terms, each weighted by [`RewardConfig`] and each
//! turned off by a weight of 0.
//!
//! Per step, with `d` the horizontal distance from the trunk centre to the goal before and
//! after the step and `c` the command the robot followed (clamped, [`RobotState::command`]
//! before and after the step), the terms are, in [`TERMS`] order:
//!
//! | term | value |
//! | --- | --- |
//! | `progress` | `progress · (d_before − d_after)` (metres nearer the goal) |
//! | `success` | `success` in the step that reaches the goal, else 0 |
//! | `fall` | `−fall` in the step that falls, else 0 |
//! | `block` | `−block` in the last step of an episode that ends `blocked_by_step` or `blocked_by_ceiling`, else 0 |
//! | `collision` | `−collision` in a step with a trunk contact, else 0 |
//! | `smoothness` | `−smoothness · Σ_i (c_after,i − c_before,i)²` over the six components |
//!
//! The reward is their sum, added in that order in single precision.
//!
//! [`RobotState::command`]: crate::eval::RobotState::command

use serde::{Deserialize, Serialize};

use crate::eval::episode::Outcome;
use crate::eval::robot::{Command, StepEvents};
use crate::{Error, Result};

/// The reward terms' names, in the order of [`RewardTerms::to_array`].
pub const TERMS: [&str; 6] = [
    "progress",
    "success",
    "fall",
    "block",
    "collision",
    "smoothness",
];

/// Largest weight a term may have.
pub const MAX_WEIGHT: f32 = 1e6;

/// Weights of the reward terms (module docs); 0 turns a term off. RON/serde with
/// `deny_unknown_fields`; every field has a default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// Per metre nearer the goal.
    pub progress: f32,
    /// Bonus for reaching the goal.
    pub success: f32,
    /// Penalty for a fall.
    pub fall: f32,
    /// Penalty for an episode that ends blocked by a step or a ceiling.
    pub block: f32,
    /// Penalty per step with a trunk contact.
    pub collision: f32,
    /// Penalty per squared change of the followed command.
    pub smoothness: f32,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            progress: 1.0,
            success: 10.0,
            fall: 10.0,
            block: 2.0,
            collision: 0.05,
            smoothness: 0.01,
        }
    }
}

impl RewardConfig {
    /// The weights in [`TERMS`] order.
    pub fn to_array(&self) -> [f32; 6] {
        [
            self.progress,
            self.success,
            self.fall,
            self.block,
            self.collision,
            self.smoothness,
        ]
    }

    /// Checks every weight: finite, from 0 to [`MAX_WEIGHT`].
    pub fn validate(&self) -> Result<()> {
        for (name, w) in TERMS.iter().zip(self.to_array()) {
            if !(w.is_finite() && (0.0..=MAX_WEIGHT).contains(&w)) {
                return Err(Error::config(
                    &format!("rewards.{name}"),
                    w,
                    &format!("a weight from 0 to {MAX_WEIGHT}"),
                ));
            }
        }
        Ok(())
    }

    /// The terms of one step (module docs): `distance` before and after it, the followed
    /// command before and after it, the step's events and the episode's outcome if it ended.
    pub fn terms(
        &self,
        distance: (f32, f32),
        command: (Command, Command),
        events: &StepEvents,
        outcome: Option<Outcome>,
    ) -> RewardTerms {
        let (a, b) = (command.0.to_array(), command.1.to_array());
        let change: f32 = a.iter().zip(b).map(|(x, y)| (y - x) * (y - x)).sum();
        let on = |c: bool, w: f32| if c { w } else { 0.0 };
        RewardTerms {
            progress: self.progress * (distance.0 - distance.1),
            success: on(outcome == Some(Outcome::Success), self.success),
            fall: -on(outcome == Some(Outcome::Fell), self.fall),
            block: -on(
                matches!(
                    outcome,
                    Some(Outcome::BlockedByStep | Outcome::BlockedByCeiling)
                ),
                self.block,
            ),
            collision: -on(events.trunk_contact, self.collision),
            smoothness: -self.smoothness * change,
        }
    }
}

/// One step's reward terms, signed (penalties negative).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RewardTerms {
    /// Progress towards the goal.
    pub progress: f32,
    /// Success bonus.
    pub success: f32,
    /// Fall penalty.
    pub fall: f32,
    /// Block penalty.
    pub block: f32,
    /// Trunk-contact penalty.
    pub collision: f32,
    /// Command-change penalty.
    pub smoothness: f32,
}

impl RewardTerms {
    /// The terms in [`TERMS`] order.
    pub fn to_array(&self) -> [f32; 6] {
        [
            self.progress,
            self.success,
            self.fall,
            self.block,
            self.collision,
            self.smoothness,
        ]
    }

    /// The reward: the terms added in [`TERMS`] order (single precision).
    pub fn total(&self) -> f32 {
        self.to_array().iter().fold(0.0f32, |s, &t| s + t)
    }
}
