//! Wire ↔ domain for the simulation service (the shared types are in
//! `actuate_proto::convert`).

use actuate_proto::ServiceError;
use actuate_proto::common::v1 as common;
use actuate_proto::convert::{action_values, observation, step_info};
use actuate_proto::sim::v1 as pb;
use actuate_tasks::{BoxSpace, VecEnv};

/// The flat, env-major action vector of a Step request for `copies` copies.
pub fn flat_actions(
    actions: &[common::Action],
    copies: usize,
    space: &BoxSpace,
) -> Result<Vec<f32>, ServiceError> {
    if actions.len() != copies {
        return Err(ServiceError::bad_request(
            "actions",
            format!(
                "expected one action per copy ({copies}), got {}",
                actions.len()
            ),
        ));
    }
    let mut flat = Vec::with_capacity(copies * space.dim());
    for (i, a) in actions.iter().enumerate() {
        flat.extend_from_slice(action_values(a, space, &format!("actions[{i}]"))?);
    }
    Ok(flat)
}

/// What the last step of every copy returned.
pub fn step_response(envs: &VecEnv) -> pb::StepResponse {
    let mut out = pb::StepResponse::default();
    for (step, last) in envs.steps().zip(envs.final_observations()) {
        out.observations.push(observation(&step.obs));
        out.rewards.push(step.reward);
        out.terminated.push(step.terminated);
        out.truncated.push(step.truncated);
        out.infos.push(step_info(&step.info));
        out.final_observations
            .push(last.map(observation).unwrap_or_default());
    }
    out
}
