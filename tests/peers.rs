//! The IPOPT reference controller (issue 17): the paper's OCP written in CasADi, flown by
//! `hexa bench-control --reference ipopt` in the same lockstep loop as hexa through the
//! external-controller protocol (JSON lines), on the same plant, noise and obstacles. CasADi
//! comes from PyPI into `target/python` on first use.

use hexa_tests::python::{CASADI_REQUIREMENTS, PythonEnv};
use std::io::Write;
use std::process::{Command, Stdio};

fn repo_root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("repo root")
        .to_path_buf()
}

#[test]
fn ipopt_reference_flies_the_same_seeds_beside_hexa() {
    let py = PythonEnv::for_tests_with(CASADI_REQUIREMENTS);
    let json = std::env::temp_dir().join(format!("{}-peers.json", hexa_tests::unique("ipopt")));
    let models = repo_root().join("deploy/models");
    let out = Command::new(hexa_tests::hexa_exe())
        .args([
            "bench-control",
            "--seeds",
            "3..5",
            "--duration",
            "25",
            "--jobs",
            "2",
        ])
        .args(["--reference", "ipopt", "--models"])
        .arg(&models)
        .arg("--json")
        .arg(&json)
        .env("PYTHONPATH", py.site())
        .output()
        .expect("run hexa bench-control");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "hexa must fly both seeds without a violation:\n{stdout}\n{stderr}"
    );
    assert!(
        stdout.contains("rmse hexa / ipopt: median"),
        "the comparison line:\n{stdout}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("the JSON report"))
            .expect("JSON");
    let _ = std::fs::remove_file(&json);
    let runs = report["runs"].as_array().expect("runs");
    assert_eq!(runs.len(), 2);
    for run in runs {
        let peer = &run["reference"];
        let rmse = peer["rmse_m"].as_f64().expect("the reference's rmse");
        // The reference really tracked (a controller that held still would be metres off).
        assert!(rmse.is_finite() && rmse < 1.0, "ipopt rmse {rmse}: {run}");
        assert!(
            peer["tick_ms"]["p50"].as_f64().expect("tick p50") > 0.0,
            "IPOPT's solve time is measured: {run}"
        );
        assert_eq!(run["violations"].as_u64(), Some(0), "hexa: {run}");
    }
    let cmp = &report["summary"]["reference"];
    assert_eq!(cmp["controller"], "ipopt");
    assert!(
        cmp["rmse_ratio_median"]
            .as_f64()
            .expect("ratio")
            .is_finite()
    );
}

#[test]
fn a_reference_that_stops_answering_ends_the_run_with_a_message() {
    // `false -c …` exits at once: the run stops naming the peer and its exit status.
    let out = Command::new(hexa_tests::hexa_exe())
        .args(["bench-control", "--seeds", "0..1", "--duration", "20"])
        .args(["--reference", "ipopt", "--python", "false", "--models"])
        .arg(repo_root().join("deploy/models"))
        .output()
        .expect("run hexa bench-control");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("ipopt reference") && stderr.contains("exit status: 1"),
        "{stderr}"
    );
}

#[test]
fn the_reference_refuses_a_malformed_tick_by_name() {
    let py = PythonEnv::for_tests_with(CASADI_REQUIREMENTS);
    let model = std::fs::read_to_string(repo_root().join("deploy/models/paper-dmd.toml"))
        .expect("model file");
    let model: toml::Value = toml::from_str(&model).expect("TOML");
    let setup = serde_json::json!({
        "model": model,
        "settings": {
            "horizon": 5, "sample_time_s": 0.1, "rk4_substeps": 1,
            "pose_weight": [1.0, 1.0, 1.0, 1.0], "terminal_pose_weight": [1.0, 1.0, 1.0, 1.0],
            "input_weight": [0.005, 0.005, 0.005, 0.005], "input_max": [1.0, 1.0, 1.0, 1.5],
            "input_rate_max": [0.05, 0.05, 0.05, 0.05], "safety_radius_m": 0.4,
            "slack_penalty": 1000.0
        },
        "obstacle_slots": 2
    });
    let reference: Vec<[f64; 4]> = (1..=5).map(|k| [0.1 * k as f64, 0.0, 1.0, 0.0]).collect();
    let (x8, x7, u4) = ([0.0_f64; 8], [0.0_f64; 7], [0.0_f64; 4]);
    let good = serde_json::json!({"t": 0.0, "x": x8, "u_prev": u4,
        "reference": reference, "obstacles": [{"position": [0.3, 0.0, 1.0], "radius": 0.1}]});
    let bad = serde_json::json!({"t": 0.1, "x": x7, "u_prev": u4,
        "reference": reference, "obstacles": []});
    let mut child = Command::new("python3")
        .arg(repo_root().join("services/ipopt-reference/ipopt_reference.py"))
        .env("PYTHONPATH", py.site())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("python3");
    {
        let stdin = child.stdin.as_mut().expect("stdin");
        for line in [&setup, &good, &bad] {
            writeln!(stdin, "{line}").expect("write");
        }
    }
    let out = child.wait_with_output().expect("wait");
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("JSON line"))
        .collect();
    assert_eq!(lines.len(), 3, "{lines:?}");
    assert_eq!(lines[0]["ready"], true);
    let u = lines[1]["u"].as_array().expect("a command");
    assert_eq!(u.len(), 4);
    // Within the rate limit from the last command, as the OCP requires.
    assert!(
        u.iter()
            .all(|v| v.as_f64().expect("number").abs() <= 0.05 + 1e-12),
        "{u:?}"
    );
    assert_eq!(lines[1]["status"], "converged");
    assert!(
        lines[2]["error"]
            .as_str()
            .expect("an error")
            .starts_with("x:"),
        "{lines:?}"
    );
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn bench_solve_finds_every_converged_plan_at_a_local_optimum_of_the_same_problem() {
    // One instance of each kind: hexa's converged plans against IPOPT started from them and
    // from other sides, on the rows hexa reports.
    let py = PythonEnv::for_tests_with(CASADI_REQUIREMENTS);
    let json = std::env::temp_dir().join(format!("{}-solve.json", hexa_tests::unique("ipopt")));
    let out = Command::new(hexa_tests::hexa_exe())
        .args(["bench-solve", "--seeds", "0..8", "--models"])
        .arg(repo_root().join("deploy/models"))
        .arg("--json")
        .arg(&json)
        .env("PYTHONPATH", py.site())
        .output()
        .expect("run hexa bench-solve");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("the JSON report"))
            .expect("JSON");
    let _ = std::fs::remove_file(&json);
    let summary = &report["summary"];
    assert_eq!(summary["instances"], 8);
    assert_eq!(
        summary["converged_not_at_local_optimum"],
        serde_json::json!([])
    );
    assert_eq!(
        summary["converged_inside_when_free_exists"],
        serde_json::json!([])
    );
    // Both sides state the same problem: hexa's cost figure is the reference's evaluation of
    // hexa's inputs, to rounding.
    let agreement = summary["cost_agreement"].as_f64().expect("agreement");
    assert!(agreement < 1e-9, "{agreement}");
    for run in report["instances"].as_array().expect("instances") {
        assert!(
            run["ipopt_cost"].as_f64().is_some(),
            "IPOPT solved it from some start: {run}"
        );
    }
}
