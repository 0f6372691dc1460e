//! Bad configuration, table-driven: each broken scenario or service config file makes a real
//! service exit non-zero with a message that names the file and the field — never a panic,
//! never a service that starts half configured.

use hexa_tests::hexa_exe;
use hexa_tests::stack::{paper_sim, root, tmp_dir};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The paper's scenario with its model paths made absolute (so a copy works anywhere).
fn base_scenario() -> String {
    let models = root().join("deploy/models");
    std::fs::read_to_string(paper_sim())
        .expect("scenario")
        .replace("\"../models/", &format!("\"{}/", models.display()))
}

/// Replaces `from` (which must occur) in the base scenario.
fn scenario_with(from: &str, to: &str) -> String {
    let base = base_scenario();
    assert!(base.contains(from), "{from:?} is in the scenario");
    base.replacen(from, to, 1)
}

/// Runs a service on `scenario` (and `config`), returning (exit ok, stderr). A service that
/// starts instead of refusing is killed after 30 s (and the case fails).
fn run(service: &str, scenario: &Path, config: Option<&Path>) -> (bool, String) {
    let mut c = Command::new(hexa_exe());
    c.arg(service).arg("--scenario").arg(scenario);
    match config {
        Some(cfg) => c.arg("--config").arg(cfg),
        // A domain of its own, should a case get as far as the bus.
        None => c.args(["--domain", &hexa_tests::unique("cfg")]),
    };
    refusal(c)
}

