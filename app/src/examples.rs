//! The committed reproductions of `docs/results/`, bundled into the app so
//! that a student opens each with one click, on the web and natively alike
//! (one code path: no fetch, no file system). Since they record every
//! iteration of every seed (issue 30) they add about 5.2 MB to the wasm
//! module (about 0.6 MB gzip-compressed).

/// A bundled `results.json`.
#[derive(Clone, Copy, Debug)]
pub struct Example {
    /// Its folder in `docs/results/`.
    pub name: &'static str,
    /// The button's text.
    pub label: &'static str,
    pub json: &'static str,
}

pub const EXAMPLES: [Example; 5] = [
    Example {
        name: "reaching",
        label: "Example: reaching (10 seeds)",
        json: include_str!("../../docs/results/reaching/results.json"),
    },
    Example {
        name: "excavation",
        label: "Example: excavation (20 seeds)",
        json: include_str!("../../docs/results/excavation/results.json"),
    },
    Example {
        name: "excavation-in-sample",
        label: "Example: excavation, Σ estimated in sample (10 seeds)",
        json: include_str!("../../docs/results/excavation-in-sample/results.json"),
    },
    Example {
        name: "excavation-alpha2",
        label: "Example: excavation, α = 2 (10 seeds)",
        json: include_str!("../../docs/results/excavation-alpha2/results.json"),
    },
    Example {
        name: "excavation-alpha4",
        label: "Example: excavation, α = 4 (10 seeds)",
        json: include_str!("../../docs/results/excavation-alpha4/results.json"),
    },
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::results_view::ResultsView;

    #[test]
    fn each_label_says_the_examples_task_seeds_and_scale() {
        for e in EXAMPLES {
            let view = ResultsView::from_json(e.json.as_bytes()).unwrap();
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
