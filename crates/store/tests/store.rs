//! The store against a real sqlite database: run lifecycle, paging, metric replay,
//! checkpoint hashes, evaluations, and that refused input leaves no row behind.

use std::collections::BTreeMap;

use actuate_store::{
    MetricSummary, NewBaseline, NewCheckpoint, NewEvaluation, NewRun, RunFilter, RunStatus, Store,
    StoreError, checkpoint_digest,
};

fn new_run(name: &str, task: &str) -> NewRun {
    NewRun {
        name: name.into(),
        task: task.into(),
        algorithm: "ppo".into(),
        spec_json: r#"{"config_toml":"..."}"#.into(),
        seed: u64::MAX - 1,
        group: "g".into(),
        total_steps: 4096,
    }
}

async fn run_count(store: &Store) -> u64 {
    store
        .list_runs(&RunFilter::default(), None, 1)
        .await
        .unwrap()
        .total
}

#[tokio::test]
async fn a_run_goes_from_queued_to_running_to_a_final_status_and_no_further() {
    let store = Store::open_in_memory().await.unwrap();
    let run = store.create_run(&new_run("a", "sorting")).await.unwrap();
    assert_eq!(run.status, RunStatus::Queued);
    assert_eq!(
        run.seed,
        u64::MAX - 1,
        "u64 seeds survive the signed column"
    );
    assert_eq!(store.get_run(run.id).await.unwrap(), run);

    let started = store.start_run(run.id).await.unwrap();
    assert_eq!(started.status, RunStatus::Running);
    let first_start = started.started_ms;
    // Resuming after a restart starts it again and keeps the first start time.
    assert_eq!(
        store.start_run(run.id).await.unwrap().started_ms,
        first_start
    );

    let done = store
        .finish_run(run.id, RunStatus::Succeeded, None)
        .await
        .unwrap();
    assert_eq!(done.status, RunStatus::Succeeded);
    assert!(done.finished_ms.is_some());
    let again = store.finish_run(run.id, RunStatus::Cancelled, None).await;
    assert!(
        matches!(again, Err(StoreError::Transition { ref from, .. }) if from == "succeeded"),
        "{again:?}"
    );
    assert!(matches!(
        store.start_run(run.id).await,
        Err(StoreError::Transition { .. })
    ));
    assert!(matches!(
        store.get_run(999).await,
        Err(StoreError::NotFound {
            what: "run",
            id: 999
        })
    ));
    assert!(matches!(
        store.finish_run(999, RunStatus::Failed, Some("x")).await,
        Err(StoreError::NotFound { .. })
    ));
}

#[tokio::test]
async fn refused_runs_leave_no_row() {
    let store = Store::open_in_memory().await.unwrap();
    let mut bad = new_run("a", "sorting");
    bad.total_steps = 0;
    let error = store.create_run(&bad).await.unwrap_err();
    assert!(error.to_string().starts_with("total_steps:"), "{error}");
    bad.total_steps = 10;
    bad.name = " ".into();
    assert!(
        store
            .create_run(&bad)
            .await
            .unwrap_err()
            .to_string()
            .starts_with("name:")
    );
    assert_eq!(run_count(&store).await, 0);
}

#[tokio::test]
async fn runs_page_newest_first_with_filters_and_totals() {
    let store = Store::open_in_memory().await.unwrap();
    let mut ids = Vec::new();
    for i in 0..7 {
        let task = if i % 2 == 0 { "sorting" } else { "singulation" };
        ids.push(
            store
                .create_run(&new_run(&format!("r{i}"), task))
                .await
                .unwrap()
                .id,
        );
    }
    store.start_run(ids[6]).await.unwrap();

    let all = RunFilter::default();
    let first = store.list_runs(&all, None, 3).await.unwrap();
    assert_eq!(first.total, 7);
    assert_eq!(
        first.runs.iter().map(|r| r.id).collect::<Vec<_>>(),
        [ids[6], ids[5], ids[4]]
    );
    let second = store.list_runs(&all, first.next_cursor, 3).await.unwrap();
    assert_eq!(
        second.runs.iter().map(|r| r.id).collect::<Vec<_>>(),
        [ids[3], ids[2], ids[1]]
    );
    let third = store.list_runs(&all, second.next_cursor, 3).await.unwrap();
    assert_eq!(
        third.runs.iter().map(|r| r.id).collect::<Vec<_>>(),
        [ids[0]]
    );
    assert_eq!(third.next_cursor, None);

    let sorting = RunFilter {
        task: Some("sorting".into()),
        ..RunFilter::default()
    };
    let page = store.list_runs(&sorting, None, 100).await.unwrap();
    assert_eq!((page.total, page.runs.len()), (4, 4));
    assert!(page.runs.iter().all(|r| r.task == "sorting"));
    let running = RunFilter {
        status: Some(RunStatus::Running),
        ..sorting.clone()
    };
    let page = store.list_runs(&running, None, 100).await.unwrap();
    assert_eq!(page.runs.iter().map(|r| r.id).collect::<Vec<_>>(), [ids[6]]);
    assert_eq!(
        store
            .runs_with_status(RunStatus::Queued)
            .await
            .unwrap()
            .len(),
        6
    );

    let error = store.list_runs(&all, None, 0).await.unwrap_err();
    assert!(error.to_string().starts_with("page_size:"), "{error}");
}

