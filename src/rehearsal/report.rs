//! A rehearsal's report: completion, error percentiles (median, p95, worst), the worst
//! flights' seeds, the error envelope over mission time, and go/no-go against the
//! thresholds. Computed from the flight records alone, in seed order, so that the shards'
//! records merged give the very report one process gives.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::conditions::Thresholds;
use super::flight::{ENVELOPE_STEP, FlightRecord, Outcome};

/// How many of the worst flights the report names.
pub const WORST_NAMED: usize = 5;

/// Median, p95 and worst of a figure over the flights that have it (nearest rank).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Flights with the figure.
    pub flights: usize,
    /// Median.
    pub median: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Worst (largest; for the clearance, the smallest).
    pub worst: f64,
}

/// The nearest-rank `q`-quantile of sorted `v` (q in (0, 1]).
fn rank(v: &[f64], q: f64) -> f64 {
    let k = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[k - 1]
}

impl Spread {
    /// Of `values`; `low_is_worse`: the worst is the smallest (and the percentiles count
    /// from below).
    fn of(values: impl Iterator<Item = f64>, low_is_worse: bool) -> Option<Self> {
        let mut v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        if low_is_worse {
            v.reverse();
        }
        Some(Self { flights: v.len(), median: rank(&v, 0.5), p95: rank(&v, 0.95), worst: v[v.len() - 1] })
    }
}

/// One mission time of the envelope: the spread of ‖x₀ − x₀d‖ across the flights there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EnvelopePoint {
    /// Mission time \[s\].
    pub tau: f64,
    /// Across the flights flying then.
    pub error: Spread,
}

/// The flights' worst errors in [`HISTOGRAM_BINS`] equal bins from 0 to the largest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Histogram {
    /// The right edge of the last bin \[m\].
    pub max: f64,
    /// Flights per bin.
    pub counts: Vec<usize>,
}

/// Bins of [`Histogram`].
pub const HISTOGRAM_BINS: usize = 20;

impl Histogram {
    fn of(values: &[f64]) -> Self {
        let max = values.iter().copied().filter(|v| v.is_finite()).fold(0.0, f64::max);
        let mut counts = vec![0; HISTOGRAM_BINS];
        for v in values.iter().filter(|v| v.is_finite()) {
            let k = if max > 0.0 { (v / max * HISTOGRAM_BINS as f64) as usize } else { 0 };
            counts[k.min(HISTOGRAM_BINS - 1)] += 1;
        }
        Self { max, counts }
    }
}

/// A named worst flight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorstFlight {
    /// Its seed (`skyhose rehearse ... --seed S` flies it alone).
    pub seed: u64,
    /// How it ended.
    pub outcome: Outcome,
    /// Its worst true ‖x₀ − x₀d‖ \[m\].
    pub worst_x0_error: Option<f64>,
    /// Why it ended so.
    pub reason: Option<String>,
}

/// Go or no-go.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    /// Every threshold met.
    pub go: bool,
    /// The thresholds missed, each with the figure against the bound.
    pub missed: Vec<String>,
}

/// The report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Flights in the report.
    pub flights: usize,
    /// Their seeds' range (first, last).
    pub seeds: Option<(u64, u64)>,
    /// Flights per outcome.
    pub outcomes: BTreeMap<String, usize>,
    /// Completed over all.
    pub completion_rate: f64,
    /// How often each safety response fired, over all flights.
    pub failsafes: BTreeMap<String, usize>,
    /// Flights whose filter reset while the mission flew, and the resets over all.
    #[serde(default)]
    pub filter_resets: (usize, usize),
    /// The flights' worst true ‖x₀ − x₀d‖ \[m\].
    pub x0_error: Option<Spread>,
    /// The flights' worst true ‖x₀ − x₀d‖ once the mission's first step is flown \[m\].
    #[serde(default)]
    pub x0_error_after_first_step: Option<Spread>,
    /// The flights' worst distance of a hose point from its desired place \[m\].
    pub point_error: Option<Spread>,
    /// The flights' lowest hose point above the ground \[m\] (worst: the lowest).
    pub lowest_point: Option<Spread>,
    /// The flights' clearance margins \[m\] (worst: the smallest).
    pub clearance_margin: Option<Spread>,
    /// The flights' peak thrust fractions.
    pub peak_thrust: Option<Spread>,
    /// The flights' longest sustained moment saturation \[s\] (flights that flew).
    #[serde(default)]
    pub longest_saturation: Option<Spread>,
    /// The flights' worst vehicle's share of flown time with its moments saturated.
    #[serde(default)]
    pub saturated_share: Option<Spread>,
    /// The flights' worst true ‖x₀ − x₀d‖, binned.
    pub histogram: Histogram,
    /// The worst flights by outcome, then error.
    pub worst: Vec<WorstFlight>,
    /// ‖x₀ − x₀d‖ across flights over mission time.
    pub envelope: Vec<EnvelopePoint>,
    /// The thresholds judged against.
    pub thresholds: Thresholds,
    /// Go/no-go.
    pub verdict: Verdict,
}

