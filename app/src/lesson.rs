//! The guided lesson: the paper's Fig. 1 as a sequence of steps.
//!
//! Each step sets one configuration for the student (runnable with one
//! button), says in two or three sentences what it is about and what to
//! look at, and, once its run has finished, says what the run showed, from
//! the run's own numbers ([`Numbers`]): a claim the run does not support is
//! not made, the step says what the run did show instead.
//!
//! Steps (a)–(c) are Fig. 1 (a)–(c) on the reaching task; each adds one
//! method to the same seed, so the earlier methods stay in the plots for
//! comparison. Step (d) is the same contrast on the excavation task, step
//! (e) hands over the sandbox.

use serde::Serialize;
use tawdi::alg1::IterationRecord;
use tawdi::{Dataset, DemonstratorRole, Method, TaskKind, Trajectory};

use crate::settings::RunConfig;

/// One step of the lesson.
pub struct Step {
    /// What a link names (`#lesson=N` uses the index, 1-based).
    pub title: &'static str,
    /// Two or three sentences: the idea of the step.
    pub text: &'static str,
    /// What to look at once it has run.
    pub look: &'static str,
    /// The run this step sets up (`None`: the sandbox, nothing is set).
    pub run: Option<StepRun>,
}

/// The configuration of a step's run.
#[derive(Clone, Copy, Debug)]
pub struct StepRun {
    pub task: TaskKind,
    /// The methods run side by side; the last one is the one the step is
    /// about (the scene shows it).
    pub methods: &'static [Method],
    pub iterations: usize,
    pub epochs: usize,
    pub seed: u64,
}

impl StepRun {
    /// The run configuration: the task's defaults (β, σ, E) with this step's
    /// methods, K, epochs and seed.
    pub fn config(&self) -> RunConfig {
        let focus = *self.methods.last().expect("a step runs at least one method");
        RunConfig {
            method: focus,
            seed: self.seed,
            compare: self.methods.len() > 1,
            compare_methods: if self.methods.len() > 1 { self.methods.to_vec() } else { Vec::new() },
            ..RunConfig::for_task(self.task)
                .with(&tawdi::parameter::ITERATIONS, self.iterations)
                .with(&tawdi::parameter::EPOCHS, self.epochs)
        }
    }
}

pub const STEPS: [Step; 5] = [
    Step {
        title: "(a) Copying demonstrations: errors compound",
        text: "Behaviour cloning (BC°) copies every demonstration, the optimal one (green, straight to the goal) \
               and the sub-optimal one (orange, aiming off to the side). The plant is unstable sideways, and the \
               demonstrations only ever visited a thin band of states, so a small error of the copy takes the \
               policy where no demonstration went, and nothing there tells it how to come back.",
        look: "the blue test paths against the green and orange demonstrations, and how far from the goal the tests end.",
        run: Some(StepRun {
            task: TaskKind::Reaching,
            methods: &[Method::BcAll],
            iterations: 10,
            epochs: 100,
            seed: 1,
        }),
    },
    Step {
        title: "(b) Noise teaches recovery, but copies the sub-optimal demonstrator too",
        text: "DART° injects noise N(0, Σ) into the demonstrator's actions while it demonstrates, so the \
               demonstrations show how to recover from errors (the red ellipses around the white arrow are Σ). \
               But it copies both demonstrators equally, so it learns the sub-optimal aim as well, and Σ, \
               estimated from how far the policy disagrees with the demonstrators, grows with their disagreement.",
        look: "the tr Σ plot (DART°, blue) and where the tests end compared with BC°.",
        run: Some(StepRun {
            task: TaskKind::Reaching,
            methods: &[Method::BcAll, Method::DartAll],
            iterations: 10,
            epochs: 100,
            seed: 1,
        }),
    },
    Step {
        title: "(c) TAW-DI: weighted by achievement, robust and optimal",
        text: "TAW-DI keeps the noise, but weights every demonstration by its task achievement, exp(R/β): the \
               sub-optimal demonstrations fade (see the weights plot), the policy follows the optimal one, and Σ \
               is estimated from the well-weighted demonstrations only.",
        look: "the weights plot (orange bars shrink), tr Σ of TAW-DI against DART°, and the final distance of all three.",
        run: Some(StepRun {
            task: TaskKind::Reaching,
            methods: &[Method::BcAll, Method::DartAll, Method::TawDi],
            iterations: 10,
            epochs: 100,
            seed: 1,
        }),
    },
    Step {
        title: "(d) The same contrast on the real task: excavation",
        text: "The paper's experiment: strip soil with three scoops. The optimal demonstrator digs about 1 m deep, \
               the sub-optimal one 0.3 m; achievement R is the soil mass in the bin. A run takes a while (the \
               soil is simulated); fast-forward helps.",
        look: "the achievement plot of the three methods, the tr Σ plot, and the depth of the test cuts \
               (red dashes: the dangerous depth).",
        run: Some(StepRun {
            task: TaskKind::Excavation,
            methods: &[Method::BcAll, Method::DartAll, Method::TawDi],
            iterations: 3,
            epochs: 30,
            seed: 1,
        }),
    },
    Step {
        title: "(e) Your turn: the sandbox",
        text: "Every control is yours now (below): all seven methods (tick compare methods in the top bar), β \
               (how sharply achievement weights), σ (how varied the demonstrations are), K, the seed, and your \
               own demonstration (Demonstrate). Try a small β, a large σ, or a demonstration of your own that \
               cuts a corner.",
        look: "whatever you change: one thing at a time, on the same seed.",
        run: None,
    },
];

