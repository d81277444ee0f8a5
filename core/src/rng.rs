//! Seeded, portable randomness.
//!
//! Every stream of random numbers is a [`Pcg64`] seeded from a 64-bit seed,
//! and sub-streams are derived by hashing the parent seed with a purpose tag
//! and indices ([`derive_seed`]). Two methods run with the same seed therefore
//! see the same initial states, demonstrator noise and test episodes (common
//! random numbers), which makes their comparison fair and their results
//! reproducible bit for bit.

use rand::{Rng, SeedableRng};
pub use rand_pcg::Pcg64;

/// The generator used throughout the crate.
pub type TawdiRng = Pcg64;

/// A generator from a seed.
pub fn rng_from_seed(seed: u64) -> TawdiRng {
    Pcg64::seed_from_u64(seed)
}

/// SplitMix64 finaliser: a bijective mixer of 64 bits.
fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A child seed for `purpose` and `indices`, deterministic and well mixed.
pub fn derive_seed(seed: u64, purpose: &str, indices: &[u64]) -> u64 {
    let mut h = mix64(seed);
    for b in purpose.bytes() {
        h = mix64(h ^ b as u64);
    }
    for &i in indices {
        h = mix64(h ^ i);
    }
    h
}

/// Uniform in `[lo, hi)`.
pub fn uniform(rng: &mut impl Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

/// Uniform in `[-half_width, half_width)`: the paper's `U(−σ, σ)`.
pub fn symmetric_uniform(rng: &mut impl Rng, half_width: f64) -> f64 {
    uniform(rng, -half_width, half_width)
}

/// A standard normal draw by the Box–Muller transform (portable: uses
/// [`crate::math`], unlike samplers that call the platform libm).
pub fn standard_normal(rng: &mut impl Rng) -> f64 {
    // u1 in (0, 1] so that ln(u1) is finite.
    let u1 = 1.0 - rng.random::<f64>();
    let u2 = rng.random::<f64>();
    crate::math::sqrt(-2.0 * crate::math::ln(u1)) * crate::math::cos(std::f64::consts::TAU * u2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_seeds_differ_and_repeat() {
        let a = derive_seed(1, "episode", &[0, 1]);
        let b = derive_seed(1, "episode", &[1, 0]);
        let c = derive_seed(1, "test", &[0, 1]);
        assert_ne!(a, b);
        assert_ne!(a, c);
        assert_eq!(a, derive_seed(1, "episode", &[0, 1]));
    }

    #[test]
    fn standard_normal_moments() {
        let mut rng = rng_from_seed(7);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| standard_normal(&mut rng)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "var {var}");
    }
}
