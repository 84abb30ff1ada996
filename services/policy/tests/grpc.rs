//! The policy service over real gRPC: a checkpoint trained here is loaded by store id (hash
//! checked), by path and as the latest of its run; batched Act calls answer exactly what
//! single ones do; the control stream acts; bad input names the field.

use std::path::Path;

use actuate_proto::ServiceError;
use actuate_proto::common::v1::Observation;
use actuate_proto::policy::v1::load_policy_request::Source;
use actuate_proto::policy::v1::policy_client::PolicyClient;
use actuate_proto::policy::v1::{
    ActRequest, ControlRequest, ListPoliciesRequest, LoadPolicyRequest, UnloadPolicyRequest,
};
use actuate_proto::tonic::{Code, Status, transport::Channel};
use actuate_rl::train::load_scenario;
use actuate_rl::{TrainConfig, Trainer};
use actuate_store::{NewCheckpoint, NewRun, Store, checkpoint_digest};

const PPO: &str = r#"
algorithm = "ppo"
total_steps = 128
seed = 7
[env]
task = "pendulum"
num_envs = 2
[ppo]
n_steps = 64
batch_size = 32
n_epochs = 1
normalize_obs = true
[eval]
episodes = 1
"#;

/// Trains a tiny pendulum policy under `data/runs/1` and records it; returns (run, checkpoint).
async fn recorded_checkpoint(store: &Store, data: &Path) -> (i64, i64) {
    let cfg = TrainConfig::from_toml(PPO).unwrap();
    let (scenario, toml) = load_scenario(&cfg, Path::new(".")).unwrap();
    let run = store
        .create_run(&NewRun {
            name: "tiny".into(),
            task: "pendulum".into(),
            algorithm: "ppo".into(),
            spec_json: "{}".into(),
            seed: 7,
            group: String::new(),
            total_steps: 128,
        })
        .await
        .unwrap();
    let out = data.join("runs/1");
    let dir = tokio::task::spawn_blocking(move || {
        let mut trainer = Trainer::new(cfg, scenario, toml, out).unwrap();
        trainer.run(None, |_| {}).unwrap()
    })
    .await
    .unwrap();
    let (sha256, bytes) = checkpoint_digest(&dir).unwrap();
    let relative = dir.strip_prefix(data).unwrap().display().to_string();
    let checkpoint = store
        .record_checkpoint(&NewCheckpoint {
            run_id: run.id,
            step: 128,
            path: relative,
            sha256,
            bytes,
        })
        .await
        .unwrap();
    (run.id, checkpoint.id)
}

async fn start(store: Store, data: &Path) -> PolicyClient<Channel> {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let config = actuate_policy::Config {
        store: Some(store),
        data_dir: data.to_path_buf(),
        ..Default::default()
    };
    tokio::spawn(actuate_policy::serve(
        listener,
        config,
        std::future::pending(),
    ));
    PolicyClient::connect(format!("http://{addr}"))
        .await
        .unwrap()
}

fn obs(theta: f32) -> Observation {
    Observation {
        values: vec![theta.cos(), theta.sin(), 0.3],
        item_dim: 0,
    }
}