impl Report {
    /// The report of `records` (any order) against `thresholds`.
    pub fn of(records: &[FlightRecord], thresholds: Thresholds) -> Self {
        let mut r: Vec<&FlightRecord> = records.iter().collect();
        r.sort_by_key(|f| f.seed);
        let n = r.len();
        let mut outcomes = BTreeMap::new();
        let mut failsafes = BTreeMap::new();
        for f in &r {
            *outcomes.entry(format!("{:?}", f.outcome).to_lowercase()).or_insert(0) += 1;
            for k in &f.failsafes {
                *failsafes.entry(k.clone()).or_insert(0) += 1;
            }
        }
        let filter_resets = (r.iter().filter(|f| f.filter_resets > 0).count(), r.iter().map(|f| f.filter_resets).sum());
        let completed = r.iter().filter(|f| f.outcome == Outcome::Completed).count();
        let completion_rate = if n == 0 { 0.0 } else { completed as f64 / n as f64 };
        let x0_error = Spread::of(r.iter().filter_map(|f| f.worst_x0_error), false);
        let x0_error_after_first_step = Spread::of(r.iter().filter_map(|f| f.worst_x0_after_first_step), false);
        let point_error = Spread::of(r.iter().filter_map(|f| f.worst_point_error), false);
        let lowest_point = Spread::of(r.iter().filter_map(|f| f.lowest_point), true);
        let clearance_margin = Spread::of(r.iter().filter_map(|f| f.clearance_margin), true);
        let peak_thrust = Spread::of(r.iter().filter_map(|f| f.peak_thrust), false);
        let flew = || r.iter().filter(|f| f.worst_x0_error.is_some());
        let longest_saturation = Spread::of(flew().map(|f| f.longest_saturation), false);
        let saturated_share = Spread::of(flew().map(|f| f.saturated_share), false);
        // Worst: not completed first, then by error, then by seed.
        let mut worst: Vec<&&FlightRecord> = r.iter().collect();
        worst.sort_by(|a, b| {
            let bad = |f: &FlightRecord| f.outcome != Outcome::Completed;
            bad(b)
                .cmp(&bad(a))
                .then(b.worst_x0_error.unwrap_or(f64::INFINITY).total_cmp(&a.worst_x0_error.unwrap_or(f64::INFINITY)))
                .then(a.seed.cmp(&b.seed))
        });
        let worst = worst
            .iter()
            .take(WORST_NAMED)
            .map(|f| WorstFlight {
                seed: f.seed,
                outcome: f.outcome,
                worst_x0_error: f.worst_x0_error,
                reason: f.reason.clone(),
            })
            .collect();
        let slots = r.iter().map(|f| f.x0_error.len()).max().unwrap_or(0);
        let envelope = (0..slots)
            .filter_map(|k| {
                let error = Spread::of(r.iter().filter_map(|f| f.x0_error.get(k).copied().flatten()), false)?;
                Some(EnvelopePoint { tau: k as f64 * ENVELOPE_STEP, error })
            })
            .collect();
        let mut missed = Vec::new();
        let t = thresholds;
        if completion_rate < t.min_completion {
            missed.push(format!("completion {completion_rate:.3} < {}", t.min_completion));
        }
        match x0_error {
            None => missed.push("no flight flew the mission".to_string()),
            Some(e) => {
                if e.p95 > t.max_p95_error {
                    missed.push(format!("p95 error {:.4} m > {} m", e.p95, t.max_p95_error));
                }
                if e.worst > t.max_worst_error {
                    missed.push(format!("worst error {:.4} m > {} m", e.worst, t.max_worst_error));
                }
            }
        }
        if let Some(e) = point_error.filter(|e| e.p95 > t.max_p95_point_error) {
            missed.push(format!("p95 hose point error {:.4} m > {} m", e.p95, t.max_p95_point_error));
        }
        if let Some(e) = clearance_margin.filter(|e| e.worst < t.min_clearance_margin) {
            missed.push(format!("clearance margin {:.4} m < {} m", e.worst, t.min_clearance_margin));
        }
        Self {
            flights: n,
            seeds: r.first().zip(r.last()).map(|(a, b)| (a.seed, b.seed)),
            outcomes,
            completion_rate,
            failsafes,
            filter_resets,
            x0_error,
            x0_error_after_first_step,
            point_error,
            lowest_point,
            clearance_margin,
            peak_thrust,
            longest_saturation,
            saturated_share,
            histogram: Histogram::of(&r.iter().filter_map(|f| f.worst_x0_error).collect::<Vec<_>>()),
            worst,
            envelope,
            thresholds,
            verdict: Verdict { go: missed.is_empty(), missed },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rehearsal::conditions::Conditions;

    fn flight(seed: u64, outcome: Outcome, worst: f64) -> FlightRecord {
        FlightRecord {
            seed,
            conditions: Conditions::default().draw(seed, 2, 1.0, (0.02, 0.0)),
            outcome,
            reason: None,
            failsafes: if outcome == Outcome::Aborted { vec!["geofence".into()] } else { vec![] },
            filter_resets: usize::from(outcome == Outcome::Aborted),
            estimates_lent: 0,
            covariance_jobs: 0,
            worst_x0_error: Some(worst),
            worst_x0_after_first_step: Some(0.9 * worst),
            worst_point_error: Some(2.0 * worst),
            lowest_point: Some(1.0 - worst),
            clearance_margin: Some(0.5 - worst),
            peak_thrust: Some(0.5),
            flown: 1.0,
            simulated: 2.0,
            x0_error: vec![Some(worst / 2.0), Some(worst)],
            wall_seconds: seed as f64,
            longest_saturation: 0.0,
            saturated_share: 0.0,
            identified: Vec::new(),
            margins: None,
        }
    }

    #[test]
    fn percentiles_are_nearest_rank_the_worst_are_named_and_the_verdict_follows_the_thresholds() {
        // Errors 0.01 .. 1.00 m over seeds 1..=100, seed 100 aborted.
        let mut records: Vec<FlightRecord> = (1..=100)
            .map(|s| flight(s, if s == 100 { Outcome::Aborted } else { Outcome::Completed }, s as f64 / 100.0))
            .collect();
        records.reverse();
        let r = Report::of(&records, Thresholds::default());
        let e = r.x0_error.unwrap();
        assert_eq!((e.flights, e.median, e.p95, e.worst), (100, 0.5, 0.95, 1.0));
        let low = r.lowest_point.unwrap();
        assert_eq!((low.median, low.worst), (0.5, 0.0), "the lowest point's worst is its smallest");
        assert_eq!(r.completion_rate, 0.99);
        assert_eq!(r.outcomes["aborted"], 1);
        assert_eq!(r.failsafes["geofence"], 1);
        assert_eq!(r.filter_resets, (1, 1), "the one aborted flight's reset");
        assert_eq!(r.worst.iter().map(|w| w.seed).collect::<Vec<_>>(), vec![100, 99, 98, 97, 96]);
        assert_eq!(r.envelope.len(), 2);
        assert_eq!(r.envelope[1].error.worst, 1.0);
        assert_eq!(r.seeds, Some((1, 100)));
        assert_eq!((r.histogram.max, r.histogram.counts.iter().sum::<usize>()), (1.0, 100));
        assert_eq!(
            (r.histogram.counts[0], r.histogram.counts[19]),
            (4, 6),
            "0.01-0.04 below 0.05; 0.95-1.00 in the last"
        );
        assert!(!r.verdict.go && r.verdict.missed.iter().any(|m| m.contains("p95 error")), "{:?}", r.verdict);
        let lenient = Thresholds {
            min_completion: 0.9,
            max_p95_error: 1.0,
            max_worst_error: 1.0,
            max_p95_point_error: 2.0,
            min_clearance_margin: -1.0,
        };
        assert!(Report::of(&records, lenient).verdict.go);
        // A record read back from its JSON line is the very record (floats round-trip exactly:
        // serde_json's float_roundtrip), so merged shards report what one process reports.
        let mut odd = flight(7, Outcome::Completed, 0.1 + 0.2);
        odd.worst_point_error = Some(std::f64::consts::PI / 3.0);
        odd.x0_error = vec![Some(1.0 / 3.0), None, Some(2f64.sqrt() * 1e-7)];
        let back: FlightRecord = serde_json::from_str(&serde_json::to_string(&odd).unwrap()).unwrap();
        assert_eq!(back, odd);
        // Wall time is no part of the report: the same flights timed otherwise give the same one.
        let retimed: Vec<FlightRecord> =
            records.iter().map(|f| FlightRecord { wall_seconds: 0.0, ..f.clone() }).collect();
        assert_eq!(Report::of(&retimed, lenient), Report::of(&records, lenient));
    }
}
