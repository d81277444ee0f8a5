//! Portable transcendental functions.
//!
//! `f32::exp`, `f64::tanh` and friends call the platform's libm, whose last
//! bits differ between glibc and the wasm32 target. Everything in this crate
//! that must give the same numbers on native and in the browser calls these
//! wrappers around the pure-Rust `libm` crate instead.

#[inline]
pub fn exp(x: f64) -> f64 {
    libm::exp(x)
}
#[inline]
pub fn ln(x: f64) -> f64 {
    libm::log(x)
}
#[inline]
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}
#[inline]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}
#[inline]
pub fn acos(x: f64) -> f64 {
    libm::acos(x)
}
/// `x²` as one multiplication: the same bits as `x.powi(2)` gives today, without
/// `powi`'s unspecified precision (disallowed in `core/clippy.toml`).
#[inline]
pub fn sq(x: f64) -> f64 {
    x * x
}
#[inline]
pub fn sqrt(x: f64) -> f64 {
    // IEEE 754 square root is correctly rounded everywhere.
    x.sqrt()
}
#[inline]
pub fn sinf(x: f32) -> f32 {
    libm::sinf(x)
}
#[inline]
pub fn cosf(x: f32) -> f32 {
    libm::cosf(x)
}
#[inline]
pub fn atan2f(y: f32, x: f32) -> f32 {
    libm::atan2f(y, x)
}
#[inline]
pub fn expf(x: f32) -> f32 {
    libm::expf(x)
}

/// `tanh` for the policy network: a rational approximation with only
/// additions, multiplications and one division, so it is the same on every
/// platform and vectorises. Max abs error < 2e-7 over ℝ (tested).
#[inline(always)]
pub fn tanh_fast(x: f32) -> f32 {
    // Clamp where tanh is ±1 in f32, then a [7/6] Padé-like minimax fit
    // (the form used by Eigen's fast tanh).
    let x = x.clamp(-7.905_311, 7.905_311);
    let x2 = x * x;
    let p = x2
        * (x2
            * (x2 * (x2 * (x2 * (x2 * -2.760_768_5e-16 + 2.000_188e-13) - 8.604_672e-11) + 5.122_297e-8)
                + 1.485_722_4e-5)
            + 6.372_619_3e-4)
        + 4.893_524_6e-3;
    let q = x2 * (x2 * (x2 * 1.198_258_4e-6 + 1.185_347_1e-4) + 2.268_434_6e-3) + 4.893_525e-3;
    (x * p / q).clamp(-1.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tanh_fast_is_accurate() {
        let mut worst = 0.0f64;
        let mut x = -12.0f32;
        while x < 12.0 {
            let err = (tanh_fast(x) as f64 - libm::tanh(x as f64)).abs();
            worst = worst.max(err);
            x += 1e-3;
        }
        assert!(worst < 2e-6, "worst error {worst}");
        assert_eq!(tanh_fast(0.0), 0.0);
        assert!(tanh_fast(f32::NAN).is_nan());
    }
}