#[tokio::test]
async fn a_replayed_step_overwrites_and_discarded_steps_go() {
    let store = Store::open_in_memory().await.unwrap();
    let run = store.create_run(&new_run("a", "sorting")).await.unwrap().id;
    for step in [2048u64, 4096, 6144] {
        let values = [("mean_return", step as f64), ("train/loss", 1.0)];
        store.record_metrics(run, step, 1, &values).await.unwrap();
    }
    // A crash after 6144 with the last checkpoint at 4096: the resumed run discards past
    // 4096 and records 6144 again (once).
    assert_eq!(store.discard_metrics_after(run, 4096).await.unwrap(), 2);
    store
        .record_metrics(run, 6144, 2, &[("mean_return", 6144.0)])
        .await
        .unwrap();
    store
        .record_metrics(run, 6144, 3, &[("mean_return", 6144.5)])
        .await
        .unwrap();
    let series = store
        .metric_envelope(run, "mean_return", (None, None), 0)
        .await
        .unwrap();
    let points: Vec<(u64, f64, i64)> = series
        .iter()
        .map(|b| (b.step, b.value, b.wall_ms))
        .collect();
    assert_eq!(
        points,
        [(2048, 2048.0, 1), (4096, 4096.0, 1), (6144, 6144.5, 3)]
    );
    assert_eq!(
        store.metric_keys(run).await.unwrap(),
        ["mean_return", "train/loss"]
    );
    let after = store.metrics_after(run, Some(2048)).await.unwrap();
    assert_eq!(
        after
            .iter()
            .map(|p| (p.step, p.key.as_str()))
            .collect::<Vec<_>>(),
        [
            (4096, "mean_return"),
            (4096, "train/loss"),
            (6144, "mean_return")
        ]
    );
    assert_eq!(store.metrics_after(run, None).await.unwrap().len(), 5);
}

#[tokio::test]
async fn latest_steps_of_a_page_agree_with_latest_step_of_each_run() {
    let store = Store::open_in_memory().await.unwrap();
    let mut ids = Vec::new();
    for (i, steps) in [vec![10u64, 30, 20], vec![], vec![5]]
        .into_iter()
        .enumerate()
    {
        let run = store
            .create_run(&new_run(&format!("r{i}"), "sorting"))
            .await
            .unwrap()
            .id;
        for step in steps {
            store
                .record_metrics(run, step, 1, &[("k", 1.0)])
                .await
                .unwrap();
        }
        ids.push(run);
    }
    let latest = store.latest_steps(&ids).await.unwrap();
    for &id in &ids {
        assert_eq!(
            latest.get(&id).copied(),
            store.latest_step(id).await.unwrap()
        );
    }
    assert_eq!(latest.len(), 2, "the run without points is left out");
    assert!(store.latest_steps(&[]).await.unwrap().is_empty());
    assert!(store.latest_steps(&[9_999]).await.unwrap().is_empty());
}

#[tokio::test]
async fn a_batch_with_a_non_finite_value_or_an_unknown_run_writes_nothing() {
    let store = Store::open_in_memory().await.unwrap();
    let run = store.create_run(&new_run("a", "sorting")).await.unwrap().id;
    let error = store
        .record_metrics(run, 10, 1, &[("a", 1.0), ("b", f64::NAN)])
        .await
        .unwrap_err();
    assert!(error.to_string().starts_with("metrics.b:"), "{error}");
    assert!(store.metrics_after(run, None).await.unwrap().is_empty());
    let error = store
        .record_metrics(run + 1, 10, 1, &[("a", 1.0)])
        .await
        .unwrap_err();
    assert!(
        matches!(error, StoreError::NotFound { what: "run", .. }),
        "{error:?}"
    );
}

