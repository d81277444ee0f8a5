//! The URL hash: a link to the page's state. It names the run
//! ([`RunConfig::to_hash`]), whether to start it (`run=1`), and the UI
//! settings that go with it: fast-forward (`ff=1`), control steps per frame
//! (`spf=N`) and the open lesson step (`lesson=N`, 1-based), and the
//! `results.json` the Results view shows (`results=URL`, a path on the same
//! site, percent-encoded). Read once at
//! start-up and again whenever the student (or a test) edits the URL; written
//! back whenever the state changes.

use crate::settings::{RunConfig, Settings};

/// Control steps per frame a link may ask for.
const STEPS_PER_FRAME: std::ops::RangeInclusive<usize> = 1..=200;

/// What a hash asks for.
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    /// The run: the base the hash was read on, with the keys it gives.
    pub run: RunConfig,
    /// `run=1`: start the run.
    pub start: bool,
    /// `ff=…`
    pub fast_forward: Option<bool>,
    /// `spf=N`
    pub steps_per_frame: Option<usize>,
    /// `lesson=N` (1-based as in the link).
    pub lesson: Option<usize>,
    /// `results=URL`: a `results.json` to fetch and show.
    pub results: Option<String>,
    /// The hash has only `results=…` (a link to a reproduction): the live
    /// run is left as it is.
    pub only_results: bool,
    /// The hash names a task (`task=…`): it describes a run of its own, so a
    /// lesson step it opens keeps it.
    pub names_task: bool,
    /// Bad values, one sentence each (they left the base's value).
    pub problems: Vec<String>,
}

impl Link {
    /// Read `hash` (with or without its `#`) on top of `base`.
    pub fn parse(hash: &str, base: &RunConfig) -> Self {
        let (run, start, problems) = RunConfig::from_hash(hash, base);
        Self {
            run,
            start,
            fast_forward: hash_flag(hash, "ff"),
            steps_per_frame: hash_number(hash, "spf"),
            lesson: hash_number(hash, "lesson"),
            results: pairs(hash.trim_start_matches('#')).find(|(k, _)| k == "results").map(|(_, v)| v),
            only_results: {
                let mut keys = pairs(hash.trim_start_matches('#')).map(|(k, _)| k).peekable();
                keys.peek().is_some() && keys.all(|k| k == "results")
            },
            names_task: pairs(hash.trim_start_matches('#')).any(|(k, _)| k == "task"),
            problems,
        }
    }

    /// The problems as the one line the app shows (`None` if there are none).
    pub fn problem_text(&self) -> Option<String> {
        (!self.problems.is_empty()).then(|| format!("URL: {}", self.problems.join("; ")))
    }

    /// Open the lesson step the link names, if any: a link that names no
    /// run (no `task=`) gets the step's own configuration, in `self.run`
    /// and in `settings.run`. Returns whether the link named a step.
    pub fn open_lesson(&mut self, settings: &mut Settings) -> bool {
        let Some(n) = self.lesson else { return false };
        settings.show_lesson = true;
        settings.lesson_step = n.clamp(1, crate::lesson::STEPS.len()) - 1;
        if !self.names_task {
            self.run = crate::lesson::step_config(settings.lesson_step, &self.run);
            settings.run = self.run.clone();
        }
        true
    }

    /// Apply the link's UI settings and lesson step to `settings`; returns
    /// the run it asks for (the caller decides whether that restarts the run).
    pub fn apply(mut self, settings: &mut Settings) -> Self {
        if let Some(ff) = self.fast_forward {
            settings.fast_forward = ff;
        }
        if let Some(spf) = self.steps_per_frame {
            settings.steps_per_frame = spf.clamp(*STEPS_PER_FRAME.start(), *STEPS_PER_FRAME.end());
        }
        self.open_lesson(settings);
        self
    }
}

/// The hash (with its `#`) for the current state: the run, whether it has
/// started, the UI settings, and the URL of the results shown, if they were
/// opened by URL.
pub fn format(settings: &Settings, started: bool, results: Option<&str>) -> String {
    let ff = if settings.fast_forward { "&ff=1" } else { "" };
    let spf = settings.steps_per_frame;
    let lesson = if settings.show_lesson { format!("&lesson={}", settings.lesson_step + 1) } else { String::new() };
    let results = results.map(|u| format!("&results={}", percent_encode(u))).unwrap_or_default();
    format!("#{}{ff}&spf={spf}{lesson}{results}", settings.run.to_hash(started))
}

