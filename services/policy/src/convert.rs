//! Wire ↔ domain for the policy service.

use actuate_proto::ServiceError;
use actuate_proto::policy::v1 as pb;
use actuate_rl::RlError;
use actuate_rl::checkpoint::Manifest;

/// A learning-crate error as the client sees it: the one mapping
/// ([`actuate_proto::error::rl_error`]), a bad key of the checkpoint's config named
/// `checkpoint.<key>`.
pub fn rl_error(error: RlError) -> ServiceError {
    actuate_proto::error::rl_error(error, "checkpoint")
}

/// What a loaded policy is.
pub fn policy_info(
    policy_id: &str,
    manifest: &Manifest,
    source: &crate::service::Source,
    spec: &actuate_tasks::EnvSpec,
) -> pb::PolicyInfo {
    pb::PolicyInfo {
        policy_id: policy_id.into(),
        checkpoint_id: source.checkpoint_id.unwrap_or(0),
        run_id: source.run_id.unwrap_or(0),
        path: source.path.display().to_string(),
        sha256: source.sha256.clone(),
        step: manifest.step,
        algorithm: manifest.algorithm.clone(),
        structure: match manifest.algorithm.as_str() {
            "sac" => manifest.config.sac.structure.name(),
            _ => manifest.config.ppo.structure.name(),
        }
        .into(),
        spec: Some(actuate_proto::convert::env_spec(spec)),
    }
}
