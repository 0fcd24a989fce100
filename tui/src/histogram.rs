//! Quantiles estimated from a `StageHistogram`'s buckets, the way
//! Prometheus' `histogram_quantile` does: find the bucket holding the rank,
//! then interpolate linearly inside it (latencies start at 0 ms).

use caric_wire::v1::StageHistogram;

/// A quantile estimate, in milliseconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Estimate {
    /// Inside a bucket with a finite upper bound.
    Ms(f64),
    /// In the +inf bucket: above this bound, by how much unknown.
    Above(f64),
}

/// A histogram the protocol does not allow.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HistogramError {
    #[error("{bounds} bucket bounds for {counts} counts")]
    Shape { bounds: usize, counts: usize },
    #[error("bucket bounds are not increasing")]
    Unordered,
}

/// The `q` quantile (0 ≤ q ≤ 1) of `h`; `None` when it counts nothing.
///
/// Bucket k holds (upper_ms[k-1], upper_ms[k]]; the last bucket is
/// unbounded, whether its +inf bound is sent or left implicit (one count
/// more than bounds).
pub fn quantile(h: &StageHistogram, q: f64) -> Result<Option<Estimate>, HistogramError> {
    let (bounds, counts) = (&h.upper_ms, &h.counts);
    if counts.len() != bounds.len() && counts.len() != bounds.len() + 1 {
        return Err(HistogramError::Shape {
            bounds: bounds.len(),
            counts: counts.len(),
        });
    }
    // NaN bounds fail both tests.
    let increasing = bounds.windows(2).all(|w| w[0] < w[1]) && bounds.first().is_none_or(|&b| b >= 0.0);
    if !increasing {
        return Err(HistogramError::Unordered);
    }
    let total: u64 = counts.iter().sum();
    if total == 0 {
        return Ok(None);
    }
    let rank = q.clamp(0.0, 1.0) * total as f64;
    // The first non-empty bucket whose cumulative count reaches the rank
    // (so q = 0 lands on the first non-empty one); the last non-empty one
    // reaches every rank up to the total.
    let mut holding = None;
    let mut below = 0u64;
    for (k, &count) in counts.iter().enumerate().filter(|(_, c)| **c > 0) {
        holding = Some((k, below, count));
        if (below + count) as f64 >= rank {
            break;
        }
        below += count;
    }
    let Some((k, below, count)) = holding else {
        return Ok(None);
    };
    let lower = if k == 0 { 0.0 } else { bounds[k - 1] };
    Ok(Some(match bounds.get(k) {
        Some(&upper) if upper.is_finite() => {
            Estimate::Ms(lower + (upper - lower) * (rank - below as f64) / count as f64)
        }
        _ => Estimate::Above(lower),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn histogram(upper_ms: &[f64], counts: &[u64]) -> StageHistogram {
        StageHistogram {
            stage: "sketch".into(),
            upper_ms: upper_ms.to_vec(),
            counts: counts.to_vec(),
            budget_ms: 1.0,
        }
    }

    /// Asserts an in-bucket estimate, to rounding.
    fn assert_ms(h: &StageHistogram, q: f64, expected: f64) {
        match quantile(h, q) {
            Ok(Some(Estimate::Ms(ms))) => assert!((ms - expected).abs() < 1e-9, "q {q}: {ms} ms, expected {expected}"),
            other => panic!("q {q}: {other:?}, expected {expected} ms"),
        }
    }

    #[test]
    fn interpolates_inside_the_bucket_holding_the_rank() {
        // 10 latencies: 2 in (0, 1], 6 in (1, 2], 2 in (2, 4].
        let h = histogram(&[1.0, 2.0, 4.0, f64::INFINITY], &[2, 6, 2, 0]);
        // p50: rank 5, 3 of the 6 in (1, 2] → 1 + 1·3/6.
        assert_ms(&h, 0.5, 1.5);
        // p99: rank 9.9, 1.9 of the 2 in (2, 4] → 2 + 2·1.9/2.
        assert_ms(&h, 0.99, 3.9);
        // p10: rank 1, half of the first bucket, which starts at 0 ms.
        assert_ms(&h, 0.1, 0.5);
        // The maximum is the top of the last non-empty bucket.
        assert_ms(&h, 1.0, 4.0);
    }

    #[test]
    fn a_rank_on_a_bucket_edge_takes_that_bucket_s_upper_bound() {
        // 4 in (0, 10], 4 in (10, 20]: the median is exactly 10.
        let h = histogram(&[10.0, 20.0, f64::INFINITY], &[4, 4, 0]);
        assert_ms(&h, 0.5, 10.0);
        // Empty buckets in between are skipped, not interpolated into.
        let gap = histogram(&[10.0, 20.0, 30.0, f64::INFINITY], &[1, 0, 1, 0]);
        assert_ms(&gap, 0.75, 25.0);
        assert_ms(&gap, 0.0, 0.0);
    }

    #[test]
    fn the_unbounded_bucket_gives_only_a_lower_bound() {
        // 98 under 50 ms, 2 above: p99 is somewhere over 50.
        let sent = histogram(&[50.0, f64::INFINITY], &[98, 2]);
        assert_eq!(quantile(&sent, 0.99), Ok(Some(Estimate::Above(50.0))));
        // The same with the +inf bound left implicit.
        let implicit = histogram(&[50.0], &[98, 2]);
        assert_eq!(quantile(&implicit, 0.99), Ok(Some(Estimate::Above(50.0))));
        assert_ms(&implicit, 0.5, 50.0 * 50.0 / 98.0);
    }

    #[test]
    fn empty_and_malformed_histograms() {
        assert_eq!(quantile(&histogram(&[1.0, f64::INFINITY], &[0, 0]), 0.5), Ok(None));
        assert_eq!(quantile(&histogram(&[], &[]), 0.5), Ok(None));
        assert_eq!(
            quantile(&histogram(&[1.0], &[1, 2, 3]), 0.5),
            Err(HistogramError::Shape { bounds: 1, counts: 3 })
        );
        assert_eq!(
            quantile(&histogram(&[2.0, 1.0], &[1, 1]), 0.5),
            Err(HistogramError::Unordered)
        );
        assert_eq!(
            quantile(&histogram(&[f64::NAN, 1.0], &[1, 1]), 0.5),
            Err(HistogramError::Unordered)
        );
    }
}
