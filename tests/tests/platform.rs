//! The platform end to end, in one process: through REST a short PPO job on sorting is
//! submitted, followed over SSE to completion, its metrics, checkpoint and evaluation found
//! in the store; the checkpoint is loaded in the policy service and acts on an observation
//! from the simulation service; through gRPC an env is created, stepped and rendered and the
//! frame's parcels detected; an episode streams under the loaded policy; 64 gRPC clients
//! act at once without an error. Bad input gets 400 naming the field, 401, 404 or 413, and
//! leaves no row behind.

use std::time::{Duration, Instant};

use actuate_e2e::{SHORT_JOB, TOKEN, start};
use actuate_gateway::PeerAddrs;
use actuate_proto::common::v1::{Action, Observation};
use actuate_proto::policy::v1::ActRequest;
use actuate_proto::policy::v1::policy_client::PolicyClient;
use actuate_proto::sim::v1::simulation_client::SimulationClient;
use actuate_proto::sim::v1::stream_episode_request::Driver;
use actuate_proto::sim::v1::{CreateEnvRequest, RenderRequest, StepRequest, StreamEpisodeRequest};
use actuate_proto::vision::v1::vision_client::VisionClient;
use actuate_proto::vision::v1::{DetectRequest, Image};
use actuate_store::RunFilter;
use serde_json::{Value, json};

fn client() -> reqwest::Client {
    reqwest::Client::new()
}

async fn json_of(response: reqwest::Response) -> (u16, Value) {
    let status = response.status().as_u16();
    (status, response.json().await.unwrap_or(Value::Null))
}

/// GET `url`: the status and the JSON body (`null` when it is not JSON).
async fn get(http: &reqwest::Client, url: impl reqwest::IntoUrl) -> (u16, Value) {
    json_of(http.get(url).send().await.unwrap()).await
}

/// Asserts a refusal: its status and the field its error names.
fn refused((status, e): (u16, Value), want: u16, field: &str) {
    assert_eq!((status, e["field"].as_str()), (want, Some(field)), "{e}");
}