/// Percent-encode what would end a hash value (`&`, `#`, `%`, spaces and
/// anything outside printable ASCII).
fn percent_encode(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for b in s.bytes() {
        if b.is_ascii_graphic() && !matches!(b, b'&' | b'#' | b'%' | b'+') {
            out.push(char::from(b));
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

/// A boolean key of the hash that is a UI setting, not part of the run
/// (`ff=1`: fast-forward).
pub fn hash_flag(hash: &str, key: &str) -> Option<bool> {
    pairs(hash.trim_start_matches('#')).find(|(k, _)| k == key).map(|(_, v)| v == "1" || v == "true")
}

/// A numeric UI setting in the hash (`spf=N`: control steps per frame).
pub fn hash_number(hash: &str, key: &str) -> Option<usize> {
    pairs(hash.trim_start_matches('#')).find(|(k, _)| k == key).and_then(|(_, v)| v.parse().ok())
}

/// A count in the hash (`workers=N`), at most `max`: the count to use
/// (`None`: the hash does not set it, or not as a whole number, so the
/// default) and, for a value that is not a whole number or is over `max`,
/// the sentence to show.
pub fn hash_count(hash: &str, key: &str, max: usize) -> (Option<usize>, Option<String>) {
    let Some((_, v)) = pairs(hash.trim_start_matches('#')).find(|(k, _)| k == key) else { return (None, None) };
    match v.parse::<usize>() {
        Ok(n) if n <= max => (Some(n), None),
        Ok(n) => (Some(max), Some(format!("#{key}={n} asks for more than {max}; the page uses {max}."))),
        Err(_) => (None, Some(format!("#{key}={v} is not a whole number; the page uses its default."))),
    }
}

/// The `key=value` pairs of a hash (without its `#`), values percent-decoded.
pub(crate) fn pairs(hash: &str) -> impl Iterator<Item = (String, String)> + '_ {
    hash.split('&').filter(|p| !p.is_empty()).map(|p| {
        let (k, v) = p.split_once('=').unwrap_or((p, ""));
        (k.to_string(), percent_decode(v))
    })
}

/// `%C2%B0` → `°` and friends (browsers percent-encode the hash).
fn percent_decode(s: &str) -> String {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            let hex = std::str::from_utf8(&bytes[i + 1..i + 3]).ok();
            if let Some(b) = hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
                out.push(b);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lesson::STEPS;
    use tawdi::{Method, TaskKind};

    #[test]
    fn a_formatted_hash_reads_back_to_the_same_state() {
        for (show_lesson, fast_forward, started) in [(false, false, false), (true, true, true), (true, false, true)] {
            let settings = Settings {
                run: RunConfig {
                    seed: 5,
                    compare: true,
                    compare_methods: vec![Method::BcAll, Method::TawDi],
                    ..RunConfig::for_task(TaskKind::Excavation)
                },
                fast_forward,
                steps_per_frame: 17,
                show_lesson,
                lesson_step: 2,
                ..Settings::default()
            };
            let hash = format(&settings, started, None);
            assert!(hash.starts_with("#task=excavation&"), "{hash}");
            let mut back = Settings { show_lesson: false, ..Settings::default() };
            let link = Link::parse(&hash, &RunConfig::default()).apply(&mut back);
            assert!(link.problems.is_empty(), "{hash}: {:?}", link.problems);
            assert_eq!(link.run, settings.run, "{hash}");
            assert_eq!(link.start, started, "{hash}");
            assert_eq!(link.problem_text(), None);
            assert_eq!(
                (back.fast_forward, back.steps_per_frame, back.show_lesson),
                (fast_forward, 17, show_lesson),
                "{hash}"
            );
            if show_lesson {
                assert_eq!(back.lesson_step, 2, "{hash}");
            }
            // Formatting the state read back gives the same hash.
            assert_eq!(format(&Settings { run: link.run, ..back }, started, None), hash);
        }
    }

    #[test]
    fn the_results_url_reads_back_and_alone_leaves_the_run() {
        let settings = Settings::default();
        for url in ["results/reaching/results.json", "/a b&c=d#e%f+ü.json"] {
            let hash = format(&settings, true, Some(url));
            let link = Link::parse(&hash, &RunConfig::default());
            assert_eq!(link.results.as_deref(), Some(url), "{hash}");
            assert!(!link.only_results, "{hash}");
            assert_eq!((link.run, link.start), (settings.run.clone(), true), "{hash}");
        }
        let link = Link::parse("#results=r.json", &RunConfig::default());
        assert!(link.only_results);
        assert_eq!(link.results.as_deref(), Some("r.json"));
        assert!(!Link::parse("#task=reaching", &RunConfig::default()).only_results);
        assert!(!Link::parse("#", &RunConfig::default()).only_results);
        assert_eq!(Link::parse("#task=reaching", &RunConfig::default()).results, None);
    }

    #[test]
    fn ui_keys_leave_the_run_and_steps_per_frame_are_clamped() {
        let base = RunConfig { seed: 4, ..RunConfig::default() };
        let mut settings = Settings { show_lesson: false, ..Settings::default() };
        let link = Link::parse("#ff=1&spf=999", &base).apply(&mut settings);
        assert_eq!((link.run, link.start), (base.clone(), false));
        assert!(settings.fast_forward && !settings.show_lesson);
        assert_eq!(settings.steps_per_frame, 200);
        Link::parse("spf=0&ff=0", &base).apply(&mut settings);
        assert_eq!((settings.steps_per_frame, settings.fast_forward), (1, false));
        // A bad number is no setting at all.
        Link::parse("spf=lots", &base).apply(&mut settings);
        assert_eq!(settings.steps_per_frame, 1);
    }

    #[test]
    fn bad_values_make_one_line_for_the_student() {
        let link = Link::parse("#K=0&task=digging&seed=x", &RunConfig::default());
        assert_eq!(
            link.problem_text().as_deref(),
            Some(r#"URL: unknown task "digging"; bad value "0" for K; bad value "x" for seed"#)
        );
        assert_eq!(link.run, RunConfig::default());
    }

    #[test]
    fn a_lesson_link_opens_its_step_with_its_configuration() {
        let mut settings = Settings { show_lesson: false, ..Default::default() };
        assert!(Link::parse("#lesson=3", &settings.run.clone()).open_lesson(&mut settings));
        assert!(settings.show_lesson);
        assert_eq!(settings.lesson_step, 2);
        assert_eq!(settings.run, STEPS[2].run.unwrap().config());
        // Out of range: the nearest step; the sandbox step keeps the task
        // and compares no chosen set.
        assert!(Link::parse("#lesson=99", &settings.run.clone()).open_lesson(&mut settings));
        assert_eq!(settings.lesson_step, STEPS.len() - 1);
        assert!(!settings.run.compare && settings.run.compare_methods.is_empty());
        // A link that names a run keeps it and only opens the step.
        let mut settings = Settings::default();
        let run = RunConfig { seed: 9, ..RunConfig::for_task(TaskKind::Reaching) };
        settings.run = run.clone();
        let hash = format!("#{}&lesson=2", run.to_hash(false));
        assert!(Link::parse(&hash, &settings.run.clone()).open_lesson(&mut settings));
        assert_eq!((settings.lesson_step, settings.run), (1, run));
        let mut settings = Settings::default();
        assert!(!Link::parse("#task=reaching", &settings.run.clone()).open_lesson(&mut settings));
    }

    #[test]
    fn the_sandbox_step_takes_the_links_run_keys() {
        // The last step has no run of its own: the link's run, one method.
        let base = RunConfig { compare: true, ..RunConfig::default() };
        let mut settings = Settings { run: base.clone(), ..Settings::default() };
        let link = Link::parse(&format!("lesson={}&seed=3", STEPS.len()), &base).apply(&mut settings);
        let wanted = RunConfig { seed: 3, compare: false, ..base };
        assert_eq!((link.run, settings.run), (wanted.clone(), wanted));
    }
}
