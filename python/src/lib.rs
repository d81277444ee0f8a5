//! tawdi for Python: the tasks as Gymnasium environments, the demonstrators
//! as experts and the learners over NumPy (the extension module
//! `tawdi._tawdi`, built by maturin; docs/python.md).
//!
//! The crate has two halves. Without features it is plain Rust, what
//! `cargo test` tests: the environments ([`task`]: resets, steps, bounds,
//! metrics, the one home of the core's `Task` calls), the scene images
//! ([`render`]), the learners, rollouts and file formats ([`learn`]) and the
//! errors ([`error`]). The `python` feature (on for maturin,
//! `pyproject.toml`) adds the pyo3 bindings over them (`bindings`), tested by
//! the pytest suite in `python/tests/` (`cargo xtask test`). The bindings are
//! off for `cargo test`: an extension module does not link libpython, so a
//! test binary holding them could not link.

pub mod error;
pub mod learn;
pub mod render;
pub mod task;

#[cfg(feature = "python")]
mod bindings;
