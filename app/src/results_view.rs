//! A reproduction's `results.json` (written by `tawdi reproduce`), loaded
//! for the Results view: parsed as the core's [`Results`], checked (a known
//! task, known methods, series as long as the run), its findings computed
//! by the same pure code as the CLI's report ([`tawdi_research::findings()`])
//! and its curves ready for the live run's plotting code
//! ([`crate::plots`]).
//!
//! [`ResultsView::from_json`] is pure: bytes in, a view or a
//! [`ResultsError`] out. A file that is not a results file is refused with a
//! sentence that says what it seems to be instead; nothing panics.

use std::str::FromStr;

use serde_json::{Value, json};
use tawdi::experiment::{Results, SeriesSummary};
use tawdi::{Method, TaskKind};
use tawdi_research::{Finding, Verdict};

use crate::plots::{Band, Curve, Reference};

/// The largest `results.json` accepted (the committed excavation run, 20
/// seeds with their per-seed series, is 146 KB; 100 seeds of 30 iterations
/// of every method, about 1.2 MB by the same count, stay below 2 MiB).
pub const MAX_BYTES: usize = 4 << 20;

/// Why bytes are not a results file the view can show.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ResultsError {
    #[error("it is {size} bytes, more than the {max} bytes a results.json may have")]
    TooLarge { size: usize, max: usize },
    #[error("it is empty")]
    Empty,
    /// Not JSON at all, or cut short.
    #[error("it is not JSON ({0})")]
    NotJson(String),
    /// JSON of another kind (a trajectory file, a sigma.json, …).
    #[error("it is {0}, not a results.json of `tawdi reproduce`")]
    Foreign(String),
    /// Results-shaped but with a field missing or of the wrong type.
    #[error("it is not a valid results.json ({0})")]
    Malformed(String),
    #[error("it is a results.json of the unknown task {0:?} (known: {1})")]
    UnknownTask(String, String),
    #[error("it has results of the unknown method {0:?}")]
    UnknownMethod(String),
    #[error("it has no results of any method")]
    NoMethods,
    #[error("it names no seeds")]
    NoSeeds,
    /// A series whose length is not the run's number of iterations (or of seeds).
    #[error("{method}'s {series} has {len} values, but the run has {expected}")]
    Inconsistent { method: String, series: String, len: usize, expected: usize },
}

/// A results file ready to show: the results, their task and methods (in the
/// paper's order, [`Method::ALL`]) and their findings.
#[derive(Clone, Debug, PartialEq)]
pub struct ResultsView {
    pub results: Results,
    pub task: TaskKind,
    pub methods: Vec<Method>,
    /// `tawdi_research::findings(&results)`, as in the CLI's `results.md`.
    pub findings: Vec<Finding>,
}

impl ResultsView {
    /// Parse and check `bytes` as a `results.json`.
    pub fn from_json(bytes: &[u8]) -> Result<Self, ResultsError> {
        if bytes.len() > MAX_BYTES {
            return Err(ResultsError::TooLarge { size: bytes.len(), max: MAX_BYTES });
        }
        if bytes.iter().all(u8::is_ascii_whitespace) {
            return Err(ResultsError::Empty);
        }
        let results: Results = match serde_json::from_slice(bytes) {
            Ok(r) => r,
            Err(e) => return Err(classify(bytes, &e)),
        };
        Self::from_results(results)
    }

