//! Actuate's wire: the gRPC messages and services of `proto/actuate/<service>/v1/*.proto`,
//! compiled here and nowhere else (build.rs: protox + tonic-prost-build, no system protoc),
//! the one mapping of service errors to gRPC codes and HTTP statuses ([`error`]), and what
//! every process shares to be operated: logs, spans, the request id and metrics
//! ([`telemetry`]).
//!
//! Proto types are wire types only; the domain types live in the crates that own them and
//! each service converts at its edge, in its `convert.rs`.

#[cfg(feature = "tasks")]
pub mod convert;
pub mod error;
pub mod grpc;
pub mod telemetry;

pub use error::{ServiceError, ServiceErrorCode};

/// Most `KEY=VALUE` overrides one request may carry, and the longest one, in bytes (the
/// services check them, the gateway's document states them).
pub const MAX_OVERRIDES: (usize, usize) = (64, 1024);
pub use {prost, tonic, tonic_health, tonic_reflection};

/// Types shared by every service.
pub mod common {
    /// Version 1 (generated from the .proto files, whose comments document it).
    #[allow(missing_docs)]
    pub mod v1 {
        tonic::include_proto!("actuate.common.v1");
    }
}

/// The simulation service: environments for outside clients.
pub mod sim {
    /// Version 1 (generated from the .proto files, whose comments document it).
    #[allow(missing_docs)]
    pub mod v1 {
        tonic::include_proto!("actuate.sim.v1");
    }
}

/// The policy service: loaded checkpoints answering observations with actions.
pub mod policy {
    /// Version 1 (generated from the .proto files, whose comments document it).
    #[allow(missing_docs)]
    pub mod v1 {
        tonic::include_proto!("actuate.policy.v1");
    }
}

/// The training service: jobs, progress, checkpoints, evaluations.
pub mod training {
    /// Version 1 (generated from the .proto files, whose comments document it).
    #[allow(missing_docs)]
    pub mod v1 {
        tonic::include_proto!("actuate.training.v1");
    }
}

/// The vision service: frames to detections and observations.
pub mod vision {
    /// Version 1 (generated from the .proto files, whose comments document it).
    #[allow(missing_docs)]
    pub mod v1 {
        tonic::include_proto!("actuate.vision.v1");
    }
}

/// The encoded `FileDescriptorSet` of every Actuate proto, for gRPC reflection.
pub const FILE_DESCRIPTOR_SET: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/actuate_descriptor.bin"));
