//! The paper's findings, checked against the numbers, as data.
//!
//! Each [`Finding`] is a claim of the paper, a [`Verdict`] where the claim
//! has one of its own, and the evidence: the numbers the verdict rests on,
//! each with its own verdict where it is a comparison. [`findings`] computes
//! them from [`Results`]; [`crate::markdown`] renders them.
//!
//! 1. Final achievement TAW-DI > DART° > BC°, and TAW-DI > TAW-BC (per pair:
//!    the paired per-seed difference with its 95 % interval, the IQMs with
//!    stratified-bootstrap intervals and the probability of improvement,
//!    [`crate::paired`]).
//! 2. DART°'s disturbance level keeps growing while TAW-DI's converges (the
//!    raw estimates α Σ̂ and each seed's least-squares slope over the second
//!    half, paired DART° − TAW-DI).
//! 3. TAW-DI reaches the optimal demonstrator's level (within 10 %) in fewer
//!    iterations than DART* (each seed's first iteration at the level,
//!    paired).
//! 4. TAW-DI ends within 10 % of the optimal demonstrator (each seed's final
//!    achievement less the level).
//!
//! Files without per-seed data (made before it was kept) get the same
//! findings on the means and their intervals. Findings 3 and 4 need the
//! optimal demonstrator's level; a comparison needs both of its methods in
//! the results. What is missing is left out.

use serde::Serialize;
use tawdi::DemonstratorRole;
use tawdi::alg1::Method;
use tawdi::experiment::{MethodResults, Results, first_iteration_reaching};

use crate::markdown::fmt_ci;
use crate::paired::{Interval, PairedDifference, iqm_interval, paired_difference, probability_of_improvement_interval};

/// How a claim fared against the numbers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// The claim holds (a claim without intervals).
    Holds,
    /// `a > b` on the means and the 95 % intervals separate (`low(a) > high(b)`).
    HoldsIntervalsSeparate,
    /// `a > b` on the means, but the 95 % intervals overlap.
    HoldsOnTheMeans,
    /// The claim does not hold.
    DoesNotHold,
    /// The paired 95 % interval over seeds lies above 0.
    HoldsPaired,
    /// Above 0 on the paired mean, but the paired interval includes 0.
    HoldsOnThePairedMean,
}

impl Verdict {
    /// Whether the claim holds (on the means at least).
    pub fn holds(self) -> bool {
        !matches!(self, Verdict::DoesNotHold)
    }

    /// The verdict of `a > b` from whether the means are ordered and whether
    /// the intervals separate.
    pub fn of_comparison(means_ordered: bool, intervals_separate: bool) -> Self {
        match (means_ordered, intervals_separate) {
            (true, true) => Verdict::HoldsIntervalsSeparate,
            (true, false) => Verdict::HoldsOnTheMeans,
            _ => Verdict::DoesNotHold,
        }
    }

    /// The verdict of a paired difference that the claim says is positive.
    pub fn of_paired(d: &PairedDifference) -> Self {
        if d.above_zero() {
            Verdict::HoldsPaired
        } else if d.mean > 0.0 {
            Verdict::HoldsOnThePairedMean
        } else {
            Verdict::DoesNotHold
        }
    }

    /// [`Verdict::Holds`] or [`Verdict::DoesNotHold`].
    pub fn of(holds: bool) -> Self {
        if holds { Verdict::Holds } else { Verdict::DoesNotHold }
    }

    /// The verdict as `results.md` writes it.
    pub fn markdown(self) -> &'static str {
        match self {
            Verdict::Holds => "**holds**",
            Verdict::HoldsIntervalsSeparate => "**holds** (intervals separate)",
            Verdict::HoldsOnTheMeans => "**holds on the means** (intervals overlap)",
            Verdict::DoesNotHold => "**does not hold**",
            Verdict::HoldsPaired => "**holds** (paired 95 % interval above 0)",
            Verdict::HoldsOnThePairedMean => "**holds on the mean** (paired 95 % interval includes 0)",
        }
    }
}

