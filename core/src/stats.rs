//! Summary statistics over seeds: mean, sample standard deviation and the 95 %
//! confidence interval of the mean, `x̄ ± t_{0.975, n−1} · s / √n`.

use serde::{Deserialize, Serialize};

/// Mean, spread and 95 % interval of a sample.
///
/// The floats are written losslessly ([`crate::lossless`]): the summary of
/// an empty sample (NaN) reads back as it was written.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub n: usize,
    #[serde(with = "crate::lossless")]
    pub mean: f64,
    /// Sample standard deviation (n − 1 in the denominator; 0 for n = 1).
    #[serde(with = "crate::lossless")]
    pub std: f64,
    #[serde(with = "crate::lossless")]
    pub ci95: [f64; 2],
}

/// Two-sided 97.5 % quantiles of Student's t for 1..=30 degrees of freedom.
const T975: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131, 2.120,
    2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
];

/// `t_{0.975, df}`; the normal 1.96 beyond 30 degrees of freedom (an
/// approximation within 2 %).
pub fn t_quantile_975(df: usize) -> f64 {
    match df {
        0 => f64::INFINITY,
        1..=30 => T975[df - 1],
        _ => 1.96 + 2.4 / df as f64,
    }
}

/// Summarise the finite values of `xs` (non-finite ones are dropped).
pub fn summarize(xs: &[f64]) -> Summary {
    let v: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite()).collect();
    let n = v.len();
    if n == 0 {
        return Summary { n: 0, mean: f64::NAN, std: f64::NAN, ci95: [f64::NAN, f64::NAN] };
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    if n == 1 {
        return Summary { n, mean, std: 0.0, ci95: [mean, mean] };
    }
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64;
    let std = crate::math::sqrt(var);
    let half = t_quantile_975(n - 1) * std / crate::math::sqrt(n as f64);
    Summary { n, mean, std, ci95: [mean - half, mean + half] }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_interval() {
        // x = 1..=5: mean 3, s = √2.5, half width = 2.776 · √2.5 / √5.
        let s = summarize(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(s.mean, 3.0);
        assert!((s.std - 2.5f64.sqrt()).abs() < 1e-12);
        let half = 2.776 * 2.5f64.sqrt() / 5f64.sqrt();
        assert!((s.ci95[1] - 3.0 - half).abs() < 1e-12);
        assert_eq!(summarize(&[2.0]).ci95, [2.0, 2.0]);
        assert!(summarize(&[]).mean.is_nan());
        assert_eq!(summarize(&[1.0, f64::NAN, 3.0]).n, 2);
    }
}
