//! The report's four plots, from the results and the runs.
//!
//! `achievement.svg` (test achievement per iteration of TAW-DI, TAW-BC,
//! DART°, BC°, DAgger with the demonstrators' levels), `convergence.svg`
//! (weighting all demonstrations vs the optimal ones only),
//! `disturbance.svg` (tr Σ_k) and `trajectories.svg` (the last iteration's
//! demonstrations of the first seed, drawn in the task's plane:
//! [`tawdi::task::TaskInfo::plane`]). Colours and dashes are the app's
//! (`tawdi::palette`).

use tawdi::alg1::Method;
use tawdi::experiment::Results;
use tawdi::{DemonstratorRole, TaskKind};

use crate::protocol::JobOutput;

use crate::svg::{HLine, Path, Series, line_plot, xy_plot};

/// The plots' file names, in the order [`plots`] returns them.
pub const FILES: [&str; 4] = ["achievement.svg", "convergence.svg", "disturbance.svg", "trajectories.svg"];

/// The method's colour, the same as in the app (`tawdi::palette`).
fn color_of(m: Method) -> &'static str {
    tawdi::palette::of(m).hex
}

/// One line per method present in `results`, of the series `pick` selects.
fn series<'a>(
    results: &'a Results,
    methods: &[Method],
    pick: impl Fn(&'a tawdi::experiment::MethodResults) -> &'a tawdi::experiment::SeriesSummary,
) -> Vec<Series<'a>> {
    methods
        .iter()
        .filter_map(|m| {
            results.method(*m).map(|r| Series {
                name: m.name(),
                color: color_of(*m),
                dash: tawdi::palette::of(*m).dash.svg_dasharray(),
                mean: &pick(r).mean,
                band: Some(&pick(r).ci95),
            })
        })
        .collect()
}

/// The methods whose first-seed demonstrations `trajectories.svg` draws.
pub const TRAJECTORY_METHODS: [Method; 3] = [Method::BcAll, Method::DartAll, Method::TawDi];

/// The four plots as `(file name, SVG)`, in the order of [`FILES`].
/// `outputs` supply the trajectories (the first seed's, of
/// [`TRAJECTORY_METHODS`]); `task` the plane they are drawn in.
pub fn plots(task: TaskKind, results: &Results, outputs: &[JobOutput]) -> Vec<(&'static str, String)> {
    let name = task.name();
    let mut hlines = Vec::new();
    if let Some(s) = results.demonstrators.get(DemonstratorRole::Optimal.name()) {
        hlines.push(HLine { name: "optimal demo", color: "black", y: s.mean });
    }
    if let Some(s) = results.demonstrators.get(DemonstratorRole::SubOptimal.name()) {
        hlines.push(HLine { name: "sub-optimal demo", color: "#999", y: s.mean });
    }
    let achievement_plot = |title: &str, methods: &[Method]| -> String {
        let series = series(results, methods, |r| &r.achievement);
        line_plot(title, "iteration k", "test task achievement R", &series, &hlines)
    };
    let achievement = achievement_plot(
        &format!("{name}: test performance (mean, 95% CI over seeds)"),
        &[Method::TawDi, Method::TawBc, Method::DartAll, Method::BcAll, Method::Dagger],
    );
    let convergence = achievement_plot(
        &format!("{name}: weighting all demos vs optimal-only"),
        &[Method::TawDi, Method::TawBc, Method::DartStar, Method::BcStar],
    );
    let noise = series(results, &[Method::TawDi, Method::DartAll, Method::DartStar], |r| &r.disturbance_trace);
    let disturbance = line_plot(&format!("{name}: disturbance level"), "iteration k", "tr(Σ_k)", &noise, &[]);

    // Last iteration's demonstrations of the first seed, per method.
    let plane = task.info().plane;
    let seed0 = results.seeds.first().copied().unwrap_or(0);
    let mut paths_store: Vec<(Method, String, Vec<[f64; 2]>)> = Vec::new();
    for m in TRAJECTORY_METHODS {
        let Some(o) = outputs.iter().find(|o| o.job.method == m && o.job.seed == seed0) else { continue };
        for p in &o.paths {
            paths_store.push((m, format!("{} ({})", m.name(), p.demonstrator), p.points.clone()));
        }
    }
    let paths: Vec<Path<'_>> = paths_store
        .iter()
        .map(|(m, name, pts)| Path { name: name.as_str(), color: color_of(*m), points: pts })
        .collect();
    let trajectories = xy_plot(
        &format!("{name}: last iteration's demonstrations (seed {seed0})"),
        plane.x_label,
        plane.y_label,
        &paths,
        &plane.marks,
    );
    let [a, c, d, t] = FILES;
    vec![(a, achievement), (c, convergence), (d, disturbance), (t, trajectories)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{Overrides, Protocol};
    use tawdi::parameter::{EPOCHS, ITERATIONS, TESTS};

    #[test]
    fn four_plots_with_the_tasks_plane_and_the_methods_present() {
        let o = Overrides::new().with(&ITERATIONS, 2).with(&EPOCHS, 1).with(&TESTS, 1);
        let p = Protocol::new(TaskKind::Reaching, &o, vec![Method::TawDi, Method::BcStar], vec![0]).unwrap();
        let runs: Vec<JobOutput> = p.jobs().into_iter().map(|j| p.run_output(j)).collect();
        let results = p.results(&runs);
        let plots = plots(TaskKind::Reaching, &results, &runs);
        let names: Vec<&str> = plots.iter().map(|(n, _)| *n).collect();
        assert_eq!(names, FILES);
        let svg = |n: &str| &plots.iter().find(|(f, _)| *f == n).unwrap().1;
        assert!(svg("achievement.svg").contains(">TAW-DI</text>") && !svg("achievement.svg").contains(">BC*</text>"));
        assert!(
            svg("convergence.svg").contains(">BC*</text>") && svg("convergence.svg").contains(">optimal demo</text>")
        );
        assert!(svg("disturbance.svg").contains("tr(Σ_k)"));
        let t = svg("trajectories.svg");
        assert!(t.contains(">x (m)</text>") && t.contains(">goal</text>") && t.contains(">start</text>"), "{t}");
        assert!(t.contains("TAW-DI (optimal)") || t.contains("TAW-DI (sub_optimal)"), "{t}");
        assert!(plots.iter().all(|(_, s)| s.starts_with("<svg") && s.ends_with("</svg>\n") && !s.contains("NaN")));
    }
}