/// One piece of evidence of a finding.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Evidence {
    /// What it is about (`"TAW-DI > DART°"`, a method's name); `None` for the
    /// single piece of evidence of a one-line finding.
    pub subject: Option<String>,
    /// The verdict of this comparison, if it is one.
    pub verdict: Option<Verdict>,
    /// The numbers, as text.
    pub text: String,
}

/// A claim of the paper with its verdict and evidence.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Finding {
    /// The claim (with the level it is checked at, where there is one).
    pub claim: String,
    /// The claim's own verdict; `None` when the verdicts are per comparison
    /// (finding 1) or the finding reports numbers only (finding 2).
    pub verdict: Option<Verdict>,
    /// The numbers behind it.
    pub evidence: Vec<Evidence>,
}

/// Least-squares slope of `ys` against their index (NaN for fewer than two
/// values).
pub fn slope(ys: &[f64]) -> f64 {
    let n = ys.len() as f64;
    if ys.len() < 2 {
        return f64::NAN;
    }
    let xm = (n - 1.0) / 2.0;
    let ym = ys.iter().sum::<f64>() / n;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (i, y) in ys.iter().enumerate() {
        sxy += (i as f64 - xm) * (y - ym);
        sxx += (i as f64 - xm) * (i as f64 - xm);
    }
    sxy / sxx
}

fn item(subject: &str, verdict: Option<Verdict>, text: String) -> Evidence {
    Evidence { subject: Some(subject.to_string()), verdict, text }
}

/// How far below the optimal demonstrator's mean `optimal_mean` findings 3
/// and 4 still count as its level: 10 % of its magnitude.
fn tolerance(optimal_mean: f64) -> f64 {
    0.1 * optimal_mean.abs()
}

/// The optimal demonstrator's level of findings 3 and 4: its mean less 10 %
/// of its magnitude (`tolerance`; `None` without an optimal demonstrator).
pub fn optimal_level(results: &Results) -> Option<f64> {
    results.demonstrators.get(DemonstratorRole::Optimal.name()).map(|opt| opt.mean - tolerance(opt.mean))
}

