//! Paired statistics over seeds (issue 30, item 5): every method runs on the
//! same seeds, so a comparison is made on the per-seed differences, and the
//! robust aggregates of Agarwal et al., *Deep Reinforcement Learning at the
//! Edge of the Statistical Precipice* (NeurIPS 2021; the `rliable` library):
//! the interquartile mean with stratified-bootstrap intervals and the
//! probability of improvement.
//!
//! One task is one stratum, so the stratified bootstrap resamples the seeds
//! of each method with replacement ([`BOOTSTRAP_REPLICATES`] times, from a
//! fixed seed: the same intervals on every platform). Intervals are the
//! bootstrap's 2.5 % and 97.5 % percentiles (rliable's default).

use serde::Serialize;
use tawdi::rng::derive_seed;
use tawdi::stats::t_quantile_975;

/// Bootstrap replicates of every interval.
pub const BOOTSTRAP_REPLICATES: usize = 2000;

/// A statistic and its 95 % interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Interval {
    pub estimate: f64,
    pub ci95: [f64; 2],
}

impl Interval {
    /// `estimate [low, high]` with `dp` decimals.
    pub fn fmt(&self, dp: usize) -> String {
        format!("{:.dp$} [{:.dp$}, {:.dp$}]", self.estimate, self.ci95[0], self.ci95[1])
    }
}

/// The per-seed differences `a_i − b_i` of two methods on the same seeds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PairedDifference {
    /// Seeds with both values finite.
    pub n: usize,
    pub mean: f64,
    /// Standard deviation of the differences.
    pub sd: f64,
    /// Student-t 95 % interval of the mean difference.
    pub ci95: [f64; 2],
    /// Seeds a two-sided paired t-test at the 5 % level needs to detect a
    /// difference of this mean and spread with 80 % power (`None` when the
    /// mean is 0 or not finite).
    pub seeds_needed: Option<usize>,
}

impl PairedDifference {
    /// Whether the interval lies above 0.
    pub fn above_zero(&self) -> bool {
        self.ci95[0] > 0.0
    }

    /// `+mean [low, high]` with `dp` decimals.
    pub fn fmt(&self, dp: usize) -> String {
        format!("{:+.dp$} [{:+.dp$}, {:+.dp$}]", self.mean, self.ci95[0], self.ci95[1])
    }
}

/// `a_i − b_i` over the seeds (by index) where both are finite.
pub fn paired_difference(a: &[f64], b: &[f64]) -> PairedDifference {
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).filter(|d| d.is_finite()).collect();
    let n = d.len();
    let nan = PairedDifference { n, mean: f64::NAN, sd: f64::NAN, ci95: [f64::NAN; 2], seeds_needed: None };
    if n == 0 {
        return nan;
    }
    let mean = d.iter().sum::<f64>() / n as f64;
    if n == 1 {
        return PairedDifference { mean, ..nan };
    }
    let sd = (d.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64).sqrt();
    let half = t_quantile_975(n - 1) * sd / (n as f64).sqrt();
    PairedDifference { n, mean, sd, ci95: [mean - half, mean + half], seeds_needed: seeds_needed(mean, sd) }
}

/// Seeds a two-sided paired t-test at α = 0.05 needs for 80 % power against
/// a true mean difference `mean` with per-seed spread `sd`: the normal
/// approximation with Guenther's correction,
/// `n = ⌈((z_{0.975} + z_{0.8}) / d)² + z_{0.975}² / 2⌉`, `d = |mean| / sd`.
pub fn seeds_needed(mean: f64, sd: f64) -> Option<usize> {
    const Z_975: f64 = 1.959_963_984_540_054;
    const Z_80: f64 = 0.841_621_233_572_914_3;
    if !(mean != 0.0 && mean.is_finite() && sd.is_finite()) {
        return None;
    }
    if sd == 0.0 {
        return Some(2);
    }
    let d = mean.abs() / sd;
    let n = ((Z_975 + Z_80) / d).powi(2) + Z_975 * Z_975 / 2.0;
    Some((n.ceil() as usize).max(2))
}

/// The interquartile mean: the mean of the middle half, trimming
/// `⌊n/4⌋` values from each end (`scipy.stats.trim_mean(x, 0.25)`, as
/// rliable computes it). Non-finite values are left out; NaN for none.
pub fn iqm(xs: &[f64]) -> f64 {
    let mut v: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let cut = v.len() / 4;
    let mid = &v[cut..v.len() - cut];
    mid.iter().sum::<f64>() / mid.len() as f64
}

/// A uniform index below `n` for draw `i` of replicate `r` of stream `tag`.
fn draw(tag: &str, r: usize, i: usize, n: usize) -> usize {
    (derive_seed(0x7A3D_1B0C, tag, &[r as u64, i as u64]) % n as u64) as usize
}

/// The 2.5 % and 97.5 % percentiles of `stats` (sorted here), by linear
/// interpolation between order statistics (`numpy.percentile`'s default).
fn percentile_interval(mut stats: Vec<f64>) -> [f64; 2] {
    stats.retain(|x| x.is_finite());
    if stats.is_empty() {
        return [f64::NAN; 2];
    }
    stats.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let pos = p * (stats.len() - 1) as f64;
        let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
        stats[lo] + (stats[hi] - stats[lo]) * (pos - lo as f64)
    };
    [q(0.025), q(0.975)]
}

/// One bootstrap resample of `xs` (stream `tag`, replicate `r`).
fn resample(xs: &[f64], tag: &str, r: usize) -> Vec<f64> {
    (0..xs.len()).map(|i| xs[draw(tag, r, i, xs.len())]).collect()
}

