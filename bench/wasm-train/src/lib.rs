//! The training benchmark of `core/benches/train.rs`, compiled to wasm32 with
//! simd128 and called from Node (`run.js`), which does the timing: the core
//! reads no clock. The synthetic data is the bench's, so the checksum of the
//! trained policy can be compared with the native run bit for bit.

use tawdi::policy::{Activation, PolicyConfig, Trainer, TrainingData};
use wasm_bindgen::prelude::*;

const OBS: usize = 31;
const ACT: usize = 3;

struct XorShift(u64);

impl XorShift {
    fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn unit(&mut self) -> f32 {
        ((self.next_u64() >> 40) as f32) * (2.0 / 16_777_216.0) - 1.0
    }
}

/// `core/benches/train.rs::synthetic`, verbatim.
fn synthetic(n: usize) -> TrainingData {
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

fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// A trainer ready to run (data generation and whitening are not timed).
#[wasm_bindgen]
pub struct Bench {
    trainer: Option<Trainer>,
}

#[wasm_bindgen]
impl Bench {
    /// `relu` selects ReLU instead of tanh.
    #[wasm_bindgen(constructor)]
    pub fn new(n: usize, epochs: usize, relu: bool) -> Bench {
        let activation = if relu { Activation::Relu } else { Activation::Tanh };
        let config = PolicyConfig { hidden: vec![64, 64], activation, epochs, batch_size: 256, ..Default::default() };
        Bench { trainer: Trainer::new(&config, synthetic(n), 1).ok() }
    }

    /// Train to the end; returns the policy's FNV-1a checksum (hex), the
    /// same as the native bench prints for the same `n`, `epochs`.
    pub fn run(&mut self) -> String {
        match self.trainer.take() {
            Some(mut t) => {
                t.step_batches(usize::MAX);
                format!("{:016x}", fnv1a(&t.finish().0.to_safetensors()))
            }
            None => "invalid".into(),
        }
    }
}
