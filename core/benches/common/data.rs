//! The synthetic training data of the training benchmarks, in one place:
//! included with `#[path]` by `core/benches/train.rs` (native) and by
//! `bench/wasm-train/src/lib.rs` (wasm32 under Node), and regenerated exactly
//! by `bench/pytorch_mlp.py`, so that the checksums of the trained policies
//! can be compared bit for bit across builds.

use tawdi::policy::TrainingData;

/// Inputs: the excavation state of the paper's network (Sec. V-A).
pub const OBS: usize = 31;
/// Outputs: one per actuator.
pub const ACT: usize = 3;

/// A 64-bit xorshift* generator, reproduced in `bench/pytorch_mlp.py`.
struct XorShift(u64);

impl XorShift {
    fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in [-1, 1) with 24 bits.
    fn unit(&mut self) -> f32 {
        ((self.next_u64() >> 40) as f32) * (2.0 / 16_777_216.0) - 1.0
    }
}

/// Synthetic data, the same in `bench/pytorch_mlp.py`: `s ~ U(-1, 1)^31`,
/// labels `a_o = sin(s_o + s_{o+3}) + s_{o+6}·s_{o+9}` (nonlinear, bounded),
/// weights `w ~ 0.5 + 0.5·U(-1, 1)` ∈ [0, 1).
pub fn synthetic(n: usize) -> TrainingData {
    let mut rng = XorShift(0x9E37_79B9_7F4A_7C15);
    let mut d = TrainingData::new(OBS, ACT);
    let mut w = Vec::with_capacity(n);
    for _ in 0..n {
        let s: Vec<f32> = (0..OBS).map(|_| rng.unit()).collect();
        for o in 0..ACT {
            d.labels.push(tawdi::math::sinf(s[o] + s[o + 3]) + s[o + 6] * s[o + 9]);
        }
        d.obs.extend(s);
        w.push(0.5 + 0.5 * rng.unit());
    }
    d.weights = Some(w);
    d
}

/// FNV-1a, 64 bit: the checksum of a trained policy's safetensors bytes.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}
