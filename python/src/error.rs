//! The one error type of the crate: every way a call from Python can be
//! refused, each with the message Python sees (`tawdi.TawdiError`, a
//! `ValueError`).

use tawdi::alg1::UnknownMethod;
use tawdi::dataset::DatasetError;
use tawdi::disturbance::SigmaError;
use tawdi::policy::PolicyFileError;
use tawdi::registry::UnknownTask;
use tawdi_research::protocol::ProtocolError;

/// Why a call was refused.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A task name that is not one of the registry's.
    #[error(transparent)]
    UnknownTask(#[from] UnknownTask),
    /// A method name that is none of the paper's spellings.
    #[error(transparent)]
    UnknownMethod(#[from] UnknownMethod),
    /// A demonstrator name the task does not have.
    #[error("task {task} has no demonstrator {name:?} (known: {known})")]
    UnknownDemonstrator { task: &'static str, name: String, known: String },
    /// An array of the wrong shape.
    #[error("{what} has shape {got:?}, expected {expected}")]
    Shape { what: &'static str, got: Vec<usize>, expected: String },
    /// A NaN or infinite entry where a number is needed.
    #[error("{what}[{index}] = {value} is not a finite number")]
    NonFinite { what: &'static str, index: usize, value: f64 },
    /// A seed that is not a `u64`.
    #[error("seed {0} is not an integer in 0..=18446744073709551615")]
    Seed(String),
    /// `step` on a finished episode, or before the first `reset`.
    #[error("{0}")]
    Episode(&'static str),
    /// A protocol keyword that `tawdi.run` does not know, or a value of the wrong kind.
    #[error("{0}")]
    Option(String),
    /// A protocol value outside its domain (β ≤ 0, α < 0, σ < 0).
    #[error(transparent)]
    Protocol(#[from] ProtocolError),
    /// A malformed trajectory file, or a trajectory that cannot be written.
    #[error("trajectory data: {0}")]
    Dataset(#[from] DatasetError),
    /// A malformed policy file.
    #[error("policy file: {0}")]
    PolicyFile(#[from] PolicyFileError),
    /// A Σ that is not a covariance (not square, not symmetric, not PSD, above the cap).
    #[error(transparent)]
    Sigma(#[from] SigmaError),
    /// Training refused its data (e.g. every weight zero).
    #[error("training failed: {0}")]
    Training(#[from] tawdi::policy::TrainingError),
}

/// Results of this crate.
pub type Result<T> = std::result::Result<T, Error>;

/// `values` checked finite: the first NaN or infinity is an
/// [`Error::NonFinite`] naming `what` and its index.
pub fn check_finite(what: &'static str, values: &[f32]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(Error::NonFinite { what, index, value: f64::from(values[index]) }),
        None => Ok(()),
    }
}

/// `values` checked to hold `expected` numbers (a flat array of `what`).
pub fn check_len(what: &'static str, values: &[f32], expected: usize) -> Result<()> {
    if values.len() == expected {
        Ok(())
    } else {
        Err(Error::Shape { what, got: vec![values.len()], expected: format!("({expected},)") })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_non_finite_value_is_named_with_its_index() {
        let e = check_finite("action", &[0.5, f32::NAN, f32::INFINITY]).unwrap_err();
        assert_eq!(e.to_string(), "action[1] = NaN is not a finite number");
        assert!(check_finite("action", &[0.0, -1.0]).is_ok());
    }

    #[test]
    fn a_wrong_length_names_the_expected_shape() {
        let e = check_len("action", &[0.0; 3], 2).unwrap_err();
        assert_eq!(e.to_string(), "action has shape [3], expected (2,)");
        assert!(check_len("action", &[0.0; 2], 2).is_ok());
    }
}
