//! A trained policy read from a checkpoint: its networks and observation statistics, for
//! acting (the policy service, `actuate eval`) and evaluating on a scenario.

use std::path::Path;

use actuate_tasks::Scenario;

use crate::checkpoint::{self, Manifest};
use crate::error::{Result, RlError};
use crate::eval::{EvalReport, Moment, evaluate_env_watched};
use crate::learner::Learner;
use crate::train::{new_learner, restore, scenario_from_text};

/// A trained policy read from a checkpoint, for acting and evaluation.
pub struct Policy {
    /// The manifest.
    pub manifest: Manifest,
    /// The learner with the checkpoint's weights and normalisation statistics.
    pub learner: Box<dyn Learner>,
    /// Whether evaluations act with samples of the policy's distribution, not its mean.
    sampled: bool,
}

impl Policy {
    /// Loads checkpoint `dir` (model only).
    pub fn load(dir: &Path) -> Result<Self> {
        let loaded = checkpoint::load(dir)?;
        let m = loaded.manifest;
        let scenario = scenario_from_text(m.task, &m.scenario_toml)?;
        let spec = scenario.build(0)?.spec().clone();
        checkpoint::check_contract(dir, &m, &spec)?;
        let mut learner = new_learner(&m.config, &scenario, &spec)?;
        restore(
            learner.as_mut(),
            &loaded.model,
            None,
            m.normalization.clone(),
        )
        .map_err(|e| RlError::checkpoint(dir, e))?;
        Ok(Self {
            manifest: m,
            learner,
            sampled: false,
        })
    }

    /// Makes the evaluations act with samples of the policy's distribution, drawn from
    /// `seed`, instead of its mean (the deterministic policy, the default): independent
    /// samples at every step, whatever noise process training explored with. Seed 002's runs
    /// used MushroomRL, whose `Core.evaluate` acts through `draw_action`, which samples its
    /// Gaussian policies (`GaussianTorchPolicy.draw_action_t`); the paper does not say
    /// otherwise.
    pub fn sample_actions(&mut self, seed: u64) {
        self.learner.reseed(seed);
        self.sampled = true;
    }

    /// Whether evaluations sample actions ([`Self::sample_actions`]).
    pub fn samples_actions(&self) -> bool {
        self.sampled
    }

    /// The scenario the policy was trained on.
    pub fn scenario(&self) -> Result<Scenario> {
        scenario_from_text(self.manifest.task, &self.manifest.scenario_toml)
    }

    /// Evaluates on `scenario` (refused when its spaces differ from the policy's).
    pub fn evaluate(
        &mut self,
        scenario: &Scenario,
        episodes: u64,
        seed: u64,
    ) -> Result<EvalReport> {
        self.evaluate_watched(scenario, episodes, seed, |_| Ok(()))
    }

    /// [`Self::evaluate`] with a hook after every reset and step ([`evaluate_watched`]).
    pub fn evaluate_watched(
        &mut self,
        scenario: &Scenario,
        episodes: u64,
        seed: u64,
        watch: impl FnMut(Moment<'_>) -> Result<()>,
    ) -> Result<EvalReport> {
        let env = scenario.build(seed)?;
        checkpoint::check_contract(Path::new("(policy)"), &self.manifest, env.spec())?;
        let deterministic = !self.sampled;
        evaluate_env_watched(
            self.learner.as_mut(),
            env,
            episodes,
            seed,
            deterministic,
            watch,
        )
    }
}