#[tokio::test]
async fn checkpoint_hashes_are_checked_and_a_re_recorded_step_keeps_its_id() {
    let data = tempfile::tempdir().unwrap();
    let store = Store::open_in_memory().await.unwrap();
    let run = store.create_run(&new_run("a", "sorting")).await.unwrap().id;
    let dir = data.path().join("runs/1/step-0000004096");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("model.safetensors"), b"weights").unwrap();
    std::fs::write(dir.join("manifest.json"), b"{}").unwrap();
    let (sha256, bytes) = checkpoint_digest(&dir).unwrap();
    let new = NewCheckpoint {
        run_id: run,
        step: 4096,
        path: "runs/1/step-0000004096".into(),
        sha256,
        bytes,
    };
    let checkpoint = store.record_checkpoint(&new).await.unwrap();
    assert_eq!(checkpoint.bytes, 9);
    assert_eq!(checkpoint.verify(data.path()).unwrap(), dir);
    assert_eq!(
        store.record_checkpoint(&new).await.unwrap().id,
        checkpoint.id
    );
    assert_eq!(
        store.latest_checkpoint(run).await.unwrap(),
        Some(checkpoint.clone())
    );
    assert_eq!(
        store
            .list_checkpoints(Some(run), None, 10)
            .await
            .unwrap()
            .len(),
        1
    );

    std::fs::write(dir.join("model.safetensors"), b"tampered").unwrap();
    let error = checkpoint.verify(data.path()).unwrap_err();
    assert!(
        matches!(error, StoreError::HashMismatch { .. }),
        "{error:?}"
    );

    let error = store
        .record_checkpoint(&NewCheckpoint {
            sha256: "xyz".into(),
            ..new.clone()
        })
        .await
        .unwrap_err();
    assert!(error.to_string().starts_with("sha256:"), "{error}");
    let error = store
        .record_checkpoint(&NewCheckpoint { run_id: 77, ..new })
        .await
        .unwrap_err();
    assert!(
        matches!(
            error,
            StoreError::NotFound {
                what: "run",
                id: 77
            }
        ),
        "{error:?}"
    );
    assert_eq!(
        store.list_checkpoints(None, None, 10).await.unwrap().len(),
        1
    );
}

#[tokio::test]
async fn evaluations_keep_every_metric_as_a_row_to_sort_by() {
    let store = Store::open_in_memory().await.unwrap();
    let run = store.create_run(&new_run("a", "sorting")).await.unwrap().id;
    let checkpoint = store
        .record_checkpoint(&NewCheckpoint {
            run_id: run,
            step: 1,
            path: "/abs/ckpt".into(),
            sha256: "0".repeat(64),
            bytes: 0,
        })
        .await
        .unwrap();
    let summary = |mean| MetricSummary {
        mean,
        ci95: 0.1,
        n: 10,
    };
    let metrics: BTreeMap<_, _> = [
        ("mean_return".to_string(), summary(-3.0)),
        ("accuracy".to_string(), summary(0.9)),
        ("pph".to_string(), summary(5900.0)),
    ]
    .into();
    let new = NewEvaluation {
        checkpoint_id: checkpoint.id,
        scenario: "sorting-5x5.toml".into(),
        episodes: 10,
        seed: 0,
        metrics,
    };
    let evaluation = store.record_evaluation(&new).await.unwrap();
    assert_eq!(evaluation.metrics["accuracy"], summary(0.9));
    assert_eq!(
        store
            .evaluations_of_checkpoint(checkpoint.id)
            .await
            .unwrap(),
        std::slice::from_ref(&evaluation)
    );
    assert_eq!(
        store.evaluations_of_run(run).await.unwrap(),
        std::slice::from_ref(&evaluation)
    );
    let rows: Vec<(String, f64)> =
        sqlx::query_as("SELECT name, mean FROM evaluation_metrics ORDER BY name")
            .fetch_all(store.pool())
            .await
            .unwrap();
    assert_eq!(
        rows,
        [
            ("accuracy".to_string(), 0.9),
            ("mean_return".to_string(), -3.0),
            ("pph".to_string(), 5900.0)
        ]
    );
    // The rows sort a task's evaluations by any of its metrics.
    let mut better = new.clone();
    better.metrics.insert("accuracy".into(), summary(0.95));
    let better = store.record_evaluation(&better).await.unwrap();
    let best = store
        .best_evaluations("sorting", "accuracy", 5)
        .await
        .unwrap();
    assert_eq!(
        best.iter().map(|e| e.id).collect::<Vec<_>>(),
        [better.id, evaluation.id]
    );
    assert!(
        store
            .best_evaluations("insertion", "accuracy", 5)
            .await
            .unwrap()
            .is_empty()
    );
    let of_task = store.evaluations_of_task("sorting").await.unwrap();
    assert_eq!(of_task, [(run, evaluation.clone()), (run, better.clone())]);
    assert!(
        store
            .evaluations_of_task("insertion")
            .await
            .unwrap()
            .is_empty()
    );

    let mut missing = new.clone();
    missing.metrics.remove("mean_return");
    assert!(
        store
            .record_evaluation(&missing)
            .await
            .unwrap_err()
            .to_string()
            .starts_with("metrics:")
    );
    let error = store
        .record_evaluation(&NewEvaluation {
            checkpoint_id: 99,
            ..new
        })
        .await
        .unwrap_err();
    assert!(
        matches!(
            error,
            StoreError::NotFound {
                what: "checkpoint",
                ..
            }
        ),
        "{error:?}"
    );
    // Nothing of a refused evaluation is left: no evaluation, no metric rows.
    assert_eq!(store.evaluations_of_run(run).await.unwrap().len(), 2);
    let rows: i64 = sqlx::query_scalar("SELECT count(*) FROM evaluation_metrics")
        .fetch_one(store.pool())
        .await
        .unwrap();
    assert_eq!(rows, 6);
}

