//! What an operator relies on, end to end in one process: a request id sent to the gateway
//! is in the training service's log line for that call (and comes back in the response);
//! `/metrics` is Prometheus text whose counters count the calls made; `/readyz` is 200 with
//! the four services up and 503 naming the one stopped; a diverged run records why; errors
//! about missing files or checkpoints name no server path.
//!
//! One test, one process: the log subscriber and the metrics registry are the process's.

use std::io::Write;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use actuate_e2e::{TOKEN, start};
use serde_json::{Value, json};

/// Every log line of the process, as the text format writes them.
#[derive(Clone, Default)]
struct Captured(Arc<Mutex<Vec<u8>>>);

impl Write for Captured {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Captured {
    fn text(&self) -> String {
        String::from_utf8_lossy(&self.0.lock().unwrap()).into_owned()
    }
}

fn capture_logs() -> Captured {
    let captured = Captured::default();
    let writer = captured.clone();
    tracing_subscriber::fmt()
        .with_env_filter("info")
        .with_ansi(false)
        .with_writer(move || writer.clone())
        .init();
    captured
}

/// The value of counter `name` with `labels` in the Prometheus text `text` (0 when absent).
fn counter(text: &str, name: &str, labels: &[(&str, &str)]) -> f64 {
    let lines = text.lines().map(|l| Ok(l.to_string()));
    let scrape = prometheus_parse::Scrape::parse(lines).expect("/metrics parses");
    scrape
        .samples
        .iter()
        .filter(|s| s.metric == name)
        .filter(|s| labels.iter().all(|(k, v)| s.labels.get(k) == Some(*v)))
        .map(|s| match s.value {
            prometheus_parse::Value::Counter(v) | prometheus_parse::Value::Untyped(v) => v,
            _ => 0.0,
        })
        .sum()
}

async fn metrics_text(http: &reqwest::Client, url: &str) -> String {
    let response = http.get(format!("{url}/metrics")).send().await.unwrap();
    assert_eq!(response.status(), 200);
    let kind = response.headers()["content-type"]
        .to_str()
        .unwrap()
        .to_string();
    assert!(kind.starts_with("text/plain"), "{kind}");
    response.text().await.unwrap()
}

/// `/readyz` until `want` (services take a moment to start), at most 10 s.
async fn readyz(http: &reqwest::Client, url: &str, want: u16) -> Value {
    let start = Instant::now();
    loop {
        let response = http.get(format!("{url}/readyz")).send().await.unwrap();
        let status = response.status().as_u16();
        let body: Value = response.json().await.unwrap();
        if status == want || start.elapsed() > Duration::from_secs(10) {
            assert_eq!(status, want, "{body}");
            return body;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

const DIVERGING: &str = r#"
algorithm = "ppo"
total_steps = 4096
[env]
task = "pendulum"
[ppo]
learning_rate = 1e6
max_grad_norm = 1e30
n_steps = 256
batch_size = 64
n_epochs = 10
"#;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn operators_see_ids_metrics_readiness_and_clean_errors() {
    let logs = capture_logs();
    let mut p = start(8 << 20).await;
    let url = p.url.clone();
    let http = reqwest::Client::new();
    // Counted from the first request on, before anyone asked for /metrics.
    let first = http
        .get(format!("{url}/api/v1/tasks"))
        .send()
        .await
        .unwrap();
    assert_eq!(first.status(), 200);
    let ready = readyz(&http, &url, 200).await;
    assert_eq!(ready["ready"], true, "{ready}");

    // The request id goes gateway → training and comes back.
    let before = metrics_text(&http, &url).await;
    let tasks = [
        ("method", "GET"),
        ("route", "/api/v1/tasks"),
        ("status", "200"),
    ];
    assert!(
        counter(&before, "actuate_http_requests_total", &tasks) >= 1.0,
        "{before}"
    );
    let response = http
        .post(format!("{url}/api/v1/runs"))
        .bearer_auth(TOKEN)
        .header("x-request-id", "e2e-request-42")
        .json(&json!({"config_toml": "algorithm = \"ppo\"\n"}))
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), 400);
    assert_eq!(response.headers()["x-request-id"], "e2e-request-42");
    let made = http
        .get(format!("{url}/api/v1/tasks"))
        .send()
        .await
        .unwrap();
    assert_eq!(made.headers()["x-request-id"].len(), 16, "an id is made");
    http.get(format!("{url}/api/v1/tasks"))
        .send()
        .await
        .unwrap();
    let line = logs
        .text()
        .lines()
        .find(|l| {
            l.contains("e2e-request-42")
                && l.contains("actuate.training.v1.Training")
                && l.contains("SubmitJob")
        })
        .map(str::to_string);
    let line = line.unwrap_or_else(|| panic!("no training log line:\n{}", logs.text()));
    assert!(line.contains("INVALID_ARGUMENT"), "{line}");

    // A made-up method is one label, not a series of its own.
    let brew = reqwest::Method::from_bytes(b"BREW").unwrap();
    http.request(brew, format!("{url}/api/v1/tasks"))
        .send()
        .await
        .unwrap();

    // The counters count those calls.
    let after = metrics_text(&http, &url).await;
    assert!(!after.contains("BREW"), "a client's method became a label");
    assert!(
        counter(
            &after,
            "actuate_http_requests_total",
            &[("method", "OTHER")]
        ) >= 1.0,
        "{after}"
    );
    // Only the scrape itself is in flight.
    let in_flight = after
        .lines()
        .find_map(|l| l.strip_prefix("actuate_http_requests_in_flight "))
        .map(|v| v.trim().parse::<f64>().unwrap());
    assert_eq!(in_flight, Some(1.0), "{after}");
    let delta = |name: &str, labels: &[(&str, &str)]| {
        counter(&after, name, labels) - counter(&before, name, labels)
    };
    let tasks = [
        ("method", "GET"),
        ("route", "/api/v1/tasks"),
        ("status", "200"),
    ];
    assert_eq!(delta("actuate_http_requests_total", &tasks), 2.0);
    let runs = [
        ("method", "POST"),
        ("route", "/api/v1/runs"),
        ("status", "400"),
    ];
    assert_eq!(delta("actuate_http_requests_total", &runs), 1.0);
    let list = [
        ("service", "actuate.sim.v1.Simulation"),
        ("method", "ListTasks"),
        ("code", "OK"),
    ];
    assert_eq!(delta("actuate_rpc_requests_total", &list), 2.0);
    let submit = [("method", "SubmitJob"), ("code", "INVALID_ARGUMENT")];
    assert_eq!(delta("actuate_rpc_requests_total", &submit), 1.0);
    assert!(after.contains("actuate_http_request_duration_seconds_bucket"));

    // Overrides are the config's keys (`scenario.` ones the scenario's), refused by name
    // before anything is recorded.
    let runs_before = p
        .store
        .list_runs(&Default::default(), None, 1)
        .await
        .unwrap()
        .total;
    for (overrides, field) in [
        (json!(["scenario.region=G"]), "overrides[0]"),
        (
            json!(["ppo.n_steps=128", "ppo.learnin_rate=1"]),
            "overrides[1]",
        ),
        (json!(["no-equals-sign"]), "overrides[0]"),
    ] {
        let (status, e) = post(
            &http,
            &url,
            json!({"config_toml": DIVERGING, "overrides": overrides}),
        )
        .await;
        assert_eq!((status, e["field"].as_str()), (400, Some(field)), "{e}");
    }
    let runs_after = p
        .store
        .list_runs(&Default::default(), None, 1)
        .await
        .unwrap()
        .total;
    assert_eq!(runs_after, runs_before, "a refused job leaves no run");

    // A diverged run records why, and says which key to change.
    let (status, run) = post(&http, &url, json!({"config_toml": DIVERGING})).await;
    assert_eq!(status, 201, "{run}");
    let id = run["run_id"].as_i64().unwrap();
    let run = finished(&http, &url, id).await;
    assert_eq!(run["status"], "failed", "{run}");
    let error = run["error"].as_str().unwrap();
    assert!(
        error.starts_with("training diverged:") && error.contains("ppo.learning_rate"),
        "{error}"
    );

    // Missing files are named by their name only, never by where they are on the server.
    let data = p.data.path().display().to_string();
    let missing_scenario = DIVERGING.replace(
        "task = \"pendulum\"",
        "task = \"pendulum\"\nscenario = \"no-such-scenario.toml\"",
    );
    let (status, e) = post(&http, &url, json!({"config_toml": missing_scenario})).await;
    assert_eq!(
        (status, e["field"].as_str()),
        (400, Some("config_toml.env.scenario")),
        "{e}"
    );
    let message = e["message"].as_str().unwrap();
    assert!(message.contains("no-such-scenario.toml"), "{message}");
    assert!(!message.contains('/'), "{message}");
    // A checkpoint whose files went away.
    let gone = p
        .store
        .record_checkpoint(&actuate_store::NewCheckpoint {
            run_id: id,
            step: 1,
            path: "runs/gone/step-0000000001".into(),
            sha256: "0".repeat(64),
            bytes: 0,
        })
        .await
        .unwrap();
    let (status, e) = post_to(
        &http,
        &format!("{url}/api/v1/policies"),
        json!({"checkpoint_id": gone.id}),
    )
    .await;
    assert_eq!(status, 409, "{e}");
    let message = e["message"].as_str().unwrap();
    assert!(message.contains("no longer in the data directory"), "{e}");
    assert!(
        !message.contains(&data) && !message.contains("runs/gone"),
        "{e}"
    );
    let (status, e) = post_to(
        &http,
        &format!("{url}/api/v1/policies"),
        json!({"path": format!("{data}/runs/77/step-0000000001")}),
    )
    .await;
    assert!((400..500).contains(&status), "{status} {e}");
    assert!(!e["message"].as_str().unwrap().contains(&data), "{e}");

    // Readiness follows the services.
    assert!(p.stop("vision"));
    let down = readyz(&http, &url, 503).await;
    assert_eq!(down["ready"], false, "{down}");
    assert!(
        down["message"].as_str().unwrap().contains("vision"),
        "{down}"
    );
    assert_eq!(down["services"]["training"], "serving", "{down}");
}

async fn post(http: &reqwest::Client, url: &str, body: Value) -> (u16, Value) {
    post_to(http, &format!("{url}/api/v1/runs"), body).await
}

async fn post_to(http: &reqwest::Client, url: &str, body: Value) -> (u16, Value) {
    let response = http
        .post(url)
        .bearer_auth(TOKEN)
        .json(&body)
        .send()
        .await
        .unwrap();
    let status = response.status().as_u16();
    (status, response.json().await.unwrap_or(Value::Null))
}

/// Run `id` once it is no longer queued or running (at most 120 s).
async fn finished(http: &reqwest::Client, url: &str, id: i64) -> Value {
    let start = Instant::now();
    loop {
        let run: Value = http
            .get(format!("{url}/api/v1/runs/{id}"))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        let status = run["status"].as_str().unwrap_or_default();
        if !matches!(status, "queued" | "running") || start.elapsed() > Duration::from_secs(120) {
            return run;
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}
