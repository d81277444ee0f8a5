//! The paper's findings, checked against the numbers, as data.
//!
//! Each [`Finding`] is a claim of the paper, a [`Verdict`] where the claim
//! has one of its own, and the evidence: the numbers the verdict rests on,
//! each with its own verdict where it is a comparison. [`findings`] computes
//! them from [`Results`]; [`crate::markdown`] renders them.
//!
//! 1. Final achievement TAW-DI > DART° > BC°, and TAW-DI > TAW-BC (one
//!    comparison of the means and 95 % intervals per pair).
//! 2. DART°'s disturbance level keeps growing while TAW-DI's converges (the
//!    traces and their least-squares slope over the second half; numbers
//!    only).
//! 3. TAW-DI reaches the optimal demonstrator's level (within 10 %) in fewer
//!    iterations than DART*.
//! 4. TAW-DI ends within 10 % of the optimal demonstrator.
//!
//! Findings 3 and 4 need the optimal demonstrator's level; a comparison
//! needs both of its methods in the results. What is missing is left out.

use serde::Serialize;
use tawdi::DemonstratorRole;
use tawdi::alg1::Method;
use tawdi::experiment::{Results, first_iteration_reaching};

use crate::markdown::fmt_ci;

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
    let mut evidence = Vec::new();
    for (a, b) in [
        (Method::TawDi, Method::DartAll),
        (Method::DartAll, Method::BcAll),
        (Method::TawDi, Method::BcAll),
        (Method::TawDi, Method::TawBc),
    ] {
        let (Some(x), Some(y)) = (fin(a), fin(b)) else { continue };
        let verdict = Verdict::of_comparison(x.mean > y.mean, x.ci95[0] > y.ci95[1]);
        let text = format!("{} {} vs {} {}", a.name(), fmt_ci(&x), b.name(), fmt_ci(&y));
        evidence.push(item(&format!("{} > {}", a.name(), b.name()), Some(verdict), text));
    }
    out.push(Finding {
        claim: "Final achievement TAW-DI > DART° > BC°, and TAW-DI > TAW-BC".into(),
        verdict: None,
        evidence,
    });

    // 2. Disturbance growth.
    let mut evidence = Vec::new();
    for m in [Method::DartAll, Method::TawDi, Method::DartStar] {
        let Some(r) = results.method(m) else { continue };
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
    out.push(Finding {
        claim: "DART°'s disturbance level keeps growing while TAW-DI's converges".into(),
        verdict: None,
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
    let verdict = match (results.method(Method::TawDi), results.method(Method::DartStar)) {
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
    out.push(Finding {
        claim: format!(
            "TAW-DI reaches the optimal demonstrator's level (taken as within 10 %: R ≥ {level:.4}) in fewer iterations than DART*"
        ),
        verdict,
        evidence,
    });
    if let Some(taw) = fin(Method::TawDi) {
        let gap = (taw.mean - opt.mean).abs();
        out.push(Finding {
            claim: "TAW-DI ends within 10 % of the optimal demonstrator".into(),
            verdict: Some(Verdict::of(taw.mean >= level)),
            evidence: vec![Evidence {
                subject: None,
                verdict: None,
                text: format!("({}): TAW-DI {} — gap {gap:.4} vs tolerance {tol:.4}", fmt_ci(opt), fmt_ci(&taw)),
            }],
        });
    }
    out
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
                    final_achievement_per_seed: vec![fin; 3],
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
        assert!(!Verdict::DoesNotHold.holds());
        assert_eq!(Verdict::of_comparison(false, true), Verdict::DoesNotHold);
        assert_eq!(serde_json::to_string(&Verdict::HoldsOnTheMeans).unwrap(), "\"holds_on_the_means\"");
    }
}
