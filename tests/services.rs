//! The four services as processes: `hexa run --clock lockstep` flies the same true trajectory
//! as `hexa sim`, bit for bit (nothing lost, duplicated or reordered between processes); its
//! MCAP log is read by the `mcap` Python package with the counts the logger reports.

use std::path::PathBuf;
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hexa-services-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&d).expect("tmp dir");
    d
}

#[test]
fn lockstep_run_across_processes_matches_sim_bit_for_bit() {
    let out = tmp("lockstep");
    let json = out.join("metrics.json");
    let status = Command::new(hexa_tests::hexa_exe())
        .current_dir(root())
        .args([
            "run",
            "deploy/scenarios/paper-sim.toml",
            "--clock",
            "lockstep",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .arg("--json")
        .arg(&json)
        .status()
        .expect("hexa run");
    assert!(status.success());
    let log = hexa_log::read_log(&out.join("log.mcap")).expect("log reads");
    assert!(log.complete, "the logger finished the file");
    assert_eq!(log.unreadable, 0);

    let scenario = hexa_scenario::Scenario::load(&root().join("deploy/scenarios/paper-sim.toml"))
        .expect("scenario");
    let sim = hexa_sim::run_lockstep(&scenario, |_| {}).expect("sim");
    assert_eq!(
        log.true_state.len(),
        sim.trajectory.len(),
        "every true-state sample logged once"
    );
    for (i, (logged, simulated)) in log.true_state.iter().zip(&sim.trajectory).enumerate() {
        assert_eq!(logged.seq, i as u64, "in order, no gaps or duplicates");
        assert_eq!(
            logged.stamp_s.to_bits(),
            simulated.t_s.to_bits(),
            "time of sample {i}"
        );
        for k in 0..8 {
            assert_eq!(
                logged.x[k].to_bits(),
                simulated.x[k].to_bits(),
                "sample {i} component {k}"
            );
        }
    }
    assert_eq!(log.command.len(), 1000);
    assert_eq!(log.telemetry.len(), 1000);
    // The same metrics as hexa sim (solve times aside: they are measured).
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("json");
    assert_eq!(m["rmse_pos_m"].as_f64(), Some(sim.metrics.rmse_pos_m));
    assert_eq!(m["min_clearance_m"].as_f64(), sim.metrics.min_clearance_m);
    assert_eq!(m["safety_violations"], 0);
    assert_eq!(m["solver_failures"], 0);
    // ... plus what only separate processes have: the plant measured every command's
    // control-loop latency, and its last heartbeat carried the figures into the log.
    let latency = &m["control_loop_latency_ms"];
    assert_eq!(latency["commands"], 1000, "{latency}");
    let (p50, p99, max) = (
        latency["p50"].as_f64().expect("p50"),
        latency["p99"].as_f64().expect("p99"),
        latency["max"].as_f64().expect("max"),
    );
    assert!(0.0 < p50 && p50 <= p99 && p99 <= max, "{latency}");
    assert_eq!(
        sim.metrics.control_loop_latency_ms, None,
        "one process has no control loop between processes to measure"
    );

    // The plant's heartbeats export with their latency columns, one value per column.
    let csv = out.join("csv");
    let export = Command::new(hexa_tests::hexa_exe())
        .args(["export"])
        .arg(out.join("log.mcap"))
        .arg("--csv")
        .arg(&csv)
        .status()
        .expect("hexa export");
    assert!(export.success());
    let health = std::fs::read_to_string(csv.join("health.csv")).expect("health.csv");
    let mut lines = health.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let samples = header
        .iter()
        .position(|c| *c == "loop_latency_samples")
        .expect("a latency column");
    let mut plant_rows_with_latency = 0;
    for line in lines {
        let row: Vec<&str> = line.split(',').collect();
        assert_eq!(row.len(), header.len(), "health.csv row {line}");
        if row[3] == "PlantSim" && row[samples] != "0" {
            plant_rows_with_latency += 1;
        }
    }
    assert!(plant_rows_with_latency > 0, "{health}");

    // The mcap tooling reads the file with the logger's counts (hexa's channels are JSON; the
    // Foxglove-native view's protobuf channels are decoded in tests/foxglove.rs).
    let script = r#"
import sys, json, collections
from mcap.reader import make_reader
counts = collections.Counter()
with open(sys.argv[1], "rb") as f:
    for schema, channel, message in make_reader(f).iter_messages():
        if channel.message_encoding == "json":
            json.loads(message.data)
        counts[channel.topic] += 1
print(json.dumps(counts))
"#;
    let py = hexa_tests::python::PythonEnv::for_tests()
        .run_script(script, &[out.join("log.mcap").as_os_str()])
        .expect("python3 runs");
    assert!(
        py.status.success(),
        "mcap reader: {}",
        String::from_utf8_lossy(&py.stderr)
    );
    let counts: serde_json::Value = serde_json::from_slice(&py.stdout).expect("counts");
    for (topic, n) in &log.counts {
        assert_eq!(counts[topic].as_u64(), Some(*n), "{topic}");
    }
    assert_eq!(
        counts["/hexa/hexa1/true_state"].as_u64(),
        Some(sim.trajectory.len() as u64)
    );
}
