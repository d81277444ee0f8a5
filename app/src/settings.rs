//! What the student chose: the run configuration (shared through the URL
//! hash) and the persisted UI settings (eframe storage, localStorage on the
//! web).

use serde::{Deserialize, Serialize};
use tawdi::{Method, MethodConfig, PolicyConfig, TaskKind};

use crate::hash::pairs;

/// One run's configuration: everything a link needs to reproduce a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RunConfig {
    pub task: TaskKind,
    #[serde(with = "method_name")]
    pub method: Method,
    /// Iterations K of Alg. 1.
    pub iterations: usize,
    /// Episodes per iteration E (they alternate between the optimal and the
    /// sub-optimal demonstrator).
    pub episodes: usize,
    /// Temperature β of the trajectory weights, in units of task achievement.
    pub temperature: f64,
    /// Half-width σ of the uniform noise on the demonstrators' support points
    /// (the reaching aim point / the excavation support points), metres.
    pub support_noise: f64,
    /// Training epochs per iteration.
    pub epochs: usize,
    pub seed: u64,
    /// Run several methods on the same seed side by side.
    pub compare: bool,
    /// The methods compared (empty: all of them). The lesson compares a few.
    #[serde(with = "method_names")]
    pub compare_methods: Vec<Method>,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self::for_task(TaskKind::Reaching)
    }
}

impl RunConfig {
    /// The paper's protocol with the task's suggested β and σ.
    pub fn for_task(task: TaskKind) -> Self {
        let defaults = task.info().defaults;
        Self {
            task,
            method: Method::TawDi,
            iterations: 10,
            episodes: 2,
            temperature: defaults.temperature,
            support_noise: crate::tasks::view_for(task).default_support_noise(),
            epochs: 100,
            seed: 1,
            compare: false,
            compare_methods: Vec::new(),
        }
    }

    /// The core's configuration for this run.
    pub fn method_config(&self, defaults: &tawdi::task::TaskDefaults) -> MethodConfig {
        MethodConfig {
            iterations: self.iterations.max(1),
            episodes_per_iteration: self.episodes.max(1),
            temperature: self.temperature.max(1e-6),
            policy: PolicyConfig { epochs: self.epochs.max(1), ..Default::default() },
            ..MethodConfig::for_task(defaults)
        }
    }

    /// The methods this run trains: one, or in compare mode the chosen ones
    /// (all of them if none was chosen), always including `method`.
    pub fn methods(&self) -> Vec<Method> {
        if !self.compare {
            return vec![self.method];
        }
        if self.compare_methods.is_empty() {
            return Method::ALL.to_vec();
        }
        let mut methods = self.compare_methods.clone();
        if !methods.contains(&self.method) {
            methods.push(self.method);
        }
        methods
    }

    /// `task=reaching&method=taw-di&K=10&E=2&beta=0.05&sigma=0.1&epochs=100&seed=1&compare=0`,
    /// plus `&methods=bco,darto` when only some methods are compared and
    /// `&run=1` when the link should start the run on load.
    pub fn to_hash(&self, run: bool) -> String {
        let methods = if self.compare && !self.compare_methods.is_empty() {
            let names: Vec<String> = self.compare_methods.iter().map(|m| ascii_method_name(*m)).collect();
            format!("&methods={}", names.join(","))
        } else {
            String::new()
        };
        format!(
            "task={}&method={}&K={}&E={}&beta={}&sigma={}&epochs={}&seed={}&compare={}{methods}{}",
            self.task.name(),
            ascii_method_name(self.method),
            self.iterations,
            self.episodes,
            self.temperature,
            self.support_noise,
            self.epochs,
            self.seed,
            u8::from(self.compare),
            if run { "&run=1" } else { "" }
        )
    }

