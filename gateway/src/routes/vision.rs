//! `/vision`: parcel detection on a frame.

use axum::Json;
use axum::extract::State;
use base64::Engine;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use actuate_proto::vision::v1 as pb;

use crate::AppState;
use crate::error::{ApiResult, AppError};
use crate::extract::ApiJson;

/// A frame to detect parcels in.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct DetectRequest {
    /// The PNG, base64 (standard alphabet).
    #[schema(min_length = 1)]
    pub png_base64: String,
    /// Drop detections scoring below (0 to 1).
    #[serde(default)]
    #[schema(minimum = 0, maximum = 1)]
    pub min_score: f32,
}

/// An oriented box in pixels.
#[derive(Debug, Serialize, ToSchema)]
pub struct Detection {
    /// Centre x.
    pub cx: f32,
    /// Centre y (from the top).
    pub cy: f32,
    /// Extent along the first axis.
    pub width: f32,
    /// Extent along the second axis.
    pub height: f32,
    /// First axis angle, radians counter-clockwise as seen.
    pub angle: f32,
    /// Confidence.
    pub score: f32,
    /// `box` or `envelope`.
    pub label: String,
}

/// What was found.
#[derive(Debug, Serialize, ToSchema)]
pub struct Detections {
    /// Highest score first.
    pub detections: Vec<Detection>,
    /// The detector that found them.
    pub detector: String,
}

pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new().routes(routes!(detect))
}

/// Parcels in a frame.
#[utoipa::path(post, path = "/vision/detect", tag = "vision", request_body = DetectRequest,
    responses((status = 200, body = Detections), (status = 400, body = crate::error::ErrorBody),
              (status = 413, body = crate::error::ErrorBody)),
    security(("bearer" = [])))]
async fn detect(
    State(state): State<AppState>,
    ApiJson(r): ApiJson<DetectRequest>,
) -> ApiResult<Json<Detections>> {
    let png = base64::engine::general_purpose::STANDARD
        .decode(r.png_base64.as_bytes())
        .map_err(|e| AppError::bad_request("png_base64", e.to_string()))?;
    let reply = state
        .peers
        .vision
        .clone()
        .detect(pb::DetectRequest {
            image: Some(pb::Image { png }),
            min_score: r.min_score,
        })
        .await
        .map_err(|s| AppError::from(s).rename_field("image.png", "png_base64"))?
        .into_inner();
    Ok(Json(Detections {
        detections: reply
            .detections
            .into_iter()
            .map(|d| Detection {
                cx: d.cx,
                cy: d.cy,
                width: d.width,
                height: d.height,
                angle: d.angle,
                score: d.score,
                label: d.label,
            })
            .collect(),
        detector: reply.detector,
    }))
}
