//! Human demonstrations: the student drives the task with the keyboard or a
//! gamepad while the current Σ is injected into their actions, exactly like a
//! scripted demonstrator; the finished episode is scored by its task
//! achievement and joins the data set.

use tawdi::TaskKind;
use tawdi::alg1::{Episode, EpisodeKind, EpisodeSeeds, Session};
use tawdi::dataset::Trajectory;
use tawdi::disturbance::Disturbance;
use tawdi::task::{Demonstrator, Scenario};

use crate::tasks::{Actor, HumanInput, Scene};

/// The name a human's demonstrations are recorded under.
pub const NAME: &str = "human";

/// The human as a [`Demonstrator`]: it returns whatever the sticks say.
#[derive(Clone, Debug, Default)]
pub struct HumanDemonstrator {
    pub action: Vec<f32>,
}

impl Demonstrator for HumanDemonstrator {
    fn name(&self) -> &str {
        NAME
    }
    fn reset(&mut self, _seed: u64, _obs: &[f32]) {}
    fn act(&mut self, _obs: &[f32], action: &mut [f32]) {
        for (a, h) in action.iter_mut().zip(self.action.iter().chain(std::iter::repeat(&0.0))) {
            *a = *h;
        }
    }
}

pub struct HumanDemo {
    pub kind: TaskKind,
    scenario: Scenario,
    demonstrator: HumanDemonstrator,
    episode: Option<Episode>,
    pub disturbance: Disturbance,
    /// Real time not yet simulated, seconds.
    backlog: f64,
}

impl HumanDemo {
    /// Start a demonstration on a fresh copy of the task, disturbed by the
    /// focused session's current Σ.
    pub fn start(kind: TaskKind, support_noise: f64, session: &Session, number: u64) -> Self {
        let view = crate::tasks::view_for(kind);
        let mut scenario = view.scenario(Some(support_noise));
        let disturbance = session.collection_disturbance();
        let mut demonstrator = HumanDemonstrator { action: vec![0.0; scenario.task.info().action_dim] };
        let k = session.learner().iteration();
        let seeds =
            EpisodeSeeds::collection(tawdi::rng::derive_seed(session.learner().seed(), "human", &[number]), k, 0);
        let episode = Episode::start(
            EpisodeKind::Demonstration,
            scenario.task.as_mut(),
            Some(&mut demonstrator),
            seeds,
            &disturbance.sigma,
        );
        Self { kind, scenario, demonstrator, episode: Some(episode), disturbance, backlog: 0.0 }
    }

    /// Advance by `dt_real` seconds of wall time with the human's input;
    /// returns the finished trajectory at the end of the episode.
    pub fn update(&mut self, dt_real: f64, input: &HumanInput) -> Option<Trajectory> {
        let view = crate::tasks::view_for(self.kind);
        let task = self.scenario.task.as_mut();
        self.demonstrator.action = view.human_action(task, input);
        self.backlog += dt_real.clamp(0.0, 0.25);
        let step_time = task.info().dt * view.human_slowdown();
        while self.backlog >= step_time {
            self.backlog -= step_time;
            let episode = self.episode.as_mut()?;
            if episode.step(task, Some(&mut self.demonstrator), None, &self.disturbance) {
                let episode = self.episode.take()?;
                return Some(episode.finish(task));
            }
        }
        None
    }

    /// The scene with the human's episode over the session's data.
    pub fn scene<'a>(&'a self, session: &'a Session) -> Scene<'a> {
        let mut scene = Scene::of_session(session);
        scene.task = self.scenario.task.as_ref();
        scene.current = self.episode.as_ref().map(|e| (&e.trajectory, Actor::Human));
        scene.sigma = self.disturbance.sigma.clone();
        scene
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_human_episode_joins_the_data_set_with_its_achievement() {
        let config = crate::settings::RunConfig::default();
        let runner = crate::runner::Runner::new(config.clone());
        let mut session = runner.sessions.into_iter().next().unwrap();
        let mut demo = HumanDemo::start(config.task, config.support_noise(), &session, 0);
        // Push right: the dot moves towards the goal.
        let input = HumanInput { axes: [1.0, 0.0, 0.0, 0.0] };
        let mut tau = None;
        for _ in 0..10_000 {
            if let Some(t) = demo.update(0.05, &input) {
                tau = Some(t);
                break;
            }
        }
        let tau = tau.expect("the episode ends");
        assert_eq!(tau.header.demonstrator, "human");
        assert_eq!(tau.len(), 60);
        assert!(tau.labels.chunks(2).all(|a| a[0] == 1.0));
        let before = session.learner().dataset().len();
        session.add_external_trajectory(tau.clone());
        assert_eq!(session.learner().dataset().len(), before + 1);
        assert_eq!(session.learner().dataset().trajectories.last().unwrap().achievement(), tau.achievement());
    }
}