    /// Parse a URL hash (with or without the leading `#`) on top of `base`.
    /// Unknown keys are ignored; a bad value is reported and leaves the base
    /// value. Returns the config, whether `run=1` was given, and the problems.
    pub fn from_hash(hash: &str, base: &RunConfig) -> (RunConfig, bool, Vec<String>) {
        let hash = hash.trim_start_matches('#');
        let mut c = base.clone();
        let mut run = false;
        let mut problems = Vec::new();
        // The task first: it changes the defaults of the other keys.
        for (k, v) in pairs(hash) {
            if k == "task" {
                match v.parse::<TaskKind>() {
                    Ok(t) if t != c.task => c = RunConfig { seed: c.seed, ..RunConfig::for_task(t) },
                    Ok(_) => {}
                    Err(_) => problems.push(format!("unknown task {v:?}")),
                }
            }
        }
        for (k, v) in pairs(hash) {
            let bad = |problems: &mut Vec<String>| problems.push(format!("bad value {v:?} for {k}"));
            match k.as_str() {
                "task" => {}
                "method" => match Method::from_name(&v) {
                    Some(m) => c.method = m,
                    None => bad(&mut problems),
                },
                "K" | "k" => {
                    parse_into(&v, &mut c.iterations, |x| (1..=100).contains(x)).unwrap_or_else(|| bad(&mut problems))
                }
                "E" | "e" => {
                    parse_into(&v, &mut c.episodes, |x| (1..=20).contains(x)).unwrap_or_else(|| bad(&mut problems))
                }
                "beta" => parse_into(&v, &mut c.temperature, |x: &f64| *x > 0.0 && x.is_finite())
                    .unwrap_or_else(|| bad(&mut problems)),
                "sigma" => parse_into(&v, &mut c.support_noise, |x: &f64| *x >= 0.0 && *x <= 2.0)
                    .unwrap_or_else(|| bad(&mut problems)),
                "epochs" => {
                    parse_into(&v, &mut c.epochs, |x| (1..=1000).contains(x)).unwrap_or_else(|| bad(&mut problems))
                }
                "seed" => parse_into(&v, &mut c.seed, |_| true).unwrap_or_else(|| bad(&mut problems)),
                "compare" => c.compare = v == "1" || v == "true",
                "methods" => match v.split(',').filter(|n| !n.is_empty()).map(Method::from_name).collect() {
                    Some(methods) => c.compare_methods = methods,
                    None => bad(&mut problems),
                },
                "run" => run = v == "1" || v == "true",
                "ff" | "spf" | "lesson" => {} // UI settings: see crate::hash::Link
                _ => {}
            }
        }
        (c, run, problems)
    }
}

fn parse_into<T: std::str::FromStr>(v: &str, out: &mut T, ok: impl Fn(&T) -> bool) -> Option<()> {
    let x: T = v.parse().ok()?;
    if !ok(&x) {
        return None;
    }
    *out = x;
    Some(())
}

/// A spelling of the method name that needs no escaping in a URL.
pub fn ascii_method_name(m: Method) -> String {
    m.name().to_ascii_lowercase().replace('°', "o").replace('*', "-star")
}

/// A method stored by its ASCII name (`taw-di`), a string: eframe stores
/// settings as RON, which cannot write the core's names (`TAW-DI`, `BC°`)
/// as enum identifiers, and then saved nothing at all.
mod method_name {
    use serde::{Deserialize, Deserializer, Serializer};
    use tawdi::Method;

    pub fn serialize<S: Serializer>(m: &Method, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&super::ascii_method_name(*m))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Method, D::Error> {
        let name = String::deserialize(d)?;
        Method::from_name(&name).ok_or_else(|| serde::de::Error::custom(format!("unknown method {name:?}")))
    }
}

mod method_names {
    use serde::{Deserialize, Deserializer, Serializer};
    use tawdi::Method;

    pub fn serialize<S: Serializer>(ms: &[Method], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(ms.iter().map(|m| super::ascii_method_name(*m)))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Method>, D::Error> {
        let names = Vec::<String>::deserialize(d)?;
        names
            .iter()
            .map(|n| Method::from_name(n).ok_or_else(|| serde::de::Error::custom(format!("unknown method {n:?}"))))
            .collect()
    }
}

/// UI settings kept between visits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Settings {
    pub run: RunConfig,
    /// Control steps per frame at normal speed.
    pub steps_per_frame: usize,
    /// Fill each frame's budget with work instead of playing at watchable speed.
    pub fast_forward: bool,
    pub show_teaching: bool,
    /// The lesson panel is open (on at the first visit).
    pub show_lesson: bool,
    /// The lesson step the student is at (0-based; `#lesson=N` is 1-based).
    pub lesson_step: usize,
    /// Draw every iteration's demonstrations strongly, not only the latest.
    pub show_all_iterations: bool,
}

