//! Gaussian disturbance injection `N(0, Σ)` and its task-achievement-weighted
//! estimate.
//!
//! The demonstrator's clean action `a_t^D` is the label; the executed action
//! is `a_t^D + ε_t` with `ε_t ~ N(0, Σ_k)` (Eq. (prob_traj_noise) with the
//! Gaussian disturbance of Sec. IV-B).

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::linalg::Matrix;

/// Upper bound on the jitter attempts of [`Disturbance::new`].
const JITTER_ATTEMPTS: usize = 16;

/// Why a Σ from outside (a file, an episode header, a configuration) was
/// refused by [`Disturbance::checked`].
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SigmaError {
    #[error("Σ is not square: {0}")]
    NotSquare(#[from] crate::linalg::ShapeError),
    #[error("Σ is {got}×{got}, expected {expected}×{expected} (one row and column per action)")]
    Dimension { expected: usize, got: usize },
    #[error("Σ[{i}][{j}] = {value} is not a finite number")]
    NonFinite { i: usize, j: usize, value: f64 },
    #[error("the cap on tr Σ must be a finite number ≥ 0, got {0}")]
    InvalidCap(f64),
    #[error("tr Σ = {trace:e} exceeds the cap {cap} ({why})")]
    AboveCap { trace: f64, cap: f64, why: &'static str },
    #[error("Σ is not symmetric: |Σ[{i}][{j}] − Σ[{j}][{i}]| = {difference:e} > {tolerance:e}")]
    Asymmetric { i: usize, j: usize, difference: f64, tolerance: f64 },
    #[error("Σ is not positive semi-definite: smallest eigenvalue {min_eigenvalue:e} < −{tolerance:e}")]
    NotPositiveSemiDefinite { min_eigenvalue: f64, tolerance: f64 },
}

/// The disturbance distribution `N(0, Σ)` with a cached sampling factor.
///
/// Serde writes `Σ` alone; reading rebuilds the factor with
/// [`Disturbance::new`] (the only way one is made), so a disturbance read
/// back samples exactly as the one written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "SigmaOnly")]
pub struct Disturbance {
    /// The covariance `Σ`, `d × d`.
    pub sigma: Matrix,
    /// `L` with `L Lᵀ = Σ + jitter·I` (see [`Disturbance::new`]).
    #[serde(skip)]
    factor: Option<Matrix>,
}

impl Disturbance {
    /// No disturbance: `Σ = 0` (BC, and DART's first iteration).
    pub fn zero(dim: usize) -> Self {
        Self::new(Matrix::zeros(dim))
    }

    /// `N(0, Σ)`. Non-finite entries make the whole disturbance zero (a safe
    /// stop rather than NaN actions).
    ///
    /// A singular or slightly indefinite `Σ` (a joint that never moved, round
    /// off in the estimate) has no Cholesky factor. The fix: symmetrise, then
    /// add `jitter·I` with `jitter = 1e-12·max(tr Σ / d, 1e-300)`, growing ×10
    /// up to 1e-3·tr Σ / d, until the factorisation succeeds; if it never does
    /// (an indefinite input), fall back to the diagonal of `Σ` clipped at 0.
    /// The jitter is far below any physically meaningful noise level.
    pub fn new(sigma: Matrix) -> Self {
        let d = sigma.dim;
        if !sigma.is_finite() {
            return Self { sigma: Matrix::zeros(d), factor: None };
        }
        let mut sym = sigma.clone();
        for i in 0..d {
            for j in 0..i {
                let m = 0.5 * (sym.get(i, j) + sym.get(j, i));
                sym.set(i, j, m);
                sym.set(j, i, m);
            }
        }
        let tr = sym.trace();
        // Finite entries can still overflow on the way (1e308 + 1e308): such a
        // Σ is as unusable as a NaN one.
        if !sym.is_finite() || !tr.is_finite() {
            return Self { sigma: Matrix::zeros(d), factor: None };
        }
        if tr <= 0.0 {
            return Self { sigma: Matrix::zeros(d), factor: None };
        }
        let scale = tr / d as f64;
        let mut jitter = 1e-12 * scale;
        // At most JITTER_ATTEMPTS tries whatever the numbers do (10 are
        // needed from 1e-12 to 1e-3); the bound only matters for inputs that
        // would otherwise never leave the loop.
        let mut factor = None;
        for _ in 0..JITTER_ATTEMPTS {
            let mut m = sym.clone();
            for i in 0..d {
                m.set(i, i, m.get(i, i) + jitter);
            }
            if let Some(l) = m.cholesky() {
                factor = Some(l);
                break;
            }
            jitter *= 10.0;
            if jitter.is_nan() || jitter > 1e-3 * scale {
                break;
            }
        }
        let factor = factor.unwrap_or_else(|| {
            let diag: Vec<f64> = (0..d).map(|i| crate::math::sqrt(sym.get(i, i).max(0.0))).collect();
            Matrix::diagonal(&diag)
        });
        Self { sigma: sym, factor: Some(factor) }
    }

    /// The largest tr Σ [`Disturbance::checked`] accepts when no tighter
    /// cap is given: far above any actuator's variance (in squared action
    /// units), and far below where sums of Σ's entries lose precision.
    pub const TRACE_LIMIT: f64 = 1e6;

    /// Relative tolerance of the symmetry and positive semi-definiteness
    /// checks of [`Disturbance::checked`] (relative to the largest |Σ_ij|):
    /// round-off of an estimate is ~1e-15, a typo is not.
    pub const TOLERANCE: f64 = 1e-9;

    /// `N(0, Σ)` from rows that came from outside (a `sigma.json`, an
    /// episode header, a configuration): they must form a square,
    /// `expected_dim × expected_dim` (if given), finite, symmetric and
    /// positive semi-definite matrix (within [`Disturbance::TOLERANCE`])
    /// whose trace is within `max_trace` (or [`Disturbance::TRACE_LIMIT`]
    /// without one). Anything else is a [`SigmaError`], never a panic or a
    /// silently zeroed Σ.
    pub fn checked(rows: &[Vec<f64>], expected_dim: Option<usize>, max_trace: Option<f64>) -> Result<Self, SigmaError> {
        let sigma = Matrix::try_from_rows(rows)?;
        if let Some(expected) = expected_dim
            && sigma.dim != expected
        {
            return Err(SigmaError::Dimension { expected, got: sigma.dim });
        }
        Self::try_new(sigma, max_trace)
    }

    /// [`Disturbance::checked`] for a matrix that is already square.
    pub fn try_new(sigma: Matrix, max_trace: Option<f64>) -> Result<Self, SigmaError> {
        validate_sigma(&sigma, max_trace)?;
        Ok(Self::new(sigma))
    }

    pub fn dim(&self) -> usize {
        self.sigma.dim
    }

    /// The disturbance level tr(Σ) plotted per iteration.
    pub fn trace(&self) -> f64 {
        self.sigma.trace()
    }

    pub fn is_zero(&self) -> bool {
        self.factor.is_none()
    }

    /// Scale `Σ` down so that `tr Σ ≤ max_trace` (no-op below the cap).
    pub fn capped(self, max_trace: Option<f64>) -> Self {
        match max_trace {
            Some(cap) if self.trace() > cap => {
                let mut s = self.sigma;
                s.scale(cap / s.trace());
                Self::new(s)
            }
            _ => self,
        }
    }

    /// Draw `ε = L z`, `z ~ N(0, I)`, into `eps`.
    pub fn sample(&self, rng: &mut impl Rng, eps: &mut [f64]) {
        let Some(l) = &self.factor else {
            eps.iter_mut().for_each(|e| *e = 0.0);
            return;
        };
        let z: Vec<f64> = (0..self.dim()).map(|_| crate::rng::standard_normal(rng)).collect();
        l.mul_vec(&z, eps);
    }
}

/// What serde reads of a [`Disturbance`].
#[derive(Deserialize)]
struct SigmaOnly {
    sigma: Matrix,
}

impl From<SigmaOnly> for Disturbance {
    fn from(wire: SigmaOnly) -> Self {
        Self::new(wire.sigma)
    }
}

// The factor is derived data: rebuild it after deserialising.
impl Disturbance {
    /// Rebuild the sampling factor (after deserialisation).
    pub fn refreshed(self) -> Self {
        Self::new(self.sigma)
    }
}

/// The checks of [`Disturbance::checked`] on a square matrix.
pub fn validate_sigma(sigma: &Matrix, max_trace: Option<f64>) -> Result<(), SigmaError> {
    let d = sigma.dim;
    for i in 0..d {
        for j in 0..d {
            let value = sigma.get(i, j);
            if !value.is_finite() {
                return Err(SigmaError::NonFinite { i, j, value });
            }
        }
    }
    let (cap, why) = match max_trace {
        Some(c) if !(c.is_finite() && c >= 0.0) => return Err(SigmaError::InvalidCap(c)),
        Some(c) if c <= Disturbance::TRACE_LIMIT => (c, "the configured cap on the disturbance"),
        _ => (Disturbance::TRACE_LIMIT, "beyond any actuator's variance"),
    };
    let trace = sigma.trace();
    // A Σ capped by `capped` may land a rounding step above the cap.
    if trace.is_nan() || trace > cap * (1.0 + Disturbance::TOLERANCE) {
        return Err(SigmaError::AboveCap { trace, cap, why });
    }
    // Scale-free checks: divide by the largest entry first, so that nothing
    // overflows and the tolerance is relative.
    let max_abs = sigma.max_abs();
    if max_abs == 0.0 {
        return Ok(());
    }
    let mut unit = sigma.clone();
    unit.scale(1.0 / max_abs);
    let tolerance = Disturbance::TOLERANCE;
    for i in 0..d {
        for j in 0..i {
            let difference = (unit.get(i, j) - unit.get(j, i)).abs();
            if difference.is_nan() || difference > tolerance {
                return Err(SigmaError::Asymmetric {
                    i,
                    j,
                    difference: difference * max_abs,
                    tolerance: tolerance * max_abs,
                });
            }
        }
    }
    for i in 0..d {
        for j in 0..i {
            let m = 0.5 * (unit.get(i, j) + unit.get(j, i));
            unit.set(i, j, m);
            unit.set(j, i, m);
        }
    }
    let min = unit.symmetric_eigenvalues().first().copied().unwrap_or(0.0);
    if min.is_nan() || min < -tolerance * d as f64 {
        return Err(SigmaError::NotPositiveSemiDefinite {
            min_eigenvalue: min * max_abs,
            tolerance: tolerance * d as f64 * max_abs,
        });
    }
    Ok(())
}

/// The residuals of one trajectory: `π_θ(s_t) − a_t^D` for each step.
#[derive(Clone, Debug, PartialEq)]
pub struct Residuals {
    /// `(T, d)` row-major.
    pub values: Vec<f64>,
    pub dim: usize,
}

impl Residuals {
    pub fn len(&self) -> usize {
        self.values.len().checked_div(self.dim).unwrap_or(0)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The iteration's weighted residual second moment, Eq. (loss_dart):
///
/// ```text
/// Σ̂_k = Σ_e w_e S_e / Σ_e w_e,   S_e = (1/T_e) Σ_t d_t d_tᵀ,   d_t = π(s_t) − a_t^D,
/// ```
///
/// over the trajectories `e` of the latest iteration (each with at least one
/// residual), where `w_e = p(o=1|τ_k^e)` is the trajectory's weight from
/// [`crate::weighting`]. Implements Eq. (loss_dart), the Monte-Carlo solution
/// of Eq. (rw_dart_disturbance). Symbols → code: `π_{θ^NN}(s_t) − a_t^D` is
/// `residuals[e].values[t]`, `c(τ_k^e)` of the paper (the weight,
/// `docs/decisions.md` §1) is `weights[e]`, `T_e` is `residuals[e].len()`.
/// The paper's `1/E` is read as the self-normalised `1/Σ_e w_e`
/// (`docs/decisions.md` §20): the expectation is under `p(τ | o=1)`. With
/// uniform weights (all 1) this is DART's estimate `(1/E) Σ_e S_e` exactly.
///
/// `None` when no trajectory has a positive, finite weight and a residual
/// (the caller keeps `Σ_k`); a NaN weight makes the whole estimate `None`.
pub fn weighted_residual_moment(residuals: &[Residuals], weights: &[f64], dim: usize) -> Option<Matrix> {
    assert_eq!(residuals.len(), weights.len(), "one weight per trajectory");
    let mut sigma = Matrix::zeros(dim);
    let mut total_weight = 0.0;
    for (res, &w) in residuals.iter().zip(weights) {
        assert_eq!(res.dim, dim, "residual dimension");
        if w.is_nan() {
            return None;
        }
        if w <= 0.0 || res.is_empty() {
            continue;
        }
        let mut per_traj = Matrix::zeros(dim);
        for d in res.values.chunks_exact(dim) {
            per_traj.add_outer(d, 1.0);
        }
        per_traj.scale(1.0 / res.len() as f64);
        for (s, p) in sigma.data.iter_mut().zip(&per_traj.data) {
            *s += w * p;
        }
        total_weight += w;
    }
    if !(total_weight > 0.0 && total_weight.is_finite()) {
        return None;
    }
    sigma.scale(1.0 / total_weight);
    Some(sigma)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_disturbance_read_back_from_json_samples_the_same_noise() {
        let d = Disturbance::new(Matrix::from_rows(&[vec![0.04, -0.01], vec![-0.01, 0.02]]));
        let back: Disturbance = serde_json::from_str(&serde_json::to_string(&d).unwrap()).unwrap();
        assert_eq!(back, d);
        let (mut a, mut b) = (crate::rng::rng_from_seed(3), crate::rng::rng_from_seed(3));
        let (mut ea, mut eb) = ([0.0; 2], [0.0; 2]);
        d.sample(&mut a, &mut ea);
        back.sample(&mut b, &mut eb);
        assert_eq!(ea, eb);
        assert!(ea.iter().any(|e| *e != 0.0));
    }
    use crate::rng::rng_from_seed;
    use proptest::prelude::*;

    fn res(rows: &[[f64; 2]]) -> Residuals {
        Residuals { values: rows.iter().flatten().copied().collect(), dim: 2 }
    }

    /// A hand-computed example.
    ///
    /// Trajectory 1, residuals (1, 0), (0, 2): mean outer product
    /// [[0.5, 0], [0, 2]]. Trajectory 2, residual (1, 1): [[1, 1], [1, 1]].
    /// Weights 3 and 1: Σ̂ = (3·[[0.5,0],[0,2]] + [[1,1],[1,1]]) / 4
    /// = [[0.625, 0.25], [0.25, 1.75]], whatever the scale of the weights.
    #[test]
    fn hand_computed_example() {
        let r = vec![res(&[[1.0, 0.0], [0.0, 2.0]]), res(&[[1.0, 1.0]])];
        let s = weighted_residual_moment(&r, &[3.0, 1.0], 2).unwrap();
        assert_eq!(s, Matrix::from_rows(&[vec![0.625, 0.25], vec![0.25, 1.75]]));
        let s = weighted_residual_moment(&r, &[0.75, 0.25], 2).unwrap();
        assert_eq!(s, Matrix::from_rows(&[vec![0.625, 0.25], vec![0.25, 1.75]]));
    }

    /// DART's reference estimate, written independently: the mean over
    /// trajectories of the per-trajectory covariance of residuals (about 0).
    fn dart_reference(rs: &[Residuals], dim: usize) -> Matrix {
        let mut m = Matrix::zeros(dim);
        for r in rs {
            for i in 0..dim {
                for j in 0..dim {
                    let s: f64 = (0..r.len()).map(|t| r.values[t * dim + i] * r.values[t * dim + j]).sum();
                    m.data[i * dim + j] += s / r.len() as f64 / rs.len() as f64;
                }
            }
        }
        m
    }

    #[test]
    fn uniform_weights_give_darts_estimate() {
        let mut rng = rng_from_seed(5);
        let rs: Vec<Residuals> = (0..4)
            .map(|e| Residuals {
                values: (0..(10 + e) * 3).map(|_| rand::Rng::random_range(&mut rng, -1.0..1.0)).collect(),
                dim: 3,
            })
            .collect();
        let w = crate::weighting::achievement_weights(&[0.1, 5.0, -2.0, 0.0], f64::INFINITY);
        let ours = weighted_residual_moment(&rs, &w, 3).unwrap();
        let dart = dart_reference(&rs, 3);
        for (a, b) in ours.data.iter().zip(&dart.data) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
    }

    #[test]
    fn zero_weight_excludes_a_trajectory() {
        let a = res(&[[1.0, 0.0]]);
        let b = res(&[[10.0, 10.0]]);
        let alone = weighted_residual_moment(std::slice::from_ref(&a), &[1.0], 2).unwrap();
        assert_eq!(weighted_residual_moment(&[a.clone(), b.clone()], &[1.0, 0.0], 2), Some(alone.clone()));
        // The other weight counts when it is positive: the test can fail.
        assert_ne!(weighted_residual_moment(&[a.clone(), b.clone()], &[1.0, 1e-3], 2), Some(alone));
        // Nothing with weight, or nothing at all: no estimate (Σ_k is kept).
        assert_eq!(weighted_residual_moment(&[b], &[0.0], 2), None);
        assert_eq!(weighted_residual_moment(&[], &[], 2), None);
    }

    /// A NaN weight (an achievement that came out NaN) cannot carry NaN
    /// into Σ: the iteration has no estimate and Σ_k is kept.
    #[test]
    fn a_nan_weight_gives_no_estimate() {
        let both = [res(&[[1.0, 0.0]]), res(&[[0.0, 2.0]])];
        assert_eq!(weighted_residual_moment(&both, &[1.0, f64::NAN], 2), None);
        assert_eq!(weighted_residual_moment(&both, &[f64::INFINITY, 1.0], 2), None);
        assert!(weighted_residual_moment(&both, &[1.0, 1.0], 2).is_some());
    }

    #[test]
    fn samples_have_the_covariance() {
        let sigma = Matrix::from_rows(&[vec![0.04, 0.01], vec![0.01, 0.09]]);
        let d = Disturbance::new(sigma.clone());
        let mut rng = rng_from_seed(1);
        let n = 100_000;
        let mut acc = Matrix::zeros(2);
        let mut eps = [0.0; 2];
        for _ in 0..n {
            d.sample(&mut rng, &mut eps);
            acc.add_outer(&eps, 1.0 / n as f64);
        }
        for (a, b) in acc.data.iter().zip(&sigma.data) {
            assert!((a - b).abs() < 2e-3, "{a} vs {b}");
        }
    }

    #[test]
    fn singular_and_bad_sigma_are_handled() {
        // Rank one: one direction never moved.
        let d = Disturbance::new(Matrix::from_rows(&[vec![1.0, 1.0], vec![1.0, 1.0]]));
        assert!(!d.is_zero());
        let mut eps = [0.0; 2];
        d.sample(&mut rng_from_seed(2), &mut eps);
        assert!(eps.iter().all(|e| e.is_finite()));
        assert!((eps[0] - eps[1]).abs() < 1e-3 * eps[0].abs().max(1.0));
        // NaN → no disturbance at all.
        let d = Disturbance::new(Matrix::from_rows(&[vec![f64::NAN, 0.0], vec![0.0, 1.0]]));
        assert!(d.is_zero());
        d.sample(&mut rng_from_seed(2), &mut eps);
        assert_eq!(eps, [0.0, 0.0]);
        // Indefinite → diagonal fallback, still finite.
        let d = Disturbance::new(Matrix::from_rows(&[vec![1.0, 2.0], vec![2.0, 1.0]]));
        d.sample(&mut rng_from_seed(3), &mut eps);
        assert!(eps.iter().all(|e| e.is_finite()));
    }

    /// `[[1e308, 0], [0, 1e308]]` overflowed the trace to ∞ and the jitter
    /// loop never ended; now `new` returns a zero disturbance at once and
    /// `checked` refuses it with a typed error.
    #[test]
    fn huge_sigma_neither_hangs_nor_passes_the_check() {
        let huge = vec![vec![1e308, 0.0], vec![0.0, 1e308]];
        let d = Disturbance::new(Matrix::from_rows(&huge));
        assert!(d.is_zero());
        assert!(matches!(Disturbance::checked(&huge, Some(2), None), Err(SigmaError::AboveCap { .. })));
        // Symmetrising finite entries can overflow too.
        let d = Disturbance::new(Matrix::from_rows(&[vec![1.0, 1.7e308], vec![1.7e308, 1.0]]));
        assert!(d.is_zero());
        // Large but finite: the bounded jitter loop ends on the diagonal fallback.
        let d = Disturbance::new(Matrix::from_rows(&[vec![1e200, 1e300], vec![1e300, 1e200]]));
        assert!(!d.is_zero());
    }

    #[test]
    fn checked_sigma_refuses_bad_input_with_typed_errors() {
        let ok = vec![vec![0.04, 0.01], vec![0.01, 0.09]];
        let d = Disturbance::checked(&ok, Some(2), Some(0.5)).unwrap();
        assert_eq!(d, Disturbance::new(Matrix::from_rows(&ok)), "the same disturbance as new()");
        assert!(Disturbance::checked(&[vec![0.0; 2], vec![0.0; 2]], Some(2), Some(0.5)).unwrap().is_zero());
        let ragged = [vec![0.1, 0.0], vec![0.0]];
        assert!(matches!(Disturbance::checked(&ragged, None, None), Err(SigmaError::NotSquare(_))));
        assert!(matches!(Disturbance::checked(&ok, Some(3), None), Err(SigmaError::Dimension { expected: 3, got: 2 })));
        let nan = [vec![f64::NAN, 0.0], vec![0.0, 0.1]];
        assert!(matches!(Disturbance::checked(&nan, None, None), Err(SigmaError::NonFinite { i: 0, j: 0, .. })));
        assert!(matches!(Disturbance::checked(&ok, None, Some(0.1)), Err(SigmaError::AboveCap { cap: 0.1, .. })));
        assert!(matches!(Disturbance::checked(&ok, None, Some(f64::NAN)), Err(SigmaError::InvalidCap(_))));
        assert!(matches!(Disturbance::checked(&ok, None, Some(-1.0)), Err(SigmaError::InvalidCap(_))));
        let asym = [vec![0.04, 0.02], vec![0.01, 0.09]];
        assert!(matches!(Disturbance::checked(&asym, None, None), Err(SigmaError::Asymmetric { i: 1, j: 0, .. })));
        let indefinite = [vec![0.1, 0.2], vec![0.2, 0.1]];
        assert!(matches!(
            Disturbance::checked(&indefinite, None, None),
            Err(SigmaError::NotPositiveSemiDefinite { .. })
        ));
        let negative = [vec![-0.1, 0.0], vec![0.0, 0.3]];
        assert!(Disturbance::checked(&negative, None, None).is_err());
        // Huge off-diagonals with a small trace: not PSD (and no overflow).
        let off = [vec![0.0, 1e308], vec![1e308, 0.0]];
        assert!(matches!(Disturbance::checked(&off, None, None), Err(SigmaError::NotPositiveSemiDefinite { .. })));
        // Round-off of an estimate passes (rank one, tiny asymmetry).
        let rank_one = [vec![0.01, 0.01 + 1e-18], vec![0.01, 0.01]];
        assert!(Disturbance::checked(&rank_one, None, Some(0.5)).is_ok());
    }

    proptest! {
        /// Whatever the entries, `new` returns and `checked` never panics; a
        /// Σ that passes the check samples finite noise.
        #[test]
        fn any_sigma_gives_an_answer(entries in proptest::collection::vec(
            prop_oneof![any::<f64>(), -1.0f64..1.0, Just(1e308), Just(f64::MAX), Just(-0.0)], 4)) {
            let rows = vec![entries[..2].to_vec(), entries[2..].to_vec()];
            let _ = Disturbance::new(Matrix::from_rows(&rows));
            if let Ok(d) = Disturbance::checked(&rows, Some(2), None) {
                let mut eps = [0.0; 2];
                d.sample(&mut rng_from_seed(1), &mut eps);
                prop_assert!(eps.iter().all(|e| e.is_finite()));
            }
        }
    }

    #[test]
    fn trace_cap() {
        let d = Disturbance::new(Matrix::diagonal(&[3.0, 1.0])).capped(Some(2.0));
        assert!((d.trace() - 2.0).abs() < 1e-12);
        assert!((d.sigma.get(0, 0) - 1.5).abs() < 1e-12);
        let d = Disturbance::new(Matrix::diagonal(&[0.3, 0.1])).capped(Some(2.0));
        assert!((d.trace() - 0.4).abs() < 1e-12);
    }

    proptest! {
        /// Σ̂ is symmetric positive semi-definite for any residuals and weights.
        #[test]
        fn estimate_is_symmetric_psd(
            dim in 1usize..5,
            trajs in proptest::collection::vec((proptest::collection::vec(-100.0f64..100.0, 1..60), 0.0f64..10.0), 1..6),
        ) {
            let mut rs = Vec::new();
            let mut ws = Vec::new();
            for (vals, w) in trajs {
                let t = vals.len() / dim;
                if t == 0 { continue; }
                rs.push(Residuals { values: vals[..t * dim].to_vec(), dim });
                ws.push(w);
            }
            let Some(s) = weighted_residual_moment(&rs, &ws, dim) else { return Ok(()) };
            prop_assert!(s.asymmetry() == 0.0);
            let ev = s.symmetric_eigenvalues();
            let scale = s.trace().abs().max(1.0);
            prop_assert!(ev[0] >= -1e-9 * scale, "eigenvalues {:?}", ev);
        }
    }
}
