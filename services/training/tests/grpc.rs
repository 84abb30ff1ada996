//! The training service over real gRPC: a short PPO job runs to completion and is followed
//! over WatchJob; its metrics, checkpoints and evaluation are in the store with matching
//! hashes; refused specs leave no row; cancellation; recovery after a dead process.

use actuate_proto::ServiceError;
use actuate_proto::tonic::{Code, Status, transport::Channel};
use actuate_proto::training::v1::training_client::TrainingClient;
use actuate_proto::training::v1::{
    CancelJobRequest, EvaluateRequest, GetJobRequest, GetMetricsRequest, JobSpec, JobStatus,
    ListCheckpointsRequest, ListEvaluationsRequest, ListJobsRequest, SubmitJobRequest,
    WatchJobRequest, job_event::Event,
};
use actuate_store::{RunFilter, RunStatus, Store};
use actuate_training::{Jobs, JobsConfig};

const PPO: &str = r#"
name = "tiny-sorting"
algorithm = "ppo"
total_steps = 256
seed = 1
checkpoint_every_steps = 128
[env]
task = "sorting"
scenario = "sorting-table1.toml"
num_envs = 1
[ppo]
n_steps = 64
batch_size = 32
n_epochs = 1
pi_hidden = [16]
vf_hidden = [16]
[eval]
episodes = 1
every_steps = 128
"#;

struct Server {
    client: TrainingClient<Channel>,
    store: Store,
    jobs: Jobs,
    _data: tempfile::TempDir,
}

async fn start() -> Server {
    let data = tempfile::tempdir().unwrap();
    let store = Store::open(&data.path().join("actuate.db")).await.unwrap();
    let jobs = Jobs::new(
        store.clone(),
        JobsConfig {
            data_dir: data.path().to_path_buf(),
            scenarios: concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs").into(),
            ..JobsConfig::default()
        },
    );
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(actuate_training::serve(
        listener,
        jobs.clone(),
        std::future::pending(),
    ));
    let client = TrainingClient::connect(format!("http://{addr}"))
        .await
        .unwrap();
    Server {
        client,
        store,
        jobs,
        _data: data,
    }
}

fn submit(config: &str) -> SubmitJobRequest {
    SubmitJobRequest {
        spec: Some(JobSpec {
            config_toml: config.into(),
            ..Default::default()
        }),
    }
}

