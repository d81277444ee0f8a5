//! Importing and exporting files: the focused run's data set (JSON Lines)
//! and policy (safetensors), and data sets or policies of the same task
//! loaded into the run. Every outcome is a [`Notice`] for the student; a
//! file that does not fit changes nothing.

use tawdi::alg1::{EpisodeKind, EpisodeSeeds, run_episode};
use tawdi::disturbance::Disturbance;
use tawdi::{Dataset, Policy};

use crate::notice::Notice;
use crate::platform;
use crate::runner::Runner;
use crate::settings::ascii_method_name;
use crate::tasks::view_for;

/// Load `bytes` (a file called `name`) into the run: a policy goes into the
/// focused session (after a test rollout), a data set's trajectories join
/// every session's data. Anything that does not fit the run's task is
/// refused with a reason.
pub fn import(runner: &mut Runner, name: &str, bytes: &[u8]) -> Notice {
    let looks_like_policy = name.ends_with(".safetensors") || bytes.first() != Some(&b'{');
    if looks_like_policy { import_policy(runner, name, bytes) } else { import_dataset(runner, name, bytes) }
}

fn import_policy(runner: &mut Runner, name: &str, bytes: &[u8]) -> Notice {
    let task = runner.config.task;
    let info = task.info();
    let (od, ad) = (info.obs_dim, info.action_dim);
    match Policy::from_safetensors(bytes) {
        Ok(p) if p.obs_dim() == od && p.action_dim() == ad => {
            let mut scenario = view_for(task).scenario(None);
            let seeds = EpisodeSeeds::test(runner.config.seed, 0, 0);
            let zero = Disturbance::zero(ad);
            let tau = run_episode(EpisodeKind::Test, scenario.task.as_mut(), None, Some(&p), &zero, seeds);
            // The sizes were checked above, so the learner takes it.
            runner.install_policy(runner.focus, p, vec![tau.clone()]);
            Notice::Info(format!("Loaded policy {name}: a test rollout scores R = {:.3}.", tau.achievement()))
        }
        Ok(p) => Notice::Error(format!(
            "{name} is a policy for {}→{} dimensions, but {} needs {od}→{ad}; nothing changed.",
            p.obs_dim(),
            p.action_dim(),
            task.name()
        )),
        Err(e) => Notice::Error(format!("{name} is not a tawdi policy ({e}); nothing changed.")),
    }
}

fn import_dataset(runner: &mut Runner, name: &str, bytes: &[u8]) -> Notice {
    let task = runner.config.task;
    let info = task.info();
    let (od, ad) = (info.obs_dim, info.action_dim);
    let ds = match Dataset::from_jsonl(bytes) {
        Ok(ds) if ds.is_empty() => return Notice::Error(format!("{name} holds no trajectory; nothing changed.")),
        Ok(ds) => ds,
        Err(e) => return Notice::Error(format!("{name} is not a tawdi data set ({e}); nothing changed.")),
    };
    if let Some(t) = ds
        .trajectories
        .iter()
        .find(|t| t.header.task != task.name() || t.header.obs_dim != od || t.header.action_dim != ad)
    {
        return Notice::Error(format!(
            "{name} holds {} trajectories, not {}; nothing changed.",
            t.header.task,
            task.name()
        ));
    }
    for tau in &ds.trajectories {
        runner.add_external_trajectory(tau);
    }
    Notice::Info(format!("Added {} trajectories from {name} to the data set.", ds.len()))
}

/// `tawdi-reaching-taw-di-seed1.jsonl`: the focused run's file name.
fn file_name(runner: &Runner, extension: &str) -> String {
    let learner = runner.focused().learner();
    format!(
        "tawdi-{}-{}-seed{}.{extension}",
        runner.config.task.name(),
        ascii_method_name(learner.method()),
        learner.seed()
    )
}

/// Save (natively) or download (on the web) the focused run's data set.
pub fn export_dataset(runner: &Runner) -> Notice {
    let name = file_name(runner, "jsonl");
    let saved = match runner.focused().learner().dataset().to_jsonl() {
        Ok(text) => platform::save_file(&name, text.as_bytes(), "application/jsonl").map_err(|e| e.to_string()),
        Err(e) => Err(e.to_string()),
    };
    saved_notice(saved)
}

/// Save or download the focused run's policy.
pub fn export_policy(runner: &Runner) -> Notice {
    let Some(policy) = runner.focused().learner().policy() else {
        return Notice::Error("No policy yet: run at least one iteration first.".into());
    };
    let name = file_name(runner, "safetensors");
    saved_notice(
        platform::save_file(&name, &policy.to_safetensors(), "application/octet-stream").map_err(|e| e.to_string()),
    )
}

fn saved_notice(saved: Result<String, String>) -> Notice {
    match saved {
        Ok(m) => Notice::Info(m),
        Err(e) => Notice::Error(format!("export failed: {e}")),
    }
}

/// Natively: the bytes of the file at the typed `path`, or why not.
pub fn read_path(path: &str) -> Result<Vec<u8>, Notice> {
    std::fs::read(path).map_err(|e| Notice::Error(format!("reading {path}: {e}")))
}

/// Natively: read the file at the typed `path` and import it.
pub fn import_path(runner: &mut Runner, path: &str) -> Notice {
    match read_path(path) {
        Ok(bytes) => import(runner, path, &bytes),
        Err(notice) => notice,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::settings::RunConfig;

    fn runner() -> Runner {
        Runner::new(RunConfig {
            seed: 4,
            ..RunConfig::default().with(&tawdi::parameter::ITERATIONS, 1).with(&tawdi::parameter::EPOCHS, 2)
        })
    }

    #[test]
    fn export_file_names_say_the_task_the_method_and_the_seed() {
        assert_eq!(file_name(&runner(), "jsonl"), "tawdi-reaching-taw-di-seed4.jsonl");
    }

    #[test]
    fn a_policy_export_before_any_iteration_is_refused() {
        assert_eq!(export_policy(&runner()), Notice::Error("No policy yet: run at least one iteration first.".into()));
    }

    #[test]
    fn an_unreadable_path_is_an_error_and_changes_nothing() {
        let mut r = runner();
        let notice = import_path(&mut r, "/nonexistent/tawdi.jsonl");
        assert!(notice.is_error() && notice.text().starts_with("reading /nonexistent/tawdi.jsonl: "), "{notice}");
        assert!(r.focused().learner().dataset().is_empty());
    }
}
