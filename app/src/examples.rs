//! The committed reproductions of `docs/results/`, opened with one click,
//! on the web and natively alike: one code path, the app's fetcher
//! ([`crate::platform::Fetcher`]), by the same relative URL
//! `results/<name>/results.json` that a `#results=` link uses. The page's
//! bundle carries them under `results/` (`cargo xtask demo` copies every
//! committed `results.json`; `trunk build` copies `docs/results/`,
//! www/index.html); natively the fetcher reads the same path below the
//! source tree's `docs/` (or `TAWDI_SITE`). They are not compiled into the
//! wasm module: since they record every iteration of every seed (issue 30)
//! they would add about 5.2 MB to it (0.6 MB gzip-compressed, beyond the
//! module's size budget), and a student who never opens them would
//! download them anyway.

/// A committed `results.json`.
#[derive(Clone, Copy, Debug)]
pub struct Example {
    /// Its folder in `docs/results/`.
    pub name: &'static str,
    /// The button's text.
    pub label: &'static str,
}

impl Example {
    /// Where the app fetches it: relative to the page (the bundle's
    /// `results/`), natively to the site folder (`docs/`).
    pub fn url(&self) -> String {
        format!("results/{}/results.json", self.name)
    }

    /// Its text in the source tree (the tests read what the app fetches).
    #[cfg(test)]
    pub fn committed_json(&self) -> String {
        let path = format!("{}/../docs/{}", env!("CARGO_MANIFEST_DIR"), self.url());
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
    }
}

pub const EXAMPLES: [Example; 5] = [
    Example { name: "reaching", label: "Example: reaching (10 seeds)" },
    Example { name: "excavation", label: "Example: excavation (20 seeds)" },
    Example { name: "excavation-in-sample", label: "Example: excavation, Σ estimated in sample (10 seeds)" },
    Example { name: "excavation-alpha2", label: "Example: excavation, α = 2 (10 seeds)" },
    Example { name: "excavation-alpha4", label: "Example: excavation, α = 4 (10 seeds)" },
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::results_view::ResultsView;

    #[test]
    fn each_label_says_the_examples_task_seeds_and_scale() {
        for e in EXAMPLES {
            let view = ResultsView::from_json(e.committed_json().as_bytes()).unwrap();
            let r = &view.results;
            assert!(e.label.starts_with(&format!("Example: {}", view.task.name())), "{}", e.label);
            assert!(e.label.ends_with(&format!("({} seeds)", r.seeds.len())), "{}", e.label);
            let alpha = r.config.disturbance_scale;
            assert_eq!(e.label.contains(&format!("α = {alpha}")), alpha != 1.0, "{}", e.label);
            let in_sample = r.config.sigma_estimate == tawdi::alg1::SigmaEstimate::InSample;
            assert_eq!(e.label.contains("Σ estimated in sample"), in_sample, "{}", e.label);
        }
    }

    #[test]
    fn the_examples_are_the_committed_folders() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/results");
        let mut folders: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.path().join("results.json").is_file())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        folders.sort();
        let mut names: Vec<&str> = EXAMPLES.iter().map(|e| e.name).collect();
        names.sort();
        assert_eq!(names, folders, "every committed reproduction is an example, and only those");
    }
}