fn field(status: &Status) -> Option<String> {
    ServiceError::from(status.clone()).field
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_trains_to_the_end_and_leaves_its_records() {
    let Server {
        mut client,
        store,
        _data: data,
        ..
    } = start().await;
    let job = client
        .submit_job(submit(PPO))
        .await
        .unwrap()
        .into_inner()
        .job
        .unwrap();
    assert_eq!(
        (job.name.as_str(), job.task.as_str(), job.total_steps),
        ("tiny-sorting", "sorting", 256)
    );
    let mut stream = client
        .watch_job(WatchJobRequest {
            run_id: job.run_id,
            after_step: 0,
        })
        .await
        .unwrap()
        .into_inner();
    let mut steps = Vec::new();
    let mut last = None;
    while let Some(event) = stream.message().await.unwrap() {
        match event.event.unwrap() {
            Event::Progress(p) => {
                assert!(p.values.contains_key("steps_per_s"), "{p:?}");
                steps.push(p.step);
            }
            Event::Job(j) => last = Some(j),
        }
    }
    assert_eq!(steps, [64, 128, 192, 256]);
    let last = last.unwrap();
    assert_eq!(last.status, JobStatus::Succeeded as i32, "{last:?}");
    assert_eq!(last.step, 256);

    let metrics = client
        .get_metrics(GetMetricsRequest {
            run_id: job.run_id,
            keys: vec![],
            max_points: 0,
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    let keys: Vec<_> = metrics.series.iter().map(|s| s.key.as_str()).collect();
    assert!(
        keys.contains(&"eval/accuracy") && keys.contains(&"train/value_loss"),
        "{keys:?}"
    );
    for s in &metrics.series {
        assert!(
            s.steps.windows(2).all(|w| w[0] < w[1]),
            "{}: {:?}",
            s.key,
            s.steps
        );
    }
    let checkpoints = client
        .list_checkpoints(ListCheckpointsRequest {
            run_id: job.run_id,
            page: None,
        })
        .await
        .unwrap()
        .into_inner()
        .checkpoints;
    assert_eq!(
        checkpoints.iter().map(|c| c.step).collect::<Vec<_>>(),
        [256, 128]
    );
    // One of them is the run's best, the one its best.json names; the job says which.
    let best: Vec<_> = checkpoints.iter().filter(|c| c.best).collect();
    assert_eq!(best.len(), 1, "{checkpoints:?}");
    let run_dir = data.path().join("runs").join(job.run_id.to_string());
    let best_json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("best.json")).unwrap()).unwrap();
    assert_eq!(best_json["step"], best[0].step, "{best_json}");
    let fetched = client
        .get_job(GetJobRequest { run_id: job.run_id })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(fetched.best_checkpoint_id, best[0].checkpoint_id);
    assert_eq!(last.best_checkpoint_id, best[0].checkpoint_id);
    assert_eq!(
        job.best_checkpoint_id, 0,
        "none before the first evaluation"
    );
    for c in store
        .list_checkpoints(Some(job.run_id), None, 10)
        .await
        .unwrap()
    {
        c.verify(data.path()).unwrap();
    }
    let evaluations = client
        .list_evaluations(ListEvaluationsRequest {
            run_id: job.run_id,
            checkpoint_id: 0,
        })
        .await
        .unwrap()
        .into_inner()
        .evaluations;
    assert_eq!(evaluations.len(), 2, "one per checkpoint");
    assert_eq!(
        evaluations[0].main_metric.as_ref().unwrap().name,
        "accuracy"
    );

    let extra = client
        .evaluate(EvaluateRequest {
            checkpoint_id: checkpoints[0].checkpoint_id,
            scenario: "sorting-two-modules".into(),
            episodes: 1,
            seed: 5,
        })
        .await;
    // Two modules change the state's size: refused with what differs, nothing recorded.
    let error = extra.unwrap_err();
    assert_eq!(field(&error).as_deref(), Some("scenario"), "{error:?}");
    let again = client
        .evaluate(EvaluateRequest {
            checkpoint_id: checkpoints[0].checkpoint_id,
            scenario: String::new(),
            episodes: 2,
            seed: 5,
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!((again.episodes, again.seed), (2, 5));
    assert_eq!(store.evaluations_of_run(job.run_id).await.unwrap().len(), 3);

    let done = client
        .cancel_job(CancelJobRequest { run_id: job.run_id })
        .await
        .unwrap_err();
    assert_eq!(done.code(), Code::FailedPrecondition);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn refused_specs_name_the_field_and_leave_no_row() {
    let server = start().await;
    let (mut client, store) = (server.client.clone(), server.store.clone());
    let cases = [
        (
            PPO.replace("n_epochs = 1", "n_epochz = 1"),
            "spec.config_toml.ppo.n_epochz",
        ),
        (
            PPO.replace("n_epochs = 1", "learning_rate = -1.0"),
            "spec.config_toml.ppo.learning_rate",
        ),
        (
            PPO.replace("batch_size = 32", "batch_size = 128"),
            "spec.config_toml.ppo.batch_size",
        ),
        (
            PPO.replace("sorting-table1.toml", "../../etc/passwd"),
            "spec.config_toml.env.scenario",
        ),
        (
            PPO.replace("sorting-table1.toml", "no-such.toml"),
            "spec.config_toml.env.scenario",
        ),
        (
            PPO.replace("task = \"sorting\"", "task = \"juggling\""),
            "spec.config_toml.env.task",
        ),
        (
            format!("init_from = \"/var/lib/actuate/runs/1/step-0000000000\"\n{PPO}"),
            "spec.config_toml.init_from",
        ),
    ];
    for (config, expected) in cases {
        let error = client.submit_job(submit(&config)).await.unwrap_err();
        assert_eq!(error.code(), Code::InvalidArgument, "{expected}: {error:?}");
        assert_eq!(field(&error).as_deref(), Some(expected), "{error:?}");
    }
    let mut zero = submit(PPO);
    zero.spec.as_mut().unwrap().total_steps = Some(0);
    let error = client.submit_job(zero).await.unwrap_err();
    assert_eq!(field(&error).as_deref(), Some("spec.total_steps"));
    // Overrides are refused by name, the config's and the scenario's alike.
    for (overrides, expected) in [
        (vec!["scenario.region=G"], "spec.overrides[0]"),
        (vec!["ppo.learning_rate=-1"], "spec.overrides[0]"),
        (
            vec!["ppo.n_steps=256", "ppo.learnin_rate=1"],
            "spec.overrides[1]",
        ),
        (vec!["no value"], "spec.overrides[0]"),
    ] {
        let mut bad = submit(PPO);
        bad.spec.as_mut().unwrap().overrides = overrides.iter().map(|o| o.to_string()).collect();
        let error = client.submit_job(bad).await.unwrap_err();
        assert_eq!(error.code(), Code::InvalidArgument, "{overrides:?}");
        assert_eq!(field(&error).as_deref(), Some(expected), "{error:?}");
    }
    let error = client
        .submit_job(SubmitJobRequest { spec: None })
        .await
        .unwrap_err();
    assert_eq!(field(&error).as_deref(), Some("spec"));
    assert_eq!(
        store
            .list_runs(&RunFilter::default(), None, 10)
            .await
            .unwrap()
            .total,
        0
    );

    let missing = client
        .get_job(GetJobRequest { run_id: 42 })
        .await
        .unwrap_err();
    assert_eq!(
        (missing.code(), field(&missing).as_deref()),
        (Code::NotFound, Some("run_id"))
    );
    let token = client
        .list_jobs(ListJobsRequest {
            page: Some(actuate_proto::common::v1::PageRequest {
                page_size: 10,
                page_token: "abc".into(),
            }),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(field(&token).as_deref(), Some("page.page_token"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_queued_job_cancels_at_once_and_the_queue_runs_one_at_a_time() {
    let server = start().await;
    let mut client = server.client.clone();
    let long = PPO.replace("total_steps = 256", "total_steps = 100_000");
    let first = client
        .submit_job(submit(&long))
        .await
        .unwrap()
        .into_inner()
        .job
        .unwrap();
    let second = client
        .submit_job(submit(PPO))
        .await
        .unwrap()
        .into_inner()
        .job
        .unwrap();
    tokio::time::sleep(std::time::Duration::from_millis(300)).await;
    let queued = client
        .get_job(GetJobRequest {
            run_id: second.run_id,
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(
        queued.status,
        JobStatus::Queued as i32,
        "one slot: the second waits"
    );
    let cancelled = client
        .cancel_job(CancelJobRequest {
            run_id: second.run_id,
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(cancelled.status, JobStatus::Cancelled as i32);
    assert!(
        !server.jobs.is_live(second.run_id),
        "a cancelled queued job is gone at once, not when a slot frees"
    );

    let stopping = client
        .cancel_job(CancelJobRequest {
            run_id: first.run_id,
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(
        stopping.status,
        JobStatus::Running as i32,
        "stops at its next progress point"
    );
    let mut stream = client
        .watch_job(WatchJobRequest {
            run_id: first.run_id,
            after_step: 0,
        })
        .await
        .unwrap()
        .into_inner();
    let mut last = None;
    while let Some(event) = stream.message().await.unwrap() {
        if let Event::Job(j) = event.event.unwrap() {
            last = Some(j);
        }
    }
    let last = last.unwrap();
    assert_eq!(last.status, JobStatus::Cancelled as i32);
    assert!(last.step < 100_000);
    let cancelled = client
        .list_jobs(ListJobsRequest {
            status: JobStatus::Cancelled as i32,
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(cancelled.total, 2);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_run_left_running_by_a_dead_process_is_resumed_and_what_it_wrote_past_is_dropped() {
    let server = start().await;
    let (jobs, store) = (server.jobs.clone(), server.store.clone());
    // What a dead process leaves: a run marked running with a checkpoint at 128 and
    // metrics recorded past it (steps 192 with a value the replay will not repeat).
    let run = jobs
        .submit(actuate_training::JobSpec {
            config_toml: PPO.into(),
            ..Default::default()
        })
        .await
        .unwrap();
    let mut watch = jobs.subscribe(run.id);
    while let Ok(event) = watch.recv().await {
        if matches!(event, actuate_training::JobEvent::Finished(_)) {
            break;
        }
    }
    let finished = store.get_run(run.id).await.unwrap();
    assert_eq!(finished.status, RunStatus::Succeeded);
    let reference = steps_and_values(&store, run.id).await;

    // Rewind the records to "died after step 192 with the checkpoint of 128 recorded".
    sqlx_reset(&store, run.id).await;
    store
        .record_metrics(run.id, 192, 1, &[("mean_return", 12345.0)])
        .await
        .unwrap();
    assert_eq!(jobs.recover().await.unwrap(), 1);
    let mut watch = jobs.subscribe(run.id);
    while let Ok(event) = watch.recv().await {
        if matches!(event, actuate_training::JobEvent::Finished(_)) {
            break;
        }
    }
    let resumed = store.get_run(run.id).await.unwrap();
    assert_eq!(resumed.status, RunStatus::Succeeded, "{resumed:?}");
    let series = steps_and_values(&store, run.id).await;
    assert_eq!(
        series, reference,
        "the replay recorded exactly what the first run did"
    );
    // Watching a finished run keeps no channel for it: the receiver is closed at once.
    assert!(!jobs.is_live(run.id));
    assert!(matches!(
        jobs.subscribe(run.id).recv().await,
        Err(tokio::sync::broadcast::error::RecvError::Closed)
    ));
}

/// Puts run `id` back to `running` with only its step-128 checkpoint and the points up to it.
async fn sqlx_reset(store: &Store, id: i64) {
    let pool = store.pool();
    for sql in [
        "UPDATE runs SET status = 'running', finished_ms = NULL WHERE id = ?1",
        "DELETE FROM evaluations WHERE checkpoint_id IN (SELECT id FROM checkpoints WHERE run_id = ?1 AND step > 128)",
        "DELETE FROM checkpoints WHERE run_id = ?1 AND step > 128",
        "DELETE FROM metric_points WHERE run_id = ?1 AND step > 128",
    ] {
        actuate_store::sqlx::query(sql)
            .bind(id)
            .execute(pool)
            .await
            .unwrap();
    }
}

/// The run's `mean_return` points as (step, value), all of them.
async fn steps_and_values(store: &Store, run_id: i64) -> Vec<(u64, f64)> {
    store
        .metric_envelope(run_id, "mean_return", (None, None), 0)
        .await
        .unwrap()
        .iter()
        .map(|b| (b.step, b.value))
        .collect()
}
