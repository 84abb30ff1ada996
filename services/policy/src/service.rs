//! The tonic implementation of `actuate.policy.v1.Policy`.

use std::collections::HashMap;
use std::path::PathBuf;
use std::pin::Pin;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, RwLock};

use actuate_proto::convert::observation_from;
use actuate_proto::error::{checkpoint_error, store_error};
use actuate_proto::policy::v1 as pb;
use actuate_proto::policy::v1::load_policy_request::Source as PbSource;
use actuate_proto::policy::v1::policy_server::Policy as PolicyApi;
use actuate_proto::tonic::{Request, Response, Status, Streaming};
use actuate_proto::{ServiceError, ServiceErrorCode};
use actuate_rl::Policy;
use actuate_store::checkpoint_digest;
use actuate_tasks::{EnvSpec, Observation};
use tokio_stream::Stream;
use tokio_stream::wrappers::ReceiverStream;

use crate::Config;
use crate::batcher::Batcher;
use crate::convert::policy_info;

/// Where a loaded policy came from.
#[derive(Debug, Clone)]
pub struct Source {
    /// The store's checkpoint id, when loaded through the store.
    pub checkpoint_id: Option<i64>,
    /// Its run.
    pub run_id: Option<i64>,
    /// Its directory.
    pub path: PathBuf,
    /// sha256 of its files.
    pub sha256: String,
    /// The request's field it was named by (`checkpoint_id`, `path`, `latest_of_run`).
    pub field: &'static str,
}

struct Loaded {
    info: pb::PolicyInfo,
    spec: EnvSpec,
    batcher: Batcher,
}

struct Inner {
    config: Config,
    policies: RwLock<HashMap<String, Arc<Loaded>>>,
    next_id: AtomicU64,
}

/// The policy service; clones share the loaded policies.
#[derive(Clone)]
pub struct PolicyService {
    inner: Arc<Inner>,
}

impl PolicyService {
    /// A service with no policy loaded.
    pub fn new(config: Config) -> Self {
        Self {
            inner: Arc::new(Inner {
                config,
                policies: RwLock::new(HashMap::new()),
                next_id: AtomicU64::new(1),
            }),
        }
    }

    fn policy(&self, id: &str) -> Result<Arc<Loaded>, ServiceError> {
        self.inner
            .policies
            .read()
            .map_err(|e| ServiceError::internal_because("reading the loaded policies", e))?
            .get(id)
            .cloned()
            .ok_or_else(|| ServiceError::not_found("policy_id", "policy", id))
    }

    /// The checkpoint a load request names, verified.
    async fn source(&self, source: Option<PbSource>) -> Result<Source, ServiceError> {
        let store = || {
            self.inner.config.store.as_ref().ok_or_else(|| {
                ServiceError::new(
                    ServiceErrorCode::FailedPrecondition,
                    "this policy service has no records; load by path",
                )
            })
        };
        let field = match &source {
            Some(PbSource::LatestOfRun(_)) => "latest_of_run",
            _ => "checkpoint_id",
        };
        let checkpoint = match source {
            None => {
                return Err(ServiceError::bad_request(
                    "source",
                    "name a checkpoint_id, path or latest_of_run",
                ));
            }
            Some(PbSource::Path(path)) => {
                let path = PathBuf::from(path);
                // The message names no path, not even the caller's own (it may be logged
                // or shown where the server's layout should not be).
                let (sha256, _) = checkpoint_digest(&path).map_err(|e| {
                    tracing::info!(error = %e, "no checkpoint at the path asked for");
                    ServiceError::new(ServiceErrorCode::NotFound, "no checkpoint directory there")
                        .with_field("path")
                })?;
                return Ok(Source {
                    checkpoint_id: None,
                    run_id: None,
                    path,
                    sha256,
                    field: "path",
                });
            }
            Some(PbSource::CheckpointId(id)) => store()
                .map_err(|e| e.with_field("checkpoint_id"))?
                .get_checkpoint(id)
                .await
                .map_err(|e| store_error(e, "checkpoint_id"))?,
            Some(PbSource::LatestOfRun(run)) => {
                let store = store().map_err(|e| e.with_field("latest_of_run"))?;
                store
                    .get_run(run)
                    .await
                    .map_err(|e| store_error(e, "latest_of_run"))?;
                store
                    .latest_checkpoint(run)
                    .await
                    .map_err(|e| store_error(e, "latest_of_run"))?
                    .ok_or_else(|| {
                        ServiceError::new(
                            ServiceErrorCode::NotFound,
                            format!("run {run} has no checkpoint yet"),
                        )
                        .with_field("latest_of_run")
                    })?
            }
        };
        let data_dir = self.inner.config.data_dir.clone();
        let path = {
            let checkpoint = checkpoint.clone();
            tokio::task::spawn_blocking(move || checkpoint.verify(&data_dir))
                .await
                .map_err(|e| ServiceError::internal_because("hashing the checkpoint", e))?
                .map_err(|e| store_error(e, field))?
        };
        Ok(Source {
            checkpoint_id: Some(checkpoint.id),
            run_id: Some(checkpoint.run_id),
            path,
            sha256: checkpoint.sha256,
            field,
        })
    }

    /// The actions for `observations` from policy `id`, each checked against its space.
    async fn act_on(
        &self,
        id: &str,
        observations: Vec<actuate_proto::common::v1::Observation>,
    ) -> Result<Vec<Vec<f32>>, ServiceError> {
        let limit = self.inner.config.max_request_observations;
        if observations.is_empty() || observations.len() > limit {
            return Err(ServiceError::bad_request(
                "observations",
                format!("send 1 to {limit} observations, not {}", observations.len()),
            ));
        }
        let policy = self.policy(id)?;
        let space = &policy.spec.observation;
        let domain: Vec<Observation> = observations
            .into_iter()
            .enumerate()
            .map(|(i, o)| observation_from(o, space, &format!("observations[{i}]")))
            .collect::<Result<_, _>>()?;
        policy.batcher.act(domain).await
    }
}

