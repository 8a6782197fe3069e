//! The evaluation harness: runs policies on benchmark courses in a rapier world.
//!
//! (Being written.)
