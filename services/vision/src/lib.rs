//! The vision service (`actuate.vision.v1.Vision`): `Detect` finds parcels in a PNG frame;
//! `Observe` turns a frame of a scenario's scene into that task's observation, encoded by
//! the env's own code. The detector is `actuate_vision::ClassicalDetector` until a learned
//! one exists.

mod convert;
mod service;

use std::future::Future;
use std::path::PathBuf;

use actuate_proto::vision::v1::vision_server::VisionServer;
use tokio::net::TcpListener;

pub use service::VisionService;

/// How to build the service.
#[derive(Debug, Clone)]
pub struct Config {
    /// Directory of named scenario files (`configs/`), for `Observe`'s layout.
    pub scenarios: Option<PathBuf>,
    /// Largest frame side accepted, pixels.
    pub max_side: u32,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            scenarios: None,
            max_side: 4096,
        }
    }
}

/// The tonic service for `config`.
pub fn service(config: Config) -> VisionServer<VisionService> {
    VisionServer::new(VisionService::new(config)).max_decoding_message_size(64 << 20)
}

/// Serves the vision service (with health and reflection) on `listener` until `shutdown`.
pub async fn serve(
    listener: TcpListener,
    config: Config,
    shutdown: impl Future<Output = ()> + Send,
) -> Result<(), actuate_proto::tonic::transport::Error> {
    actuate_proto::grpc::serve(listener, service(config), shutdown).await
}