    /// Check parsed results and compute their findings.
    pub fn from_results(results: Results) -> Result<Self, ResultsError> {
        let task = TaskKind::from_str(&results.task).map_err(|_| {
            let known = TaskKind::ALL.iter().map(|t| t.name()).collect::<Vec<_>>().join(", ");
            ResultsError::UnknownTask(results.task.clone(), known)
        })?;
        if results.seeds.is_empty() {
            return Err(ResultsError::NoSeeds);
        }
        if results.methods.is_empty() {
            return Err(ResultsError::NoMethods);
        }
        for (name, r) in &results.methods {
            if Method::from_name(name).is_none() {
                return Err(ResultsError::UnknownMethod(name.clone()));
            }
            let k = results.iterations;
            let mut series: Vec<(&str, &SeriesSummary)> = vec![
                ("achievement", &r.achievement),
                ("disturbance_trace", &r.disturbance_trace),
                ("samples", &r.samples),
                ("effective_trajectories", &r.effective_trajectories),
                ("final_train_loss", &r.final_train_loss),
            ];
            series.extend(r.test_metrics.iter().map(|(n, s)| (n.as_str(), s)));
            for (what, s) in series {
                for (part, len) in [("mean", s.mean.len()), ("std", s.std.len()), ("ci95", s.ci95.len())] {
                    if len != k {
                        return Err(inconsistent(name, &format!("{what}.{part}"), len, k));
                    }
                }
            }
            let per_seed = r.final_achievement_per_seed.len();
            if per_seed != results.seeds.len() {
                return Err(inconsistent(name, "final_achievement_per_seed", per_seed, results.seeds.len()));
            }
            // The per-seed series: absent (files from before them, or a
            // method without disturbance), or one row of k values per seed.
            for (what, rows) in [
                ("achievement_by_seed", &r.achievement_by_seed),
                ("disturbance_trace_by_seed", &r.disturbance_trace_by_seed),
            ] {
                if rows.is_empty() {
                    continue;
                }
                if rows.len() != results.seeds.len() {
                    return Err(inconsistent(name, what, rows.len(), results.seeds.len()));
                }
                if let Some((s, row)) = rows.iter().enumerate().find(|(_, row)| row.len() != k) {
                    return Err(inconsistent(name, &format!("{what}[{s}]"), row.len(), k));
                }
            }
        }
        // Every number is finite here: JSON has no NaN or infinity, and
        // serde_json refuses `NaN`, `1e999` and `null` for an f64.
        let methods = Method::ALL.into_iter().filter(|m| results.method(*m).is_some()).collect();
        let findings = tawdi_research::findings(&results);
        Ok(Self { results, task, methods, findings })
    }

    /// Mean test achievement per iteration of every method, with its 95 %
    /// interval over seeds as the band.
    pub fn achievement_curves(&self) -> Vec<Curve> {
        self.curves(|m| self.results.method(m).map(|r| &r.achievement))
    }

    /// tr Σ_k per iteration (mean over seeds, 95 % interval as the band) of
    /// the methods that inject a disturbance.
    pub fn disturbance_curves(&self) -> Vec<Curve> {
        self.curves(|m| self.results.method(m).filter(|_| m.injects_disturbance()).map(|r| &r.disturbance_trace))
    }