#[tokio::test]
async fn a_file_database_is_wal_survives_a_reopen_and_opens_read_only() {
    let data = tempfile::tempdir().unwrap();
    let path = data.path().join("nested/actuate.db");
    let store = Store::open(&path).await.unwrap();
    let id = store.create_run(&new_run("a", "sorting")).await.unwrap().id;
    let mode: String = sqlx::query_scalar("PRAGMA journal_mode")
        .fetch_one(store.pool())
        .await
        .unwrap();
    assert_eq!(mode, "wal");

    let reader = Store::open_read_only(&path).await.unwrap();
    assert_eq!(reader.get_run(id).await.unwrap().name, "a");
    assert!(reader.create_run(&new_run("b", "sorting")).await.is_err());
    reader.close().await;
    store.close().await;

    let again = Store::open(&path).await.unwrap();
    assert_eq!(run_count(&again).await, 1);
}

#[tokio::test]
async fn a_progress_point_is_recorded_whole_or_not_at_all() {
    use actuate_store::{PointEvaluation, ProgressPoint};
    let store = Store::open_in_memory().await.unwrap();
    let run = store.create_run(&new_run("a", "sorting")).await.unwrap().id;
    let checkpoint = NewCheckpoint {
        run_id: run,
        step: 2048,
        path: "runs/1/step-0000002048".into(),
        sha256: "a".repeat(64),
        bytes: 10,
    };
    let summary = MetricSummary {
        mean: 1.0,
        ci95: 0.0,
        n: 3,
    };
    let evaluation = PointEvaluation {
        scenario: String::new(),
        episodes: 3,
        seed: 9,
        metrics: [("mean_return".to_string(), summary)].into(),
    };
    let values = [("mean_return", -5.0), ("steps_per_s", 900.0)];
    let mut point = ProgressPoint {
        step: 2048,
        wall_ms: 1,
        values: &values,
        checkpoint: Some(checkpoint.clone()),
        evaluation: Some(PointEvaluation {
            metrics: BTreeMap::new(),
            ..evaluation.clone()
        }),
        best: false,
    };
    // The evaluation lacks mean_return: nothing at all is written.
    let error = store.record_progress(run, &point).await.unwrap_err();
    assert!(error.to_string().starts_with("metrics:"), "{error}");
    assert!(store.metrics_after(run, None).await.unwrap().is_empty());
    assert_eq!(store.latest_checkpoint(run).await.unwrap(), None);

    point.evaluation = Some(evaluation.clone());
    let (c, e) = store.record_progress(run, &point).await.unwrap();
    let (c, e) = (c.unwrap(), e.unwrap());
    assert_eq!(e.checkpoint_id, c.id);
    assert_eq!(store.metrics_after(run, None).await.unwrap().len(), 2);
    assert_eq!(store.evaluations_of_run(run).await.unwrap(), [e]);

    let orphan = ProgressPoint {
        step: 4096,
        checkpoint: None,
        evaluation: Some(evaluation),
        ..point.clone()
    };
    assert!(store.record_progress(run, &orphan).await.is_err());
    let other_step = ProgressPoint {
        step: 4096,
        evaluation: None,
        ..point
    };
    let error = store.record_progress(run, &other_step).await.unwrap_err();
    assert!(error.to_string().starts_with("checkpoint:"), "{error}");
    assert_eq!(store.metrics_after(run, Some(2048)).await.unwrap(), []);
}

