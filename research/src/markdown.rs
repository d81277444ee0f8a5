//! `results.md`: the protocol, the table of final achievements, the
//! findings ([`crate::findings()`]) and the diagnostics, generated from the
//! results (never typed by hand).

use tawdi::alg1::Method;
use tawdi::experiment::{MethodResults, Results, max_over_median, max_over_neighbours};
use tawdi::stats::Summary;
use tawdi::weighting::TemperatureRule;
use tawdi::{DemonstratorRole, TaskKind};

use crate::findings::{Finding, PairedComparison, findings, optimal_level, raw_traces_by_seed};
use crate::paired::paired_difference;

/// `text` with its first letter in upper case ("violation rate" → "Violation rate").
fn capitalised(text: &str) -> String {
    let mut chars = text.chars();
    chars.next().map_or_else(String::new, |c| c.to_uppercase().chain(chars).collect())
}

/// `mean [low, high]` with four decimals.
pub fn fmt_ci(s: &Summary) -> String {
    format!("{:.4} [{:.4}, {:.4}]", s.mean, s.ci95[0], s.ci95[1])
}

/// The table printed at the end of `tawdi reproduce` and used in the markdown.
pub fn summary_table(results: &Results) -> String {
    let mut out = String::from(
        "| method | final achievement, mean [95% CI] | last three iterations, mean [95% CI] | tr Σ at last iteration | samples |\n|---|---|---|---|---|\n",
    );
    for m in Method::ALL {
        let Some(r) = results.method(m) else { continue };
        let last = |v: &Vec<f64>| v.last().copied().unwrap_or(f64::NAN);
        out.push_str(&format!(
            "| {} | {} | {} | {:.4} | {:.0} |\n",
            m.name(),
            fmt_ci(&r.final_achievement),
            fmt_ci(&r.last_three_achievement),
            last(&r.disturbance_trace.mean),
            last(&r.samples.mean)
        ));
    }
    for (name, s) in &results.demonstrators {
        out.push_str(&format!("| demonstrator: {name} | {} | – | – | – |\n", fmt_ci(s)));
    }
    out
}

