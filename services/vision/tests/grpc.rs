//! The vision service over gRPC: detections on a rendered frame, the observation built from
//! it equal to the env's own, and bad frames refused naming the field.

use std::io::Cursor;

use actuate_proto::ServiceError;
use actuate_proto::tonic::{Code, Status, transport::Channel};
use actuate_proto::vision::v1::vision_client::VisionClient;
use actuate_proto::vision::v1::{DetectRequest, Image, ObserveRequest};
use actuate_tasks::controllers::make_controller;
use actuate_tasks::render::Renderer;
use actuate_tasks::{Observation, Step, TaskKind};

async fn start(max_side: u32) -> VisionClient<Channel> {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let config = actuate_vision_service::Config {
        scenarios: Some(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs").into()),
        max_side,
    };
    tokio::spawn(actuate_vision_service::serve(
        listener,
        config,
        std::future::pending(),
    ));
    VisionClient::connect(format!("http://{addr}"))
        .await
        .unwrap()
}

/// A frame of the default sorting scenario under the heuristic once two parcels are on the
/// module, and the env's own observation then.
fn sorting_frame() -> (Vec<u8>, Vec<f32>) {
    // Until two parcels are on the module (cells with a width), so the test compares
    // real parcels, not empty states.
    frame("sorting", "heuristic", |o| {
        o.values().chunks(4).filter(|c| c[2] > 0.0).count() >= 2
    })
}

/// A frame of `task`'s default scenario under `controller` once `enough` holds of the
/// observation, and the env's own observation then.
fn frame(task: &str, controller: &str, enough: fn(&Observation) -> bool) -> (Vec<u8>, Vec<f32>) {
    let scenario = TaskKind::from_name(task).unwrap().default_scenario();
    let mut env = scenario.build(4).unwrap();
    let mut c = make_controller(controller, &scenario, env.spec(), 4).unwrap();
    let mut obs = env.reset(4);
    let mut action = vec![0.0; env.spec().action.dim()];
    let mut step = Step::empty();
    while !enough(&obs) {
        c.act(&obs, &mut action);
        env.step_into(&action, &mut step).unwrap();
        assert!(!step.done(), "the episode ended first");
        std::mem::swap(&mut obs, &mut step.obs);
    }
    let frame = Renderer::new(800, 600).render(&env.scene());
    let mut png = Vec::new();
    frame
        .write_to(&mut Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    let mut own = Observation::Vector(vec![]);
    env.observe_into(&mut own);
    (png, own.values().to_vec())
}

fn field(status: &Status) -> Option<String> {
    ServiceError::from(status.clone()).field
}

#[tokio::test]
async fn a_rendered_frame_gives_detections_and_the_envs_observation() {
    let mut client = start(4096).await;
    let (png, own) = sorting_frame();
    let detected = client
        .detect(DetectRequest {
            image: Some(Image { png: png.clone() }),
            min_score: 0.5,
        })
        .await
        .unwrap()
        .into_inner();
    assert!(!detected.detections.is_empty());
    assert!(
        detected
            .detections
            .iter()
            .all(|d| d.score >= 0.5 && d.label == "box")
    );
    let observed = client
        .observe(ObserveRequest {
            image: Some(Image { png }),
            task: "sorting".into(),
            layout: String::new(),
        })
        .await
        .unwrap()
        .into_inner();
    let seen = observed.observation.unwrap().values;
    assert_eq!(seen.len(), own.len());
    for (s, o) in seen.iter().zip(&own) {
        assert!((s - o).abs() < 0.01, "{s} vs {o}");
    }
}

#[tokio::test]
async fn bad_frames_and_layouts_name_the_field() {
    let mut client = start(256).await;
    let garbage = client
        .detect(DetectRequest {
            image: Some(Image {
                png: b"not a png".to_vec(),
            }),
            min_score: 0.0,
        })
        .await
        .unwrap_err();
    assert_eq!(
        (garbage.code(), field(&garbage).as_deref()),
        (Code::InvalidArgument, Some("image.png"))
    );
    let missing = client.detect(DetectRequest::default()).await.unwrap_err();
    assert_eq!(field(&missing).as_deref(), Some("image.png"));
    let (png, _) = sorting_frame();
    let large = client
        .detect(DetectRequest {
            image: Some(Image { png: png.clone() }),
            min_score: 0.0,
        })
        .await
        .unwrap_err();
    assert_eq!(
        field(&large).as_deref(),
        Some("image.png"),
        "800 px > 256 px limit"
    );
    let score = client
        .detect(DetectRequest {
            image: Some(Image { png: png.clone() }),
            min_score: 2.0,
        })
        .await
        .unwrap_err();
    assert_eq!(field(&score).as_deref(), Some("min_score"));
    let observe = |task: &str, layout: &str| ObserveRequest {
        image: Some(Image { png: png.clone() }),
        task: task.into(),
        layout: layout.into(),
    };
    let task = client.observe(observe("juggling", "")).await.unwrap_err();
    assert_eq!(field(&task).as_deref(), Some("task"));
    let layout = client
        .observe(observe("sorting", "no-such"))
        .await
        .unwrap_err();
    assert_eq!(field(&layout).as_deref(), Some("layout"));
    // A layout given as TOML: its missing or bad key is named inside the layout.
    let toml = client
        .observe(observe("sorting", "task = \"sorting\""))
        .await
        .unwrap_err();
    assert_eq!(field(&toml).as_deref(), Some("layout.fidelity"), "{toml:?}");
    // A task without parcel observations is refused before the frame is even decoded.
    let not_parcels = client
        .observe(ObserveRequest {
            image: Some(Image {
                png: b"not a png".to_vec(),
            }),
            task: "pendulum".into(),
            layout: String::new(),
        })
        .await
        .unwrap_err();
    assert_eq!(
        field(&not_parcels).as_deref(),
        Some("task"),
        "{not_parcels:?}"
    );
}

#[tokio::test]
async fn more_parcels_in_the_frame_than_the_layout_observes_is_the_frames_fault() {
    let mut client = start(4096).await;
    // Five parcels on the array (items of 5 values), a layout that observes at most two.
    let (png, _) = frame("singulation", "greedy", |o| o.values().len() >= 5 * 5);
    let layout =
        "task = \"singulation\"\nfidelity = \"paper-code\"\nmax_parcels = 2\ninitial_parcels = 1";
    let crowded = client
        .observe(ObserveRequest {
            image: Some(Image { png }),
            task: "singulation".into(),
            layout: layout.into(),
        })
        .await
        .unwrap_err();
    assert_eq!(
        (crowded.code(), field(&crowded).as_deref()),
        (Code::InvalidArgument, Some("image")),
        "{crowded:?}"
    );
}
