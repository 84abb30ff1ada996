//! The tonic implementation of `actuate.vision.v1.Vision`.

use std::sync::Arc;

use actuate_proto::ServiceError;
use actuate_proto::convert::{observation, task_error, task_kind};
use actuate_proto::grpc::blocking;
use actuate_proto::tonic::{Request, Response, Status};
use actuate_proto::vision::v1 as pb;
use actuate_proto::vision::v1::vision_server::Vision;
use actuate_tasks::{ScenarioCatalog, TaskError};
use actuate_vision::{ClassicalDetector, Layout, detections_to_parcels};

use crate::Config;
use crate::convert::{detection, image};

/// The vision service.
#[derive(Clone)]
pub struct VisionService {
    detector: Arc<ClassicalDetector>,
    catalog: Arc<ScenarioCatalog>,
    max_side: u32,
}

impl VisionService {
    /// A service for `config`.
    pub fn new(config: Config) -> Self {
        Self {
            detector: Arc::new(ClassicalDetector::default()),
            catalog: Arc::new(
                config
                    .scenarios
                    .as_deref()
                    .map(ScenarioCatalog::load)
                    .unwrap_or_default(),
            ),
            max_side: config.max_side,
        }
    }
}

#[actuate_proto::tonic::async_trait]
impl Vision for VisionService {
    async fn detect(
        &self,
        request: Request<pb::DetectRequest>,
    ) -> Result<Response<pb::DetectResponse>, Status> {
        let r = request.into_inner();
        if !(0.0..=1.0).contains(&r.min_score) {
            return Err(ServiceError::bad_request("min_score", "must be in [0, 1]").into());
        }
        let (detector, max_side) = (self.detector.clone(), self.max_side);
        let detections = blocking("detecting", move || {
            let frame = image(r.image, max_side)?;
            Ok(detector
                .detect(&frame)
                .iter()
                .filter(|d| d.score >= r.min_score)
                .map(detection)
                .collect())
        })
        .await?;
        Ok(Response::new(pb::DetectResponse {
            detections,
            detector: ClassicalDetector::NAME.into(),
        }))
    }

    async fn observe(
        &self,
        request: Request<pb::ObserveRequest>,
    ) -> Result<Response<pb::ObserveResponse>, Status> {
        let r = request.into_inner();
        // The layout is a scenario (a name or TOML): its errors are the layout's fields.
        let task = task_kind(&r.task, "task")?;
        let (scenario, _) = self.catalog.resolve(task, &r.layout).map_err(|e| {
            let field = match &e {
                TaskError::Scenario { key, .. } => format!("layout.{key}"),
                _ if e.field() == "scenario" => "layout".to_string(),
                _ => e.field(),
            };
            ServiceError::bad_request(field, e.to_string())
        })?;
        let (detector, max_side) = (self.detector.clone(), self.max_side);
        let reply = blocking("observing", move || {
            let mut env = scenario.build(0).map_err(task_error)?;
            // A task without parcel observations is refused before the frame is decoded.
            if env.parcel_world().is_none() {
                return Err(ServiceError::bad_request(
                    "task",
                    format!("{} observations are not made of parcels", env.spec().task),
                ));
            }
            let frame = image(r.image, max_side)?;
            let layout = Layout::of(env.as_mut(), frame.width(), frame.height());
            let found = detector.detect(&frame);
            let parcels = detections_to_parcels(&found, layout);
            let world = env.parcel_world().expect("checked above");
            // More parcels than the scenario observes is a fault of the frame, not of a field
            // the client sent under the name `parcels`.
            let obs = world.observe_parcels(&parcels).map_err(|e| {
                let mut error = task_error(e);
                if error.field.as_deref() == Some("parcels") {
                    error.field = Some("image".into());
                }
                error
            })?;
            Ok(pb::ObserveResponse {
                observation: Some(observation(&obs)),
                detections: found.iter().map(detection).collect(),
            })
        })
        .await?;
        Ok(Response::new(reply))
    }
}