/// The paper's findings checked against `results`, in the paper's order.
pub fn findings(results: &Results) -> Vec<Finding> {
    let mut out = Vec::new();
    let fin = |m: Method| results.method(m).map(|r| r.final_achievement);

    // 1. The order of the final achievements.
    let dp = decimals(results);
    let mut evidence = Vec::new();
    for (a, b) in [
        (Method::TawDi, Method::DartAll),
        (Method::DartAll, Method::BcAll),
        (Method::TawDi, Method::BcAll),
        (Method::TawDi, Method::TawBc),
    ] {
        let (Some(ra), Some(rb)) = (results.method(a), results.method(b)) else { continue };
        let subject = format!("{} > {}", a.name(), b.name());
        if let Some(c) = PairedComparison::of(ra, rb) {
            evidence.push(item(&subject, Some(Verdict::of_paired(&c.difference)), c.text(a, b, dp)));
            continue;
        }
        let (x, y) = (ra.final_achievement, rb.final_achievement);
        let verdict = Verdict::of_comparison(x.mean > y.mean, x.ci95[0] > y.ci95[1]);
        let text = format!("{} {} vs {} {}", a.name(), fmt_ci(&x), b.name(), fmt_ci(&y));
        evidence.push(item(&subject, Some(verdict), text));
    }
    out.push(Finding {
        claim: "Final achievement TAW-DI > DART° > BC°, and TAW-DI > TAW-BC".into(),
        verdict: None,
        evidence,
    });

    // 2. Disturbance growth, on the raw estimates where they were recorded.
    let mut evidence = Vec::new();
    let mut slopes: Vec<(Method, Vec<f64>)> = Vec::new();
    for m in [Method::DartAll, Method::TawDi, Method::DartStar] {
        let Some(r) = results.method(m) else { continue };
        if let Some(raw) = raw_traces_by_seed(r) {
            let k = raw.first().map_or(0, Vec::len);
            let half = k / 2;
            let mean_at = |i: usize| {
                let xs: Vec<f64> = raw.iter().filter_map(|s| s.get(i).copied()).filter(|x| x.is_finite()).collect();
                xs.iter().sum::<f64>() / xs.len().max(1) as f64
            };
            let per_seed: Vec<f64> = raw.iter().map(|s| slope(s.get(half..).unwrap_or(&[]))).collect();
            let d = paired_difference(&per_seed, &vec![0.0; per_seed.len()]);
            let text = format!(
                "raw tr α Σ̂ made after k = 0, {half}, {}: {:.4}, {:.4}, {:.4} (mean over seeds); each seed's slope over the second half {} per iteration ({} seeds)",
                k.saturating_sub(1),
                mean_at(0),
                mean_at(half),
                mean_at(k.saturating_sub(1)),
                d.fmt(5),
                d.n,
            );
            evidence.push(item(m.name(), None, text));
            slopes.push((m, per_seed));
            continue;
        }
        let tr = &r.disturbance_trace.mean;
        let half = tr.len() / 2;
        let s = slope(tr.get(half.max(1)..).unwrap_or(&[]));
        let text = format!(
            "tr Σ_k at k = 1, {}, {}: {:.4}, {:.4}, {:.4}; slope over the second half {:+.5} per iteration ({:+.1} % of the final level)",
            half,
            tr.len().saturating_sub(1),
            tr.get(1).copied().unwrap_or(f64::NAN),
            tr.get(half).copied().unwrap_or(f64::NAN),
            tr.last().copied().unwrap_or(f64::NAN),
            s,
            100.0 * s / tr.last().copied().unwrap_or(f64::NAN).abs().max(1e-12),
        );
        evidence.push(item(m.name(), None, text));
    }
    let slope_of = |m: Method| slopes.iter().find(|(x, _)| *x == m).map(|(_, s)| s);
    let mut verdict = None;
    if let (Some(dart), Some(taw)) = (slope_of(Method::DartAll), slope_of(Method::TawDi)) {
        let d = paired_difference(dart, taw);
        let grows = paired_difference(dart, &vec![0.0; dart.len()]);
        evidence.push(item(
            "DART° − TAW-DI",
            None,
            format!("paired difference of the slopes {} per iteration ({} seeds)", d.fmt(5), d.n),
        ));
        // DART° must grow and grow faster than TAW-DI.
        verdict = Some(if grows.mean > 0.0 { Verdict::of_paired(&d) } else { Verdict::DoesNotHold });
    }
    out.push(Finding {
        claim: "DART°'s disturbance level keeps growing while TAW-DI's converges".into(),
        verdict,
        evidence,
    });

    // 3 and 4: relative to the optimal demonstrator.
    let Some(opt) = results.demonstrators.get(DemonstratorRole::Optimal.name()) else { return out };
    let tol = tolerance(opt.mean);
    let level = opt.mean - tol;
    let mut evidence = Vec::new();
    for m in [Method::TawDi, Method::DartStar, Method::TawBc, Method::BcStar] {
        let Some(r) = results.method(m) else { continue };
        let k = first_iteration_reaching(&r.achievement, level);
        let text = k.map_or("never within the run".to_string(), |k| format!("first at iteration {k}"));
        evidence.push(item(m.name(), None, text));
    }
    let mut verdict = match (results.method(Method::TawDi), results.method(Method::DartStar)) {
        (Some(taw), Some(dart)) => {
            let a = first_iteration_reaching(&taw.achievement, level);
            let b = first_iteration_reaching(&dart.achievement, level);
            Some(Verdict::of(match (a, b) {
                (Some(a), Some(b)) => a < b,
                (Some(_), None) => true,
                _ => false,
            }))
        }
        _ => None,
    };
    if let (Some(taw), Some(dart)) = (results.method(Method::TawDi), results.method(Method::DartStar))
        && !taw.achievement_by_seed.is_empty()
        && taw.achievement_by_seed.len() == dart.achievement_by_seed.len()
    {
        let (a, b) = (iterations_to(taw, level), iterations_to(dart, level));
        let d = paired_difference(&b, &a);
        let never = |v: &[f64]| v.iter().filter(|x| **x >= results.iterations as f64).count();
        evidence.push(item(
            "DART* − TAW-DI",
            None,
            format!(
                "each seed's first iteration at the level (K = {} where never: TAW-DI {} of {} seeds, DART* {}), paired difference {} iterations ({} seeds)",
                results.iterations,
                never(&a),
                a.len(),
                never(&b),
                d.fmt(2),
                d.n
            ),
        ));
        verdict = Some(Verdict::of_paired(&d));
    }
    out.push(Finding {
        claim: format!(
            "TAW-DI reaches the optimal demonstrator's level (taken as within 10 %: R ≥ {level:.4}) in fewer iterations than DART*"
        ),
        verdict,
        evidence,
    });
    if let Some(taw) = fin(Method::TawDi) {
        let gap = (taw.mean - opt.mean).abs();
        let per_seed = &results.method(Method::TawDi).map_or(&[][..], |r| &r.final_achievement_per_seed[..]);
        let (verdict, paired) = if per_seed.len() >= 2 {
            let d = paired_difference(per_seed, &vec![level; per_seed.len()]);
            let iqm = iqm_interval(per_seed);
            let text = format!(
                "; each seed's final achievement less the level {} ({} seeds), IQM {}",
                d.fmt(dp),
                d.n,
                iqm.fmt(dp)
            );
            (if d.mean >= 0.0 { Verdict::of_paired(&d) } else { Verdict::DoesNotHold }, text)
        } else {
            (Verdict::of(taw.mean >= level), String::new())
        };
        out.push(Finding {
            claim: "TAW-DI ends within 10 % of the optimal demonstrator".into(),
            verdict: Some(verdict),
            evidence: vec![Evidence {
                subject: None,
                verdict: None,
                text: format!(
                    "({}): TAW-DI {} — gap {gap:.4} vs tolerance {tol:.4}{paired}",
                    fmt_ci(opt),
                    fmt_ci(&taw)
                ),
            }],
        });
    }
    out
}

