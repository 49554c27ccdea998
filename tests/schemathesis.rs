//! The API against its own OpenAPI document: schemathesis (PyPI) generates requests for every
//! operation of `/api/v1/openapi.json` of a running `skyhose serve` (examples, boundary and
//! invalid values, then random ones; a fixed seed and 30 examples per operation), with every
//! check but `positive_data_acceptance` (a mission valid by the schema may still be refused,
//! 422, for its physics: reachability, thrust, tilt, the geofence): no 5xx, every status code
//! documented, every response body and header as its schema says, schema-invalid data
//! refused, the token enforced.

mod common;

#[test]
fn schemathesis_finds_no_server_error_and_no_undocumented_answer() {
    let Some(st) = std::env::var("SKYHOSE_SCHEMATHESIS").ok().or_else(|| {
        assert!(std::env::var("SKYHOSE_REQUIRE_PEERS").is_err(), "SKYHOSE_SCHEMATHESIS is not set");
        eprintln!("skipping: SKYHOSE_SCHEMATHESIS (schemathesis) is not set; ./scripts/test.sh sets it");
        None
    }) else {
        return;
    };
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/air-site.toml");
    let base = (48000 + (std::process::id() % 500) as u16 * 2).to_string();
    let (mut serve, addr) = common::spawn_serve(&["--config", config, "--gcs-port-base", &base, "--duration", "120"]);
    let url = format!("http://{addr}");
    let out = std::process::Command::new(st)
        .args(["run", &format!("{url}/api/v1/openapi.json"), "--url", &url])
        .args(["-c", "all", "--exclude-checks", "positive_data_acceptance"])
        .args(["-H", "Authorization: Bearer test-token-0123456789"])
        .args(["--max-examples", "30", "--seed", "1", "-w", "1"])
        .args(["--phases", "examples,coverage,fuzzing,stateful"])
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    let _ = serve.kill();
    let _ = serve.wait();
    let text = String::from_utf8_lossy(&out.stdout);
    let summary = text.rsplit("SUMMARY").next().unwrap_or(&text);
    eprintln!("schemathesis:{summary}{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "schemathesis failed:\n{text}");
    assert!(text.contains("Tested: 19"), "every operation tested:\n{summary}");
}
