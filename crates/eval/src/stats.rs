//! Error statistics as evo reports them (`PE.get_all_statistics`): rmse, mean, median, std,
//! min, max, sse.
//!
//! Definitions (numpy's): `rmse = sqrt(mean(e²))`, `sse = sum(e²)`, `median` = middle value,
//! or the mean of the two middle values for an even count, `std` = population standard
//! deviation `sqrt(mean((e - mean)²))` (numpy's default `ddof = 0`).

use crate::error::{EvalError, Result};
use serde::Serialize;

/// Summary statistics of a list of errors (metres for position errors).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ErrorStats {
    /// Number of error values.
    pub count: usize,
    /// Root mean square.
    pub rmse: f64,
    /// Arithmetic mean.
    pub mean: f64,
    /// Median.
    pub median: f64,
    /// Population standard deviation.
    pub std: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Sum of squares.
    pub sse: f64,
}

impl ErrorStats {
    /// Statistics of `errors`. Errors: an empty list, or a non-finite value.
    pub fn from_errors(errors: &[f64]) -> Result<Self> {
        if errors.is_empty() {
            return Err(EvalError::NoErrors);
        }
        if errors.iter().any(|e| !e.is_finite()) {
            return Err(EvalError::InvalidOption(
                "an error value is not finite".to_string(),
            ));
        }
        let n = errors.len() as f64;
        let sse: f64 = errors.iter().map(|e| e * e).sum();
        let mean = errors.iter().sum::<f64>() / n;
        let variance = errors.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / n;
        let mut sorted = errors.to_vec();
        sorted.sort_by(f64::total_cmp);
        let mid = sorted.len() / 2;
        let median = if sorted.len() % 2 == 1 {
            sorted[mid]
        } else {
            (sorted[mid - 1] + sorted[mid]) / 2.0
        };
        Ok(ErrorStats {
            count: errors.len(),
            rmse: (sse / n).sqrt(),
            mean,
            median,
            std: variance.sqrt(),
            min: sorted[0],
            max: sorted[sorted.len() - 1],
            sse,
        })
    }

    /// The statistics of the errors divided by `divisor` (e.g. per metre of travel).
    pub fn scaled(errors: &[f64], divisor: f64) -> Result<Self> {
        let scaled: Vec<f64> = errors.iter().map(|e| e / divisor).collect();
        Self::from_errors(&scaled)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may panic on failure
mod tests {
    use super::*;

    #[test]
    fn known_vector() {
        // e = [3, 1, 4, 1, 5]: sorted [1, 1, 3, 4, 5], sum 14, mean 2.8, sse 52,
        // rmse sqrt(52/5) = 3.2249..., deviations -1.8 -1.8 0.2 1.2 2.2, squared sum
        // 3.24+3.24+0.04+1.44+4.84 = 12.8, std sqrt(12.8/5) = 1.6.
        let s = ErrorStats::from_errors(&[3.0, 1.0, 4.0, 1.0, 5.0]).unwrap();
        assert_eq!(s.count, 5);
        assert!((s.mean - 2.8).abs() < 1e-12);
        assert_eq!(s.median, 3.0);
        assert!((s.sse - 52.0).abs() < 1e-12);
        assert!((s.rmse - (52.0f64 / 5.0).sqrt()).abs() < 1e-12);
        assert!((s.std - 1.6).abs() < 1e-12);
        assert_eq!(s.min, 1.0);
        assert_eq!(s.max, 5.0);
    }

    #[test]
    fn even_count_median_is_the_mean_of_the_middle_pair() {
        let s = ErrorStats::from_errors(&[4.0, 1.0, 2.0, 10.0]).unwrap();
        assert_eq!(s.median, 3.0);
        // mean 4.25, squared deviations 0.0625 + 10.5625 + 5.0625 + 33.0625 = 48.75.
        assert!((s.std - (48.75f64 / 4.0).sqrt()).abs() < 1e-12);
        assert!((s.std - 3.491060).abs() < 1e-6);
    }

    #[test]
    fn single_value_and_errors() {
        let s = ErrorStats::from_errors(&[0.5]).unwrap();
        assert_eq!(
            (s.rmse, s.mean, s.median, s.std, s.min, s.max),
            (0.5, 0.5, 0.5, 0.0, 0.5, 0.5)
        );
        assert!(matches!(
            ErrorStats::from_errors(&[]),
            Err(EvalError::NoErrors)
        ));
        assert!(ErrorStats::from_errors(&[1.0, f64::NAN]).is_err());
        let per = ErrorStats::scaled(&[1.0, 3.0], 2.0).unwrap();
        assert_eq!((per.mean, per.max), (1.0, 1.5));
    }
}
