//! The training service survives SIGKILL: `actuate serve training` is killed in the middle of
//! a job and started again on the same data; the job completes, per run and key the metric
//! steps are strictly increasing with no duplicates, and every checkpoint's files hash to
//! what the store recorded.

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use actuate_proto::training::v1::training_client::TrainingClient;
use actuate_proto::training::v1::{GetJobRequest, JobSpec, JobStatus, SubmitJobRequest};
use actuate_store::Store;
use common::Server;

const JOB: &str = r#"
algorithm = "ppo"
total_steps = 8192
seed = 3
checkpoint_every_steps = 1024
[env]
task = "sorting"
num_envs = 1
[ppo]
n_steps = 128
batch_size = 64
n_epochs = 10
pi_hidden = [256, 256]
vf_hidden = [256, 256]
[eval]
episodes = 1
every_steps = 2048
"#;

/// Starts `actuate serve training` on `data`; returns it, its address and its first line.
fn serve(data: &Path) -> (Server, String, String) {
    let data = data.to_str().unwrap();
    common::start(&[
        "serve",
        "training",
        "--listen",
        "127.0.0.1:0",
        "--data",
        data,
        "--scenarios",
        common::SCENARIOS,
    ])
}

async fn job(
    client: &mut TrainingClient<actuate_proto::tonic::transport::Channel>,
    id: i64,
) -> actuate_proto::training::v1::Job {
    client
        .get_job(GetJobRequest { run_id: id })
        .await
        .unwrap()
        .into_inner()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_killed_mid_run_completes_after_a_restart_with_clean_records() {
    let data = tempfile::tempdir().unwrap();
    let (first, addr, line) = serve(data.path());
    assert!(line.contains("(0 jobs resumed)"), "{line}");
    let mut client = TrainingClient::connect(addr).await.unwrap();
    let submitted = client
        .submit_job(SubmitJobRequest {
            spec: Some(JobSpec {
                config_toml: JOB.into(),
                ..Default::default()
            }),
        })
        .await
        .unwrap()
        .into_inner()
        .job
        .unwrap();
    let id = submitted.run_id;
    // Past the first checkpoint (512) and not yet done: kill it without a chance to clean up.
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        let j = job(&mut client, id).await;
        if j.step >= 2560 {
            assert_ne!(
                j.status,
                JobStatus::Succeeded as i32,
                "finished before the kill"
            );
            break;
        }
        assert!(Instant::now() < deadline, "no progress: {j:?}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    drop(first); // SIGKILL
    let records = Store::open_read_only(&data.path().join("actuate.db"))
        .await
        .unwrap();
    let left = records.get_run(id).await.unwrap();
    assert_eq!(
        left.status,
        actuate_store::RunStatus::Running,
        "killed mid-run: {left:?}"
    );
    let killed_at = records.latest_step(id).await.unwrap().unwrap();
    assert!(killed_at < 8192, "{killed_at}");
    records.close().await;

    let (second, addr, line) = serve(data.path());
    assert!(line.contains("(1 jobs resumed)"), "{line}");
    let mut client = TrainingClient::connect(addr).await.unwrap();
    let deadline = Instant::now() + Duration::from_secs(300);
    let done = loop {
        let j = job(&mut client, id).await;
        if j.status != JobStatus::Running as i32 && j.status != JobStatus::Queued as i32 {
            break j;
        }
        assert!(Instant::now() < deadline, "not finished: {j:?}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    assert_eq!(done.status, JobStatus::Succeeded as i32, "{done:?}");
    assert_eq!(done.step, 8192);
    drop(second);

    let store = Store::open_read_only(&data.path().join("actuate.db"))
        .await
        .unwrap();
    for key in store.metric_keys(id).await.unwrap() {
        let steps: Vec<u64> = store
            .metric_envelope(id, &key, (None, None), 0)
            .await
            .unwrap()
            .iter()
            .map(|p| p.step)
            .collect();
        assert!(steps.windows(2).all(|w| w[0] < w[1]), "{key}: {steps:?}");
    }
    let steps: Vec<u64> = store
        .metric_envelope(id, "steps_per_s", (None, None), 0)
        .await
        .unwrap()
        .iter()
        .map(|p| p.step)
        .collect();
    assert_eq!(
        steps,
        (1..=64).map(|i| i * 128).collect::<Vec<_>>(),
        "every point once"
    );
    let checkpoints = store.list_checkpoints(Some(id), None, 100).await.unwrap();
    assert_eq!(checkpoints.len(), 8, "1024, 2048, ..., 8192");
    for c in checkpoints {
        c.verify(data.path()).unwrap();
    }
}
