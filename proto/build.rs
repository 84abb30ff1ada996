//! Compiles the .proto files with protox (pure Rust: no system protoc) and generates the
//! prost messages and tonic services; the encoded descriptor set feeds gRPC reflection.

use std::path::PathBuf;

use prost::Message;

const PROTOS: [&str; 5] = [
    "actuate/common/v1/common.proto",
    "actuate/sim/v1/sim.proto",
    "actuate/policy/v1/policy.proto",
    "actuate/training/v1/training.proto",
    "actuate/vision/v1/vision.proto",
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("cargo:rerun-if-changed=actuate");
    let descriptors = protox::compile(PROTOS, ["."])?;
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    std::fs::write(
        out.join("actuate_descriptor.bin"),
        descriptors.encode_to_vec(),
    )?;
    tonic_prost_build::configure().compile_fds(descriptors)?;
    Ok(())
}
