//! The dashboard's pages and the API additions they read, over HTTP against a whole
//! platform: runs recorded in its store (no training needed) are listed, filtered and paged
//! at `/runs`; a run's page groups its series into charts with data tables whose
//! downsampling keeps a spike; errors of the API come back as pages with its status; the
//! metrics API downsamples to envelopes, zooms to a step range, lists keys and exports CSV.

use actuate_e2e::{SHORT_JOB, start};
use actuate_store::{
    MetricSummary, NewCheckpoint, NewRun, PointEvaluation, ProgressPoint, RunStatus, Store,
};
use serde_json::Value;

/// Points of the long series, and the step of its one spike.
const POINTS: u64 = 5_000;
const SPIKE: u64 = 2_500;

/// A finished sorting run with `POINTS` points of `mean_return` (flat 1.0 but one spike of
/// 100.0), an evaluation series and a loss; two more runs (a group of seeds, a pendulum run).
async fn seed_runs(store: &Store) -> (i64, i64, i64) {
    let run = |name: &str, task: &str, algorithm: &str, seed: u64, group: &str| {
        NewRun {
        name: name.into(),
        task: task.into(),
        algorithm: algorithm.into(),
        spec_json: serde_json::json!({"config_toml": "algorithm = \"ppo\"\n", "overrides": ["ppo.learning_rate=1e-4"]}).to_string(),
        seed,
        group: group.into(),
        total_steps: POINTS * 10,
    }
    };
    let long = store
        .create_run(&run("long", "sorting", "ppo", 0, "g"))
        .await
        .unwrap();
    let other = store
        .create_run(&run("seed1", "sorting", "ppo", 1, "g"))
        .await
        .unwrap();
    let pendulum = store
        .create_run(&run("swing", "pendulum", "sac", 3, ""))
        .await
        .unwrap();
    store.start_run(long.id).await.unwrap();
    for i in 1..=POINTS {
        let step = i * 10;
        let value = if step == SPIKE * 10 { 100.0 } else { 1.0 };
        let mut values = vec![("mean_return", value), ("train/policy_loss", 0.5)];
        if i % 100 == 0 {
            values.push(("eval/accuracy", 0.9));
        }
        store
            .record_metrics(long.id, step, 1_000 + step as i64, &values)
            .await
            .unwrap();
    }
    store
        .finish_run(long.id, RunStatus::Succeeded, None)
        .await
        .unwrap();
    // Seed 1 has a best checkpoint, evaluated: the list shows its accuracy.
    let summary = |mean, ci95| MetricSummary { mean, ci95, n: 4 };
    let point = ProgressPoint {
        step: 100,
        wall_ms: 2_000,
        values: &[("mean_return", 3.0)],
        checkpoint: Some(NewCheckpoint {
            run_id: other.id,
            step: 100,
            path: "checkpoints/seed1/100".into(),
            sha256: "ab".repeat(32),
            bytes: 10,
        }),
        evaluation: Some(PointEvaluation {
            scenario: "sorting-table1".into(),
            episodes: 4,
            seed: 0,
            metrics: [
                ("mean_return".to_string(), summary(3.0, 0.5)),
                ("accuracy".to_string(), summary(0.75, 0.05)),
            ]
            .into(),
        }),
        best: true,
    };
    store.record_progress(other.id, &point).await.unwrap();
    (long.id, other.id, pendulum.id)
}

async fn page(http: &reqwest::Client, url: String) -> (u16, String) {
    let r = http.get(url).send().await.unwrap();
    (r.status().as_u16(), r.text().await.unwrap())
}

/// The runs' rows on a `/runs` page: the ids their links name.
fn run_links(html: &str) -> Vec<i64> {
    html.split("<td class=\"num\"><a href=\"/runs/")
        .skip(1)
        .filter_map(|s| s.split('"').next()?.parse().ok())
        .collect()
}