/// Runs `c`, which should refuse its configuration: (exit ok, stderr). A process that starts
/// instead is killed after 30 s (and the case fails).
fn refusal(mut c: Command) -> (bool, String) {
    let mut child = c
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("runs");
    let deadline = Instant::now() + Duration::from_secs(30);
    while child.try_wait().expect("wait").is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().expect("output");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn check(
    name: &str,
    file: &Path,
    field: &str,
    (ok, stderr): (bool, String),
    rows: &mut Vec<String>,
) {
    let line = stderr
        .lines()
        .find(|l| l.contains("error"))
        .unwrap_or(stderr.trim())
        .to_string();
    rows.push(format!("{name:<34} | {line}"));
    assert!(!ok, "{name}: the service must refuse it");
    assert!(!stderr.contains("panicked"), "{name}: no panic: {stderr}");
    assert!(
        stderr.contains(&file.display().to_string()),
        "{name}: the message names the file {}: {stderr}",
        file.display()
    );
    assert!(
        stderr.contains(field),
        "{name}: the message names the field {field:?}: {stderr}"
    );
}

#[test]
fn bad_scenarios_are_refused_naming_file_and_field() {
    let dir = tmp_dir("cfg-scenario");
    let cases: &[(&str, String, &str)] = &[
        (
            "unknown key",
            scenario_with("seed = 1 ", "seeed = 1 "),
            "seeed",
        ),
        (
            "wrong type",
            scenario_with("period_s = 0.1 ", "period_s = \"fast\" "),
            "period_s",
        ),
        (
            "negative duration",
            scenario_with("duration_s = 100.0", "duration_s = -1.0"),
            "run.duration_s",
        ),
        (
            "substep does not divide period",
            scenario_with("plant_substep_s = 0.01", "plant_substep_s = 0.03"),
            "run.plant_substep_s",
        ),
        (
            "command delay out of range",
            scenario_with("command_delay_s = 0.0", "command_delay_s = 5.0"),
            "plant.command_delay_s",
        ),
        (
            "NaN initial pose",
            scenario_with(
                "pose = [4.18, 1.88, 3.97, 1.05]",
                "pose = [nan, 1.88, 3.97, 1.05]",
            ),
            "initial",
        ),
        (
            "horizon zero",
            scenario_with("horizon = 30 ", "horizon = 0 "),
            "horizon",
        ),
        (
            "negative safety radius",
            scenario_with("safety_radius_m = 0.4 ", "safety_radius_m = -0.4 "),
            "safety_radius_m",
        ),
        (
            "unknown noise kind",
            scenario_with(
                "position = { kind = \"uniform\", half_width = 0.05 }",
                "position = { kind = \"pink\", half_width = 0.05 }",
            ),
            "pink",
        ),
        (
            "negative obstacle radius",
            scenario_with(
                "radius = 0.0\nmotion = { kind = \"static\" }",
                "radius = -2.0\nmotion = { kind = \"static\" }",
            ),
            "obstacles",
        ),
        (
            "duplicate obstacle id",
            scenario_with("id = 2\n", "id = 1\n"),
            "obstacles",
        ),
        (
            "missing model file",
            scenario_with(
                "paper-dmd.toml\"       # the simulated",
                "no-such-model.toml\"  # the simulated",
            ),
            "no-such-model.toml",
        ),
        (
            "TOML syntax error",
            scenario_with("[initial]", "[initial"),
            "line",
        ),
    ];
    let mut rows = Vec::new();
    for (i, (name, text, field)) in cases.iter().enumerate() {
        let file = dir.join(format!("case{i}.toml"));
        std::fs::write(&file, text).expect("write");
        check(name, &file, field, run("plant-sim", &file, None), &mut rows);
    }
    eprintln!("FIGURE config-errors (scenario):\n{}", rows.join("\n"));
}

#[test]
fn bad_service_configs_are_refused_naming_file_and_field() {
    let dir = tmp_dir("cfg-service");
    let scenario = dir.join("scenario.toml");
    std::fs::write(&scenario, base_scenario()).expect("write");
    let cases: &[(&str, &str, &str)] = &[
        ("unknown key", "[bus]\ntrasnport = \"zenoh\"\n", "trasnport"),
        ("unknown table", "[buss]\nvehicle = \"hexa1\"\n", "buss"),
        (
            "bad transport",
            "[bus]\ntransport = \"carrier-pigeon\"\n",
            "carrier-pigeon",
        ),
        (
            "bad vehicle name",
            "[bus]\nvehicle = \"hexa 1\"\n",
            "vehicle",
        ),
        (
            "bad domain name",
            "[bus.iceoryx2]\ndomain = \"a b/c\"\n",
            "domain",
        ),
        (
            "lease of the wrong type",
            "[bus]\ntransport = \"zenoh\"\n[bus.zenoh]\nlease_ms = \"soon\"\n",
            "lease_ms",
        ),
        (
            "bad zenoh mode",
            "[bus]\ntransport = \"zenoh\"\n[bus.zenoh]\nmode = \"hub\"\n",
            "mode",
        ),
    ];
    let mut rows = Vec::new();
    for (i, (name, text, field)) in cases.iter().enumerate() {
        let file = dir.join(format!("service{i}.toml"));
        std::fs::write(&file, text).expect("write");
        for service in ["controller", "obstacle-gen"] {
            check(
                &format!("{service}: {name}"),
                &file,
                field,
                run(service, &scenario, Some(&file)),
                &mut rows,
            );
        }
    }
    eprintln!("FIGURE config-errors (service):\n{}", rows.join("\n"));
}

#[test]
fn bad_bridge_configs_are_refused_naming_file_and_field() {
    let dir = tmp_dir("cfg-bridge");
    let cases: &[(&str, &str, &str)] = &[
        (
            "unknown topic",
            "to_zenoh = [\"state\", \"stat\"]\n",
            "to_zenoh",
        ),
        (
            "topic in another case",
            "from_zenoh = [\"Command\"]\n",
            "from_zenoh",
        ),
        ("unknown key", "to_zenohh = [\"state\"]\n", "to_zenohh"),
    ];
    let mut rows = Vec::new();
    for (i, (name, text, field)) in cases.iter().enumerate() {
        let file = dir.join(format!("bridge{i}.toml"));
        std::fs::write(&file, text).expect("write");
        let mut c = Command::new(hexa_exe());
        c.arg("bridge")
            .arg("--config")
            .arg(&file)
            .args(["--domain", &hexa_tests::unique("cfgb")]);
        check(name, &file, field, refusal(c), &mut rows);
    }
    eprintln!("FIGURE config-errors (bridge):\n{}", rows.join("\n"));
}