impl Default for Settings {
    fn default() -> Self {
        // The first visit opens the lesson at its first step, set up.
        let first_step = crate::lesson::STEPS[0].run.map(|r| r.config());
        Self {
            run: first_step.unwrap_or_default(),
            steps_per_frame: 2,
            fast_forward: false,
            show_teaching: true,
            show_lesson: true,
            lesson_step: 0,
            show_all_iterations: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hash::{hash_flag, hash_number};

    #[test]
    fn hash_round_trips_every_method() {
        for m in Method::ALL {
            let c = RunConfig {
                method: m,
                iterations: 7,
                seed: 99,
                temperature: 0.125,
                compare: true,
                ..Default::default()
            };
            let (back, run, problems) = RunConfig::from_hash(&format!("#{}", c.to_hash(true)), &RunConfig::default());
            assert_eq!(back, c);
            assert!(run);
            assert!(problems.is_empty(), "{problems:?}");
        }
    }

    #[test]
    fn bad_hash_values_are_reported_and_ignored() {
        let base = RunConfig::default();
        let (c, run, problems) = RunConfig::from_hash("K=0&seed=abc&method=nope&beta=-1&foo=1", &base);
        assert_eq!(c, base);
        assert!(!run);
        assert_eq!(problems.len(), 4, "{problems:?}");
    }

    #[test]
    fn every_registered_task_round_trips_through_the_hash_with_its_own_defaults() {
        for &task in TaskKind::ALL {
            let c = RunConfig { seed: 3, ..RunConfig::for_task(task) };
            let (back, _, problems) = RunConfig::from_hash(&c.to_hash(false), &RunConfig::default());
            assert!(problems.is_empty(), "{task}: {problems:?}");
            assert_eq!(back, c, "{task}");
            assert_eq!(back.support_noise, task.demonstration_noise(), "{task}");
            assert_eq!(back.temperature, task.info().defaults.temperature, "{task}");
        }
    }

    #[test]
    fn tasks_parse_by_their_exact_names_and_others_are_reported() {
        let base = RunConfig { seed: 7, ..RunConfig::default() };
        let (c, _, problems) = RunConfig::from_hash("task=excavation", &base);
        assert!(problems.is_empty(), "{problems:?}");
        assert_eq!(c, RunConfig { seed: 7, ..RunConfig::for_task(TaskKind::Excavation) });
        for bad in ["digging", "Reaching", ""] {
            let (c, _, problems) = RunConfig::from_hash(&format!("task={bad}&K=3"), &base);
            assert_eq!(problems, vec![format!("unknown task {bad:?}")]);
            assert_eq!(c, RunConfig { iterations: 3, ..base.clone() });
        }
    }

    #[test]
    fn fast_forward_flag_is_read_apart_from_the_run() {
        assert_eq!(hash_flag("#task=reaching&ff=1", "ff"), Some(true));
        assert_eq!(hash_flag("#ff=0", "ff"), Some(false));
        assert_eq!(hash_flag("#task=reaching", "ff"), None);
        assert_eq!(hash_number("#spf=12&ff=0", "spf"), Some(12));
        assert_eq!(hash_number("#spf=x", "spf"), None);
        let (c, _, problems) = RunConfig::from_hash("#ff=1&seed=5", &RunConfig::default());
        assert!(problems.is_empty());
        assert_eq!(c.seed, 5);
    }

    #[test]
    fn percent_encoded_names_parse() {
        let (c, _, problems) = RunConfig::from_hash("method=DART%C2%B0", &RunConfig::default());
        assert!(problems.is_empty());
        assert_eq!(c.method, Method::DartAll);
    }

    #[test]
    fn a_chosen_set_of_compared_methods_round_trips() {
        let c = RunConfig {
            method: Method::TawDi,
            compare: true,
            compare_methods: vec![Method::BcAll, Method::DartAll, Method::TawDi],
            ..Default::default()
        };
        let hash = c.to_hash(false);
        assert!(hash.contains("&methods=bco,darto,taw-di"), "{hash}");
        let (back, _, problems) = RunConfig::from_hash(&hash, &RunConfig::default());
        assert!(problems.is_empty(), "{problems:?}");
        assert_eq!(back, c);
        assert_eq!(back.methods(), vec![Method::BcAll, Method::DartAll, Method::TawDi]);
        let (_, _, problems) = RunConfig::from_hash("methods=bco,nope", &RunConfig::default());
        assert_eq!(problems.len(), 1);
    }

    #[test]
    fn old_saves_keep_loading() {
        let s: Settings = serde_json::from_str(r#"{"fast_forward":true,"unknown":1}"#).unwrap();
        assert!(s.fast_forward);
        assert_eq!(s.run, Settings::default().run);
        // A save from before the lesson opens it at its first step.
        assert!(s.show_lesson);
        assert_eq!(s.lesson_step, 0);
    }
}

#[cfg(test)]
mod storage_tests {
    use super::*;

    /// eframe's storage (localStorage on the web) in memory.
    #[derive(Default)]
    struct Memory(std::collections::HashMap<String, String>);

    impl eframe::Storage for Memory {
        fn get_string(&self, key: &str) -> Option<String> {
            self.0.get(key).cloned()
        }
        fn set_string(&mut self, key: &str, value: String) {
            self.0.insert(key.to_string(), value);
        }
        fn remove_string(&mut self, key: &str) {
            self.0.remove(key);
        }
        fn flush(&mut self) {}
    }

    #[test]
    fn settings_survive_eframe_storage() {
        for m in Method::ALL {
            let s = Settings {
                run: RunConfig {
                    method: m,
                    compare: true,
                    compare_methods: vec![m, Method::BcAll],
                    ..Default::default()
                },
                lesson_step: 3,
                ..Default::default()
            };
            let mut storage = Memory::default();
            eframe::set_value(&mut storage, eframe::APP_KEY, &s);
            let back: Option<Settings> = eframe::get_value(&storage, eframe::APP_KEY);
            assert_eq!(back, Some(s.clone()), "{}: stored as {:?}", m.name(), storage.0.get(eframe::APP_KEY));
        }
    }
}