/// The numbers of one method's finished run that a step's text refers to.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Numbers {
    pub method: String,
    /// Mean test achievement of the final policy (reaching: −distance, m;
    /// excavation: kg in the bin).
    pub final_achievement: f64,
    /// The worst of those tests.
    pub worst_achievement: f64,
    /// Mean achievement of the optimal / sub-optimal demonstrations collected.
    pub optimal_demo: f64,
    pub sub_optimal_demo: f64,
    /// tr Σ_k of the first iteration with a disturbance (k = 1) and of the
    /// last one.
    pub sigma_first: f64,
    pub sigma_last: f64,
    /// The task's headline measurement ([`tawdi::task::Headline`]) of the
    /// final tests, mean: reaching the sideways offset |y| (m), excavation
    /// the deepest cut (m).
    pub final_offset: f64,
    /// Share of the final tests past the task's limit
    /// ([`tawdi::TaskInfo::limit`]: the excavation's dangerous depth).
    pub violation_rate: Option<f64>,
    /// Share of the final policy update's weight on sub-optimal demonstrations.
    pub sub_optimal_weight: f64,
}

/// The run a lesson step sets: its own, or for the sandbox step (no run of
/// its own) `current` with one method (ticking *compare methods* then
/// compares all seven).
pub fn step_config(step: usize, current: &RunConfig) -> RunConfig {
    match STEPS[step].run {
        Some(run) => run.config(),
        None => RunConfig { compare: false, compare_methods: Vec::new(), ..current.clone() },
    }
}