#[tokio::test]
async fn the_best_checkpoint_is_the_last_one_a_point_named_best() {
    use actuate_store::ProgressPoint;
    let store = Store::open_in_memory().await.unwrap();
    let run = store
        .create_run(&new_run("a", "singulation"))
        .await
        .unwrap()
        .id;
    let other = store
        .create_run(&new_run("b", "singulation"))
        .await
        .unwrap()
        .id;
    let values = [("mean_return", -5.0)];
    let point = |step: u64, best: bool| ProgressPoint {
        step,
        wall_ms: 1,
        values: &values,
        checkpoint: Some(NewCheckpoint {
            run_id: run,
            step,
            path: format!("runs/{run}/step-{step:010}"),
            sha256: "b".repeat(64),
            bytes: 10,
        }),
        evaluation: None,
        best,
    };
    assert_eq!(store.best_checkpoint(run).await.unwrap(), None);
    let (first, _) = store
        .record_progress(run, &point(1000, true))
        .await
        .unwrap();
    // A later checkpoint that is not better leaves the best where it was.
    store
        .record_progress(run, &point(2000, false))
        .await
        .unwrap();
    assert_eq!(store.best_checkpoint(run).await.unwrap(), first);
    let (third, _) = store
        .record_progress(run, &point(3000, true))
        .await
        .unwrap();
    assert_eq!(store.best_checkpoint(run).await.unwrap(), third);
    assert_eq!(store.best_checkpoint(other).await.unwrap(), None);
    let ids = store.best_checkpoint_ids(&[run, other, 99]).await.unwrap();
    assert_eq!(ids, [(run, third.as_ref().unwrap().id)].into());
    // A best with no checkpoint at its point is refused, and changes nothing.
    let bare = ProgressPoint {
        checkpoint: None,
        ..point(4000, true)
    };
    let error = store.record_progress(run, &bare).await.unwrap_err();
    assert!(error.to_string().starts_with("best:"), "{error}");
    assert_eq!(store.best_checkpoint(run).await.unwrap(), third);
    assert_eq!(store.metrics_after(run, Some(3000)).await.unwrap(), []);
}

/// Migration 0003 moves the evaluations a database at 0002 holds into rows, every metric of
/// them, and drops the task columns.
#[tokio::test]
async fn migration_0003_keeps_the_recorded_evaluations_as_rows() {
    let pool = sqlx::SqlitePool::connect("sqlite::memory:").await.unwrap();
    let run = |sql: &'static str| {
        let pool = pool.clone();
        async move { sqlx::raw_sql(sql).execute(&pool).await.unwrap() }
    };
    run(include_str!("../../../migrations/0001_records.sql")).await;
    run(include_str!(
        "../../../migrations/0002_best_checkpoints.sql"
    ))
    .await;
    run(r#"
        INSERT INTO runs (name, task, algorithm, spec_json, seed, status, total_steps, created_ms)
        VALUES ('a', 'sorting', 'ppo', '{}', 0, 'succeeded', 10, 0);
        INSERT INTO checkpoints (run_id, step, path, sha256, bytes, created_ms)
        VALUES (1, 10, 'runs/1/step-10', '0000000000000000000000000000000000000000000000000000000000000000', 0, 0);
        INSERT INTO evaluations (checkpoint_id, scenario, episodes, seed, mean_return,
            mean_return_ci95, accuracy, pph, metrics_json, created_ms)
        VALUES (1, '', 10, 0, -3.0, 0.5, 0.9, 5900.0,
            '{"mean_return":{"mean":-3.0,"ci95":0.5,"n":10},"accuracy":{"mean":0.9,"ci95":0.1,"n":10},"pph":{"mean":5900.0,"ci95":20.0,"n":10}}',
            0);
    "#)
    .await;
    run(include_str!(
        "../../../migrations/0003_evaluation_metrics.sql"
    ))
    .await;
    let rows: Vec<(String, f64, f64, i64)> = sqlx::query_as(
        "SELECT name, mean, ci95, n FROM evaluation_metrics WHERE evaluation_id = 1 ORDER BY name",
    )
    .fetch_all(&pool)
    .await
    .unwrap();
    assert_eq!(
        rows,
        [
            ("accuracy".to_string(), 0.9, 0.1, 10),
            ("mean_return".to_string(), -3.0, 0.5, 10),
            ("pph".to_string(), 5900.0, 20.0, 10)
        ]
    );
    let columns: Vec<String> =
        sqlx::query_scalar("SELECT name FROM pragma_table_info('evaluations')")
            .fetch_all(&pool)
            .await
            .unwrap();
    assert!(
        !columns.iter().any(|c| c == "accuracy" || c == "pass_rate"),
        "{columns:?}"
    );
}

