//! `actuate health`, the probe docker-compose's health checks run: exit 0 for a serving gRPC
//! service and for the gateway's `/healthz`, non-zero where nothing answers; `actuate serve
//! gateway` names the peer flag it lacks; an empty token is refused.

mod common;

use std::process::Command;

fn health(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_actuate"))
        .arg("health")
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

#[test]
fn health_passes_for_a_serving_service_and_the_gateway_and_fails_for_nothing() {
    let (_vision, url, _) = common::start(&[
        "serve",
        "vision",
        "--listen",
        "127.0.0.1:0",
        "--scenarios",
        common::SCENARIOS,
    ]);
    let (ok, err) = health(&[&url]);
    assert!(ok, "{err}");
    // The gateway's peers are dialled lazily, so it serves /healthz without them.
    let nowhere = "http://127.0.0.1:9";
    let (_gateway, gateway_url, _) = common::start(&[
        "serve",
        "gateway",
        "--listen",
        "127.0.0.1:0",
        "--simulation",
        nowhere,
        "--policy",
        nowhere,
        "--training",
        nowhere,
        "--vision",
        &url,
    ]);
    let (ok, err) = health(&["--http", &gateway_url]);
    assert!(ok, "{err}");

    // Nothing listens on port 9; a gRPC probe of the HTTP gateway is refused too.
    let (ok, err) = health(&[nowhere]);
    assert!(!ok && err.contains("127.0.0.1:9"), "{err}");
    let (ok, _) = health(&["--http", nowhere]);
    assert!(!ok);
    let (ok, _) = health(&[&gateway_url]);
    assert!(!ok);
}

#[test]
fn the_gateway_names_the_peer_it_lacks() {
    let out = Command::new(env!("CARGO_BIN_EXE_actuate"))
        .args([
            "serve",
            "gateway",
            "--listen",
            "127.0.0.1:0",
            "--policy",
            "http://p:1",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--simulation"), "{err}");
}

#[test]
fn an_empty_token_is_refused_rather_than_leaving_the_routes_open() {
    for command in [&["up"][..], &["serve", "gateway"][..]] {
        let out = Command::new(env!("CARGO_BIN_EXE_actuate"))
            .args(command)
            .args(["--token", ""])
            .env_remove("ACTUATE_TOKEN")
            .output()
            .unwrap();
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("--token"), "{err}");
    }
}