/// POST `body` to `url` with the token.
async fn post(http: &reqwest::Client, url: impl reqwest::IntoUrl, body: Value) -> (u16, Value) {
    json_of(
        http.post(url)
            .bearer_auth(TOKEN)
            .json(&body)
            .send()
            .await
            .unwrap(),
    )
    .await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_goes_from_rest_to_records_to_a_served_policy() {
    let p = start(8 << 20).await;
    let http = client();
    let (status, run) = post(
        &http,
        format!("{}/api/v1/runs", p.url),
        json!({"config_toml": SHORT_JOB, "name": "e2e"}),
    )
    .await;
    assert_eq!(status, 201, "{run}");
    let id = run["run_id"].as_i64().unwrap();

    // Follow it over SSE to its end.
    let mut events = http
        .get(format!("{}/api/v1/runs/{id}/events", p.url))
        .send()
        .await
        .unwrap();
    assert_eq!(events.headers()["content-type"], "text/event-stream");
    let mut text = String::new();
    while let Some(chunk) = events.chunk().await.unwrap() {
        text.push_str(&String::from_utf8_lossy(&chunk));
        if text.contains("event: run") {
            break;
        }
    }
    assert_eq!(text.matches("event: progress").count(), 2, "{text}");
    // The `run` event's block (its fields in any order, up to the blank line).
    let block = text
        .split("\n\n")
        .find(|b| b.contains("event: run"))
        .unwrap();
    let last = block
        .lines()
        .find_map(|l| l.strip_prefix("data: "))
        .unwrap();
    let last: Value = serde_json::from_str(last).unwrap();
    assert_eq!(last["status"], "succeeded", "{last}");
    assert!(
        text.contains("id: 128\n") && text.contains("id: end\n"),
        "{text}"
    );
    // Picking up after step 128 (as a reconnecting EventSource does with Last-Event-ID)
    // sends only what came after; a reconnect after the end gets 204, which stops it.
    let events = format!("{}/api/v1/runs/{id}/events", p.url);
    let resumed = http
        .get(format!("{events}?after_step=128"))
        .send()
        .await
        .unwrap();
    let resumed = resumed.text().await.unwrap();
    assert_eq!(resumed.matches("event: progress").count(), 1, "{resumed}");
    assert!(resumed.contains("id: 256\n"), "{resumed}");
    let again = http
        .get(&events)
        .header("Last-Event-ID", "128")
        .send()
        .await
        .unwrap();
    assert_eq!(
        again
            .text()
            .await
            .unwrap()
            .matches("event: progress")
            .count(),
        1
    );
    let ended = http
        .get(&events)
        .header("Last-Event-ID", "end")
        .send()
        .await
        .unwrap();
    assert_eq!(ended.status(), 204);
    refused(
        json_of(
            http.get(&events)
                .header("Last-Event-ID", "x")
                .send()
                .await
                .unwrap(),
        )
        .await,
        400,
        "Last-Event-ID",
    );

    // Its records. The run as submitted comes back with it (the list leaves it out).
    let (_, got) = get(&http, format!("{}/api/v1/runs/{id}", p.url)).await;
    assert_eq!(
        (
            got["spec"]["config_toml"].as_str(),
            got["spec"]["name"].as_str()
        ),
        (Some(SHORT_JOB), Some("e2e")),
        "{got}"
    );
    let (_, listed) = get(&http, format!("{}/api/v1/runs", p.url)).await;
    assert!(listed["runs"][0].get("spec").is_none(), "{listed}");
    let (_, metrics) = get(
        &http,
        format!(
            "{}/api/v1/runs/{id}/metrics?keys=mean_return,steps_per_s",
            p.url
        ),
    )
    .await;
    let series = metrics["series"].as_array().unwrap();
    assert_eq!(series.len(), 2);
    assert_eq!(series[1]["steps"], json!([128, 256]));
    let checkpoints = p.store.list_checkpoints(Some(id), None, 10).await.unwrap();
    assert_eq!(checkpoints.len(), 1);
    checkpoints[0].verify(p.data.path()).unwrap();
    let evaluations = p.store.evaluations_of_run(id).await.unwrap();
    assert_eq!(evaluations.len(), 1);
    assert!(evaluations[0].metrics.contains_key("accuracy"));
    let (_, listed) = get(&http, format!("{}/api/v1/runs/{id}/evaluations", p.url)).await;
    assert_eq!(listed["evaluations"][0]["main_metric"]["name"], "accuracy");
    // Its one evaluation is its best so far: the run and its checkpoint list say which.
    assert_eq!(got["best_checkpoint_id"], json!(checkpoints[0].id), "{got}");
    let (_, listed) = get(&http, format!("{}/api/v1/runs/{id}/checkpoints", p.url)).await;
    assert_eq!(listed["checkpoints"][0]["best"], json!(true), "{listed}");

    // Served: load the checkpoint, act on an observation from the simulation service.
    let (status, policy) = post(
        &http,
        format!("{}/api/v1/policies", p.url),
        json!({"checkpoint_id": checkpoints[0].id}),
    )
    .await;
    assert_eq!(status, 201, "{policy}");
    let (status, env) = post(
        &http,
        format!("{}/api/v1/envs", p.url),
        json!({"task": "sorting", "scenario": "sorting-table1", "seed": 5}),
    )
    .await;
    assert_eq!(status, 201, "{env}");
    let env_id = env["env_id"].as_str().unwrap();
    // A reset without a body is a reset with seed 0.
    let reset_url = format!("{}/api/v1/envs/{env_id}/reset", p.url);
    let bare = json_of(
        http.post(&reset_url)
            .bearer_auth(TOKEN)
            .send()
            .await
            .unwrap(),
    )
    .await;
    let (_, seed_0) = post(&http, &reset_url, json!({"seed": 0})).await;
    assert_eq!(bare, (200, seed_0));
    let (_, reset) = post(
        &http,
        format!("{}/api/v1/envs/{env_id}/reset", p.url),
        json!({"seed": 5}),
    )
    .await;
    let observation = reset["observations"][0].clone();
    let policy_id = policy["policy_id"].as_str().unwrap();
    let (status, acted) = post(
        &http,
        format!("{}/api/v1/policies/{policy_id}/act", p.url),
        json!({"observations": [observation]}),
    )
    .await;
    assert_eq!(status, 200, "{acted}");
    let action = acted["actions"][0].as_array().unwrap();
    assert_eq!(action.len(), 50);
    concurrent_clients_get_the_same_action(&p.addrs.policy, &policy, &observation, action).await;
    an_episode_streams_under_the_loaded_policy(&p.addrs, policy_id).await;
    let (status, stepped) = post(
        &http,
        format!("{}/api/v1/envs/{env_id}/step", p.url),
        json!({"actions": [action]}),
    )
    .await;
    assert_eq!(
        (status, stepped["episode_steps"][0].as_u64()),
        (200, Some(1)),
        "{stepped}"
    );
    assert_eq!(stepped["final_observations"], json!([null]), "not ended");
    let frame = http
        .get(format!("{}/api/v1/envs/{env_id}/frame?width=320", p.url))
        .send()
        .await
        .unwrap();
    assert_eq!(frame.status(), 200, "one side given, the other defaults");

    // The OpenAPI document lists the routes.
    let (_, doc) = get(&http, format!("{}/api/v1/openapi.json", p.url)).await;
    for path in [
        "/api/v1/runs",
        "/api/v1/runs/{run_id}/events",
        "/api/v1/policies/{policy_id}/act",
        "/api/v1/vision/detect",
    ] {
        assert!(
            doc["paths"].get(path).is_some(),
            "{path} missing from the document"
        );
    }
}

/// The simulation service streams an episode driven by the policy loaded in the policy
/// service: every streamed action is what Act answers for the observation it was taken on.
async fn an_episode_streams_under_the_loaded_policy(addrs: &PeerAddrs, policy_id: &str) {
    let mut sim = SimulationClient::connect(addrs.simulation.clone())
        .await
        .unwrap();
    let mut policy = PolicyClient::connect(addrs.policy.clone()).await.unwrap();
    let request = StreamEpisodeRequest {
        task: "sorting".into(),
        scenario: "sorting-table1".into(),
        seed: 9,
        driver: Some(Driver::PolicyId(policy_id.into())),
        max_steps: 30,
        ..Default::default()
    };
    let mut stream = sim.stream_episode(request).await.unwrap().into_inner();
    let mut events = Vec::new();
    while let Some(event) = stream.message().await.unwrap() {
        events.push(event);
    }
    assert_eq!(events.len(), 30);
    // Event k carries the observation after its action; the action of event k + 1 was
    // taken on it.
    for pair in events.windows(2) {
        let acted = policy
            .act(ActRequest {
                policy_id: policy_id.into(),
                observations: vec![pair[0].observation.clone().unwrap()],
            })
            .await
            .unwrap()
            .into_inner();
        let streamed = &pair[1].action.as_ref().unwrap().values;
        let off = acted.actions[0]
            .values
            .iter()
            .zip(streamed)
            .map(|(a, b)| (a - b).abs());
        assert!(off.fold(0.0, f32::max) < 1e-5, "step {}", pair[1].step);
    }
}

/// 64 gRPC clients, each on its own connection, call Act at once for `ACT_SECONDS`: no call
/// fails and every answer is `expected` (the policy is deterministic; the service batches
/// concurrent calls). `actuate bench platform` runs the same for 30 s and records latencies.
async fn concurrent_clients_get_the_same_action(
    addr: &str,
    policy: &Value,
    observation: &Value,
    expected: &[Value],
) {
    const CLIENTS: usize = 64;
    const ACT_SECONDS: f64 = 2.0;
    let floats = |v: &Value| -> Vec<f32> {
        let values = v.as_array().expect("an array");
        values.iter().map(|x| x.as_f64().unwrap() as f32).collect()
    };
    let request = ActRequest {
        policy_id: policy["policy_id"].as_str().unwrap().into(),
        observations: vec![Observation {
            values: floats(&observation["values"]),
            item_dim: observation["item_dim"].as_u64().unwrap_or(0) as u32,
        }],
    };
    let expected = floats(&Value::Array(expected.to_vec()));
    let until = Instant::now() + Duration::from_secs_f64(ACT_SECONDS);
    let mut clients = tokio::task::JoinSet::new();
    for _ in 0..CLIENTS {
        let mut client = PolicyClient::connect(addr.to_string()).await.unwrap();
        let request = request.clone();
        clients.spawn(async move {
            let mut answers = Vec::new();
            while Instant::now() < until {
                let reply = client.act(request.clone()).await;
                answers.push(reply.map(|r| r.into_inner().actions.remove(0).values));
            }
            answers
        });
    }
    let mut calls = 0;
    while let Some(answers) = clients.join_next().await {
        for answer in answers.unwrap() {
            let values = answer.expect("no Act call fails");
            let off = values.iter().zip(&expected).map(|(a, b)| (a - b).abs());
            assert!(off.fold(0.0, f32::max) < 1e-5, "{values:?} vs {expected:?}");
            calls += 1;
        }
    }
    eprintln!("{calls} Act calls from {CLIENTS} clients in {ACT_SECONDS} s");
    assert!(calls >= CLIENTS, "only {calls} calls answered");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn grpc_creates_steps_and_renders_an_env_and_vision_finds_its_parcels() {
    let p = start(8 << 20).await;
    let mut sim = SimulationClient::connect(p.addrs.simulation.clone())
        .await
        .unwrap();
    let env = sim
        .create_env(CreateEnvRequest {
            task: "sorting".into(),
            seed: 1,
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    let dim = env.spec.unwrap().action.unwrap().low.len();
    // Full speed straight ahead: parcels come onto the module.
    let mut values = vec![0.0; dim];
    for cell in values.chunks_mut(2) {
        cell[1] = 2.0;
    }
    for _ in 0..40 {
        sim.step(StepRequest {
            env_id: env.env_id.clone(),
            actions: vec![Action {
                values: values.clone(),
            }],
        })
        .await
        .unwrap();
    }
    let frame = sim
        .render(RenderRequest {
            env_id: env.env_id.clone(),
            index: 0,
            width: 800,
            height: 600,
        })
        .await
        .unwrap()
        .into_inner();
    let mut vision = VisionClient::connect(p.addrs.vision.clone()).await.unwrap();
    let found = vision
        .detect(DetectRequest {
            image: Some(Image { png: frame.png }),
            min_score: 0.5,
        })
        .await
        .unwrap()
        .into_inner();
    assert!(!found.detections.is_empty(), "parcels in the frame");
}

/// `GET /api/v1/episodes`: a controller's episode as JSON lines, with frames when asked;
/// the same query gives the same trace; bad queries are 400 naming the field.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_episode_streams_over_rest_as_json_lines() {
    let p = start(4096).await;
    let http = client();
    let episode = |q: &str| {
        let http = http.clone();
        let url = format!("{}/api/v1/episodes?{q}", p.url);
        async move {
            let reply = http.get(url).send().await.unwrap();
            let status = reply.status().as_u16();
            let kind = reply
                .headers()
                .get("content-type")
                .map(|v| v.to_str().unwrap().to_string());
            (status, kind, reply.text().await.unwrap())
        }
    };
    let q = "task=sorting&scenario=sorting-table1&seed=4&controller=zero&max_steps=25";
    let (status, kind, body) = episode(q).await;
    assert_eq!(status, 200, "{body}");
    assert_eq!(kind.as_deref(), Some("application/x-ndjson"));
    let steps: Vec<Value> = body
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(steps.len(), 25);
    for (k, s) in steps.iter().enumerate() {
        assert_eq!(s["step"], k + 1);
        assert!(
            s["action"].as_array().unwrap().iter().all(|a| a == 0.0),
            "the zero controller"
        );
        assert!(s["info"]["parcels_in"].is_number(), "{s}");
        assert!(s.get("png_base64").is_none(), "no frames unless asked");
    }
    assert_eq!(episode(q).await.2, body, "the same query, the same episode");
    let (status, _, framed) = episode(&format!("{q}&frames=true&width=160&height=120")).await;
    assert_eq!(status, 200);
    let first: Value = serde_json::from_str(framed.lines().next().unwrap()).unwrap();
    let png = first["png_base64"].as_str().expect("a frame");
    assert!(png.starts_with("iVBORw0KGgo"), "a PNG");

    for (query, field) in [
        ("task=sorting", "controller"),
        ("task=sorting&controller=zero&policy_id=p1", "policy_id"),
        ("task=sorting&controller=juggle", "controller"),
        ("task=sorting&controller=zero&scenario=nowhere", "scenario"),
        ("task=juggling&controller=zero", "task"),
        ("task=sorting&controller=zero&max_steps=100001", "max_steps"),
        ("task=sorting&controller=zero&seed=-1", "seed"),
        ("task=sorting&controller=zero&colour=red", "colour"),
    ] {
        let (status, _, body) = episode(query).await;
        let e: Value = serde_json::from_str(&body).unwrap_or(Value::Null);
        assert_eq!(
            (status, e["field"].as_str()),
            (400, Some(field)),
            "{query}: {body}"
        );
    }
    let (status, _, body) = episode("task=sorting&policy_id=nosuch").await;
    assert_eq!(status, 404, "{body}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_baseline_evaluated_over_rest_fills_its_cell_of_the_papers_table() {
    let p = start(4096).await;
    let http = client();
    let tables = |task: &str| get(&http, format!("{}/api/v1/evaluations?task={task}", p.url));
    let (status, body) = tables("insertion").await;
    assert_eq!(status, 200, "{body}");
    let table = &body["tables"][0];
    assert_eq!(table["id"], "insertion-generalisation");
    // Seed 002 Table 1 beside it: MSVF from 𝒢 in PandaLShape, 0.94.
    let msvf = &table["reported"][2];
    assert_eq!(
        (&msvf["label"], &msvf["values"][9]),
        (&json!("MSVF"), &json!(0.94))
    );
    let column = &table["columns"][0];
    assert_eq!(
        (&column["label"], &column["scenario"]),
        (&json!("Box2D 𝒯"), &json!("box2d"))
    );
    let scripted = |t: &Value| {
        t["rows"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["controller"] == "scripted")
            .cloned()
            .unwrap()
    };
    assert!(
        scripted(table)["cells"]
            .as_array()
            .unwrap()
            .iter()
            .all(Value::is_null)
    );

    // The column's own episodes, as the page's button sends them.
    let request = json!({
        "task": "insertion",
        "controller": "scripted",
        "scenario": column["scenario"],
        "episodes": column["episodes"],
        "seed": column["seed"],
    });
    let (status, baseline) = post(
        &http,
        format!("{}/api/v1/baselines", p.url),
        request.clone(),
    )
    .await;
    assert_eq!(status, 201, "{baseline}");
    let success = baseline["metrics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["name"] == "success_rate")
        .cloned()
        .unwrap();
    assert_eq!(success["n"], column["episodes"]);
    let (_, body) = tables("insertion").await;
    let cells = scripted(&body["tables"][0])["cells"].clone();
    assert_eq!(cells[0]["baseline_id"], baseline["baseline_id"]);
    assert_eq!(cells[0]["metrics"][0], success);
    assert!(cells[0]["run_id"].is_null());
    assert!(cells[1].is_null(), "𝒢 is another scenario");
    // Again on the same episodes: the same numbers, the same row.
    let (_, again) = post(
        &http,
        format!("{}/api/v1/baselines", p.url),
        request.clone(),
    )
    .await;
    assert_eq!(again["baseline_id"], baseline["baseline_id"]);
    assert_eq!(again["metrics"], baseline["metrics"]);
    // The tasks say which have tables; pendulum has none.
    let (_, pendulum) = tables("pendulum").await;
    assert_eq!(pendulum["tables"], json!([]));

    let bad = |change: Value| {
        let mut body = request.clone();
        body.as_object_mut()
            .unwrap()
            .extend(change.as_object().unwrap().clone());
        post(&http, format!("{}/api/v1/baselines", p.url), body)
    };
    refused(
        bad(json!({"controller": "greedy"})).await,
        400,
        "controller",
    );
    refused(bad(json!({"task": "juggling"})).await, 400, "task");
    refused(bad(json!({"episodes": 0})).await, 400, "episodes");
    refused(bad(json!({"scenario": "nowhere"})).await, 400, "scenario");
    refused(bad(json!({"colour": "red"})).await, 400, "colour");
    refused(tables("juggling").await, 400, "task");
    let unauthorised = http
        .post(format!("{}/api/v1/baselines", p.url))
        .json(&request)
        .send()
        .await
        .unwrap();
    assert_eq!(unauthorised.status().as_u16(), 401);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_requests_are_refused_with_the_field_and_leave_no_row() {
    let p = start(4096).await;
    let http = client();
    let runs = format!("{}/api/v1/runs", p.url);
    let submit = |body: Value| post(&http, &runs, body);

    refused(
        submit(json!({"config_toml": SHORT_JOB, "total_steps": -5})).await,
        400,
        "total_steps",
    );
    refused(
        submit(
            json!({"config_toml": SHORT_JOB.replace("\"sorting\"\nscenario", "\"juggling\"\nscenario")}),
        )
        .await,
        400,
        "config_toml.env.task",
    );
    let (status, e) = submit(json!({"config_toml": SHORT_JOB, "colour": "red"})).await;
    assert_eq!(status, 400, "{e}");
    let (status, e) = submit(json!({"config_toml": "x".repeat(5000)})).await;
    assert_eq!(
        (status, e["code"].as_str()),
        (413, Some("payload_too_large")),
        "{e}"
    );
    let job = json!({"config_toml": SHORT_JOB});
    let (status, e) = json_of(http.post(&runs).json(&job).send().await.unwrap()).await;
    assert_eq!(
        (status, e["code"].as_str()),
        (401, Some("unauthenticated")),
        "{e}"
    );
    let wrong = http.post(&runs).bearer_auth("wrong").json(&job);
    let (status, _) = json_of(wrong.send().await.unwrap()).await;
    assert_eq!(status, 401);
    assert_eq!(
        p.store
            .list_runs(&RunFilter::default(), None, 10)
            .await
            .unwrap()
            .total,
        0,
        "no row behind"
    );

    for (path, status, field) in [
        ("/987", 404, "run_id"),
        ("/abc", 400, "run_id"),
        ("?page_size=0", 400, "page_size"),
        ("?page_size=ten", 400, "page_size"),
        ("?status=sleeping", 400, "status"),
        ("?page_token=zz", 400, "page_token"),
        ("/1/checkpoints?page_size=0", 400, "page_size"),
    ] {
        refused(get(&http, format!("{runs}{path}")).await, status, field);
    }
    refused(
        submit(json!({"name": "no config"})).await,
        400,
        "config_toml",
    );

    let envs = format!("{}/api/v1/envs", p.url);
    refused(
        post(&http, &envs, json!({"task": "juggling"})).await,
        400,
        "task",
    );
    let (_, env) = post(&http, &envs, json!({"task": "pendulum"})).await;
    let step = format!("{envs}/{}/step", env["env_id"].as_str().unwrap());
    refused(
        post(&http, &step, json!({"actions": [[1.0, 2.0]]})).await,
        400,
        "actions[0]",
    );
    refused(
        post(&http, &step, json!({"actions": [["NaN"]]})).await,
        400,
        "actions[0][0]",
    );
    refused(
        post(
            &http,
            format!("{envs}/env-999/step"),
            json!({"actions": [[1.0]]}),
        )
        .await,
        404,
        "env_id",
    );
    let detect = format!("{}/api/v1/vision/detect", p.url);
    for bad in ["not base64!", "bm90IGEgcG5n"] {
        // The second is base64 of "not a png": the vision service's `image.png` error.
        refused(
            post(&http, &detect, json!({"png_base64": bad})).await,
            400,
            "png_base64",
        );
    }
    // Which checkpoint to load: none, or more than one, names a field.
    let policies = format!("{}/api/v1/policies", p.url);
    for (body, field) in [
        (json!({}), "checkpoint_id"),
        (
            json!({"checkpoint_id": 1, "latest_of_run": 2}),
            "latest_of_run",
        ),
        (json!({"path": "/x", "latest_of_run": 2}), "latest_of_run"),
        (json!({"checkpoint_id": 1, "path": "/x"}), "path"),
    ] {
        refused(post(&http, &policies, body).await, 400, field);
    }
    let (status, e) = get(&http, format!("{}/api/v1/nowhere", p.url)).await;
    assert_eq!(
        (status, e["code"].as_str()),
        (404, Some("not_found")),
        "{e}"
    );
}