/// Decimals for the achievements of `results`: four significant digits of
/// the optimal demonstrator's level (of the largest final mean without one).
fn decimals(results: &Results) -> usize {
    let scale =
        results.demonstrators.get(DemonstratorRole::Optimal.name()).map(|o| o.mean.abs()).unwrap_or_else(|| {
            results
                .methods
                .values()
                .map(|r| r.final_achievement.mean.abs())
                .filter(|x| x.is_finite())
                .fold(0.0, f64::max)
        });
    crate::markdown::decimals_for(scale)
}

/// The paired comparison of two methods on the final achievement per seed:
/// the paired difference, both IQMs and the probability of improvement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairedComparison {
    pub difference: PairedDifference,
    pub iqm_a: Interval,
    pub iqm_b: Interval,
    /// `P(a > b)`.
    pub improvement: Interval,
}

impl PairedComparison {
    /// The comparison of `ra` over `rb` (`None` without per-seed values for
    /// both on the same seeds).
    pub fn of(ra: &MethodResults, rb: &MethodResults) -> Option<Self> {
        let (x, y) = (&ra.final_achievement_per_seed, &rb.final_achievement_per_seed);
        if x.len() < 2 || x.len() != y.len() {
            return None;
        }
        Some(Self {
            difference: paired_difference(x, y),
            iqm_a: iqm_interval(x),
            iqm_b: iqm_interval(y),
            improvement: probability_of_improvement_interval(x, y),
        })
    }

    /// The comparison as finding 1's evidence writes it, `a` over `b`.
    pub fn text(&self, a: Method, b: Method, dp: usize) -> String {
        let d = &self.difference;
        let needed = d.seeds_needed.map_or("no number of".to_string(), |n| format!("about {n}"));
        format!(
            "paired difference {} over {} seeds (a difference of this size needs {needed} seeds for 80 % power); IQM {} {} vs {} {}; P({} > {}) = {}",
            d.fmt(dp),
            d.n,
            a.name(),
            self.iqm_a.fmt(dp),
            b.name(),
            self.iqm_b.fmt(dp),
            a.name(),
            b.name(),
            self.improvement.fmt(2),
        )
    }
}

