//! What the console watches: per-stage latency histograms and the daemon's
//! counters. Kept by the hub; written out as `Monitor` snapshots.

use caric_session::Stage;
use caric_wire::v1 as wire;

/// Bucket upper bounds in ms (the last, +inf, is implied): fine where the
/// budgets are (1–150 ms), coarse beyond.
const UPPER_MS: [f64; 17] = [
    0.5, 1.0, 2.0, 3.0, 5.0, 7.5, 10.0, 15.0, 20.0, 30.0, 50.0, 75.0, 100.0, 150.0, 250.0, 500.0, 1000.0,
];

/// Each stage's budget, ms: the time budgets of the paper's Table 1 rows as
/// BENCHMARKS.md lists them beside the paper's times (render sharing
/// detailEnhance's row, refinement with §6.2's own); `roundTrip` has the
/// drawing loop's 30 ms goal; preview, journal and encode, which it does not list,
/// budgets of our own (half the round trip's goal for the preview).
fn budget_ms(stage: Stage) -> f64 {
    match stage {
        Stage::ShapeRec => 10.0,
        Stage::Sketch => 1.0,
        Stage::CaricInfer => 10.0,
        Stage::CaricRecon => 3.0,
        // Issue 15's: the sketch's read and the transfer, a stroke.
        Stage::Expression => 3.0,
        Stage::Preview => 15.0,
        Stage::Journal => 5.0,
        Stage::RoundTrip => 30.0,
        Stage::Render | Stage::DetailEnhance => 150.0,
        Stage::Warping3d => 15.0,
        Stage::BgFusing => 100.0,
        Stage::ReShading => 60.0,
        Stage::Refinement => 50.0,
        Stage::Encode => 100.0,
    }
}

#[derive(Debug, Clone)]
struct Histogram {
    counts: [u64; UPPER_MS.len() + 1],
}

impl Histogram {
    fn record(&mut self, ms: f64) {
        let k = UPPER_MS.iter().position(|&u| ms <= u).unwrap_or(UPPER_MS.len());
        self.counts[k] += 1;
    }
}

/// Everything counted since the daemon started.
#[derive(Debug, Clone)]
pub struct Stats {
    stages: Vec<Histogram>,
    pub events: u64,
    pub refused: u64,
    pub errors: u64,
    pub superseded: u64,
    pub preview_drops: u64,
}

impl Default for Stats {
    fn default() -> Self {
        Self {
            stages: vec![
                Histogram {
                    counts: [0; UPPER_MS.len() + 1]
                };
                Stage::ALL.len()
            ],
            events: 0,
            refused: 0,
            errors: 0,
            superseded: 0,
            preview_drops: 0,
        }
    }
}

impl Stats {
    /// Records `ms` for `stage`.
    pub fn record(&mut self, stage: Stage, ms: f64) {
        let i = Stage::ALL
            .iter()
            .position(|&s| s == stage)
            .expect("ALL lists every stage");
        self.stages[i].record(ms);
    }

    pub fn histograms(&self) -> Vec<wire::StageHistogram> {
        let mut upper_ms = UPPER_MS.to_vec();
        upper_ms.push(f64::INFINITY);
        Stage::ALL
            .iter()
            .zip(&self.stages)
            .map(|(&stage, h)| wire::StageHistogram {
                stage: stage.name().into(),
                upper_ms: upper_ms.clone(),
                counts: h.counts.to_vec(),
                budget_ms: budget_ms(stage),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latencies_fall_in_their_buckets() {
        let mut stats = Stats::default();
        for ms in [0.2, 0.5, 0.51, 29.0, 30.0, 31.0, 5000.0] {
            stats.record(Stage::RoundTrip, ms);
        }
        stats.record(Stage::Refinement, 1.0);
        let h = stats.histograms().into_iter().find(|h| h.stage == "roundTrip").unwrap();
        let count_in = |upper: f64| h.counts[h.upper_ms.iter().position(|&u| u == upper).unwrap()];
        assert_eq!(count_in(0.5), 2);
        assert_eq!(count_in(1.0), 1);
        assert_eq!(count_in(30.0), 2);
        assert_eq!(count_in(50.0), 1);
        assert_eq!(count_in(f64::INFINITY), 1);
        assert_eq!(h.counts.iter().sum::<u64>(), 7);
        assert_eq!(h.budget_ms, 30.0);
        // Every stage has its histogram, the refinement's too.
        let all = stats.histograms();
        assert_eq!(all.len(), Stage::ALL.len());
        assert_eq!(
            all.iter()
                .find(|h| h.stage == "refinement")
                .unwrap()
                .counts
                .iter()
                .sum::<u64>(),
            1
        );
    }
}