    fn curves<'a>(&'a self, series: impl Fn(Method) -> Option<&'a SeriesSummary>) -> Vec<Curve> {
        let mut out = Vec::new();
        for &m in &self.methods {
            let Some(s) = series(m) else { continue };
            let xs: Vec<f64> = (0..s.mean.len()).map(|k| k as f64).collect();
            let points = xs.iter().zip(&s.mean).map(|(x, y)| [*x, *y]).collect();
            let band =
                Band { lo: s.ci95.iter().map(|c| c[0]).collect(), hi: s.ci95.iter().map(|c| c[1]).collect(), xs };
            out.push(Curve { method: m, points, band: Some(band) });
        }
        out
    }

    /// The raw estimate tr(α Σ̂) made after iteration k, before any cap,
    /// drawn at k + 1 beside the Σ_{k+1} it became (mean over seeds, no
    /// band), for the methods whose runs recorded it (issue 30).
    pub fn raw_estimate_curves(&self) -> Vec<Curve> {
        self.logged_curves(|m| m.injects_disturbance(), 1.0, |it| it.next_sigma_raw_trace().unwrap_or(f64::NAN))
    }

    /// The sub-optimal demonstrator's share of the policy update's weight
    /// per iteration (mean over seeds), for the methods that weigh.
    pub fn sub_optimal_share_curves(&self) -> Vec<Curve> {
        let sub = tawdi::DemonstratorRole::SubOptimal.name();
        self.logged_curves(
            |m| m.selection() != tawdi::alg1::Selection::Uniform,
            0.0,
            |it| it.weight_shares.get(sub).copied().unwrap_or(f64::NAN),
        )
    }

    /// Mean over seeds of `f` of each iteration's log, at `k + shift`.
    fn logged_curves(
        &self,
        which: impl Fn(Method) -> bool,
        shift: f64,
        f: impl Fn(&tawdi::experiment::IterationLog) -> f64,
    ) -> Vec<Curve> {
        let mut out = Vec::new();
        for &m in self.methods.iter().filter(|m| which(**m)) {
            let Some(r) = self.results.method(m) else { continue };
            if r.iterations_by_seed.is_empty() {
                continue;
            }
            let points: Vec<[f64; 2]> = (0..self.results.iterations)
                .map(|k| [k as f64 + shift, r.logged_mean(k, &f)])
                .filter(|p| p[1].is_finite())
                .collect();
            if !points.is_empty() {
                out.push(Curve { method: m, points, band: None });
            }
        }
        out
    }

    /// The demonstrators' levels without disturbance.
    pub fn references(&self) -> Vec<Reference> {
        self.results.demonstrators.iter().map(|(name, s)| Reference { name: name.clone(), level: s.mean }).collect()
    }

    /// The protocol, as `(name, value)` lines.
    pub fn protocol(&self) -> Vec<(&'static str, String)> {
        let r = &self.results;
        let seeds = match (r.seeds.first(), r.seeds.last()) {
            (Some(a), Some(b)) if r.seeds.len() > 1 => format!("{} ({a} … {b})", r.seeds.len()),
            _ => format!("{} ({:?})", r.seeds.len(), r.seeds),
        };
        vec![
            ("task", self.task.name().to_string()),
            ("seeds", seeds),
            ("iterations K", r.iterations.to_string()),
            ("episodes per iteration E", r.episodes_per_iteration.to_string()),
            ("tests per iteration", r.tests_per_iteration.to_string()),
            (
                "temperature β",
                match r.config.temperature_rule {
                    tawdi::weighting::TemperatureRule::AchievementSd => format!("{} × sd(R)", r.config.temperature),
                    tawdi::weighting::TemperatureRule::Absolute => format!("{}", r.config.temperature),
                },
            ),
            ("disturbance scale α", format!("{}", r.config.disturbance_scale)),
            ("cap on tr Σ", r.config.max_disturbance_trace.map_or("none".to_string(), |c| c.to_string())),
            ("Σ estimated (decisions §20)", r.config.sigma_estimate.name().to_string()),
            ("epochs", r.config.policy.epochs.to_string()),
        ]
    }

    /// What the view shows, for `#tawdi-status` (the page test reads it).
    pub fn status(&self) -> Value {
        let curves = |cs: Vec<Curve>| -> Vec<Value> {
            cs.iter()
                .map(|c| json!({ "method": c.method.name(), "points": c.points.len(), "band": c.band.is_some() }))
                .collect()
        };
        let references: Vec<&str> = self.results.demonstrators.keys().map(String::as_str).collect();
        let mut plots = vec![
            json!({ "id": "achievement", "curves": curves(self.achievement_curves()), "references": references }),
            json!({ "id": "disturbance", "curves": curves(self.disturbance_curves()), "references": [] }),
        ];
        for (id, cs) in
            [("raw-estimate", self.raw_estimate_curves()), ("sub-optimal-share", self.sub_optimal_share_curves())]
        {
            if !cs.is_empty() {
                plots.push(json!({ "id": id, "curves": curves(cs), "references": [] }));
            }
        }
        json!({
            "task": self.task.name(),
            "methods": self.methods.iter().map(|m| m.name()).collect::<Vec<_>>(),
            "seeds": self.results.seeds.len(),
            "iterations": self.results.iterations,
            "findings": self.findings,
            "plots": plots,
        })
    }
}

/// Whether a picked or dropped file called `name` is meant for the Results
/// view: a `.json` file that is not a trajectory data set (those, also
/// JSON, go into the live run as before).
pub fn is_results_candidate(name: &str, bytes: &[u8]) -> bool {
    let first = serde_json::Deserializer::from_slice(bytes).into_iter::<Value>().next().and_then(Result::ok);
    let trajectory = first.as_ref().and_then(|v| v.get("format")).and_then(Value::as_str) == Some("tawdi-trajectory");
    name.to_ascii_lowercase().ends_with(".json") && !trajectory
}