/// Each seed's raw estimates `tr(α Σ̂)` by iteration (NaN where none was
/// made), or `None` for a file that did not record them.
pub fn raw_traces_by_seed(r: &MethodResults) -> Option<Vec<Vec<f64>>> {
    let raw: Vec<Vec<f64>> = r
        .iterations_by_seed
        .iter()
        .map(|s| s.iter().map(|it| it.next_sigma_raw_trace().unwrap_or(f64::NAN)).collect())
        .collect();
    raw.iter().flatten().any(|x| x.is_finite()).then_some(raw)
}

/// Each seed's first iteration whose mean test achievement is at least
/// `level` (K, the number of iterations, where it never is).
pub fn iterations_to(r: &MethodResults, level: f64) -> Vec<f64> {
    r.achievement_by_seed.iter().map(|s| s.iter().position(|x| *x >= level).unwrap_or(s.len()) as f64).collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use std::collections::BTreeMap;

    use tawdi::alg1::MethodConfig;
    use tawdi::experiment::{MethodResults, SeriesSummary};
    use tawdi::stats::Summary;

    use super::*;

    fn summary(mean: f64, half_width: f64) -> Summary {
        Summary { mean, std: half_width, ci95: [mean - half_width, mean + half_width], n: 3 }
    }

    fn series(mean: &[f64]) -> SeriesSummary {
        SeriesSummary {
            mean: mean.to_vec(),
            std: vec![0.1; mean.len()],
            ci95: mean.iter().map(|m| [m - 0.1, m + 0.1]).collect(),
        }
    }

    /// A method's made-up results: (method, final mean, CI half width,
    /// achievement per iteration, tr Σ per iteration).
    pub(crate) type Row<'a> = (Method, f64, f64, &'a [f64], &'a [f64]);

    /// Results with the given methods, and demonstrators when `optimal` is
    /// the optimal one's level (the sub-optimal one 1 below).
    pub(crate) fn results(methods: &[Row<'_>], optimal: Option<f64>) -> Results {
        let mut r = Results {
            task: "reaching".into(),
            config: MethodConfig::for_task(&tawdi::TaskKind::Reaching.info().defaults),
            seeds: vec![0, 1, 2],
            iterations: methods.first().map_or(0, |m| m.3.len()),
            episodes_per_iteration: 2,
            tests_per_iteration: 3,
            demonstrators: BTreeMap::new(),
            methods: BTreeMap::new(),
        };
        if let Some(o) = optimal {
            r.demonstrators.insert("optimal".into(), summary(o, 0.01));
            r.demonstrators.insert("sub_optimal".into(), summary(o - 1.0, 0.01));
        }
        for &(m, fin, hw, ach, tr) in methods {
            r.methods.insert(
                m.name().to_string(),
                MethodResults {
                    achievement: series(ach),
                    disturbance_trace: series(tr),
                    samples: series(&vec![10.0; ach.len()]),
                    effective_trajectories: series(&vec![2.0; ach.len()]),
                    final_train_loss: series(&vec![0.01; ach.len()]),
                    final_achievement: summary(fin, hw),
                    last_three_achievement: summary(fin, hw),
                    // No per-seed values: the findings on the means (files
                    // from before them); `with_seeds` adds them.
                    final_achievement_per_seed: Vec::new(),
                    test_metrics: BTreeMap::new(),
                    residual_by_demonstrator: BTreeMap::new(),
                    sigma_jump: None,
                    sigma_jump_max: None,
                    achievement_by_seed: Vec::new(),
                    disturbance_trace_by_seed: Vec::new(),
                    iterations_by_seed: Vec::new(),
                    shared_states: BTreeMap::new(),
                },
            );
        }
        r
    }

    #[test]
    fn slope_of_a_line() {
        assert!((slope(&[1.0, 3.0, 5.0]) - 2.0).abs() < 1e-12);
        assert!(slope(&[1.0]).is_nan());
    }

    #[test]
    fn each_comparison_verdict_is_reachable() {
        let k = [0.0, 1.0];
        let r = results(
            &[
                (Method::TawDi, 10.0, 0.5, &k, &k),  // separate from DART°
                (Method::DartAll, 5.0, 3.0, &k, &k), // above BC° on the means only
                (Method::BcAll, 4.0, 3.0, &k, &k),
                (Method::TawBc, 11.0, 0.5, &k, &k), // above TAW-DI
            ],
            None,
        );
        let f = findings(&r);
        assert_eq!(f.len(), 2, "no optimal demonstrator: findings 3 and 4 are left out");
        let verdicts: Vec<(Option<&str>, Option<Verdict>)> =
            f[0].evidence.iter().map(|e| (e.subject.as_deref(), e.verdict)).collect();
        assert_eq!(
            verdicts,
            [
                (Some("TAW-DI > DART°"), Some(Verdict::HoldsIntervalsSeparate)),
                (Some("DART° > BC°"), Some(Verdict::HoldsOnTheMeans)),
                (Some("TAW-DI > BC°"), Some(Verdict::HoldsIntervalsSeparate)),
                (Some("TAW-DI > TAW-BC"), Some(Verdict::DoesNotHold)),
            ]
        );
        assert_eq!(f[0].verdict, None);
        assert_eq!(f[0].evidence[0].text, "TAW-DI 10.0000 [9.5000, 10.5000] vs DART° 5.0000 [2.0000, 8.0000]");
    }

    /// `r` with each method's per-seed values: final achievements and
    /// achievement series per seed (`per_seed[method]`), raw Σ̂ traces.
    /// (method, final achievement per seed, achievement series per seed).
    type PerSeed<'a> = (Method, &'a [f64], &'a [&'a [f64]]);

    fn with_seeds(mut r: Results, per_seed: &[PerSeed<'_>]) -> Results {
        for (m, fin, series) in per_seed {
            let mr = r.methods.get_mut(m.name()).unwrap();
            mr.final_achievement_per_seed = fin.to_vec();
            mr.achievement_by_seed = series.iter().map(|s| s.to_vec()).collect();
        }
        r
    }

    #[test]
    fn paired_verdicts_come_from_the_per_seed_differences_not_the_overlapping_intervals() {
        let k = [0.0, 1.0];
        // Seeds spread widely (the unpaired intervals overlap), but TAW-DI
        // is 1 above DART° on every seed, and TAW-BC's difference to TAW-DI
        // changes sign.
        let r = results(
            &[
                (Method::TawDi, 11.0, 5.0, &k, &k),
                (Method::DartAll, 10.0, 5.0, &k, &k),
                (Method::TawBc, 11.0, 5.0, &k, &k),
            ],
            None,
        );
        let r = with_seeds(
            r,
            &[
                (Method::TawDi, &[1.0, 11.0, 21.0], &[&[0.0, 1.0][..]; 3]),
                (Method::DartAll, &[0.0, 10.0, 20.0], &[&[0.0, 1.0][..]; 3]),
                (Method::TawBc, &[0.0, 13.0, 20.5], &[&[0.0, 1.0][..]; 3]),
            ],
        );
        let f = findings(&r);
        let verdicts: Vec<(Option<&str>, Option<Verdict>)> =
            f[0].evidence.iter().map(|e| (e.subject.as_deref(), e.verdict)).collect();
        assert_eq!(
            verdicts,
            [
                (Some("TAW-DI > DART°"), Some(Verdict::HoldsPaired)),
                (Some("TAW-DI > TAW-BC"), Some(Verdict::DoesNotHold))
            ]
        );
        let text = &f[0].evidence[0].text;
        assert!(text.starts_with("paired difference +1.00 [+1.00, +1.00] over 3 seeds"), "{text}");
        assert!(text.contains("P(TAW-DI > DART°) = 0.67"), "{text}");
        // A positive mean whose interval includes 0.
        let r = with_seeds(r, &[(Method::TawBc, &[0.0, 12.0, 20.5], &[&[0.0, 1.0][..]; 3])]);
        let f = findings(&r);
        assert_eq!(f[0].evidence[1].verdict, Some(Verdict::HoldsOnThePairedMean));
    }

    #[test]
    fn finding_three_pairs_each_seeds_first_iteration_at_the_level() {
        let tr = [0.0, 1.0, 1.0];
        let r = results(
            &[(Method::TawDi, 9.5, 0.1, &[0.0, 9.5, 10.0], &tr), (Method::DartStar, 9.5, 0.1, &[0.0, 5.0, 9.5], &tr)],
            Some(10.0),
        );
        // TAW-DI at the level from iteration 1 on every seed, DART* from 2
        // on two seeds and never (counted as K = 3) on the third.
        let r = with_seeds(
            r,
            &[
                (Method::TawDi, &[10.0; 3], &[&[0.0, 9.5, 10.0][..]; 3]),
                (Method::DartStar, &[9.5, 9.5, 0.0], &[&[0.0, 5.0, 9.5][..], &[0.0, 5.0, 9.5], &[0.0, 0.0, 0.0]]),
            ],
        );
        let f = findings(&r);
        assert_eq!(f[2].verdict, Some(Verdict::HoldsOnThePairedMean), "{:?}", f[2].evidence);
        let text = &f[2].evidence.last().unwrap().text;
        assert!(text.contains("TAW-DI 0 of 3 seeds, DART* 1"), "{text}");
        assert!(text.contains("paired difference +1.33"), "{text}");
        assert_eq!(iterations_to(r.method(Method::DartStar).unwrap(), 9.0), [2.0, 2.0, 3.0]);
    }

    #[test]
    fn a_comparison_needs_both_methods() {
        let k = [0.0];
        let f = findings(&results(&[(Method::TawDi, 1.0, 0.1, &k, &k)], None));
        assert!(f[0].evidence.is_empty());
        assert_eq!(f[1].evidence.len(), 1, "TAW-DI's trace alone");
    }

    #[test]
    fn reaching_the_optimal_level_first_holds_or_not() {
        // Optimal level 10: within 10 % means R ≥ 9.
        let early = [0.0, 9.5, 10.0];
        let late = [0.0, 0.0, 9.5];
        let never = [0.0, 0.0, 0.0];
        let tr = [0.0, 1.0, 1.0];
        let check = |taw: &[f64], dart: &[f64], fin: f64| {
            let r =
                results(&[(Method::TawDi, fin, 0.1, taw, &tr), (Method::DartStar, 0.0, 0.1, dart, &tr)], Some(10.0));
            let f = findings(&r);
            assert_eq!(f.len(), 4);
            assert!(f[2].claim.contains("R ≥ 9.0000"), "{}", f[2].claim);
            (f[2].verdict, f[3].verdict)
        };
        assert_eq!(check(&early, &late, 9.5), (Some(Verdict::Holds), Some(Verdict::Holds)));
        assert_eq!(check(&early, &never, 8.0), (Some(Verdict::Holds), Some(Verdict::DoesNotHold)));
        assert_eq!(check(&late, &early, 9.0), (Some(Verdict::DoesNotHold), Some(Verdict::Holds)));
        assert_eq!(check(&never, &never, 0.0), (Some(Verdict::DoesNotHold), Some(Verdict::DoesNotHold)));
        assert_eq!(check(&early, &early, 9.0).0, Some(Verdict::DoesNotHold), "a tie is not fewer iterations");
    }

    #[test]
    fn finding_three_without_dart_star_has_no_verdict_and_four_needs_taw_di() {
        let k = [0.0, 1.0];
        let f = findings(&results(&[(Method::BcStar, 1.0, 0.1, &k, &k)], Some(1.0)));
        assert_eq!(f.len(), 3, "no TAW-DI: no finding 4");
        assert_eq!(f[2].verdict, None);
        assert_eq!(f[2].evidence[0].text, "first at iteration 1");
    }

    #[test]
    fn verdicts_say_whether_the_claim_holds() {
        assert!(Verdict::Holds.holds() && Verdict::HoldsIntervalsSeparate.holds() && Verdict::HoldsOnTheMeans.holds());
        assert!(Verdict::HoldsPaired.holds() && Verdict::HoldsOnThePairedMean.holds());
        assert!(!Verdict::DoesNotHold.holds());
        assert_eq!(Verdict::of_comparison(false, true), Verdict::DoesNotHold);
        assert_eq!(serde_json::to_string(&Verdict::HoldsOnTheMeans).unwrap(), "\"holds_on_the_means\"");
    }
}