/// The diagnostics section of `results.md`: what explains the findings.
pub fn diagnostics_markdown(results: &Results) -> String {
    let mut md = String::from("\n## Diagnostics\n\n");
    let metric_final = |r: &MethodResults, name: &str| {
        r.test_metrics.get(name).and_then(|s| s.mean.last().copied()).unwrap_or(f64::NAN)
    };
    let metric_all = |r: &MethodResults, name: &str| {
        r.test_metrics.get(name).map_or(f64::NAN, |s| s.mean.iter().sum::<f64>() / s.mean.len().max(1) as f64)
    };
    // The task's limit (the excavation's dangerous depth) where the runs
    // report its indicator, with the quantity it is on.
    let info = results.task.parse::<TaskKind>().ok().map(TaskKind::info);
    let limit = info.as_ref().and_then(|info| {
        let (indicator, limit, quantity) = info.limit()?;
        results
            .methods
            .values()
            .any(|r| r.test_metrics.contains_key(indicator.key))
            .then_some((indicator, limit, quantity))
    });
    md.push_str(
        "Residual = the final policy's mean squared error `‖π(s) − a^D‖²` per step on its own run's \
         trajectories of each demonstrator (mean over seeds). Σ jump = `max_k tr Σ_k / median_k tr Σ_k` \
         over the iterations with Σ ≠ 0 (mean over seeds, and the largest seed).",
    );
    if let Some((indicator, limit, quantity)) = limit {
        md.push_str(&format!(
            " {} = the fraction of test episodes whose {} exceeded {} ({} {}); {} = mean over tests.",
            capitalised(indicator.label),
            quantity.label,
            limit.name,
            limit.value,
            quantity.unit,
            quantity.label
        ));
    }
    md.push_str("\n\n| method |");
    for role in DemonstratorRole::ALL {
        md.push_str(&format!(" residual on {} |", role.label()));
    }
    md.push_str(" Σ jump, mean (max) |");
    if let Some((indicator, _, quantity)) = limit {
        md.push_str(&format!(
            " {}, final (all iterations) | {}, final ({}) |",
            indicator.label, quantity.label, quantity.unit
        ));
    }
    md.push_str(if limit.is_some() { "\n|---|---|---|---|---|---|\n" } else { "\n|---|---|---|---|\n" });
    for m in Method::ALL {
        let Some(r) = results.method(m) else { continue };
        let res = |d: DemonstratorRole| r.residual_by_demonstrator.get(d.name()).map_or(f64::NAN, |s| s.mean);
        let jump = match (&r.sigma_jump, r.sigma_jump_max) {
            (Some(j), Some(max)) => format!("{:.2} ({:.2})", j.mean, max),
            _ => "–".to_string(),
        };
        md.push_str(&format!(
            "| {} | {:.5} | {:.5} | {jump} |",
            m.name(),
            res(DemonstratorRole::Optimal),
            res(DemonstratorRole::SubOptimal)
        ));
        if let Some((indicator, _, quantity)) = limit {
            md.push_str(&format!(
                " {:.2} ({:.2}) | {:.2} |",
                metric_final(r, indicator.key),
                metric_all(r, indicator.key),
                metric_final(r, quantity.key)
            ));
        }
        md.push('\n');
    }
    if let Some((indicator, limit, quantity)) = limit {
        md.push_str(&format!(
            "\n{} per iteration (fraction of test episodes {} {} {}):\n\n",
            capitalised(indicator.label),
            limit.past,
            limit.value,
            quantity.unit
        ));
        md.push_str(&iteration_header("method", results.iterations));
        for m in Method::ALL {
            let Some(r) = results.method(m) else { continue };
            let Some(v) = r.test_metrics.get(indicator.key) else { continue };
            md.push_str(&row(m.name(), v.mean.iter().map(|x| format!("{x:.2}"))));
        }
    }
    md.push_str(&per_iteration_markdown(results));
    if let Some(opt) = results.demonstrators.get(DemonstratorRole::Optimal.name()) {
        md.push_str("\nFinal achievement as a share of the optimal demonstrator's mean:");
        for m in Method::ALL {
            if let Some(r) = results.method(m) {
                md.push_str(&format!(" {} {:.0} %;", m.name(), 100.0 * r.final_achievement.mean / opt.mean));
            }
        }
        md.push('\n');
    }
    if let Some(r) = results.method(Method::Dagger) {
        let positive = r.final_achievement_per_seed.iter().filter(|x| **x > 0.0).count();
        md.push_str(&format!(
            "\nDAgger's final achievement is above 0 on {positive} of {} seeds (per seed: {}).\n",
            r.final_achievement_per_seed.len(),
            r.final_achievement_per_seed.iter().map(|x| format!("{x:.0}")).collect::<Vec<_>>().join(", ")
        ));
    }
    md
}

/// A row `| name | x_0 | x_1 | … |` of `cells`.
pub(crate) fn row(name: &str, cells: impl IntoIterator<Item = String>) -> String {
    let mut out = format!("| {name} |");
    for c in cells {
        out.push_str(&format!(" {c} |"));
    }
    out.push('\n');
    out
}

/// The header of a table with one column per iteration `0..k`.
pub(crate) fn iteration_header(first: &str, k: usize) -> String {
    format!("{}|---|{}\n", row(first, (0..k).map(|i| i.to_string())), "---|".repeat(k))
}

/// The decimals that show `scale` with four significant digits (none from
/// 1 000 up, at most 8; 4 for a scale that is 0 or not finite).
pub fn decimals_for(scale: f64) -> usize {
    if !(scale.is_finite() && scale > 0.0) {
        return 4;
    }
    (3.0 - scale.log10().floor()).clamp(0.0, 8.0) as usize
}