fn mean(xs: impl IntoIterator<Item = f64>) -> f64 {
    let (s, n) = xs.into_iter().fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

/// The numbers of a finished run, from its records, its data set and its
/// final tests (the core's `RunRecord` holds the same three).
pub fn numbers(
    task: TaskKind,
    method: Method,
    history: &[IterationRecord],
    dataset: &Dataset,
    last_tests: &[Trajectory],
) -> Option<Numbers> {
    let last = history.last()?;
    let demo = |name: &str| {
        mean(dataset.trajectories.iter().filter(|t| t.header.demonstrator == name).map(Trajectory::achievement))
    };
    let info = task.info();
    Some(Numbers {
        method: method.name().to_string(),
        final_achievement: mean(last.test_achievements.iter().copied()),
        worst_achievement: last.test_achievements.iter().copied().fold(f64::INFINITY, f64::min),
        optimal_demo: demo(DemonstratorRole::Optimal.name()),
        sub_optimal_demo: demo(DemonstratorRole::SubOptimal.name()),
        sigma_first: history.get(1).map_or(0.0, |r| r.sigma_trace),
        sigma_last: last.sigma_trace,
        final_offset: mean(last_tests.iter().filter_map(info.headline.of)),
        violation_rate: info.limit().and_then(|(indicator, _, _)| crate::plots::metric_rate(last, indicator.key)),
        sub_optimal_weight: tawdi::weighting::weight_share(
            &dataset.trajectories,
            &last.policy_weights,
            DemonstratorRole::SubOptimal.name(),
        ),
    })
}

/// What a finished step's run showed, in sentences made from its numbers.
/// `all` holds the numbers of every method of the run, the step's own last.
pub fn verdict(step: usize, all: &[Numbers]) -> Vec<String> {
    let Some(me) = all.last() else { return Vec::new() };
    let find = |name: &str| all.iter().find(|n| n.method == name);
    let mut out = Vec::new();
    match step {
        0 => {
            let d = -me.final_achievement;
            let opt = -me.optimal_demo;
            out.push(format!(
                "Your BC° run ended {d:.2} m from the goal on average (worst test {:.2} m), {:.2} m off to the side; \
                 the optimal demonstrations it copied ended {opt:.3} m from it.",
                -me.worst_achievement, me.final_offset
            ));
            if d > 3.0 * opt.max(0.01) {
                out.push(format!(
                    "That is {:.0}× the optimal demonstrator's distance: the small errors of the copy compounded.",
                    d / opt.max(1e-6)
                ));
            } else {
                out.push(
                    "This run did not show compounding error: the copy ended about as close as the optimal \
                     demonstrations. Try another seed."
                        .into(),
                );
            }
        }
        1 => {
            let d = -me.final_achievement;
            if let Some(bc) = find(Method::BcAll.name()) {
                let b = -bc.final_achievement;
                let how = if d < 0.8 * b {
                    "closer: the noise taught it to recover"
                } else if d <= 1.25 * b {
                    "about as far: the noise alone did not bring it closer"
                } else {
                    "further away"
                };
                out.push(format!("Your DART° run ended {d:.2} m from the goal, BC° {b:.2} m: {how}."));
            } else {
                out.push(format!("Your DART° run ended {d:.2} m from the goal."));
            }
            out.push(format!(
                "The sub-optimal demonstrations carry {:.0} % of the weight in its last update (they are half the data).",
                100.0 * me.sub_optimal_weight
            ));
            let grew = me.sigma_last > 1.5 * me.sigma_first && me.sigma_last > 0.0;
            out.push(format!(
                "tr Σ went from {:.4} at k = 1 to {:.4} at the last iteration{}",
                me.sigma_first,
                me.sigma_last,
                if grew {
                    format!(
                        ": it grew {:.1}× while the policy was fitted to both demonstrators at once.",
                        me.sigma_last / me.sigma_first.max(1e-12)
                    )
                } else {
                    ": in this run it did not grow.".to_string()
                }
            ));
            out.push(format!(
                "Its tests end {:.2} m to the side on average (the optimal demonstrator aims on the axis, the \
                 sub-optimal one 0.25 m off it).",
                me.final_offset
            ));
        }
        2 => {
            let d = -me.final_achievement;
            let others: Vec<String> =
                all[..all.len() - 1].iter().map(|n| format!("{} {:.2} m", n.method, -n.final_achievement)).collect();
            out.push(format!(
                "Your TAW-DI run ended {d:.3} m from the goal ({}); the optimal demonstrations ended {:.3} m from it.",
                others.join(", "),
                -me.optimal_demo
            ));
            let best = all.iter().all(|n| n.final_achievement <= me.final_achievement);
            out.push(if best {
                "TAW-DI ended closest of the three.".into()
            } else {
                "In this run TAW-DI was not the closest of the three.".into()
            });
            out.push(format!(
                "The sub-optimal demonstrations carry {:.1} % of its weight in the last update.",
                100.0 * me.sub_optimal_weight
            ));
            if let Some(dart) = find(Method::DartAll.name()) {
                out.push(format!(
                    "tr Σ at the last iteration: TAW-DI {:.4}, DART° {:.4}{}",
                    me.sigma_last,
                    dart.sigma_last,
                    if me.sigma_last < dart.sigma_last {
                        ": weighting kept the noise small."
                    } else {
                        ": here TAW-DI's noise was not the smaller one."
                    }
                ));
            }
        }
        3 => {
            let mut ranked: Vec<&Numbers> = all.iter().collect();
            ranked.sort_by(|a, b| b.final_achievement.total_cmp(&a.final_achievement));
            let list: Vec<String> = ranked
                .iter()
                .map(|n| {
                    format!(
                        "{} {:.0} kg (deepest cut {:.2} m, {:.0} % of tests too deep)",
                        n.method,
                        n.final_achievement,
                        n.final_offset,
                        100.0 * n.violation_rate.unwrap_or(0.0)
                    )
                })
                .collect();
            out.push(format!(
                "Final policies, best first: {}. The optimal demonstrations moved {:.0} kg, the sub-optimal {:.0} kg.",
                list.join("; "),
                me.optimal_demo,
                me.sub_optimal_demo
            ));
            out.push(if ranked[0].method == me.method {
                "TAW-DI moved the most soil, as in the paper.".into()
            } else {
                format!("In this short run TAW-DI did not move the most soil ({} did).", ranked[0].method)
            });
            if me.violation_rate.unwrap_or(0.0) > 0.0 {
                out.push(format!(
                    "But {:.0} % of TAW-DI's tests cut deeper than the dangerous 1.5 m: more soil, not yet safely. \
                     Three iterations is a short run; the paper uses ten.",
                    100.0 * me.violation_rate.unwrap_or(0.0)
                ));
            }
        }
        _ => {}
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runner::{Runner, Status};
    use web_time::{Duration, Instant};

    fn finished(config: RunConfig) -> Runner {
        let mut runner = Runner::new(config);
        runner.run();
        while runner.status == Status::Running {
            runner.advance(Duration::from_millis(100), 1000, true);
        }
        runner
    }

    fn reaching_numbers(method: &str, final_distance: f64, sigma: (f64, f64), sub_weight: f64) -> Numbers {
        Numbers {
            method: method.into(),
            final_achievement: -final_distance,
            worst_achievement: -final_distance * 1.5,
            optimal_demo: -0.012,
            sub_optimal_demo: -0.28,
            sigma_first: sigma.0,
            sigma_last: sigma.1,
            final_offset: 0.1,
            violation_rate: None,
            sub_optimal_weight: sub_weight,
        }
    }

    #[test]
    fn every_step_but_the_last_has_one_run_whose_focus_is_the_step_method() {
        let focus: Vec<Option<Method>> = STEPS.iter().map(|s| s.run.map(|r| r.config().method)).collect();
        assert_eq!(focus, [Some(Method::BcAll), Some(Method::DartAll), Some(Method::TawDi), Some(Method::TawDi), None]);
        for step in STEPS.iter().filter_map(|s| s.run) {
            let c = step.config();
            assert_eq!(c.methods(), step.methods.to_vec(), "the run trains exactly the step's methods");
            // The task's defaults, so that the step is the paper's setting.
            let d = RunConfig::for_task(step.task);
            for p in
                [&tawdi::parameter::EPISODES, &tawdi::parameter::TEMPERATURE, &tawdi::parameter::DEMONSTRATION_NOISE]
            {
                assert_eq!(c.get(p), d.get(p), "{p}");
            }
        }
    }

    #[test]
    fn verdicts_say_what_the_numbers_show_not_what_the_paper_expects() {
        // (a): compounding error is claimed only when the copy is clearly worse.
        let bad = verdict(0, &[reaching_numbers("BC°", 0.4, (0.0, 0.0), 0.5)]);
        assert!(bad[0].contains("0.40 m from the goal"), "{bad:?}");
        assert!(bad[1].contains("compounded"), "{bad:?}");
        let good = verdict(0, &[reaching_numbers("BC°", 0.013, (0.0, 0.0), 0.5)]);
        assert!(good[1].contains("did not show compounding error"), "{good:?}");

        // (b): Σ "grew" only if it did; DART° compared with this run's BC°.
        let bc = reaching_numbers("BC°", 0.13, (0.0, 0.0), 0.5);
        let grew = verdict(1, &[bc.clone(), reaching_numbers("DART°", 0.12, (0.002, 0.012), 0.5)]);
        assert!(grew[0].contains("DART° run ended 0.12 m") && grew[0].contains("BC° 0.13 m"), "{grew:?}");
        assert!(grew[0].contains("about as far"), "{grew:?}");
        assert!(grew[2].contains("grew 6.0×"), "{grew:?}");
        let flat = verdict(1, &[bc.clone(), reaching_numbers("DART°", 0.05, (0.002, 0.002), 0.5)]);
        assert!(flat[0].contains("closer") && flat[2].contains("did not grow"), "{flat:?}");

        // (c): "closest" and "smaller noise" only when true.
        let dart = reaching_numbers("DART°", 0.12, (0.002, 0.012), 0.5);
        let win = verdict(2, &[bc.clone(), dart.clone(), reaching_numbers("TAW-DI", 0.04, (0.0005, 0.0001), 0.01)]);
        assert!(win[1].contains("closest") && win[3].contains("kept the noise small"), "{win:?}");
        let lose = verdict(2, &[bc, dart, reaching_numbers("TAW-DI", 0.3, (0.0005, 0.02), 0.01)]);
        assert!(lose[1].contains("not the closest") && lose[3].contains("not the smaller"), "{lose:?}");
    }

    /// Step (a) through the real UI code, headless: its reported numbers are
    /// those of the core's `alg1::run` on the same configuration, and its
    /// verdict quotes them.
    #[test]
    fn step_a_reports_the_cores_numbers() {
        let step = STEPS[0].run.unwrap();
        let mut app =
            crate::TawdiApp::with_settings(crate::settings::Settings { fast_forward: true, ..Default::default() });
        let ctx = eframe::egui::Context::default();
        let frame = |app: &mut crate::TawdiApp| {
            let input = eframe::egui::RawInput {
                screen_rect: Some(eframe::egui::Rect::from_min_size(
                    eframe::egui::Pos2::ZERO,
                    eframe::egui::vec2(1400.0, 860.0),
                )),
                ..Default::default()
            };
            ctx.run_ui(input, |ui| app.frame_ui(ui)).textures_delta.clear(); // no renderer here
        };
        frame(&mut app);
        // The first visit opens the lesson at step (a), with its configuration.
        let status: serde_json::Value = serde_json::from_str(&app.status_json()).unwrap();
        assert_eq!(status["lesson"]["shown"], true);
        assert_eq!(status["lesson"]["step"], 1);
        assert_eq!(status["lesson"]["is_step_config"], true);
        assert!(status["lesson"]["numbers"].is_null());
        app.run_lesson_step();
        let mut frames = 0;
        while app.lesson_result().is_none() && frames < 100_000 {
            frame(&mut app);
            frames += 1;
        }
        let (numbers, verdict) = app.lesson_result().expect("step (a) finishes");

        let config = step.config();
        let view = crate::tasks::view_for(config.task);
        let mut scenario = view.scenario(Some(config.support_noise()));
        let mc = config.method_config();
        let core = tawdi::alg1::run(&mut scenario, Method::BcAll, &mc, config.seed);
        let expected = super::numbers(config.task, Method::BcAll, &core.iterations, &core.dataset, &core.last_tests);
        assert_eq!(numbers, vec![expected.clone().unwrap()]);
        let d = format!("{:.2} m from the goal", -expected.unwrap().final_achievement);
        assert!(verdict[0].contains(&d), "{verdict:?} should quote {d}");
    }

    /// Prints the numbers of every step's run and how long it takes natively.
    /// `cargo test -p tawdi-app --release -- --ignored --nocapture lesson_numbers`
    #[test]
    #[ignore = "a measurement, not a check"]
    fn lesson_numbers() {
        for (i, step) in STEPS.iter().enumerate() {
            let Some(run) = step.run else { continue };
            let t = Instant::now();
            let runner = finished(run.config());
            println!("step {}: {:.1} s", i + 1, t.elapsed().as_secs_f64());
            for s in &runner.sessions {
                let n = numbers(
                    run.task,
                    s.learner().method(),
                    s.learner().history(),
                    s.learner().dataset(),
                    &s.last_tests,
                );
                println!("  {n:?}");
                let sig: Vec<String> = s.learner().history().iter().map(|r| format!("{:.4}", r.sigma_trace)).collect();
                let r: Vec<String> = s
                    .learner()
                    .history()
                    .iter()
                    .map(|r| format!("{:.3}", mean(r.test_achievements.iter().copied())))
                    .collect();
                println!("    Σ {}  R {}", sig.join(" "), r.join(" "));
            }
        }
    }
}