/// Downsampling keeps what a plot must show: at most `max_points` buckets with increasing
/// steps inside the asked range, each bucket's mean between its envelope, the envelope of a
/// single spike kept whatever the bucket count, and the range's ends honoured.
#[tokio::test]
async fn downsampled_series_keep_their_spikes_and_stay_in_the_range() {
    let store = Store::open_in_memory().await.unwrap();
    let run = store.create_run(&new_run("a", "sorting")).await.unwrap().id;
    for step in 1..=10_000u64 {
        let spike = if step == 7_777 { 1e6 } else { 0.0 };
        let value = (step % 100) as f64 + spike;
        store
            .record_metrics(run, step * 10, step as i64, &[("loss", value)])
            .await
            .unwrap();
    }
    for (range, max_points) in [
        ((None, None), 50),
        ((Some(20_000), Some(90_000)), 7),
        ((None, None), 1),
    ] {
        let series = store
            .metric_envelope(run, "loss", range, max_points)
            .await
            .unwrap();
        assert!(
            !series.is_empty() && series.len() <= max_points,
            "{}",
            series.len()
        );
        assert!(series.windows(2).all(|w| w[0].step < w[1].step));
        let (lo, hi) = (range.0.unwrap_or(10), range.1.unwrap_or(100_000));
        assert!(series.iter().all(|b| b.step >= lo && b.step <= hi));
        assert!(series.iter().all(|b| b.min <= b.value && b.value <= b.max));
        let top = series.iter().map(|b| b.max).fold(f64::MIN, f64::max);
        assert_eq!(
            top,
            1e6 + 77.0,
            "the spike at step 77,770 survives in {range:?}"
        );
        assert_eq!(series.iter().map(|b| b.min).fold(f64::MAX, f64::min), 0.0);
    }
    let narrow = store
        .metric_envelope(run, "loss", (Some(100), Some(130)), 0)
        .await
        .unwrap();
    assert_eq!(
        narrow.iter().map(|b| b.step).collect::<Vec<_>>(),
        [100, 110, 120, 130]
    );
    let none = store
        .metric_envelope(run, "loss", (Some(200_000), None), 10)
        .await
        .unwrap();
    assert!(none.is_empty());
}