/// The per-iteration evidence behind findings 2 and 3 and the Σ jump check:
/// each method's mean test achievement by iteration, each disturbing
/// method's `tr Σ_k` by iteration (with how many seeds sat at the task's cap),
/// and the Σ jump and spike of every seed, with the worst seed's levels.
/// Empty for files without the per-seed series.
pub fn per_iteration_markdown(results: &Results) -> String {
    let mut md = String::new();
    let k = results.iterations;
    let methods: Vec<(Method, &MethodResults)> =
        Method::ALL.iter().filter_map(|&m| results.method(m).map(|r| (m, r))).collect();
    let level = optimal_level(results);
    // Four significant digits of the optimal level (of the largest mean without one).
    let scale =
        results.demonstrators.get(DemonstratorRole::Optimal.name()).map(|o| o.mean.abs()).unwrap_or_else(|| {
            methods.iter().flat_map(|(_, r)| r.achievement.mean.iter().map(|x| x.abs())).fold(0.0, f64::max)
        });
    let dp = decimals_for(scale);
    md.push_str("\nMean test achievement per iteration (over seeds)");
    if let Some(level) = level {
        md.push_str(&format!(
            "; **bold** where it is within 10 % of the optimal demonstrator (R ≥ {level:.dp$}), finding 3's level"
        ));
    }
    md.push_str(":\n\n");
    md.push_str(&iteration_header("method", k));
    for (m, r) in &methods {
        let cell = |x: &f64| match level {
            Some(l) if *x >= l => format!("**{x:.dp$}**"),
            _ => format!("{x:.dp$}"),
        };
        md.push_str(&row(m.name(), r.achievement.mean.iter().map(cell)));
    }
    let disturbing: Vec<&(Method, &MethodResults)> =
        methods.iter().filter(|(_, r)| !r.disturbance_trace_by_seed.is_empty()).collect();
    if disturbing.is_empty() {
        return md;
    }
    let cap = results.config.max_disturbance_trace;
    let at_cap = |t: f64| cap.is_some_and(|c| t >= c * (1.0 - 1e-9));
    md.push_str("\ntr Σ_k per iteration (mean over seeds)");
    if let Some(c) = cap {
        md.push_str(&format!(", and in brackets the number of seeds at the task's cap tr Σ = {c}"));
    }
    md.push_str(" (finding 2):\n\n");
    md.push_str(&iteration_header("method", k));
    for (m, r) in &disturbing {
        let cells = (0..k).map(|i| {
            let mean = r.disturbance_trace.mean.get(i).copied().unwrap_or(f64::NAN);
            let n = r.disturbance_trace_by_seed.iter().filter(|tr| tr.get(i).is_some_and(|t| at_cap(*t))).count();
            if cap.is_some() { format!("{mean:.4} ({n})") } else { format!("{mean:.4}") }
        });
        md.push_str(&row(m.name(), cells));
    }
    md.push_str(
        "\nΣ jump and Σ spike per seed, in seed order. Jump = `max_k tr Σ_k / median_k tr Σ_k` (the issue's check: \
         at most 2); spike = `max_k tr Σ_k / max(tr Σ_{k−1}, tr Σ_{k+1})` over the iterations whose neighbours are \
         disturbed too: one iteration above both of its neighbours, which is what one failed demonstration makes, \
         while a steady fall from an early high level raises the jump and not the spike.\n\n\
         | method | jump per seed | seeds above 2 | spike per seed | seeds above 2 |\n|---|---|---|---|---|\n",
    );
    let list = |xs: &[f64]| xs.iter().map(|x| format!("{x:.2}")).collect::<Vec<_>>().join(", ");
    let above = |xs: &[f64]| xs.iter().filter(|x| **x > 2.0).count();
    let mut worst = String::new();
    for (m, r) in &disturbing {
        let jumps: Vec<f64> = r.disturbance_trace_by_seed.iter().map(|tr| max_over_median(tr)).collect();
        let spikes: Vec<f64> = r.disturbance_trace_by_seed.iter().map(|tr| max_over_neighbours(tr)).collect();
        md.push_str(&format!(
            "| {} | {} | {} of {} | {} | {} of {} |\n",
            m.name(),
            list(&jumps),
            above(&jumps),
            jumps.len(),
            list(&spikes),
            above(&spikes),
            spikes.len()
        ));
        let Some((i, j)) = jumps.iter().enumerate().filter(|(_, j)| j.is_finite()).max_by(|a, b| a.1.total_cmp(b.1))
        else {
            continue;
        };
        let seed = results.seeds.get(i).map_or("?".to_string(), |s| s.to_string());
        let trace = &r.disturbance_trace_by_seed[i];
        worst.push_str(&row(
            &format!("{} (seed {seed}, jump {j:.2})", m.name()),
            trace.iter().map(|t| format!("{t:.4}")),
        ));
    }
    md.push_str("\ntr Σ_k of each method's seed with the largest jump:\n\n");
    md.push_str(&iteration_header("method (seed)", k));
    md.push_str(&worst);
    md
}

