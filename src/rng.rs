//! Seeds and random number generators.
//!
//! Every random choice in terraingen comes from a [`ChaCha8Rng`] seeded explicitly. Child seeds
//! (per WFC attempt, per overhang pass, per batch item) are derived by hashing the parent seed
//! with a tag and indices, so results never depend on thread scheduling or iteration order.

use rand::SeedableRng;
pub use rand_chacha::ChaCha8Rng;

/// SplitMix64 finaliser: a fast, well-mixed 64-bit hash step.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Derives a child seed from `seed` and a list of words (a tag, an index, ...).
///
/// ```
/// use terraingen::rng::derive;
/// assert_eq!(derive(3, &[1, 2]), derive(3, &[1, 2]));
/// assert_ne!(derive(3, &[1, 2]), derive(3, &[2, 1]));
/// ```
pub fn derive(seed: u64, words: &[u64]) -> u64 {
    words.iter().fold(mix(seed), |h, &w| mix(h ^ mix(w)))
}

/// A 64-bit hash of a string, stable across runs and platforms (FNV-1a, then mixed).
pub fn hash_str(s: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in s.bytes() {
        h = (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01B3);
    }
    mix(h)
}

/// A seeded generator for the stream named by `seed` and `words`.
pub fn stream(seed: u64, words: &[u64]) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(derive(seed, words))
}

/// Tags that name independent random streams of one terrain.
pub mod tag {
    /// WFC attempts.
    pub const WFC: u64 = 0x5746_4300;
    /// Overhang placement.
    pub const OVERHANGS: u64 = 0x4f56_4800;
    /// Terrain seeds of a batch.
    pub const BATCH: u64 = 0x4241_5400;
}
