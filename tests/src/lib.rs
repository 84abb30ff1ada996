//! A whole Actuate in one process for end-to-end tests (`actuate_platform::start`, as
//! `actuate up` runs it) on a fresh data directory, with a known token.

use std::ops::Deref;

/// The bearer token of [`Platform`]s.
pub const TOKEN: &str = "e2e-token";

/// A sorting PPO job that trains in a second or two: 256 steps, one checkpoint and one
/// one-episode evaluation at its end (seed 2).
pub const SHORT_JOB: &str = r#"
algorithm = "ppo"
total_steps = 256
seed = 2
checkpoint_every_steps = 256
[env]
task = "sorting"
scenario = "sorting-table1.toml"
num_envs = 1
[ppo]
n_steps = 128
batch_size = 64
n_epochs = 1
pi_hidden = [16]
vf_hidden = [16]
[eval]
episodes = 1
every_steps = 256
"#;

/// A running platform (`url`, `addrs`, `store` through `Deref`); it stops and its data
/// directory goes when it is dropped.
pub struct Platform {
    running: actuate_platform::Platform,
    /// The data directory.
    pub data: tempfile::TempDir,
}

impl Deref for Platform {
    type Target = actuate_platform::Platform;

    fn deref(&self) -> &Self::Target {
        &self.running
    }
}

impl std::ops::DerefMut for Platform {
    fn deref_mut(&mut self) -> &mut Self::Target {
        &mut self.running
    }
}

/// Starts everything; the gateway's body limit is `max_body_bytes`.
pub async fn start(max_body_bytes: usize) -> Platform {
    let data = tempfile::tempdir().expect("a temporary directory");
    let running = actuate_platform::start(&actuate_platform::PlatformOptions {
        data: data.path().to_path_buf(),
        scenarios: concat!(env!("CARGO_MANIFEST_DIR"), "/../configs").into(),
        bind: "127.0.0.1:0".into(),
        token: Some(TOKEN.into()),
        limits: actuate_gateway::Limits {
            max_body_bytes,
            ..Default::default()
        },
    })
    .await
    .expect("the platform starts");
    Platform { running, data }
}