type ControlStream = Pin<Box<dyn Stream<Item = Result<pb::ControlResponse, Status>> + Send>>;

#[actuate_proto::tonic::async_trait]
impl PolicyApi for PolicyService {
    async fn load_policy(
        &self,
        request: Request<pb::LoadPolicyRequest>,
    ) -> Result<Response<pb::LoadPolicyResponse>, Status> {
        let source_request = request.into_inner().source;
        let replaces_run = match source_request {
            Some(PbSource::LatestOfRun(run)) => Some(run),
            _ => None,
        };
        let config = &self.inner.config;
        let loaded_now = self.inner.policies.read().map(|p| p.len()).unwrap_or(0);
        if replaces_run.is_none() && loaded_now >= config.max_policies {
            return Err(ServiceError::new(
                ServiceErrorCode::ResourceExhausted,
                format!(
                    "{} policies are loaded, the limit; unload one first",
                    config.max_policies
                ),
            )
            .into());
        }
        let source = self.source(source_request).await?;
        let id = format!(
            "policy-{}",
            self.inner.next_id.fetch_add(1, Ordering::Relaxed)
        );
        let max_batch = config.max_batch;
        let loaded = {
            let (id, source) = (id.clone(), source.clone());
            tokio::task::spawn_blocking(move || {
                let field = source.field;
                let policy = Policy::load(&source.path).map_err(|e| checkpoint_error(e, field))?;
                let scenario = policy.scenario().map_err(|e| checkpoint_error(e, field))?;
                let env = scenario
                    .build(0)
                    .map_err(actuate_proto::convert::task_error)?;
                let spec = env.spec().clone();
                let info = policy_info(&id, &policy.manifest, &source, &spec);
                let batcher = Batcher::start(policy, env, max_batch, &id);
                Ok::<_, ServiceError>(Loaded {
                    info,
                    spec,
                    batcher,
                })
            })
            .await
            .map_err(|e| ServiceError::internal_because("loading the checkpoint", e))??
        };
        let info = loaded.info.clone();
        let mut policies = self
            .inner
            .policies
            .write()
            .map_err(|e| ServiceError::internal_because("recording the policy", e))?;
        if let Some(run) = replaces_run {
            policies.retain(|_, p| p.info.run_id != run);
        }
        policies.insert(id, Arc::new(loaded));
        metrics::gauge!("actuate_policy_loaded").set(policies.len() as f64);
        Ok(Response::new(pb::LoadPolicyResponse { policy: Some(info) }))
    }

    async fn list_policies(
        &self,
        _: Request<pb::ListPoliciesRequest>,
    ) -> Result<Response<pb::ListPoliciesResponse>, Status> {
        let mut policies: Vec<pb::PolicyInfo> = self
            .inner
            .policies
            .read()
            .map_err(|e| ServiceError::internal_because("reading the loaded policies", e))?
            .values()
            .map(|p| p.info.clone())
            .collect();
        policies.sort_by(|a, b| a.policy_id.cmp(&b.policy_id));
        Ok(Response::new(pb::ListPoliciesResponse { policies }))
    }

    async fn act(
        &self,
        request: Request<pb::ActRequest>,
    ) -> Result<Response<pb::ActResponse>, Status> {
        let r = request.into_inner();
        let actions = self.act_on(&r.policy_id, r.observations).await?;
        Ok(Response::new(pb::ActResponse {
            actions: actions
                .into_iter()
                .map(|values| actuate_proto::common::v1::Action { values })
                .collect(),
        }))
    }

    type ControlStream = ControlStream;

    async fn control(
        &self,
        request: Request<Streaming<pb::ControlRequest>>,
    ) -> Result<Response<ControlStream>, Status> {
        let mut inbound = request.into_inner();
        let (tx, rx) = tokio::sync::mpsc::channel(16);
        let service = self.clone();
        tokio::spawn(async move {
            let mut policy_id = String::new();
            loop {
                let message = match inbound.message().await {
                    Ok(Some(m)) => m,
                    Ok(None) | Err(_) => break,
                };
                if !message.policy_id.is_empty() {
                    policy_id = message.policy_id;
                }
                let reply = match message.observation {
                    None => Err(ServiceError::bad_request("observation", "missing")),
                    Some(_) if policy_id.is_empty() => Err(ServiceError::bad_request(
                        "policy_id",
                        "the first message must name the policy",
                    )),
                    Some(obs) => service.act_on(&policy_id, vec![obs]).await,
                };
                let failed = reply.is_err();
                let reply = reply
                    .map(|mut a| pb::ControlResponse {
                        action: Some(actuate_proto::common::v1::Action {
                            values: a.pop().unwrap_or_default(),
                        }),
                    })
                    .map_err(Status::from);
                if tx.send(reply).await.is_err() || failed {
                    break;
                }
            }
        });
        Ok(Response::new(Box::pin(ReceiverStream::new(rx))))
    }

    async fn unload_policy(
        &self,
        request: Request<pb::UnloadPolicyRequest>,
    ) -> Result<Response<pb::UnloadPolicyResponse>, Status> {
        let id = request.into_inner().policy_id;
        let mut policies = self
            .inner
            .policies
            .write()
            .map_err(|e| ServiceError::internal_because("unloading", e))?;
        policies
            .remove(&id)
            .ok_or_else(|| ServiceError::not_found("policy_id", "policy", &id))?;
        metrics::gauge!("actuate_policy_loaded").set(policies.len() as f64);
        Ok(Response::new(pb::UnloadPolicyResponse {}))
    }
}