/// [`iqm`] of the finite values of `xs` with its stratified-bootstrap 95 %
/// interval.
pub fn iqm_interval(xs: &[f64]) -> Interval {
    let v: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return Interval { estimate: f64::NAN, ci95: [f64::NAN; 2] };
    }
    let stats = (0..BOOTSTRAP_REPLICATES).map(|r| iqm(&resample(&v, "iqm", r))).collect();
    Interval { estimate: iqm(&v), ci95: percentile_interval(stats) }
}

/// `P(X > Y)`: the probability that a run of the first method on a random
/// seed scores above a run of the second on a random seed, ties counting
/// one half (the Mann–Whitney statistic over all pairs, rliable's
/// `probability_of_improvement` for one task).
pub fn probability_of_improvement(x: &[f64], y: &[f64]) -> f64 {
    let x: Vec<f64> = x.iter().copied().filter(|v| v.is_finite()).collect();
    let y: Vec<f64> = y.iter().copied().filter(|v| v.is_finite()).collect();
    if x.is_empty() || y.is_empty() {
        return f64::NAN;
    }
    let mut s = 0.0;
    for a in &x {
        for b in &y {
            s += if a > b {
                1.0
            } else if a == b {
                0.5
            } else {
                0.0
            };
        }
    }
    s / (x.len() * y.len()) as f64
}

/// [`probability_of_improvement`] with its stratified-bootstrap 95 %
/// interval (each method's seeds resampled independently, as rliable does).
pub fn probability_of_improvement_interval(x: &[f64], y: &[f64]) -> Interval {
    let xs: Vec<f64> = x.iter().copied().filter(|v| v.is_finite()).collect();
    let ys: Vec<f64> = y.iter().copied().filter(|v| v.is_finite()).collect();
    let estimate = probability_of_improvement(&xs, &ys);
    if xs.is_empty() || ys.is_empty() {
        return Interval { estimate, ci95: [f64::NAN; 2] };
    }
    let stats = (0..BOOTSTRAP_REPLICATES)
        .map(|r| probability_of_improvement(&resample(&xs, "poi-x", r), &resample(&ys, "poi-y", r)))
        .collect();
    Interval { estimate, ci95: percentile_interval(stats) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iqm_trims_a_quarter_from_each_end_as_scipy_does() {
        // scipy.stats.trim_mean(range(1, 11), 0.25) = mean(3..=8) = 5.5
        let xs: Vec<f64> = (1..=10).map(f64::from).collect();
        assert_eq!(iqm(&xs), 5.5);
        // An outlier in the top quarter does not move it.
        let mut ys = xs.clone();
        ys[9] = 1e9;
        assert_eq!(iqm(&ys), 5.5);
        assert_eq!(iqm(&[3.0]), 3.0);
        assert!(iqm(&[]).is_nan());
    }

    #[test]
    fn probability_of_improvement_counts_pairs_and_ties_half() {
        assert_eq!(probability_of_improvement(&[2.0, 3.0], &[1.0, 1.0]), 1.0);
        assert_eq!(probability_of_improvement(&[1.0], &[1.0]), 0.5);
        // 2 > 1, 2 < 3: one of two pairs.
        assert_eq!(probability_of_improvement(&[2.0], &[1.0, 3.0]), 0.5);
        assert_eq!(probability_of_improvement(&[0.0, 4.0], &[1.0, 3.0]), 0.5);
    }

    #[test]
    fn a_paired_difference_sees_what_unpaired_intervals_miss() {
        // Seeds vary a lot, the second method is always 1 below the first.
        let a: Vec<f64> = (0..10).map(|i| 10.0 * i as f64).collect();
        let b: Vec<f64> = a.iter().map(|x| x - 1.0).collect();
        let d = paired_difference(&a, &b);
        assert_eq!(d.n, 10);
        assert!((d.mean - 1.0).abs() < 1e-12 && d.sd < 1e-12 && d.above_zero());
        // A noisy difference centred on 0 does not clear 0.
        let c: Vec<f64> = a.iter().enumerate().map(|(i, x)| x + if i % 2 == 0 { 1.0 } else { -1.0 }).collect();
        let e = paired_difference(&c, &a);
        assert!(!e.above_zero() && e.ci95[1] > 0.0);
        // NaN pairs are left out.
        assert_eq!(paired_difference(&[1.0, f64::NAN], &[0.0, 0.0]).n, 1);
    }

    #[test]
    fn seeds_needed_grow_with_the_noise_and_match_the_textbook() {
        // d = 0.5: the normal formula gives 31.4 + 1.9 → 34 (G*Power: 34).
        assert_eq!(seeds_needed(0.5, 1.0), Some(34));
        // d = 1: 7.85 + 1.92 → 10 (G*Power: 10).
        assert_eq!(seeds_needed(1.0, 1.0), Some(10));
        assert!(seeds_needed(1.0, 2.0).unwrap() > seeds_needed(1.0, 1.0).unwrap());
        assert_eq!(seeds_needed(0.0, 1.0), None);
    }

    #[test]
    fn bootstrap_intervals_cover_the_estimate_and_repeat_exactly() {
        let xs: Vec<f64> = (0..20).map(|i| ((i * 37) % 11) as f64).collect();
        let a = iqm_interval(&xs);
        assert!(a.ci95[0] <= a.estimate && a.estimate <= a.ci95[1], "{a:?}");
        assert!(a.ci95[0] < a.ci95[1]);
        assert_eq!(a, iqm_interval(&xs), "deterministic");
        let ys: Vec<f64> = xs.iter().map(|x| x - 3.0).collect();
        let p = probability_of_improvement_interval(&xs, &ys);
        assert!(p.estimate > 0.5 && p.ci95[0] <= p.estimate && p.estimate <= p.ci95[1], "{p:?}");
    }
}
