//! One seeded RANSAC engine, generic over the model (plane, homography, rigid fit…).
//!
//! The engine follows Fischler & Bolles with the usual refinements:
//! * the iteration count adapts to the best inlier ratio seen so far,
//!   `k = log(1 − confidence) / log(1 − wᵐ)` (m = minimal sample size);
//! * every random draw comes from a `ChaCha8Rng` seeded by [`RansacConfig::seed`], so the same
//!   input and seed give the same model, inliers and iteration count on every machine;
//! * on large data sets (more than [`SCORING_SUBSET`] data) hypotheses are scored on a seeded
//!   random subset of that size, as in preemptive RANSAC (Nistér 2003); the winner is then
//!   counted on all data, so the consensus, the inlier set and the refit use every datum;
//! * the winning hypothesis is refit by least squares on all its inliers, and the inlier set is
//!   recomputed against the refit model (one pass; repeated while it grows, at most 3 times).
//!
//! An [`Estimator`] supplies the minimal solver, the least-squares refit and the residual.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// What a model needs to be estimated robustly.
pub trait Estimator: Sync {
    /// One datum (a 3D point, a correspondence…).
    type Datum: Sync;
    /// The model estimated from data.
    type Model: Clone + Send + Sync;
    /// Size of the minimal sample (3 for a plane, 4 for a homography).
    const MIN_SAMPLES: usize;
    /// Fits a model to a minimal sample; `None` for a degenerate sample.
    fn fit_minimal(&self, sample: &[&Self::Datum]) -> Option<Self::Model>;
    /// Least-squares fit to all inliers; `None` if degenerate.
    fn fit_least_squares(&self, inliers: &[&Self::Datum]) -> Option<Self::Model>;
    /// Residual of one datum against a model, in the unit of [`RansacConfig::inlier_threshold`].
    fn residual(&self, model: &Self::Model, datum: &Self::Datum) -> f64;
}

/// Parameters of a RANSAC run.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RansacConfig {
    /// A datum is an inlier when its residual is at most this.
    pub inlier_threshold: f64,
    /// Upper bound on hypotheses drawn.
    pub max_iterations: usize,
    /// Probability that at least one all-inlier sample is drawn (adaptive stop).
    pub confidence: f64,
    /// Seed of the random sampler.
    pub seed: u64,
}

impl RansacConfig {
    /// Checks the settings: a finite positive threshold, at least one hypothesis, a confidence
    /// strictly between 0 and 1.
    pub fn validate(&self) -> Result<(), RansacError> {
        let invalid = |name, value, expected| Err(RansacError::InvalidConfig { name, value, expected });
        if !(self.inlier_threshold.is_finite() && self.inlier_threshold > 0.0) {
            return invalid("inlier_threshold", self.inlier_threshold, "needs a finite distance > 0");
        }
        if self.max_iterations == 0 {
            return invalid("max_iterations", 0.0, "needs at least one hypothesis");
        }
        if !(self.confidence > 0.0 && self.confidence < 1.0) {
            return invalid("confidence", self.confidence, "needs a probability strictly between 0 and 1");
        }
        Ok(())
    }
}

impl Default for RansacConfig {
    fn default() -> Self {
        Self { inlier_threshold: 0.005, max_iterations: 1000, confidence: 0.999, seed: 0 }
    }
}

/// The outcome of a successful run.
#[derive(Debug, Clone)]
pub struct RansacFit<M> {
    /// The model refit on its inliers.
    pub model: M,
    /// Indices of the inliers of `model`, ascending.
    pub inliers: Vec<usize>,
    /// Hypotheses drawn before the adaptive stop.
    pub iterations: usize,
}

/// Why RANSAC found no model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RansacError {
    /// Fewer data than the minimal sample.
    #[error("RANSAC needs at least {needed} data, got {found}")]
    TooFewData {
        /// Data given.
        found: usize,
        /// Minimal sample size.
        needed: usize,
    },
    /// A setting that cannot give a model (no hypotheses, a threshold that is not a distance).
    #[error("RANSAC setting {name} = {value}: {expected}")]
    InvalidConfig {
        /// Which setting.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        expected: &'static str,
    },
    /// No hypothesis gathered the minimal number of inliers.
    #[error("RANSAC found no model with at least {needed} inliers (best had {found})")]
    TooFewInliers {
        /// Inliers of the best hypothesis.
        found: usize,
        /// Inliers required.
        needed: usize,
    },
}

/// Largest number of data a hypothesis is scored on during the search.
pub const SCORING_SUBSET: usize = 8192;

/// Data sets above this size are scanned in parallel.
const PARALLEL_ABOVE: usize = 20_000;

/// Counts the inliers of `model` among `data`.
fn count_inliers<'a, E: Estimator>(
    estimator: &E,
    model: &E::Model,
    data: impl Iterator<Item = &'a E::Datum>,
    threshold: f64,
) -> usize
where
    E::Datum: 'a,
{
    data.filter(|d| estimator.residual(model, d) <= threshold).count()
}