#[tokio::test]
async fn a_controller_evaluated_again_on_the_same_episodes_replaces_its_row() {
    let store = Store::open_in_memory().await.unwrap();
    let summary = |mean| MetricSummary {
        mean,
        ci95: 0.0,
        n: 5,
    };
    let new = NewBaseline {
        task: "singulation".into(),
        controller: "greedy".into(),
        scenario: "singulation-s05-paper-code".into(),
        episodes: 5,
        seed: u64::MAX,
        metrics: [
            ("mean_return".to_string(), summary(1.0)),
            ("pass_rate".to_string(), summary(0.8)),
        ]
        .into(),
    };
    let first = store.record_baseline(&new).await.unwrap();
    assert_eq!(first.seed, u64::MAX);
    let mut again = new.clone();
    again.metrics.insert("pass_rate".into(), summary(0.9));
    let replaced = store.record_baseline(&again).await.unwrap();
    assert_eq!(replaced.id, first.id);
    let other_seed = store
        .record_baseline(&NewBaseline {
            seed: 1,
            ..new.clone()
        })
        .await
        .unwrap();
    assert_eq!(
        store.baselines_of_task("singulation").await.unwrap(),
        [replaced.clone(), other_seed]
    );
    assert_eq!(replaced.metrics["pass_rate"], summary(0.9));
    assert!(store.baselines_of_task("sorting").await.unwrap().is_empty());

    // Refused by field, nothing written.
    for (bad, field) in [
        (
            NewBaseline {
                controller: " ".into(),
                ..new.clone()
            },
            "controller",
        ),
        (
            NewBaseline {
                episodes: 0,
                ..new.clone()
            },
            "episodes",
        ),
        (
            NewBaseline {
                metrics: [("pass_rate".to_string(), summary(0.5))].into(),
                ..new.clone()
            },
            "metrics",
        ),
        (
            NewBaseline {
                metrics: [("mean_return".to_string(), summary(f64::NAN))].into(),
                ..new.clone()
            },
            "metrics.mean_return",
        ),
    ] {
        let error = store.record_baseline(&bad).await.unwrap_err();
        assert!(
            matches!(&error, StoreError::Invalid { field: f, .. } if f == field),
            "{field}: {error:?}"
        );
    }
    assert_eq!(
        store.baselines_of_task("singulation").await.unwrap().len(),
        2
    );
}

#[tokio::test]
async fn runs_list_by_name_and_by_their_best_evaluation_page_by_page() {
    use actuate_store::{PointEvaluation, ProgressPoint, RunOrder};
    let store = Store::open_in_memory().await.unwrap();
    let mut ids = Vec::new();
    for name in ["b", "c", "a", "d"] {
        ids.push(
            store
                .create_run(&new_run(name, "sorting"))
                .await
                .unwrap()
                .id,
        );
    }
    // b: accuracy 0.5 at its best; c: 0.9; a: no evaluation; d: 0.9 of another metric only.
    for (run, metric, value) in [
        (ids[0], "accuracy", 0.5),
        (ids[1], "accuracy", 0.9),
        (ids[3], "pph", 0.9),
    ] {
        let point = ProgressPoint {
            step: 10,
            wall_ms: 1,
            values: &[("mean_return", 1.0)],
            checkpoint: Some(NewCheckpoint {
                run_id: run,
                step: 10,
                path: format!("ckpt/{run}"),
                sha256: "0".repeat(64),
                bytes: 0,
            }),
            evaluation: Some(PointEvaluation {
                scenario: String::new(),
                episodes: 2,
                seed: 0,
                metrics: [
                    (
                        "mean_return".to_string(),
                        MetricSummary {
                            mean: 1.0,
                            ci95: 0.0,
                            n: 2,
                        },
                    ),
                    (
                        metric.to_string(),
                        MetricSummary {
                            mean: value,
                            ci95: 0.0,
                            n: 2,
                        },
                    ),
                ]
                .into(),
            }),
            best: true,
        };
        store.record_progress(run, &point).await.unwrap();
    }
    let list = |order, cursor, limit| {
        let filter = RunFilter {
            order,
            rank_by: [("sorting".to_string(), "accuracy".to_string())].into(),
            ..RunFilter::default()
        };
        let store = store.clone();
        async move { store.list_runs(&filter, cursor, limit).await.unwrap() }
    };
    let names = |page: &actuate_store::RunPage| {
        page.runs.iter().map(|r| r.name.clone()).collect::<Vec<_>>()
    };
    assert_eq!(
        names(&list(RunOrder::Name, None, 10).await),
        ["a", "b", "c", "d"]
    );
    // Highest first; without the metric, last and newest first.
    assert_eq!(
        names(&list(RunOrder::Best, None, 10).await),
        ["c", "b", "d", "a"]
    );
    assert_eq!(
        names(&list(RunOrder::Oldest, None, 10).await),
        ["b", "c", "a", "d"]
    );
    // Paged by position: three pages of at most two, each cursor the runs seen.
    let first = list(RunOrder::Best, None, 2).await;
    assert_eq!(
        (names(&first), first.next_cursor, first.total),
        (vec!["c".into(), "b".into()], Some(2), 4)
    );
    let second = list(RunOrder::Best, first.next_cursor, 2).await;
    assert_eq!(
        (names(&second), second.next_cursor),
        (vec!["d".to_string(), "a".to_string()], None)
    );
}