/// TAW-DI against each baseline on the paired per-seed differences of the
/// final achievement, and the paired differences per iteration of the
/// pairs the findings compare (empty without per-seed data).
pub fn paired_markdown(results: &Results) -> String {
    let Some(taw) = results.method(Method::TawDi) else { return String::new() };
    let dp = decimals_for(
        results
            .demonstrators
            .get(DemonstratorRole::Optimal.name())
            .map_or(taw.final_achievement.mean.abs(), |o| o.mean.abs()),
    );
    let mut rows = String::new();
    for b in Method::ALL.into_iter().filter(|m| *m != Method::TawDi) {
        let Some(rb) = results.method(b) else { continue };
        let Some(c) = PairedComparison::of(taw, rb) else { continue };
        let (d, ia, ib, p) = (c.difference, c.iqm_a, c.iqm_b, c.improvement);
        rows.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            b.name(),
            d.fmt(dp),
            d.seeds_needed.map_or("–".to_string(), |n| n.to_string()),
            ia.fmt(dp),
            ib.fmt(dp),
            p.fmt(2)
        ));
    }
    if rows.is_empty() {
        return String::new();
    }
    let mut md = String::from(
        "\n## Paired comparisons\n\nEvery method ran on the same seeds. Final achievement of TAW-DI against each baseline: \
         the mean of the per-seed differences with its 95 % t-interval; the seeds a two-sided paired t-test at the 5 % level \
         needs to detect a difference of this size and spread with 80 % power; the interquartile means (IQM) with 95 % \
         stratified-bootstrap intervals and the probability of improvement P(TAW-DI > baseline) with its bootstrap interval \
         (Agarwal et al. 2021; 2,000 replicates, one task, so the strata are the seeds).\n\n\
         | baseline | TAW-DI − baseline | seeds needed | IQM TAW-DI | IQM baseline | P(TAW-DI > baseline) |\n|---|---|---|---|---|---|\n",
    );
    md.push_str(&rows);
    let k = results.iterations;
    let mut table = String::new();
    for (a, b) in [
        (Method::TawDi, Method::DartStar),
        (Method::TawDi, Method::DartAll),
        (Method::TawDi, Method::TawBc),
        (Method::TawBc, Method::BcStar),
        (Method::TawBc, Method::BcAll),
    ] {
        let (Some(ra), Some(rb)) = (results.method(a), results.method(b)) else { continue };
        if ra.achievement_by_seed.is_empty() || ra.achievement_by_seed.len() != rb.achievement_by_seed.len() {
            continue;
        }
        let cells = (0..k).map(|i| {
            let col = |r: &MethodResults| {
                r.achievement_by_seed.iter().map(|s| s.get(i).copied().unwrap_or(f64::NAN)).collect::<Vec<_>>()
            };
            let d = paired_difference(&col(ra), &col(rb));
            let mark = if d.above_zero() || d.ci95[1] < 0.0 { "**" } else { "" };
            format!("{mark}{}{mark}", d.fmt(dp.min(1)))
        });
        table.push_str(&row(&format!("{} − {}", a.name(), b.name()), cells));
    }
    if !table.is_empty() {
        md.push_str(
            "\nPaired difference of the mean test achievement per iteration, mean [95 % t-interval] over seeds; **bold** where \
             the interval excludes 0:\n\n",
        );
        md.push_str(&iteration_header("pair", k));
        md.push_str(&table);
    }
    md
}

