//! The statistics of the success-rate table: Wilson score intervals for a cell's success
//! rate and plain means, computed the same way by a single run and by a merge of shards.

/// The normal quantile of a two-sided 95 % interval.
pub const Z95: f64 = 1.96;

/// The Wilson score interval `(low, high)` of `successes` out of `n` Bernoulli trials at the
/// normal quantile `z` (1.96 for 95 %): the centre `(p + z²/2n) / (1 + z²/n)` plus or minus
/// `z / (1 + z²/n) · sqrt(p(1-p)/n + z²/4n²)`, clamped to `[0, 1]`. Unlike the normal
/// approximation it stays inside `[0, 1]` and is not empty at 0 % or 100 %. `n = 0` gives
/// `(0, 1)` (nothing is known).
pub fn wilson(successes: usize, n: usize, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let n_f = n as f64;
    let p = successes.min(n) as f64 / n_f;
    let z2 = z * z;
    let denom = 1.0 + z2 / n_f;
    let centre = (p + z2 / (2.0 * n_f)) / denom;
    let half = z / denom * (p * (1.0 - p) / n_f + z2 / (4.0 * n_f * n_f)).sqrt();
    let lo = if successes == 0 { 0.0 } else { centre - half };
    let hi = if successes >= n { 1.0 } else { centre + half };
    (lo.clamp(0.0, 1.0), hi.clamp(0.0, 1.0))
}

/// The mean of `xs`, `None` for none.
pub fn mean(xs: impl IntoIterator<Item = f64>) -> Option<f64> {
    let (sum, n) = xs
        .into_iter()
        .fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| sum / n as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_published_values_and_stays_in_range() {
        // 17/20: the textbook Wilson interval is [0.640, 0.948]
        let (lo, hi) = wilson(17, 20, Z95);
        assert!(
            (lo - 0.6396).abs() < 1e-3 && (hi - 0.9476).abs() < 1e-3,
            "{lo} {hi}"
        );
        // 0/20 and 20/20: one-sided, [0, 0.161] and [0.839, 1]
        let (lo, hi) = wilson(0, 20, Z95);
        assert_eq!(lo, 0.0);
        assert!((hi - 0.1611).abs() < 1e-3, "{hi}");
        let (lo, hi) = wilson(20, 20, Z95);
        assert_eq!(hi, 1.0);
        assert!((lo - 0.8389).abs() < 1e-3, "{lo}");
        // symmetric around one half, narrowing with n, always containing p
        for n in 1..60 {
            for k in 0..=n {
                let (lo, hi) = wilson(k, n, Z95);
                let p = k as f64 / n as f64;
                assert!(0.0 <= lo && lo <= p && p <= hi && hi <= 1.0, "{k}/{n}");
                let (l2, h2) = wilson(n - k, n, Z95);
                assert!((lo - (1.0 - h2)).abs() < 1e-12 && (hi - (1.0 - l2)).abs() < 1e-12);
            }
        }
        let width = |n| {
            let (lo, hi) = wilson(n / 2, n, Z95);
            hi - lo
        };
        assert!(width(20) < width(10) && width(80) < width(20));
        assert_eq!(wilson(0, 0, Z95), (0.0, 1.0));
        assert_eq!(mean([1.0, 2.0, 6.0]), Some(3.0));
        assert_eq!(mean(std::iter::empty()), None);
    }
}
