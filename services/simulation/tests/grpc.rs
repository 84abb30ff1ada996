//! The simulation service over real gRPC on 127.0.0.1:0: create, reset, step, render,
//! stream and close envs; bad input is INVALID_ARGUMENT naming the field; limits hold.

use std::time::Duration;

use actuate_proto::ServiceError;
use actuate_proto::common::v1::{Action, InsertionInfo, step_info};
use actuate_proto::sim::v1::simulation_client::SimulationClient;
use actuate_proto::sim::v1::{
    CloseEnvRequest, CreateEnvRequest, ListTasksRequest, RenderRequest, ResetRequest, StepRequest,
    StreamEpisodeRequest, stream_episode_request::Driver,
};
use actuate_proto::tonic::{Code, Status, transport::Channel};
use actuate_simulation::{Config, Limits};

async fn start(limits: Limits) -> SimulationClient<Channel> {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let config = Config {
        limits,
        scenarios: Some(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs").into()),
        policy_addr: None,
    };
    tokio::spawn(actuate_simulation::serve(
        listener,
        config,
        std::future::pending(),
    ));
    SimulationClient::connect(format!("http://{addr}"))
        .await
        .unwrap()
}

fn field(status: &Status) -> Option<String> {
    ServiceError::from(status.clone()).field
}

fn create(task: &str, num_envs: u32) -> CreateEnvRequest {
    CreateEnvRequest {
        task: task.into(),
        num_envs,
        seed: 7,
        ..Default::default()
    }
}

#[tokio::test]
async fn an_env_steps_all_its_copies_in_one_call_and_renders_frames() {
    let mut client = start(Limits::default()).await;
    let tasks = client
        .list_tasks(ListTasksRequest {})
        .await
        .unwrap()
        .into_inner();
    let names: Vec<_> = tasks.tasks.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(names, ["singulation", "sorting", "insertion", "pendulum"]);
    let sorting = &tasks.tasks[1];
    assert!(sorting.controllers.contains(&"heuristic".to_string()));
    assert!(sorting.scenarios.contains(&"sorting-table1".to_string()));

    let env = client
        .create_env(CreateEnvRequest {
            scenario: "sorting-table1".into(),
            ..create("sorting", 3)
        })
        .await
        .unwrap()
        .into_inner();
    let spec = env.spec.unwrap();
    let dim = spec.action.unwrap().low.len();
    assert_eq!((env.num_envs, dim), (3, 50));
    let reset = client
        .reset(ResetRequest {
            env_id: env.env_id.clone(),
            seed: 1,
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(reset.observations.len(), 3);
    let action = Action {
        values: vec![0.0; dim],
    };
    for _ in 0..3 {
        let step = client
            .step(StepRequest {
                env_id: env.env_id.clone(),
                actions: vec![action.clone(); 3],
            })
            .await
            .unwrap()
            .into_inner();
        assert_eq!(step.rewards.len(), 3);
        assert_eq!(step.observations[0].values.len(), 100, "4 values per cell");
        assert!(step.infos.iter().all(|i| i.step >= 1));
    }
    let frame = client
        .render(RenderRequest {
            env_id: env.env_id.clone(),
            index: 2,
            width: 320,
            height: 200,
        })
        .await
        .unwrap()
        .into_inner();
    let image = image::load_from_memory(&frame.png).unwrap();
    assert_eq!((image.width(), image.height()), (320, 200));

    client
        .close_env(CloseEnvRequest {
            env_id: env.env_id.clone(),
        })
        .await
        .unwrap();
    let gone = client
        .step(StepRequest {
            env_id: env.env_id,
            actions: vec![action; 3],
        })
        .await
        .unwrap_err();
    assert_eq!(gone.code(), Code::NotFound);
    assert_eq!(field(&gone).as_deref(), Some("env_id"));
}

#[tokio::test]
async fn bad_input_is_invalid_argument_naming_the_field_and_changes_nothing() {
    let mut client = start(Limits::default()).await;
    let unknown = client.create_env(create("juggling", 1)).await.unwrap_err();
    assert_eq!(unknown.code(), Code::InvalidArgument);
    assert_eq!(field(&unknown).as_deref(), Some("task"));
    let scenario = client
        .create_env(CreateEnvRequest {
            scenario: "no-such-scenario".into(),
            ..create("sorting", 1)
        })
        .await
        .unwrap_err();
    assert_eq!(field(&scenario).as_deref(), Some("scenario"));
    // Overrides are the scenario's keys: sorting has no start region.
    let region = client
        .create_env(CreateEnvRequest {
            overrides: vec!["region=G".into()],
            ..create("sorting", 1)
        })
        .await
        .unwrap_err();
    assert_eq!(field(&region).as_deref(), Some("overrides.region"));
    let not_kv = client
        .create_env(CreateEnvRequest {
            overrides: vec!["region".into()],
            ..create("insertion", 1)
        })
        .await
        .unwrap_err();
    assert_eq!(field(&not_kv).as_deref(), Some("overrides[0]"));
    let g = client
        .create_env(CreateEnvRequest {
            overrides: vec!["region=G".into(), "env=lshape2d".into()],
            ..create("insertion", 1)
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(g.spec.unwrap().fidelity, "lshape2d");
    let too_many = client
        .create_env(create("pendulum", 100_000))
        .await
        .unwrap_err();
    assert_eq!(field(&too_many).as_deref(), Some("num_envs"));

    let env = client
        .create_env(create("pendulum", 2))
        .await
        .unwrap()
        .into_inner();
    let step = |actions: Vec<Action>| StepRequest {
        env_id: env.env_id.clone(),
        actions,
    };
    let one = Action { values: vec![1.0] };
    let wrong_count = client.step(step(vec![one.clone()])).await.unwrap_err();
    assert_eq!(field(&wrong_count).as_deref(), Some("actions"));
    let long = Action {
        values: vec![1.0, 2.0],
    };
    let wrong_len = client
        .step(step(vec![one.clone(), long]))
        .await
        .unwrap_err();
    assert_eq!(field(&wrong_len).as_deref(), Some("actions[1].values"));
    let nan = Action {
        values: vec![f32::NAN],
    };
    let not_finite = client.step(step(vec![nan, one.clone()])).await.unwrap_err();
    assert_eq!(not_finite.code(), Code::InvalidArgument);
    assert_eq!(field(&not_finite).as_deref(), Some("actions[0].values[0]"));
    // Nothing moved: the first good step is step 1 of the episode.
    let ok = client
        .step(step(vec![one.clone(), one]))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(ok.infos[0].step, 1);
    let frame = client
        .render(RenderRequest {
            env_id: env.env_id.clone(),
            index: 5,
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(field(&frame).as_deref(), Some("index"));
    let tiny = client
        .render(RenderRequest {
            env_id: env.env_id.clone(),
            width: 4,
            height: 400,
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(field(&tiny).as_deref(), Some("width"));
}

#[tokio::test]
async fn live_envs_are_capped_and_idle_ones_close() {
    let limits = Limits {
        max_envs: 1,
        idle_timeout: Duration::from_millis(300),
        ..Limits::default()
    };
    let mut client = start(limits).await;
    let first = client
        .create_env(create("pendulum", 1))
        .await
        .unwrap()
        .into_inner();
    let full = client.create_env(create("pendulum", 1)).await.unwrap_err();
    assert_eq!(full.code(), Code::ResourceExhausted);
    tokio::time::sleep(Duration::from_millis(700)).await;
    let gone = client
        .reset(ResetRequest {
            env_id: first.env_id,
            seed: 0,
        })
        .await
        .unwrap_err();
    assert_eq!(gone.code(), Code::NotFound);
    client.create_env(create("pendulum", 1)).await.unwrap();
}

#[tokio::test]
async fn an_episode_streams_to_its_end_under_a_controller() {
    let mut client = start(Limits::default()).await;
    let request = StreamEpisodeRequest {
        task: "insertion".into(),
        scenario: "box2d".into(),
        seed: 3,
        driver: Some(Driver::Controller("scripted".into())),
        frames: true,
        width: 200,
        height: 200,
        ..Default::default()
    };
    let mut stream = client.stream_episode(request).await.unwrap().into_inner();
    let mut events = Vec::new();
    while let Some(event) = stream.message().await.unwrap() {
        events.push(event);
    }
    let last = events.last().unwrap();
    assert!(
        last.terminated
            && matches!(
                last.info.as_ref().unwrap().task,
                Some(step_info::Task::Insertion(InsertionInfo {
                    goal_reached: true,
                    ..
                }))
            ),
        "{last:?}"
    );
    assert_eq!(
        events.iter().map(|e| e.step).collect::<Vec<_>>(),
        (1..=events.len() as u32).collect::<Vec<_>>()
    );
    assert!(image::load_from_memory(&events[0].png).is_ok());

    let capped = StreamEpisodeRequest {
        task: "pendulum".into(),
        driver: Some(Driver::Controller("zero".into())),
        max_steps: 5,
        ..Default::default()
    };
    let mut stream = client.stream_episode(capped).await.unwrap().into_inner();
    let mut n = 0;
    while stream.message().await.unwrap().is_some() {
        n += 1;
    }
    assert_eq!(n, 5);
    let no_driver = StreamEpisodeRequest {
        task: "pendulum".into(),
        ..Default::default()
    };
    let error = client.stream_episode(no_driver).await.unwrap_err();
    assert_eq!(field(&error).as_deref(), Some("driver"));
    let bad = StreamEpisodeRequest {
        task: "pendulum".into(),
        driver: Some(Driver::Controller("greedy".into())),
        ..Default::default()
    };
    let error = client.stream_episode(bad).await.unwrap_err();
    assert_eq!(field(&error).as_deref(), Some("controller"));
}

#[tokio::test]
async fn health_and_reflection_answer() {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(actuate_simulation::serve(
        listener,
        Config::default(),
        std::future::pending(),
    ));
    let channel = Channel::from_shared(format!("http://{addr}"))
        .unwrap()
        .connect()
        .await
        .unwrap();
    use actuate_proto::tonic_health::pb::{HealthCheckRequest, health_client::HealthClient};
    let reply = HealthClient::new(channel)
        .check(HealthCheckRequest {
            service: "actuate.sim.v1.Simulation".into(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(reply.status, 1, "SERVING");
}