/// What the experiment did, per iteration, as the runs recorded it (means
/// over seeds; empty for files without the records): the raw estimate
/// α Σ̂, β, the weights' effective sample size and the sub-optimal share,
/// the optimiser's steps, the collected demonstrations and the residuals.
pub fn experiment_markdown(results: &Results) -> String {
    let methods: Vec<(Method, &MethodResults)> = Method::ALL
        .iter()
        .filter_map(|&m| results.method(m).map(|r| (m, r)))
        .filter(|(_, r)| !r.iterations_by_seed.is_empty())
        .collect();
    if methods.is_empty() {
        return String::new();
    }
    let k = results.iterations;
    let sub = DemonstratorRole::SubOptimal.name();
    let opt = DemonstratorRole::Optimal.name();
    // Mean over seeds of `f` at iteration i (NaN values left out).
    let table = |title: &str,
                 which: &dyn Fn(Method) -> bool,
                 f: &dyn Fn(&tawdi::experiment::IterationLog) -> f64,
                 fmt: &dyn Fn(f64) -> String| {
        let mut t = format!("\n{title}:\n\n{}", iteration_header("method", k));
        let mut any = false;
        for (m, r) in methods.iter().filter(|(m, _)| which(*m)) {
            t.push_str(&row(m.name(), (0..k).map(|i| fmt(r.logged_mean(i, f)))));
            any = true;
        }
        if any { t } else { String::new() }
    };
    let all = |_: Method| true;
    let disturbing = |m: Method| m.injects_disturbance();
    let weighted = |m: Method| m.selection() != tawdi::alg1::Selection::Uniform;
    let f4 = |x: f64| format!("{x:.4}");
    let f2 = |x: f64| format!("{x:.2}");
    let f0 = |x: f64| format!("{x:.0}");
    let mut md = String::from(
        "\n## What the experiment did\n\nPer iteration k, means over seeds of what each run recorded (`results.json`, \
         `iterations_by_seed`, has every seed's numbers).\n",
    );
    md.push_str(&table(
        "Raw estimate tr(α Σ̂) made after iteration k, before any cap (Σ_{k+1} is it, capped if the protocol has a cap)",
        &disturbing,
        &|it| it.next_sigma_raw_trace().unwrap_or(f64::NAN),
        &f4,
    ));
    let seeds_at_cap = results.config.max_disturbance_trace.map(|cap| {
        methods
            .iter()
            .filter(|(m, _)| m.injects_disturbance())
            .map(|(m, r)| {
                let n = r
                    .iterations_by_seed
                    .iter()
                    .flatten()
                    .filter(|it| it.next_sigma_raw_trace().is_some_and(|t| t > cap))
                    .count();
                let of = r.iterations_by_seed.iter().flatten().filter(|it| it.next_sigma_raw_trace().is_some()).count();
                format!("{} {n} of {of}", m.name())
            })
            .collect::<Vec<_>>()
            .join(", ")
    });
    if let Some(s) = seeds_at_cap {
        md.push_str(&format!("\nEstimates above the cap (bound by it): {s}.\n"));
    }
    md.push_str(&table(
        "β of the weights (the achievement-weighted methods; ∞ is uniform)",
        &|m| m.selection() == tawdi::alg1::Selection::AchievementWeighted,
        &|it| it.beta.unwrap_or(f64::NAN),
        &f0,
    ));
    md.push_str(&table(
        "Effective sample size of the weights (trajectories)",
        &weighted,
        &|it| it.effective_trajectories,
        &f2,
    ));
    md.push_str(&table(
        "Sub-optimal demonstrator's share of the policy update's total weight",
        &weighted,
        &|it| it.weight_shares.get(sub).copied().unwrap_or(f64::NAN),
        &f4,
    ));
    md.push_str(&table("Adam steps of the policy update", &all, &|it| it.optimizer_steps as f64, &f0));
    let dp = decimals_for(results.demonstrators.get(opt).map_or(1.0, |o| o.mean.abs()));
    let collected = |role: &'static str, value: &'static str| {
        move |it: &tawdi::experiment::IterationLog| {
            let xs: Vec<f64> = it
                .collected
                .iter()
                .filter(|c| c.demonstrator == role)
                .map(|c| match value {
                    "R" => c.achievement,
                    "w" => c.weight,
                    metric => c.metrics.get(metric).copied().unwrap_or(f64::NAN),
                })
                .collect();
            if xs.is_empty() { f64::NAN } else { xs.iter().sum::<f64>() / xs.len() as f64 }
        }
    };
    let fdp = move |x: f64| format!("{x:.dp$}");
    let roles = [(opt, DemonstratorRole::Optimal.label()), (sub, DemonstratorRole::SubOptimal.label())];
    for (role, label) in roles {
        md.push_str(&table(
            &format!("Achievement R of the collected {label} demonstrations"),
            &disturbing,
            &collected(role, "R"),
            &fdp,
        ));
        md.push_str(&table(
            &format!("Weight p(o=1|τ) of the collected {label} demonstrations in their iteration"),
            &weighted,
            &collected(role, "w"),
            &f4,
        ));
    }
    // The task's measured quantities (not its limit indicators), e.g. the deepest cut.
    let info = results.task.parse::<TaskKind>().ok().map(|t| t.info());
    for metric in info.iter().flat_map(|i| i.metrics.iter()).filter(|m| m.limit.is_none()) {
        for (role, label) in roles {
            let key: &'static str = metric.key;
            md.push_str(&table(
                &format!("{} ({}) of the collected {label} demonstrations", capitalised(metric.label), metric.unit),
                &disturbing,
                &collected(role, key),
                &f2,
            ));
        }
    }
    // The residuals: at the last iteration, and where both demonstrators pass.
    md.push_str(
        "\nThe final policy's mean squared residual per action component on each demonstrator's states of every trajectory \
         so far: on its training states (in sample), on the states held out of every training (held out), and on the \
         training states where the other demonstrator's trajectories pass (shared: the other demonstrator's nearest state is \
         at least as close as the nearest state on another of the demonstrator's own trajectories; `experiment::shared_states`) \
         against the rest, with the share of shared states:\n\n\
         | method | optimal in sample | optimal held out | sub-optimal in sample | sub-optimal held out | optimal shared / elsewhere (share) | sub-optimal shared / elsewhere (share) |\n|---|---|---|---|---|---|---|\n",
    );
    for (m, r) in &methods {
        let last = |role: &str, held: bool| {
            r.logged_mean(k.saturating_sub(1), |it| {
                it.residuals.get(role).map_or(f64::NAN, |s| if held { s.held_out } else { s.in_sample })
            })
        };
        let shared = |role: &str| {
            r.shared_states.get(role).map_or("–".to_string(), |s| {
                format!("{:.4} / {:.4} ({:.2})", s.shared.mean, s.elsewhere.mean, s.shared_fraction.mean)
            })
        };
        md.push_str(&format!(
            "| {} | {:.4} | {:.4} | {:.4} | {:.4} | {} | {} |\n",
            m.name(),
            last(opt, false),
            last(opt, true),
            last(sub, false),
            last(sub, true),
            shared(opt),
            shared(sub)
        ));
    }
    if let Some(raw) = methods.iter().find_map(|(m, r)| (*m == Method::TawDi).then(|| raw_traces_by_seed(r)).flatten())
    {
        let first: Vec<f64> = raw.iter().filter_map(|s| s.first().copied()).collect();
        let second: Vec<f64> = raw.iter().filter_map(|s| s.get(1).copied()).collect();
        let d = paired_difference(&first, &second);
        md.push_str(&format!(
            "\nΣ_1 is estimated like every later Σ (π^0 on iteration 0's held-out states): TAW-DI's tr Σ_1 − tr Σ_2 over seeds {} ({} seeds).\n",
            d.fmt(4),
            d.n
        ));
    }
    md
}