/// Indices of the inliers of `model`, ascending (parallel over large data sets).
fn collect_inliers<E: Estimator>(estimator: &E, model: &E::Model, data: &[E::Datum], threshold: f64) -> Vec<usize> {
    let is_inlier = |(i, d): (usize, &E::Datum)| (estimator.residual(model, d) <= threshold).then_some(i);
    if data.len() > PARALLEL_ABOVE {
        data.par_iter().enumerate().filter_map(is_inlier).collect()
    } else {
        data.iter().enumerate().filter_map(is_inlier).collect()
    }
}

/// Number of hypotheses needed to reach `confidence` at inlier ratio `ratio`.
pub fn required_iterations(ratio: f64, min_samples: usize, confidence: f64) -> usize {
    let all_inlier = ratio.clamp(0.0, 1.0).powi(min_samples as i32);
    if all_inlier >= 1.0 - f64::EPSILON {
        return 1;
    }
    if all_inlier <= f64::EPSILON {
        return usize::MAX;
    }
    let k = (1.0 - confidence).ln() / (1.0 - all_inlier).ln();
    if k.is_finite() { k.ceil().max(1.0) as usize } else { usize::MAX }
}

/// Runs seeded RANSAC. `min_inliers` is the smallest consensus accepted (at least `MIN_SAMPLES`).
pub fn ransac<E: Estimator>(
    estimator: &E,
    data: &[E::Datum],
    config: &RansacConfig,
    min_inliers: usize,
) -> Result<RansacFit<E::Model>, RansacError> {
    config.validate()?;
    let needed = min_inliers.max(E::MIN_SAMPLES);
    if data.len() < E::MIN_SAMPLES {
        return Err(RansacError::TooFewData { found: data.len(), needed: E::MIN_SAMPLES });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let scoring: Vec<usize> = if data.len() > SCORING_SUBSET {
        let mut subset = vec![0; SCORING_SUBSET];
        draw_distinct_sparse(&mut rng, data.len(), &mut subset);
        subset
    } else {
        (0..data.len()).collect()
    };
    let mut best: Option<(E::Model, usize)> = None;
    let mut sample_idx = vec![0usize; E::MIN_SAMPLES];
    let mut budget = config.max_iterations.max(1);
    let mut iterations = 0;
    while iterations < budget {
        iterations += 1;
        draw_distinct(&mut rng, data.len(), &mut sample_idx);
        let sample: Vec<&E::Datum> = sample_idx.iter().map(|&i| &data[i]).collect();
        let Some(model) = estimator.fit_minimal(&sample) else { continue };
        let count = count_inliers(estimator, &model, scoring.iter().map(|&i| &data[i]), config.inlier_threshold);
        if best.as_ref().is_none_or(|(_, c)| count > *c) {
            best = Some((model, count));
            let ratio = count as f64 / scoring.len() as f64;
            budget = budget.min(required_iterations(ratio, E::MIN_SAMPLES, config.confidence));
        }
    }
    let Some((mut model, _)) = best else {
        return Err(RansacError::TooFewInliers { found: 0, needed });
    };
    let mut inliers = collect_inliers(estimator, &model, data, config.inlier_threshold);
    if inliers.len() < needed {
        return Err(RansacError::TooFewInliers { found: inliers.len(), needed });
    }
    for _ in 0..3 {
        let refs: Vec<&E::Datum> = inliers.iter().map(|&i| &data[i]).collect();
        let Some(refit) = estimator.fit_least_squares(&refs) else { break };
        let refit_inliers = collect_inliers(estimator, &refit, data, config.inlier_threshold);
        if refit_inliers.len() < inliers.len() {
            break;
        }
        let grew = refit_inliers.len() > inliers.len();
        model = refit;
        inliers = refit_inliers;
        if !grew {
            break;
        }
    }
    Ok(RansacFit { model, inliers, iterations })
}

/// Fills `out` with distinct indices below `n` (for `out.len()` much smaller than `n`), sorted
/// so the subset is scanned in memory order.
fn draw_distinct_sparse(rng: &mut ChaCha8Rng, n: usize, out: &mut [usize]) {
    let mut taken = std::collections::HashSet::with_capacity(out.len());
    for slot in out.iter_mut() {
        *slot = loop {
            let candidate = rng.random_range(0..n);
            if taken.insert(candidate) {
                break candidate;
            }
        };
    }
    out.sort_unstable();
}

/// Fills `out` with distinct indices below `n` (n ≥ out.len()).
fn draw_distinct(rng: &mut ChaCha8Rng, n: usize, out: &mut [usize]) {
    for k in 0..out.len() {
        loop {
            let candidate = rng.random_range(0..n);
            if !out[..k].contains(&candidate) {
                out[k] = candidate;
                break;
            }
        }
    }
}