/// A verdict as the report writes it, without the markdown's bold.
pub fn verdict_text(v: Verdict) -> String {
    v.markdown().replace("**", "")
}

fn inconsistent(method: &str, series: &str, len: usize, expected: usize) -> ResultsError {
    ResultsError::Inconsistent { method: method.to_string(), series: series.to_string(), len, expected }
}

/// Why `bytes` failed to parse as results: not JSON, another kind of JSON
/// file, or a results file with something wrong.
fn classify(bytes: &[u8], e: &serde_json::Error) -> ResultsError {
    use serde_json::error::Category;
    // A JSON Lines file (a trajectory data set) is several values in a row:
    // its first line says what it is.
    let first_value = || {
        let mut values = serde_json::Deserializer::from_slice(bytes).into_iter::<Value>();
        values.next().and_then(Result::ok)
    };
    if let Some(kind) = first_value().as_ref().and_then(foreign_kind) {
        return ResultsError::Foreign(kind);
    }
    match e.classify() {
        Category::Io | Category::Syntax | Category::Eof => ResultsError::NotJson(e.to_string()),
        Category::Data => match first_value() {
            Some(Value::Object(o)) if o.contains_key("methods") || o.contains_key("seeds") => {
                ResultsError::Malformed(e.to_string())
            }
            Some(v) => ResultsError::Foreign(describe(&v)),
            None => ResultsError::NotJson(e.to_string()),
        },
    }
}

/// What a JSON value of a known tawdi file says it is.
fn foreign_kind(v: &Value) -> Option<String> {
    let format = v.get("format")?.as_str()?;
    Some(match format {
        "tawdi-trajectory" => "a trajectory data set (JSON Lines: import it in the live demo instead)".to_string(),
        "tawdi-sigma" => "a sigma.json (a disturbance Σ)".to_string(),
        other => format!("a {other:?} file"),
    })
}

/// A short description of foreign JSON.
fn describe(v: &Value) -> String {
    match v {
        Value::Object(o) if o.is_empty() => "an empty JSON object".to_string(),
        Value::Object(o) => {
            let keys: Vec<&str> = o.keys().take(4).map(String::as_str).collect();
            format!("a JSON object with the fields {}{}", keys.join(", "), if o.len() > 4 { ", …" } else { "" })
        }
        Value::Array(_) => "a JSON array".to_string(),
        _ => "a single JSON value".to_string(),
    }
}