/// The numbered list of `findings` as markdown: finding `n` is either one
/// line (`n. claim evidence: verdict`, for a single piece of evidence
/// without a subject) or the claim with one item per piece of evidence
/// (`- subject: verdict — numbers`) and a last `- verdict:` item when the
/// claim has a verdict of its own.
pub fn findings_list(findings: &[Finding]) -> String {
    let mut md = String::new();
    for (i, f) in findings.iter().enumerate() {
        let n = i + 1;
        if let [e] = f.evidence.as_slice()
            && e.subject.is_none()
        {
            md.push_str(&format!("{n}. {} {}", f.claim, e.text));
            if let Some(v) = f.verdict {
                md.push_str(&format!(": {}", v.markdown()));
            }
            md.push('\n');
            continue;
        }
        md.push_str(&format!("{n}. {}:\n", f.claim));
        for e in &f.evidence {
            md.push_str("   - ");
            if let Some(s) = &e.subject {
                md.push_str(&format!("{s}: "));
            }
            if let Some(v) = e.verdict {
                md.push_str(&format!("{} — ", v.markdown()));
            }
            md.push_str(&e.text);
            md.push('\n');
        }
        if let Some(v) = f.verdict {
            md.push_str(&format!("   - verdict: {}\n", v.markdown()));
        }
    }
    md
}

/// `results.md`: each of the paper's findings, checked against the numbers.
pub fn findings_markdown(results: &Results) -> String {
    findings_markdown_with_noise(results, None)
}