/// The `href` of the link whose text is `text`, unescaped.
fn href_of(html: &str, text: &str) -> Option<String> {
    let end = html.find(&format!(">{text}</a>"))?;
    let start = html[..end].rfind("href=\"")? + 6;
    let href = html[start..end].split('"').next()?;
    Some(href.replace("&amp;", "&").replace("&#38;", "&"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pages_list_filter_and_page_runs_and_show_a_run_with_its_curves() {
    let p = start(8 << 20).await;
    let http = reqwest::Client::new();
    let (status, empty) = page(&http, format!("{}/", p.url)).await;
    assert_eq!(status, 200, "/ leads to /runs");
    assert!(empty.contains("No runs yet"), "{empty}");
    let (long, other, pendulum) = seed_runs(&p.store).await;

    let (status, all) = page(&http, format!("{}/runs", p.url)).await;
    assert_eq!(status, 200);
    assert_eq!(run_links(&all), [pendulum, other, long], "newest first");
    assert!(all.contains("3 run(s)"), "{all}");
    let (_, filtered) = page(&http, format!("{}/runs?task=pendulum", p.url)).await;
    assert_eq!(run_links(&filtered), [pendulum]);
    let (_, group) = page(&http, format!("{}/runs?group=g&status=", p.url)).await;
    assert_eq!(run_links(&group), [other, long]);
    assert!(group.contains("Cancel group g"), "{group}");
    let (_, none) = page(&http, format!("{}/runs?status=failed", p.url)).await;
    assert!(none.contains("No runs match these filters"), "{none}");
    // Text in a name or group (either case), or an id; LIKE's wildcards are literal.
    let (_, text) = page(&http, format!("{}/runs?text=SEED", p.url)).await;
    assert_eq!(run_links(&text), [other]);
    let (_, text) = page(&http, format!("{}/runs?text={pendulum}", p.url)).await;
    assert_eq!(run_links(&text), [pendulum], "by id (no name holds it)");
    let (_, text) = page(&http, format!("{}/runs?text=%25", p.url)).await;
    assert!(text.contains("No runs match these filters"), "{text}");
    // Oldest first, paged the same way.
    let (_, oldest) = page(&http, format!("{}/runs?order=oldest&page_size=2", p.url)).await;
    assert_eq!(run_links(&oldest), [long, other]);
    let next = href_of(&oldest, "Next page").expect("a next page");
    let (_, rest) = page(&http, format!("{}{next}", p.url)).await;
    assert_eq!(run_links(&rest), [pendulum]);
    // By name; by the best evaluation (only seed1 has one), the rest newest first, paged by
    // position; the headings sort too, the chosen one marked.
    let (_, by_name) = page(&http, format!("{}/runs?order=name", p.url)).await;
    assert_eq!(run_links(&by_name), [long, other, pendulum]);
    assert!(by_name.contains(r#"aria-sort="ascending""#), "{by_name}");
    let (_, best) = page(&http, format!("{}/runs?order=best&page_size=2", p.url)).await;
    assert_eq!(run_links(&best), [other, pendulum]);
    let next = href_of(&best, "Next page").expect("a next page");
    let (_, rest) = page(&http, format!("{}{next}", p.url)).await;
    assert_eq!(run_links(&rest), [long]);
    let heading = href_of(
        &all,
        "Best<span class=\"visually-hidden\">, sort best first</span>",
    )
    .expect("a sorting heading");
    assert_eq!(heading, "/runs?order=best");
    let (status, bad) = page(&http, format!("{}/runs?order=sideways", p.url)).await;
    assert_eq!(status, 400);
    assert!(bad.contains("order:"), "{bad}");
    // The best checkpoint's main metric, with its interval.
    let row = all
        .split("id=\"select-")
        .find(|r| r.starts_with(&other.to_string()))
        .unwrap();
    assert!(row.contains("0.7500 ± 0.05000"), "{row}");

    // Keyset pages: the next page's link carries the filters and the token.
    let (_, first) = page(&http, format!("{}/runs?page_size=2", p.url)).await;
    assert_eq!(run_links(&first), [pendulum, other]);
    let next = href_of(&first, "Next page").expect("a next page");
    let (_, second) = page(&http, format!("{}{next}", p.url)).await;
    assert_eq!(run_links(&second), [long]);
    assert!(href_of(&second, "Next page").is_none());
    assert_eq!(
        href_of(&second, "First page").as_deref(),
        Some("/runs?page_size=2")
    );

    // The API's refusals come back as pages with its status and the field.
    let (status, bad) = page(&http, format!("{}/runs?status=bogus", p.url)).await;
    assert_eq!(status, 400);
    assert!(bad.contains("status: unknown status"), "{bad}");
    let (status, missing) = page(&http, format!("{}/runs/999999", p.url)).await;
    assert_eq!(status, 404, "{missing}");
    let (status, bad) = page(&http, format!("{}/runs/abc", p.url)).await;
    assert_eq!(status, 400);
    assert!(bad.contains("run_id"), "{bad}");

    // A run's page: charts grouped from its keys, with the registry's names.
    let (status, run) = page(&http, format!("{}/runs/{long}", p.url)).await;
    assert_eq!(status, 200);
    assert!(run.contains(&format!("data-run-id=\"{long}\"")));
    assert!(run.contains("data-status=\"succeeded\""));
    let groups = run
        .split("<script id=\"chart-groups\" type=\"application/json\">")
        .nth(1)
        .and_then(|s| s.split("</script>").next())
        .expect("the chart groups");
    let groups: Value = serde_json::from_str(groups).unwrap();
    let ids: Vec<&str> = groups
        .as_array()
        .unwrap()
        .iter()
        .map(|g| g["id"].as_str().unwrap())
        .collect();
    assert_eq!(ids, ["return", "eval-accuracy", "losses"]);
    assert_eq!(groups[1]["title"], "Sorting accuracy");
    assert!(run.contains("<code>ppo.learning_rate=1e-4</code>"), "{run}");
    // The table of the 5,000-point series is downsampled, and its spike survives in a
    // bucket's max.
    let table = run
        .split("<caption>training: ")
        .nth(1)
        .and_then(|s| s.split("</table>").next())
        .expect("the return's table");
    let rows = table.matches("<tr><td").count();
    assert!((50..=100).contains(&rows), "{rows} rows");
    assert!(table.contains("<td class=\"num\">100.0</td>"), "{table}");

    // The bundle, where the build made one, is served for good under its hashed name.
    if let Some(js) = run
        .split("<script type=\"module\" src=\"")
        .nth(1)
        .and_then(|s| s.split('"').next())
    {
        let r = http.get(format!("{}{js}", p.url)).send().await.unwrap();
        assert_eq!(r.status(), 200);
        assert_eq!(
            r.headers()["cache-control"],
            "public, max-age=31536000, immutable"
        );
        assert!(
            r.headers()["content-type"]
                .to_str()
                .unwrap()
                .starts_with("text/javascript")
        );
    } else {
        assert_ne!(
            std::env::var("ACTUATE_DASHBOARD_BUILD").as_deref(),
            Ok("require"),
            "built with ACTUATE_DASHBOARD_BUILD=require, yet no script on the page"
        );
    }
    let r = http
        .get(format!("{}/assets/nope.js", p.url))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn metrics_come_as_envelopes_zoom_to_a_range_list_their_keys_and_export_as_csv() {
    let p = start(8 << 20).await;
    let http = reqwest::Client::new();
    let (long, other, _) = seed_runs(&p.store).await;
    let get = |path: String| {
        let http = http.clone();
        let url = format!("{}/api/v1{path}", p.url);
        async move {
            let r = http.get(url).send().await.unwrap();
            (r.status().as_u16(), r.json::<Value>().await.unwrap())
        }
    };

    let (status, m) = get(format!(
        "/runs/{long}/metrics?keys=mean_return&max_points=50"
    ))
    .await;
    assert_eq!(status, 200, "{m}");
    let s = &m["series"][0];
    let column = |name: &str| -> Vec<f64> {
        s[name]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let (steps, values, min, max) = (
        column("steps"),
        column("values"),
        column("min"),
        column("max"),
    );
    assert!(
        steps.len() <= 50 && steps.len() >= 45,
        "{} points",
        steps.len()
    );
    assert!(steps.windows(2).all(|w| w[0] < w[1]));
    assert!((0..steps.len()).all(|i| min[i] <= values[i] && values[i] <= max[i]));
    assert_eq!(
        max.iter().cloned().fold(0.0, f64::max),
        100.0,
        "the spike survives"
    );
    assert_eq!(s["wall_ms"].as_array().unwrap().len(), steps.len());

    // Zoomed: the range's raw points.
    let (_, zoomed) = get(format!(
        "/runs/{long}/metrics?keys=mean_return&max_points=0&from_step=10000&to_step=19990"
    ))
    .await;
    let steps = zoomed["series"][0]["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 1_000);
    assert_eq!(
        (steps[0].as_u64(), steps[999].as_u64()),
        (Some(10_000), Some(19_990))
    );
    let (status, e) = get(format!("/runs/{long}/metrics?from_step=10&to_step=5")).await;
    assert_eq!(
        (status, e["field"].as_str()),
        (400, Some("from_step")),
        "{e}"
    );

    let (_, keys) = get(format!("/runs/{long}/metric-keys")).await;
    assert_eq!(
        keys["keys"],
        serde_json::json!(["eval/accuracy", "mean_return", "train/policy_loss"])
    );
    let (_, keys) = get(format!("/runs/{other}/metric-keys")).await;
    assert_eq!(
        keys["keys"],
        serde_json::json!(["mean_return"]),
        "its one progress point"
    );
    let (status, e) = get("/runs/999999/metric-keys".into()).await;
    assert_eq!((status, e["field"].as_str()), (404, Some("run_id")), "{e}");

    // CSV: every point, long form, as a download.
    let r = http
        .get(format!(
            "{}/api/v1/runs/{long}/metrics.csv?keys=mean_return,eval/accuracy",
            p.url
        ))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["content-type"], "text/csv; charset=utf-8");
    assert_eq!(
        r.headers()["content-disposition"],
        format!("attachment; filename=\"run-{long}-metrics.csv\"")
    );
    let csv = r.text().await.unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "step,wall_ms,key,value");
    assert_eq!(lines.len() as u64, 1 + POINTS + POINTS / 100);
    assert_eq!(lines[1], "10,1010,mean_return,1");
    assert!(lines.contains(&"25000,26000,mean_return,100"));
    let r = http
        .get(format!("{}/api/v1/runs/999999/metrics.csv", p.url))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
}

/// What the submit form reads and calls: the server's configs, a check that records
/// nothing, a group of seeds recorded all or none, refusals naming the form's fields.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_submit_form_lists_configs_checks_jobs_and_submits_groups_all_or_nothing() {
    let p = start(8 << 20).await;
    let http = reqwest::Client::new();
    let api = |path: &str| format!("{}/api/v1{path}", p.url);
    let post = |path: &str, body: Value| {
        let request = http
            .post(api(path))
            .bearer_auth(actuate_e2e::TOKEN)
            .json(&body);
        async move {
            let r = request.send().await.unwrap();
            (r.status().as_u16(), r.json::<Value>().await.unwrap())
        }
    };
    let total = || {
        let request = http.get(api("/runs"));
        async move { request.send().await.unwrap().json::<Value>().await.unwrap()["total"].clone() }
    };

    let configs: Value = http
        .get(api("/configs"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let configs = configs["configs"].as_array().unwrap();
    let names: Vec<&str> = configs
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert!(names.windows(2).all(|w| w[0] < w[1]), "by name: {names:?}");
    assert!(
        names.contains(&"sorting-ppo") && names.contains(&"pendulum-sac"),
        "{names:?}"
    );
    assert!(
        !names.contains(&"sorting-table1"),
        "a scenario is not a training config"
    );
    let sorting = configs.iter().find(|c| c["name"] == "sorting-ppo").unwrap();
    assert_eq!(
        (&sorting["task"], &sorting["algorithm"]),
        (&Value::from("sorting"), &Value::from("ppo"))
    );
    // A config that extends another comes whole: the service refuses `extends`.
    assert!(
        configs
            .iter()
            .all(|c| !c["config_toml"].as_str().unwrap().contains("extends"))
    );

    // Checked: the resolved config, nothing recorded.
    let (status, v) = post(
        "/runs/validate",
        serde_json::json!({"config_toml": SHORT_JOB, "overrides": ["ppo.learning_rate=1e-4"], "seed": 4}),
    )
    .await;
    assert_eq!(status, 200, "{v}");
    assert_eq!(
        (
            v["task"].as_str(),
            v["seed"].as_u64(),
            v["total_steps"].as_u64()
        ),
        (Some("sorting"), Some(4), Some(256))
    );
    let resolved = v["config_toml"].as_str().unwrap();
    assert!(resolved.contains("learning_rate = 0.0001"), "{resolved}");
    let (status, e) = post(
        "/runs/validate",
        serde_json::json!({"config_toml": SHORT_JOB, "overrides": ["ppo.learning_rat=1"]}),
    )
    .await;
    assert_eq!(
        (status, e["field"].as_str()),
        (400, Some("overrides[0]")),
        "{e}"
    );
    let (status, e) = post(
        "/runs/validate",
        serde_json::json!({"config_toml": SHORT_JOB, "max_minutes": -1.0}),
    )
    .await;
    assert_eq!(
        (status, e["field"].as_str()),
        (400, Some("max_minutes")),
        "{e}"
    );
    assert_eq!(total().await, 0, "checking records nothing");

    // A group: refused whole, or recorded whole.
    for (seeds, field) in [
        (serde_json::json!([1, 1]), "seeds"),
        (serde_json::json!([]), "seeds"),
    ] {
        let (status, e) = post(
            "/run-groups",
            serde_json::json!({"run": {"config_toml": SHORT_JOB}, "seeds": seeds}),
        )
        .await;
        assert_eq!((status, e["field"].as_str()), (400, Some(field)), "{e}");
    }
    let (status, e) = post(
        "/run-groups",
        serde_json::json!({"run": {"config_toml": SHORT_JOB, "overrides": ["nope=1"]}, "seeds": [0, 1]}),
    )
    .await;
    assert_eq!(
        (status, e["field"].as_str()),
        (400, Some("run.overrides[0]")),
        "{e}"
    );
    assert_eq!(total().await, 0, "nothing half-submitted");
    let (status, g) = post(
        "/run-groups",
        serde_json::json!({"run": {"config_toml": SHORT_JOB, "name": "pair", "max_minutes": 5.0}, "seeds": [7, 8]}),
    )
    .await;
    assert_eq!(status, 201, "{g}");
    let group = g["group"].as_str().unwrap();
    assert!(group.starts_with("pair-"), "{group}");
    let runs = g["runs"].as_array().unwrap();
    let seeds: Vec<u64> = runs.iter().map(|r| r["seed"].as_u64().unwrap()).collect();
    assert_eq!(seeds, [7, 8]);
    assert!(runs.iter().all(|r| r["group"] == group));
    assert_eq!(total().await, 2);
    let id = runs[0]["run_id"].as_i64().unwrap();
    let (_, run) = {
        let r = http.get(api(&format!("/runs/{id}"))).send().await.unwrap();
        (r.status(), r.json::<Value>().await.unwrap())
    };
    assert_eq!(run["spec"]["max_minutes"], 5.0, "{run}");
    assert_eq!(run["spec"]["group"].as_str(), Some(group), "{run}");

    // The form's page: the configs to pick, one's TOML loaded, a run cloned.
    let (status, form) = page(&http, format!("{}/submit?config=pendulum-sac", p.url)).await;
    assert_eq!(status, 200);
    assert!(
        form.contains("<option value=\"pendulum-sac\" selected>"),
        "{form}"
    );
    assert!(
        form.contains("algorithm = &#34;sac&#34;") || form.contains("algorithm = &quot;sac&quot;"),
        "{form}"
    );
    let (_, clone) = page(&http, format!("{}/submit?from_run={id}", p.url)).await;
    assert!(clone.contains(&format!("value=\"{group}\"")), "{clone}");
    assert!(clone.contains("value=\"7\""), "the seed: {clone}");
    let (status, _) = page(&http, format!("{}/submit?from_run=0", p.url)).await;
    assert_eq!(status, 400);
}

/// `/compare`: a group as its seeds' mean with a Student-t band on a common step grid (n
/// shown), a single run as its curve, final and best values per group with their interval,
/// the last evaluation's rates with Wilson's interval; bad ids refused by field.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compare_draws_a_group_as_a_band_across_seeds_and_tabulates_intervals() {
    let p = start(8 << 20).await;
    let http = reqwest::Client::new();
    let mut ids = Vec::new();
    // Three seeds, recorded every 100 steps to 1,000, each a line through its seed: 1, 2, 3.
    for seed in 1..=3u64 {
        let run = p
            .store
            .create_run(&NewRun {
                name: format!("s{seed}"),
                task: "sorting".into(),
                algorithm: "ppo".into(),
                spec_json: "{}".into(),
                seed,
                group: "trio".into(),
                total_steps: 1_000,
            })
            .await
            .unwrap();
        for step in (100..=1_000).step_by(100) {
            let v = seed as f64 * step as f64 / 1_000.0;
            p.store
                .record_metrics(
                    run.id,
                    step,
                    step as i64,
                    &[("mean_return", v), ("eval/accuracy", v / 4.0)],
                )
                .await
                .unwrap();
        }
        ids.push(run.id);
    }
    let (status, html) = page(
        &http,
        format!("{}/compare?groups=trio&runs={}", p.url, ids[0]),
    )
    .await;
    assert_eq!(status, 200, "{html}");
    let data = html
        .split("<script id=\"compare-data\" type=\"application/json\">")
        .nth(1)
        .and_then(|s| s.split("</script>").next())
        .expect("the charts' data");
    let charts: Value = serde_json::from_str(data).unwrap();
    let ret = &charts[0];
    assert_eq!(ret["id"], "return");
    let lines = ret["lines"].as_array().unwrap();
    let band = lines
        .iter()
        .find(|l| l["lo"].is_array())
        .expect("the group's band");
    assert!(
        band["label"].as_str().unwrap().contains("n ≤ 3"),
        "{}",
        band["label"]
    );
    let last = band["xs"].as_array().unwrap().len() - 1;
    assert_eq!(band["xs"][last], 1000.0);
    // At step 1,000: 1, 2, 3 → mean 2, half-width 4.303/√3 = 2.484.
    assert_eq!(band["ys"][last], 2.0);
    assert!(
        (band["hi"][last].as_f64().unwrap() - 4.4843).abs() < 1e-3,
        "{}",
        band["hi"][last]
    );
    assert_eq!(band["n"][last], 3);
    let seeds = lines.iter().filter(|l| l["seed"] == true).count();
    assert_eq!(seeds, 3, "each seed, for the toggle");
    assert!(lines.iter().any(|l| {
        l["label"] == "run 1"
            || l["label"]
                .as_str()
                .unwrap()
                .starts_with(&format!("run {}", ids[0]))
    }));
    // The table: the group's final return 2 ± 2.484 over 3 seeds; the run's own final 1.
    assert!(
        html.contains("<td class=\"num\">2.000 ± 2.484</td>"),
        "{html}"
    );
    assert!(html.contains("<td class=\"num\">1.000</td>"), "{html}");

    let (status, bad) = page(&http, format!("{}/compare?runs=1,x", p.url)).await;
    assert_eq!(status, 400);
    assert!(
        bad.contains("runs: &#34;x&#34; is not a run id")
            || bad.contains("runs: &quot;x&quot; is not a run id"),
        "{bad}"
    );
    let (status, empty) = page(&http, format!("{}/compare", p.url)).await;
    assert_eq!(status, 200);
    assert!(empty.contains("Nothing to compare yet"), "{empty}");
    let (status, _) = page(&http, format!("{}/compare?runs=999999", p.url)).await;
    assert_eq!(status, 404);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_evaluations_page_tabulates_a_policy_beside_its_baseline_with_links_and_intervals() {
    let p = start(8 << 20).await;
    let http = reqwest::Client::new();
    let (status, empty) = page(&http, format!("{}/evaluations", p.url)).await;
    assert_eq!(status, 200, "{empty}");
    // The first task with tables is the default; none of its policies is evaluated yet.
    assert!(
        empty.contains("No policy of singulation has been evaluated"),
        "{empty}"
    );
    assert!(
        empty.contains(r#"data-controller="greedy""#),
        "a baseline to evaluate"
    );

    // A sorting PPO run of the committed config, its checkpoint evaluated on Table 1's setting.
    let config = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../configs/sorting-ppo.toml"
    ))
    .unwrap();
    let run = p
        .store
        .create_run(&NewRun {
            name: "sorting-ppo".into(),
            task: "sorting".into(),
            algorithm: "ppo".into(),
            spec_json: serde_json::json!({"name": "", "config_toml": config, "group": ""})
                .to_string(),
            seed: 0,
            group: String::new(),
            total_steps: 100,
        })
        .await
        .unwrap();
    let summary = |mean, ci95| MetricSummary { mean, ci95, n: 10 };
    let point = ProgressPoint {
        step: 100,
        wall_ms: 2_000,
        values: &[("mean_return", 3.0)],
        checkpoint: Some(NewCheckpoint {
            run_id: run.id,
            step: 100,
            path: "checkpoints/sorting/100".into(),
            sha256: "cd".repeat(32),
            bytes: 10,
        }),
        evaluation: Some(PointEvaluation {
            scenario: "sorting-table1".into(),
            episodes: 10,
            seed: 0,
            metrics: [
                ("mean_return".to_string(), summary(3.0, 0.5)),
                ("accuracy".to_string(), summary(0.8, 0.05)),
                ("pph".to_string(), summary(5_234.0, 120.0)),
            ]
            .into(),
        }),
        best: true,
    };
    let recorded = p.store.record_progress(run.id, &point).await.unwrap();
    let checkpoint = recorded.0.unwrap().id;

    let (status, html) = page(&http, format!("{}/evaluations?task=sorting", p.url)).await;
    assert_eq!(status, 200, "{html}");
    assert!(
        html.contains("Accuracy and throughput per scenario"),
        "{html}"
    );
    // Accuracy with Wilson's interval over 10 episodes, linked to its run and checkpoint;
    // throughput ± its recorded half-width.
    let href = href_of(&html, "0.800 [0.490, 0.943]").unwrap_or_else(|| panic!("{html}"));
    assert_eq!(href, format!("/runs/{}#checkpoint-{checkpoint}", run.id));
    assert!(html.contains("5,234 ± 120.0"), "{html}");
    // Beside the seed's own numbers (≈ 97 % at 6,000 pph in simulation, §4.1.7).
    assert!(html.contains("As the paper reports them"), "{html}");
    assert!(html.contains(r#"<td class="num">0.970</td>"#), "{html}");
    // The other columns offer the policy's checkpoint, the heuristic its baseline, each on
    // the episodes of the column.
    assert!(
        html.contains(&format!(">Evaluate checkpoint {checkpoint}<")),
        "{html}"
    );
    assert!(
        html.contains(r#"data-controller="heuristic" data-scenario="sorting-table1" data-episodes="10" data-seed="0""#),
        "{html}"
    );
    let (status, bad) = page(&http, format!("{}/evaluations?task=juggling", p.url)).await;
    assert_eq!(status, 400);
    assert!(bad.contains("The tables could not be read"), "{bad}");
}
