//! Wire ↔ domain for the vision service.

use actuate_proto::ServiceError;
use actuate_proto::vision::v1 as pb;
use actuate_vision::Detection;
use image::RgbImage;

/// The frame of a request, decoded and checked; errors name `image.png`.
pub fn image(image: Option<pb::Image>, max_side: u32) -> Result<RgbImage, ServiceError> {
    let field = "image.png";
    let png = image
        .map(|i| i.png)
        .filter(|b| !b.is_empty())
        .ok_or_else(|| ServiceError::bad_request(field, "missing"))?;
    let format =
        image::guess_format(&png).map_err(|_| ServiceError::bad_request(field, "not an image"))?;
    let mut reader = image::ImageReader::with_format(std::io::Cursor::new(&png), format);
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(max_side);
    limits.max_image_height = Some(max_side);
    reader.limits(limits);
    let decoded = reader
        .decode()
        .map_err(|e| ServiceError::bad_request(field, format!("cannot decode: {e}")))?;
    Ok(decoded.to_rgb8())
}

/// A detection on the wire.
pub fn detection(d: &Detection) -> pb::Detection {
    pb::Detection {
        cx: d.cx,
        cy: d.cy,
        width: d.width,
        height: d.height,
        angle: d.angle,
        score: d.score,
        label: d.label.into(),
    }
}