/// [`findings_markdown`] of a run whose demonstration noise σ (m) was set
/// (`Some`: the protocol line names it; `results.json` does not hold σ).
pub fn findings_markdown_with_noise(results: &Results, demonstration_noise: Option<f64>) -> String {
    let mut md = String::new();
    md.push_str(&format!(
        "# Reproduction: {} task\n\nGenerated by `tawdi reproduce` from `results.json`; do not edit by hand.\n\n\
         Protocol: K = {} iterations of E = {} episodes, {} test episodes per iteration, {} seeds ({}), \
         {} epochs per policy update, {}, optimal threshold {}, disturbance scale α = {}{}, \
         Σ estimated {}, {} (docs/decisions.md §20).\n\n",
        results.task,
        results.iterations,
        results.episodes_per_iteration,
        results.tests_per_iteration,
        results.seeds.len(),
        results.seeds.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", "),
        results.config.policy.epochs,
        match results.config.temperature_rule {
            TemperatureRule::AchievementSd => format!("temperature β = {} × sd(R)", results.config.temperature),
            TemperatureRule::Absolute => format!("temperature β = {}", results.config.temperature),
        },
        results.config.optimal_threshold,
        results.config.disturbance_scale,
        demonstration_noise.map(|s| format!(", demonstration noise σ = {s} m")).unwrap_or_default(),
        results.config.sigma_estimate.name(),
        results.config.max_disturbance_trace.map_or("no cap on tr Σ".to_string(), |c| format!("tr Σ capped at {c}")),
    ));
    md.push_str("## Final test task achievement\n\n");
    md.push_str(&summary_table(results));
    md.push_str("\nIntervals are 95 % t-intervals of the mean over seeds; each seed's value is the mean of its test episodes.\n\n## Findings\n\n");
    md.push_str(&findings_list(&findings(results)));
    md.push_str(&paired_markdown(results));
    md.push_str(&experiment_markdown(results));
    md.push_str(&diagnostics_markdown(results));
    md.push_str("\nPlots: `achievement.svg`, `convergence.svg`, `disturbance.svg`, `trajectories.svg`.\n");
    md
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::findings::tests::results;
    use crate::findings::{Evidence, Verdict};

    #[test]
    fn a_finding_renders_as_items_or_as_one_line() {
        let items = Finding {
            claim: "A beats B".into(),
            verdict: Some(Verdict::Holds),
            evidence: vec![
                Evidence {
                    subject: Some("A > B".into()),
                    verdict: Some(Verdict::HoldsOnTheMeans),
                    text: "1 vs 0".into(),
                },
                Evidence { subject: Some("A".into()), verdict: None, text: "first at iteration 2".into() },
            ],
        };
        let line = Finding {
            claim: "A ends near B".into(),
            verdict: Some(Verdict::DoesNotHold),
            evidence: vec![Evidence { subject: None, verdict: None, text: "(1): gap 2".into() }],
        };
        let empty = Finding { claim: "Nothing to show".into(), verdict: None, evidence: vec![] };
        assert_eq!(
            findings_list(&[items, line, empty]),
            "1. A beats B:\n   - A > B: **holds on the means** (intervals overlap) — 1 vs 0\n   - A: first at iteration 2\n   - verdict: **holds**\n\
             2. A ends near B (1): gap 2: **does not hold**\n\
             3. Nothing to show:\n"
        );
    }

    #[test]
    fn the_report_has_its_sections_and_numbers_findings_in_order() {
        let (k, late) = ([0.0, 9.5, 10.0], [0.0, 0.0, 9.5]);
        let r = results(
            &[
                (Method::TawDi, 10.0, 0.5, &k, &k),
                (Method::DartAll, 5.0, 3.0, &k, &k),
                (Method::DartStar, 2.0, 1.0, &late, &k),
            ],
            Some(10.0),
        );
        let md = findings_markdown(&r);
        assert!(md.starts_with("# Reproduction: reaching task\n\nGenerated by `tawdi reproduce`"), "{md}");
        let at = |s: &str| md.find(s).unwrap_or_else(|| panic!("{s:?} missing in\n{md}"));
        assert!(at("## Final test task achievement") < at("## Findings") && at("## Findings") < at("## Diagnostics"));
        assert!(at("\n1. Final achievement") < at("\n2. DART°'s") && at("\n2. DART°'s") < at("\n3. TAW-DI reaches"));
        assert!(at("\n3. TAW-DI reaches") < at("\n4. TAW-DI ends"));
        assert!(
            md.contains("   - TAW-DI > DART°: **holds** (intervals separate) — TAW-DI 10.0000 [9.5000, 10.5000]"),
            "{md}"
        );
        assert!(md.contains("   - DART*: first at iteration 2\n   - verdict: **holds**\n"), "{md}");
        assert!(md.contains("| demonstrator: optimal | 10.0000 [9.9900, 10.0100] | – | – | – |"));
        assert!(md.ends_with("`trajectories.svg`.\n"));
        assert!(!md.contains("DAgger's final achievement"), "no DAgger run, no DAgger line");
        assert!(!md.contains("demonstration noise"), "the default σ is not named");
        let noisy = findings_markdown_with_noise(&r, Some(0.15));
        assert!(
            noisy.contains(
                "disturbance scale α = 1, demonstration noise σ = 0.15 m, Σ estimated held-out, no cap on tr Σ"
            ),
            "{noisy}"
        );
        let mut inside = r.clone();
        inside.config.sigma_estimate = tawdi::alg1::SigmaEstimate::InSample;
        assert!(
            findings_markdown(&inside)
                .contains("α = 1, Σ estimated in-sample, no cap on tr Σ (docs/decisions.md §20).\n")
        );
        assert!(md.contains("temperature β = 1 × sd(R)"), "{md}");
    }

    #[test]
    fn per_iteration_tables_show_the_levels_the_cap_and_the_worst_seed() {
        let (ach, tr) = ([1.0, 9.5, 10.0, 8.0], [0.0, 0.05, 0.02, 0.02]);
        let mut r =
            results(&[(Method::TawDi, 10.0, 0.5, &ach, &tr), (Method::BcAll, 5.0, 3.0, &ach, &[0.0; 4])], Some(10.0));
        r.config.max_disturbance_trace = Some(0.05);
        let taw = r.methods.get_mut("TAW-DI").unwrap();
        taw.disturbance_trace_by_seed =
            vec![vec![0.0, 0.05, 0.04, 0.05], vec![0.0, 0.05, 0.02, 0.02], vec![0.0, 0.01, 0.05, 0.01]];
        taw.disturbance_trace.mean = vec![0.0, 0.11 / 3.0, 0.11 / 3.0, 0.08 / 3.0];
        let md = per_iteration_markdown(&r);
        // Finding 3's level is 9: iterations 1 and 2 are bold, 3 is not.
        assert!(md.contains("(R ≥ 9.00), finding 3's level"), "{md}");
        assert!(md.contains("| TAW-DI | 1.00 | **9.50** | **10.00** | 8.00 |\n"), "{md}");
        assert!(md.contains("| BC° | 1.00 | **9.50** | **10.00** | 8.00 |\n"), "{md}");
        // Seeds at the cap: 2 in iteration 1, 1 in each of the next; BC° never disturbs.
        assert!(md.contains("| TAW-DI | 0.0000 (0) | 0.0367 (2) | 0.0367 (1) | 0.0267 (1) |\n"), "{md}");
        assert!(!md.contains("| BC° | 0.0000"), "{md}");
        // Jumps 0.05/0.05, 0.05/0.02 and 0.05/0.01; spikes 0.04/0.05, 0.02/0.05 and 0.05/0.01.
        assert!(md.contains("| TAW-DI | 1.00, 2.50, 5.00 | 2 of 3 | 0.80, 0.40, 5.00 | 1 of 3 |\n"), "{md}");
        assert!(md.contains("| TAW-DI (seed 2, jump 5.00) | 0.0000 | 0.0100 | 0.0500 | 0.0100 |\n"), "{md}");
        // Without per-seed series (files from before them) only the achievement table is left.
        r.methods.get_mut("TAW-DI").unwrap().disturbance_trace_by_seed.clear();
        let md = per_iteration_markdown(&r);
        assert!(md.contains("| TAW-DI | 1.00 |") && !md.contains("tr Σ_k per iteration"), "{md}");
    }

    #[test]
    fn four_significant_digits_of_the_scale() {
        assert_eq!(decimals_for(3516.0), 0);
        assert_eq!(decimals_for(999.0), 1);
        assert_eq!(decimals_for(10.0), 2);
        assert_eq!(decimals_for(0.0161), 5);
        assert_eq!(decimals_for(1e-12), 8);
        assert_eq!(decimals_for(0.0), 4);
        assert_eq!(decimals_for(f64::NAN), 4);
    }

    #[test]
    fn missing_numbers_are_written_as_nan_not_dropped() {
        let r = results(&[(Method::BcAll, f64::NAN, f64::NAN, &[], &[])], None);
        let table = summary_table(&r);
        assert!(table.contains("| BC° | NaN [NaN, NaN] | NaN [NaN, NaN] | NaN | NaN |"), "{table}");
        let diag = diagnostics_markdown(&r);
        assert!(diag.contains("| BC° | NaN | NaN | – |"), "{diag}");
        assert!(!diag.contains("violation rate"), "no depth metrics, no depth columns");
    }
}