/// Whether `url` (from `#results=…`) may be fetched: a path on this site,
/// or an absolute URL of this `origin` (`https://host:port`). Anything that
/// could reach another site is refused: other schemes and hosts,
/// protocol-relative `//host/…`, backslashes and control characters or
/// spaces (browsers drop or turn them into slashes).
pub fn same_origin_url(url: &str, origin: Option<&str>) -> Result<String, String> {
    let refuse =
        |why: &str| Err(format!("results={url:?} {why}; only a results.json of this site can be opened by URL"));
    if url.is_empty() {
        return refuse("names no file");
    }
    if url.chars().any(|c| c.is_control() || c.is_whitespace() || c == '\\') {
        return refuse("has spaces, control characters or backslashes");
    }
    if url.starts_with("//") {
        return refuse("names another host");
    }
    let scheme_end = url.find(':').filter(|i| {
        let scheme = &url[..*i];
        !scheme.is_empty()
            && scheme.starts_with(|c: char| c.is_ascii_alphabetic())
            && scheme.chars().all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c))
            && !url[..*i].contains('/')
    });
    if scheme_end.is_none() {
        return Ok(url.to_string());
    }
    match origin {
        Some(o) if !o.is_empty() && o != "null" && (url == o || url.starts_with(&format!("{o}/"))) => {
            Ok(url.to_string())
        }
        _ => refuse("is on another site"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The committed reproductions (`docs/results/`), as the app opens them.
    fn committed() -> Vec<(&'static str, String)> {
        crate::examples::EXAMPLES.iter().map(|e| (e.name, e.committed_json())).collect()
    }

    #[test]
    fn every_committed_reproduction_loads_with_the_clis_findings() {
        for (name, json) in committed() {
            let view = ResultsView::from_json(json.as_bytes()).unwrap_or_else(|e| panic!("{name}: {e}"));
            let parsed: Results = serde_json::from_str(&json).unwrap();
            assert_eq!(view.findings, tawdi_research::findings(&parsed), "{name}");
            assert!(!view.findings.is_empty(), "{name}");
            assert_eq!(view.task.name(), parsed.task, "{name}");
            let names: Vec<&str> = view.methods.iter().map(|m| m.name()).collect();
            let mut keys: Vec<&str> = parsed.methods.keys().map(String::as_str).collect();
            keys.sort_by_key(|k| Method::ALL.iter().position(|m| m.name() == *k));
            assert_eq!(names, keys, "{name}: every method, in the paper's order");
            // The plots: a curve per method, tr Σ only for the disturbance methods.
            assert_eq!(view.achievement_curves().len(), parsed.methods.len(), "{name}");
            let disturbed = view.methods.iter().filter(|m| m.injects_disturbance()).count();
            assert_eq!(view.disturbance_curves().len(), disturbed, "{name}");
            for c in view.achievement_curves() {
                let r = parsed.method(c.method).unwrap();
                assert_eq!(c.points.len(), parsed.iterations, "{name}");
                assert_eq!(c.points.last().unwrap()[1], *r.achievement.mean.last().unwrap());
                let band = c.band.unwrap();
                assert_eq!(band.lo[0], r.achievement.ci95[0][0]);
                assert_eq!(band.hi[0], r.achievement.ci95[0][1]);
            }
            let refs = view.references();
            assert_eq!(refs.len(), parsed.demonstrators.len(), "{name}");
            assert_eq!(refs.iter().find(|r| r.name == "optimal").unwrap().level, parsed.demonstrators["optimal"].mean);
        }
    }

    #[test]
    fn the_status_names_the_task_methods_findings_and_plots() {
        let (_, json) = committed().swap_remove(0);
        let view = ResultsView::from_json(json.as_bytes()).unwrap();
        let s = view.status();
        assert_eq!(s["task"], view.task.name());
        assert_eq!(s["seeds"], view.results.seeds.len());
        assert_eq!(s["findings"], serde_json::to_value(&view.findings).unwrap());
        assert_eq!(s["plots"][0]["curves"].as_array().unwrap().len(), view.methods.len());
        assert_eq!(s["plots"][1]["id"], "disturbance");
    }

    #[test]
    fn the_protocol_lines_quote_the_file() {
        let (_, json) = committed().into_iter().find(|(n, _)| n.contains("alpha4")).unwrap();
        let view = ResultsView::from_json(json.as_bytes()).unwrap();
        let p = view.protocol();
        let get = |k: &str| p.iter().find(|(n, _)| *n == k).unwrap().1.clone();
        assert_eq!(get("disturbance scale α"), format!("{}", view.results.config.disturbance_scale));
        assert_eq!(get("seeds"), format!("{} (0 … {})", view.results.seeds.len(), view.results.seeds.len() - 1));
        assert_eq!(get("task"), "excavation");
        assert_eq!(get("Σ estimated (decisions §20)"), "held-out");
        let cap = view.results.config.max_disturbance_trace;
        assert_eq!(get("cap on tr Σ"), cap.map_or("none".to_string(), |c| c.to_string()));
        let beta = get("temperature β");
        assert!(beta.starts_with(&view.results.config.temperature.to_string()), "{beta}");
        let (_, json) = committed().into_iter().find(|(n, _)| n.contains("in-sample")).unwrap();
        let p = ResultsView::from_json(json.as_bytes()).unwrap().protocol();
        assert_eq!(p.iter().find(|(n, _)| n.starts_with("Σ estimated")).unwrap().1, "in-sample");
    }

    fn err(bytes: &[u8]) -> ResultsError {
        ResultsView::from_json(bytes).unwrap_err()
    }

    #[test]
    fn foreign_files_are_named_for_what_they_are() {
        let line = r#"{"kind":"episode","format":"tawdi-trajectory","version":1,"task":"reaching"}
{"kind":"step","t":0}"#;
        assert!(matches!(err(line.as_bytes()), ResultsError::Foreign(k) if k.starts_with("a trajectory data set")));
        let sigma = r#"{ "format": "tawdi-sigma", "iteration": 1, "sigma": [[0.1]], "trace": 0.1 }"#;
        assert_eq!(err(sigma.as_bytes()), ResultsError::Foreign("a sigma.json (a disturbance Σ)".into()));
        assert_eq!(err(b"{}"), ResultsError::Foreign("an empty JSON object".into()));
        assert_eq!(err(b"[1, 2]"), ResultsError::Foreign("a JSON array".into()));
        assert_eq!(err(b"  \n"), ResultsError::Empty);
        assert!(matches!(err(b"\x89PNG\r\n"), ResultsError::NotJson(_)));
        let message = format!("{}", err(b"{}"));
        assert_eq!(message, "it is an empty JSON object, not a results.json of `tawdi reproduce`");
    }

    #[test]
    fn a_truncated_or_huge_file_is_refused() {
        let (_, json) = committed().swap_remove(0);
        let cut = &json.as_bytes()[..json.len() / 2];
        assert!(matches!(err(cut), ResultsError::NotJson(m) if m.contains("EOF")), "{:?}", err(cut));
        let huge = vec![b' '; MAX_BYTES + 1];
        assert_eq!(err(&huge), ResultsError::TooLarge { size: MAX_BYTES + 1, max: MAX_BYTES });
    }

    /// A committed results.json with one edit to its JSON.
    fn edited(edit: impl FnOnce(&mut Value)) -> Vec<u8> {
        let (_, json) = committed().swap_remove(0);
        let mut v: Value = serde_json::from_str(&json).unwrap();
        edit(&mut v);
        serde_json::to_vec(&v).unwrap()
    }

    #[test]
    fn an_unknown_task_or_method_is_refused() {
        let e = err(&edited(|v| v["task"] = "digging".into()));
        assert_eq!(
            e.to_string(),
            r#"it is a results.json of the unknown task "digging" (known: reaching, excavation)"#
        );
        let e = err(&edited(|v| {
            let m = v["methods"].as_object_mut().unwrap();
            let any = m.values().next().unwrap().clone();
            m.insert("GAIL".into(), any);
        }));
        assert_eq!(e, ResultsError::UnknownMethod("GAIL".into()));
        let e = err(&edited(|v| v["methods"] = json!({})));
        assert_eq!(e, ResultsError::NoMethods);
        assert_eq!(err(&edited(|v| v["seeds"] = json!([]))), ResultsError::NoSeeds);
    }

    #[test]
    fn series_of_the_wrong_length_are_refused() {
        let e = err(&edited(|v| {
            let m = v["methods"]["TAW-DI"]["disturbance_trace"]["mean"].as_array_mut().unwrap();
            m.pop();
        }));
        assert!(
            matches!(&e, ResultsError::Inconsistent { method, series, .. } if method == "TAW-DI" && series == "disturbance_trace.mean"),
            "{e:?}"
        );
        let e = err(&edited(|v| v["iterations"] = 11.into()));
        assert!(matches!(e, ResultsError::Inconsistent { expected: 11, .. }), "{e:?}");
        let e = err(&edited(|v| {
            v["methods"]["BC°"]["final_achievement_per_seed"].as_array_mut().unwrap().push(1.0.into())
        }));
        assert!(matches!(e, ResultsError::Inconsistent { expected: 10, len: 11, .. }), "{e:?}");
        // The per-seed series: a seed too many, or one seed's row short.
        let e = err(&edited(|v| {
            let rows = v["methods"]["TAW-DI"]["achievement_by_seed"].as_array_mut().unwrap();
            let first = rows[0].clone();
            rows.push(first);
        }));
        assert!(
            matches!(&e, ResultsError::Inconsistent { series, len: 11, expected: 10, .. } if series == "achievement_by_seed"),
            "{e:?}"
        );
        let e = err(&edited(|v| {
            v["methods"]["TAW-DI"]["disturbance_trace_by_seed"][3].as_array_mut().unwrap().pop();
        }));
        assert!(
            matches!(&e, ResultsError::Inconsistent { series, len: 9, expected: 10, .. } if series == "disturbance_trace_by_seed[3]"),
            "{e:?}"
        );
        // Absent (files from before them) they are fine.
        assert!(
            ResultsView::from_json(&edited(|v| {
                let m = v["methods"]["TAW-DI"].as_object_mut().unwrap();
                m.remove("achievement_by_seed");
                m.remove("disturbance_trace_by_seed");
            }))
            .is_ok()
        );
    }

    #[test]
    fn a_nan_the_cli_wrote_loads_and_a_number_that_is_not_one_is_refused() {
        // `tawdi reproduce` writes a NaN (an iteration without a finite
        // value) as "NaN"; older files wrote `null`. Both load, as NaN.
        for nan in [Value::Null, Value::from("NaN")] {
            let bytes = edited(|v| v["methods"]["TAW-DI"]["achievement"]["mean"][0] = nan.clone());
            let view = ResultsView::from_json(&bytes).unwrap_or_else(|e| panic!("{nan}: {e}"));
            assert!(view.results.methods["TAW-DI"].achievement.mean[0].is_nan());
        }
        let mut results: Results = serde_json::from_str(&committed()[0].1).unwrap();
        results.methods.get_mut("TAW-DI").unwrap().final_achievement.std = f64::NAN;
        let written = serde_json::to_vec(&results).unwrap();
        assert!(ResultsView::from_json(&written).unwrap().results.methods["TAW-DI"].final_achievement.std.is_nan());
        // A word, a bare NaN token or an overflowing number is not a number.
        let word = edited(|v| v["methods"]["TAW-DI"]["achievement"]["mean"][0] = "lots".into());
        assert!(matches!(err(&word), ResultsError::Malformed(m) if m.contains("lots")), "{:?}", err(&word));
        let text = String::from_utf8(edited(|_| {})).unwrap();
        let nan = text.replacen("\"mean\":", "\"mean\":NaN,\"x\":", 1);
        assert!(matches!(err(nan.as_bytes()), ResultsError::NotJson(_)), "{:?}", err(nan.as_bytes()));
        let inf = text.replacen("\"iterations\":10", "\"iterations\":1e999", 1);
        assert!(matches!(err(inf.as_bytes()), ResultsError::Malformed(_) | ResultsError::NotJson(_)));
        // `sigma_jump` may be null: the methods without a disturbance.
        assert!(text.contains("\"sigma_jump\":null"));
    }

    #[test]
    fn json_files_other_than_data_sets_go_to_the_results_view() {
        let (_, json) = committed().swap_remove(0);
        assert!(is_results_candidate("results.json", json.as_bytes()));
        assert!(is_results_candidate("Reaching (1).JSON", json.as_bytes()));
        assert!(is_results_candidate("sigma.json", br#"{"format":"tawdi-sigma"}"#));
        assert!(!is_results_candidate("demo.json", b"{\"format\":\"tawdi-trajectory\"}\n{}\n"));
        assert!(!is_results_candidate("demo.jsonl", json.as_bytes()));
        assert!(!is_results_candidate("policy.safetensors", b"\x10\0"));
    }

    #[test]
    fn only_urls_of_this_site_are_fetched() {
        let origin = Some("http://127.0.0.1:8080");
        for ok in ["results/reaching/results.json", "/r.json", "./a%20b.json", "http://127.0.0.1:8080/x.json"] {
            assert_eq!(same_origin_url(ok, origin).as_deref(), Ok(ok), "{ok}");
        }
        for bad in [
            "https://example.com/results.json",
            "//example.com/r.json",
            "/\\example.com/r.json",
            "/\t/example.com/r.json",
            "http://127.0.0.1:8080.evil.com/r.json",
            "javascript:alert(1)",
            "data:application/json,{}",
            "",
        ] {
            let e = same_origin_url(bad, origin).unwrap_err();
            assert!(e.ends_with("only a results.json of this site can be opened by URL"), "{bad}: {e}");
        }
        assert!(same_origin_url("http://127.0.0.1:8080/x.json", None).is_err(), "no origin: no absolute URL");
    }
}
