//! What the student chose: the run configuration (shared through the URL
//! hash) and the persisted UI settings (eframe storage, localStorage on the
//! web).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use tawdi::parameter::{PARAMETERS, Parameter, Setup, Value, find};
use tawdi::{Method, MethodConfig, TaskKind};

use crate::hash::pairs;

/// One run's configuration: everything a link needs to reproduce a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RunConfig {
    pub task: TaskKind,
    #[serde(with = "method_name")]
    pub method: Method,
    /// The protocol parameters of the core's registry
    /// ([`tawdi::parameter::PARAMETERS`]: β, σ, α, K, E, epochs, tests) by
    /// key; one missing (a save from before it existed) takes the task's
    /// default ([`RunConfig::get`]).
    pub parameters: BTreeMap<String, f64>,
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
    /// The paper's protocol with the task's defaults (β, σ, tests, …),
    /// every registry parameter set.
    pub fn for_task(task: TaskKind) -> Self {
        let setup = Setup::for_task(task);
        let parameters = PARAMETERS.iter().map(|p| (p.key.to_string(), (p.get)(&setup).real())).collect();
        Self { task, method: Method::TawDi, parameters, seed: 1, compare: false, compare_methods: Vec::new() }
    }

    /// This configuration with `p` set to `v`.
    pub fn with(mut self, p: &Parameter, v: impl Into<Value>) -> Self {
        self.set(p, v.into());
        self
    }

    /// Set `p` to `v`.
    pub fn set(&mut self, p: &Parameter, v: Value) {
        self.parameters.insert(p.key.to_string(), v.real());
    }

    /// The value of `p`: the one set if it is in `p`'s domain, else the
    /// task's default.
    pub fn get(&self, p: &Parameter) -> Value {
        match self.parameters.get(p.key).map(|x| p.value(*x)) {
            Some(Ok(v)) => v,
            _ => (p.get)(&Setup::for_task(self.task)),
        }
    }

    /// A count parameter's value (K, E, epochs).
    pub fn count(&self, p: &Parameter) -> usize {
        self.get(p).count()
    }

    /// A real parameter's value (β, σ, α).
    pub fn real(&self, p: &Parameter) -> f64 {
        self.get(p).real()
    }

    /// The task's defaults with every registry parameter of this run set.
    pub fn setup(&self) -> Setup {
        let mut setup = Setup::for_task(self.task);
        for p in PARAMETERS {
            (p.set)(&mut setup, self.get(p));
        }
        setup
    }

    /// The core's configuration for this run.
    pub fn method_config(&self) -> MethodConfig {
        self.setup().config
    }

    /// The demonstration noise σ (m) of this run's scenario.
    pub fn support_noise(&self) -> f64 {
        self.real(&tawdi::parameter::DEMONSTRATION_NOISE)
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

    /// `task=reaching&method=taw-di&beta=1&sigma=0.1&alpha=1&K=10&E=2&epochs=100&tests=3&seed=1&compare=0`
    /// (every registry parameter by its short name, [`Parameter::short`]),
    /// plus `&methods=bco,darto` when only some methods are compared and
    /// `&run=1` when the link should start the run on load.
    pub fn to_hash(&self, run: bool) -> String {
        self.to_hash_with(&PARAMETERS, run)
    }

    /// [`RunConfig::to_hash`] with the parameters of `registry`.
    pub fn to_hash_with(&self, registry: &[&Parameter], run: bool) -> String {
        let methods = if self.compare && !self.compare_methods.is_empty() {
            let names: Vec<String> = self.compare_methods.iter().map(|m| ascii_method_name(*m)).collect();
            format!("&methods={}", names.join(","))
        } else {
            String::new()
        };
        let parameters: String = registry.iter().map(|p| format!("&{}={}", p.short, self.get(p))).collect();
        format!(
            "task={}&method={}{parameters}&seed={}&compare={}{methods}{}",
            self.task.name(),
            ascii_method_name(self.method),
            self.seed,
            u8::from(self.compare),
            if run { "&run=1" } else { "" }
        )
    }

    /// Parse a URL hash (with or without the leading `#`) on top of `base`.
    /// Unknown keys are ignored; a bad value is reported and leaves the base
    /// value. Returns the config, whether `run=1` was given, and the problems.
    pub fn from_hash(hash: &str, base: &RunConfig) -> (RunConfig, bool, Vec<String>) {
        Self::from_hash_with(hash, base, &PARAMETERS)
    }

    /// [`RunConfig::from_hash`] with the parameters of `registry` (each by
    /// any of its names, its value checked against its domain).
    pub fn from_hash_with(hash: &str, base: &RunConfig, registry: &[&Parameter]) -> (RunConfig, bool, Vec<String>) {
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
            if let Some(p) = find(registry, &k) {
                match p.parse(&v) {
                    Ok(x) => c.set(p, x),
                    Err(_) => bad(&mut problems),
                }
                continue;
            }
            match k.as_str() {
                "task" => {}
                "method" => match Method::from_name(&v) {
                    Some(m) => c.method = m,
                    None => bad(&mut problems),
                },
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
    use tawdi::parameter::{ITERATIONS, TEMPERATURE};

    const BATCH_SIZE: Parameter = tawdi::parameter::UNLISTED_BATCH_SIZE;

    #[test]
    fn a_parameter_added_to_the_registry_is_in_the_link_and_read_back_from_it() {
        let registry: Vec<&Parameter> = PARAMETERS.iter().copied().chain([&BATCH_SIZE]).collect();
        let c = RunConfig::default().with(&BATCH_SIZE, 64);
        let hash = c.to_hash_with(&registry, false);
        assert!(hash.contains("&B=64&"), "{hash}");
        let (back, _, problems) = RunConfig::from_hash_with(&hash, &RunConfig::default(), &registry);
        assert!(problems.is_empty(), "{problems:?}");
        assert_eq!(back.count(&BATCH_SIZE), 64);
        let mut setup = back.setup();
        (BATCH_SIZE.set)(&mut setup, back.get(&BATCH_SIZE));
        assert_eq!(setup.config.policy.batch_size, 64);
        let (_, _, problems) = RunConfig::from_hash_with("B=0", &RunConfig::default(), &registry);
        assert_eq!(problems, ["bad value \"0\" for B"], "its domain is checked");
    }

    #[test]
    fn every_registry_parameter_is_in_the_link_by_its_short_name() {
        let hash = RunConfig::for_task(TaskKind::Excavation).to_hash(false);
        for p in PARAMETERS {
            assert!(hash.contains(&format!("&{}=", p.short)), "{p}: {hash}");
        }
        let (c, _, problems) = RunConfig::from_hash("alpha=2&tests=5&k=4", &RunConfig::default());
        assert!(problems.is_empty(), "{problems:?}");
        let mc = c.method_config();
        assert_eq!((mc.disturbance_scale, mc.tests_per_iteration, mc.iterations), (2.0, 5, 4));
    }

    #[test]
    fn hash_round_trips_every_method() {
        for m in Method::ALL {
            let c = RunConfig {
                method: m,
                seed: 99,
                compare: true,
                ..RunConfig::default().with(&ITERATIONS, 7).with(&TEMPERATURE, 0.125)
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
            assert_eq!(back.support_noise(), task.demonstration_noise(), "{task}");
            assert_eq!(back.real(&TEMPERATURE), task.info().defaults.temperature, "{task}");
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
            assert_eq!(c, base.clone().with(&ITERATIONS, 3));
        }
    }

    #[test]
    fn fast_forward_flag_is_read_apart_from_the_run() {
        assert_eq!(hash_flag("#task=reaching&ff=1", "ff"), Some(true));
        assert_eq!(hash_flag("#ff=0", "ff"), Some(false));
        assert_eq!(hash_flag("#task=reaching", "ff"), None);
        assert_eq!(hash_number("#spf=12&ff=0", "spf"), Some(12));
        assert_eq!(hash_number("#spf=x", "spf"), None);
        use crate::hash::hash_count;
        assert_eq!(hash_count("#task=reaching", "workers", 8), (None, None));
        assert_eq!(hash_count("#workers=0&ff=1", "workers", 8), (Some(0), None));
        assert_eq!(hash_count("#workers=8", "workers", 8), (Some(8), None));
        let (n, e) = hash_count("#workers=50", "workers", 8);
        assert_eq!(n, Some(8));
        assert!(e.is_some_and(|e| e.contains("more than 8")));
        for hash in ["#workers=two", "#workers=-1", "#workers=", "#workers=1e3"] {
            let (n, e) = hash_count(hash, "workers", 8);
            assert_eq!(n, None, "{hash}");
            assert!(e.as_deref().is_some_and(|e| e.contains("not a whole number")), "{hash}: {e:?}");
        }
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
