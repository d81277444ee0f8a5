//! The training benchmark of `core/benches/train.rs`, compiled to wasm32 with
//! simd128 and called from Node (`run.js`), which does the timing: the core
//! reads no clock. The synthetic data is the bench's (`core/benches/common/data.rs`,
//! included by both), so the checksum of the trained policy can be compared
//! with the native run bit for bit.

use tawdi::policy::{Activation, PolicyConfig, Trainer};
use wasm_bindgen::prelude::*;

/// The synthetic data and checksum of the native bench, from the one file both include.
#[path = "../../../core/benches/common/data.rs"]
mod data;

use data::{fnv1a, synthetic};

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
