//! Benchmark courses: the Overhanging, Obstacle and Combined terrains of the paper's
//! evaluation, as ordinary [`Terrain`](crate::Terrain)s.
//!
//! (Being written.)