fn field(status: &Status) -> Option<String> {
    ServiceError::from(status.clone()).field
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_recorded_checkpoint_loads_acts_in_batches_and_streams() {
    let data = tempfile::tempdir().unwrap();
    let store = Store::open_in_memory().await.unwrap();
    let (run, checkpoint) = recorded_checkpoint(&store, data.path()).await;
    let mut client = start(store, data.path()).await;

    let info = client
        .load_policy(LoadPolicyRequest {
            source: Some(Source::CheckpointId(checkpoint)),
        })
        .await
        .unwrap()
        .into_inner()
        .policy
        .unwrap();
    assert_eq!(
        (info.run_id, info.step, info.algorithm.as_str()),
        (run, 128, "ppo")
    );
    let id = info.policy_id.clone();

    // One call, one observation at a time: the reference answers.
    let thetas: Vec<f32> = (0..48).map(|i| i as f32 * 0.13).collect();
    let mut single = Vec::new();
    for &t in &thetas {
        let reply = client
            .act(ActRequest {
                policy_id: id.clone(),
                observations: vec![obs(t)],
            })
            .await
            .unwrap()
            .into_inner();
        assert_eq!(reply.actions.len(), 1);
        let a = reply.actions[0].values[0];
        assert!((-2.0..=2.0).contains(&a), "{a}");
        single.push(reply.actions[0].values.clone());
    }
    // All at once from concurrent clients (inline while the policy is idle, else batched on
    // its thread) and in one call (48 observations: always the thread).
    let calls = thetas.iter().map(|&t| {
        let mut c = client.clone();
        let id = id.clone();
        tokio::spawn(async move {
            c.act(ActRequest {
                policy_id: id,
                observations: vec![obs(t)],
            })
            .await
            .unwrap()
            .into_inner()
            .actions[0]
                .values
                .clone()
        })
    });
    let mut concurrent = Vec::new();
    for call in calls.collect::<Vec<_>>() {
        concurrent.push(call.await.unwrap());
    }
    // Batched matrix products round differently from single rows (gemm blocks them
    // differently), so equal means equal to float rounding.
    let close = |a: &[Vec<f32>], b: &[Vec<f32>]| {
        a.len() == b.len()
            && a.iter()
                .flatten()
                .zip(b.iter().flatten())
                .all(|(x, y)| (x - y).abs() <= 1e-6)
    };
    assert!(close(&concurrent, &single), "{concurrent:?} vs {single:?}");
    let batch = client
        .act(ActRequest {
            policy_id: id.clone(),
            observations: thetas.iter().map(|&t| obs(t)).collect(),
        })
        .await
        .unwrap()
        .into_inner();
    let batch: Vec<_> = batch.actions.into_iter().map(|a| a.values).collect();
    assert!(close(&batch, &single), "{batch:?} vs {single:?}");

    // The control stream answers each observation in order.
    let (tx, rx) = tokio::sync::mpsc::channel(4);
    let mut replies = client
        .control(tokio_stream::wrappers::ReceiverStream::new(rx))
        .await
        .unwrap()
        .into_inner();
    for (i, &t) in thetas[..5].iter().enumerate() {
        let policy_id = if i == 0 { id.clone() } else { String::new() };
        tx.send(ControlRequest {
            policy_id,
            observation: Some(obs(t)),
        })
        .await
        .unwrap();
        let reply = replies.message().await.unwrap().unwrap();
        assert!(close(&[reply.action.unwrap().values], &single[i..=i]));
    }
    drop(tx);
    assert!(replies.message().await.unwrap().is_none());

    // The latest of the run replaces the policy loaded for it.
    let latest = client
        .load_policy(LoadPolicyRequest {
            source: Some(Source::LatestOfRun(run)),
        })
        .await
        .unwrap()
        .into_inner()
        .policy
        .unwrap();
    let listed = client
        .list_policies(ListPoliciesRequest {})
        .await
        .unwrap()
        .into_inner();
    assert_eq!(listed.policies.len(), 1);
    assert_eq!(listed.policies[0].policy_id, latest.policy_id);
    let old = client
        .act(ActRequest {
            policy_id: id,
            observations: vec![obs(0.0)],
        })
        .await
        .unwrap_err();
    assert_eq!(old.code(), Code::NotFound);
    client
        .unload_policy(UnloadPolicyRequest {
            policy_id: latest.policy_id,
        })
        .await
        .unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tampered_checkpoints_and_bad_observations_are_refused() {
    let data = tempfile::tempdir().unwrap();
    let store = Store::open_in_memory().await.unwrap();
    let (_, checkpoint) = recorded_checkpoint(&store, data.path()).await;
    let path = store
        .get_checkpoint(checkpoint)
        .await
        .unwrap()
        .resolve(data.path());
    let mut client = start(store, data.path()).await;

    let by_path = client
        .load_policy(LoadPolicyRequest {
            source: Some(Source::Path(path.display().to_string())),
        })
        .await
        .unwrap()
        .into_inner()
        .policy
        .unwrap();
    let act = |observations: Vec<Observation>| ActRequest {
        policy_id: by_path.policy_id.clone(),
        observations,
    };
    let short = Observation {
        values: vec![1.0, 0.0],
        item_dim: 0,
    };
    let error = client.act(act(vec![obs(0.1), short])).await.unwrap_err();
    assert_eq!(error.code(), Code::InvalidArgument);
    assert_eq!(field(&error).as_deref(), Some("observations[1].values"));
    let nan = Observation {
        values: vec![f32::NAN, 0.0, 0.0],
        item_dim: 0,
    };
    let error = client.act(act(vec![nan])).await.unwrap_err();
    assert_eq!(field(&error).as_deref(), Some("observations[0].values[0]"));
    let error = client.act(act(vec![])).await.unwrap_err();
    assert_eq!(field(&error).as_deref(), Some("observations"));
    let error = client
        .act(ActRequest {
            policy_id: "policy-99".into(),
            observations: vec![obs(0.0)],
        })
        .await
        .unwrap_err();
    assert_eq!(
        (error.code(), field(&error).as_deref()),
        (Code::NotFound, Some("policy_id"))
    );

    let missing = client
        .load_policy(LoadPolicyRequest {
            source: Some(Source::CheckpointId(checkpoint + 10)),
        })
        .await
        .unwrap_err();
    assert_eq!(missing.code(), Code::NotFound);
    let weights = std::fs::read_dir(&path)
        .unwrap()
        .flatten()
        .find(|e| e.path().extension().is_some_and(|x| x == "safetensors"))
        .unwrap()
        .path();
    let mut bytes = std::fs::read(&weights).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(&weights, bytes).unwrap();
    let tampered = client
        .load_policy(LoadPolicyRequest {
            source: Some(Source::CheckpointId(checkpoint)),
        })
        .await
        .unwrap_err();
    assert_eq!(tampered.code(), Code::FailedPrecondition);
    assert!(
        tampered.message().contains("hash"),
        "{}",
        tampered.message()
    );
    let nothing = client
        .load_policy(LoadPolicyRequest { source: None })
        .await
        .unwrap_err();
    assert_eq!(field(&nothing).as_deref(), Some("source"));
}
