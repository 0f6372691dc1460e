//! The `hexa` binary as a user runs it: `--help`, `sim` with its metrics JSON, `solve` on the
//! shipped example problem, the fleet benchmarks (`scenario crossing`, `random-fleet`,
//! `bench-fleet`), and clear errors with a non-zero exit on bad input.

use std::path::PathBuf;

mod support;

use support::{hexa, root, tmp as scratch};

fn tmp(name: &str) -> PathBuf {
    scratch("cli", name)
}

#[test]
fn help_is_offered_for_every_subcommand() {
    for args in [
        vec!["--help"],
        vec!["sim", "--help"],
        vec!["solve", "--help"],
    ] {
        let out = hexa().args(&args).output().expect("runs");
        assert!(out.status.success(), "{args:?}");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains("Usage"), "{args:?}: {text}");
    }
}

#[test]
fn sim_prints_a_summary_and_writes_the_metrics_json() {
    let dir = tmp("sim");
    let json = dir.join("m.json");
    let out = hexa()
        .args(["sim", "deploy/scenarios/clear.toml", "--quiet", "--json"])
        .arg(&json)
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("scenario clear") && text.contains("rmse"),
        "{text}"
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json written")).expect("json");
    for key in [
        "rmse_pos_m",
        "max_pos_err_m",
        "min_clearance_m",
        "safety_violations",
        "ticks",
        "fallback_ticks",
        "solver_failures",
    ] {
        assert!(m.get(key).is_some(), "metrics JSON lacks {key}");
    }
    for key in ["p50", "p99", "max"] {
        assert!(m["solve_ms"][key].as_f64().is_some(), "solve_ms.{key}");
    }
    assert_eq!(m["ticks"], 1000);
    assert!(m["rmse_pos_m"].as_f64().expect("number") <= 0.002);
    let rmse = format!("rmse {:.4} m", m["rmse_pos_m"].as_f64().expect("number"));
    assert!(
        text.contains(&rmse),
        "the summary shows the JSON's figure: {rmse} in {text}"
    );
}

#[test]
fn solve_prints_a_converged_feasible_plan() {
    let out = hexa()
        .args(["solve", "deploy/problems/example.json"])
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let a: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    assert_eq!(a["status"], "converged");
    let u = a["u"].as_array().expect("u");
    let x = a["x"].as_array().expect("x");
    assert_eq!(u.len(), 20);
    assert_eq!(x.len(), 21);
    let mut prev = [0.03, -0.3, 0.05, 0.0];
    for uk in u {
        let uk: Vec<f64> = uk
            .as_array()
            .expect("row")
            .iter()
            .map(|v| v.as_f64().expect("f64"))
            .collect();
        for i in 0..4 {
            let max = if i == 3 { 1.5 } else { 1.0 };
            assert!(uk[i].abs() <= max);
            assert!((uk[i] - prev[i]).abs() <= 0.05);
            prev[i] = uk[i];
        }
    }
    assert!(a["constraint_violation"].as_f64().expect("f64") <= 1e-6);
}

#[test]
fn bad_input_exits_non_zero_with_a_message_naming_the_file() {
    let dir = tmp("bad");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "name = \"x\"\n[run]\nduration_s = 1.0\nspeed = 2\n").expect("write");
    let out = hexa().arg("sim").arg(&bad).output().expect("runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.toml") && err.contains("speed"), "{err}");

    let out = hexa()
        .args(["sim", "no/such/file.toml"])
        .output()
        .expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no/such/file.toml"));

    let problem = dir.join("p.json");
    std::fs::write(&problem, "{\"model\": \"x.toml\", \"x0\": [1, 2]}").expect("write");
    let out = hexa().arg("solve").arg(&problem).output().expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("p.json"));
}

#[test]
fn a_random_field_beyond_the_message_capacity_is_a_clear_error() {
    let out = hexa()
        .args([
            "obstacle-gen",
            "--scenario",
            "deploy/scenarios/paper-sim.toml",
            "--random",
            "62",
            "--domain",
        ])
        .arg(format!("cap{}", std::process::id()))
        .output()
        .expect("runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("65 obstacles") && err.contains("capacity of 64"),
        "{err}"
    );
}

#[test]
fn a_random_scenario_is_written_flown_and_benchmarked() {
    let dir = tmp("random");
    let file = dir.join("r.toml");
    let out = hexa()
        .args([
            "scenario",
            "random",
            "--seed",
            "4",
            "--obstacles",
            "2",
            "--duration",
            "25",
            "-o",
        ])
        .arg(&file)
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let again = hexa()
        .args([
            "scenario",
            "random",
            "--seed",
            "4",
            "--obstacles",
            "2",
            "--duration",
            "25",
        ])
        .output()
        .expect("runs");
    let written = std::fs::read_to_string(&file).expect("written");
    assert_eq!(
        written,
        String::from_utf8_lossy(&again.stdout),
        "same seed, same file"
    );
    let out = hexa()
        .args(["sim", "--quiet"])
        .arg(&file)
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("scenario random-4"));
    let json = dir.join("bench.json");
    let out = hexa()
        .args([
            "bench-control",
            "--seeds",
            "0..2",
            "--obstacles",
            "2",
            "--duration",
            "25",
            "--json",
        ])
        .arg(&json)
        .output()
        .expect("runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("hexa: 2 runs, 0 with violations"), "{text}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("json");
    assert_eq!(report["runs"].as_array().map(Vec::len), Some(2));
    // A bad request names the option.
    let out = hexa()
        .args([
            "scenario",
            "random",
            "--seed",
            "1",
            "--obstacles",
            "1",
            "--moving",
            "2",
        ])
        .output()
        .expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--moving"));
}

#[test]
fn solve_names_a_bad_obstacle_field() {
    let dir = tmp("solve-bad");
    let mut problem: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("deploy/problems/example.json")).expect("example"),
    )
    .expect("json");
    problem["model"] = serde_json::Value::String(
        root()
            .join("deploy/models/paper-dmd.toml")
            .display()
            .to_string(),
    );
    problem["obstacles"] = serde_json::json!([{ "position": [7.9, 3.0, 7.2], "radius": -0.1 }]);
    let file = dir.join("p.json");
    std::fs::write(&file, problem.to_string()).expect("write");
    let out = hexa().arg("solve").arg(&file).output().expect("runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("obstacles[0].radius = -0.1"), "{err}");
}

#[test]
fn an_output_command_whose_reader_has_gone_ends_quietly() {
    // `hexa sim … | true`: the reader closes before the summary is written. The command ends
    // on SIGPIPE as Unix tools do, never with a panic.
    use std::os::unix::process::ExitStatusExt;
    let scenario =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../deploy/scenarios/clear.toml");
    let mut child = hexa()
        .args(["sim", "--quiet"])
        .arg(&scenario)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("runs");
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("waits");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(
        out.status.success() || out.status.signal() == Some(13),
        "{:?}: {stderr}",
        out.status
    );
}

/// `hexa sim` of the multisine excitation flight into `dir`; the log's path.
fn excitation_log(dir: &std::path::Path) -> PathBuf {
    let out = hexa()
        .args(["sim", "deploy/scenarios/sysid-excite.toml", "-q", "--out"])
        .arg(dir)
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    dir.join("log.mcap")
}

/// Writes the scenario, states and commands of `log` to a new log at `path`, each command
/// changed by `edit`, and with `garbage` one command message that is not JSON.
fn rewrite_log(
    log: &hexa_log::Log,
    path: &std::path::Path,
    edit: impl Fn(&mut hexa_msgs::VelocityCommand),
    garbage: bool,
) {
    let vehicle = hexa_bus::BusConfig::default().vehicle;
    let mut rec =
        hexa_log::Recorder::create(path, std::time::Duration::from_secs(3600)).expect("create");
    let (scenario, text) = log.scenario().expect("the scenario is recorded");
    rec.record_scenario(std::path::Path::new(scenario), text)
        .expect("metadata");
    let ns = |t: f64| (t * 1e9).round() as u64;
    let state_t = hexa_log::Channel::new(&vehicle, hexa_bus::topics::STATE);
    let command_t = hexa_log::Channel::new(&vehicle, hexa_bus::topics::COMMAND);
    for s in &log.state {
        rec.record(&state_t, s, ns(s.stamp_s)).expect("state");
    }
    for c in &log.command {
        let mut c = *c;
        edit(&mut c);
        rec.record(&command_t, &c, ns(c.stamp_s)).expect("command");
    }
    if garbage {
        let channel = hexa_log::EncodedChannel {
            topic: command_t.name(),
            schema_name: "unused",
            schema_encoding: "jsonschema",
            schema: b"{}",
            message_encoding: "json",
        };
        rec.record_encoded(&channel, b"not json", 0, 0)
            .expect("garbage");
    }
    rec.finish().expect("finish");
}

/// `hexa sysid` with `args`: success, stdout, stderr.
fn sysid(args: &[&std::ffi::OsStr]) -> (bool, String, String) {
    let out = hexa().arg("sysid").args(args).output().expect("runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn sysid_fits_an_excitation_log_and_refuses_one_whose_command_channel_is_held() {
    let dir = tmp("sysid-excitation");
    let good = excitation_log(&dir.join("excite"));
    let model = dir.join("id.toml");
    let (ok, stdout, stderr) = sysid(&[
        good.as_os_str(),
        "--method".as_ref(),
        "dmdc".as_ref(),
        "--out".as_ref(),
        model.as_os_str(),
    ]);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(
        stdout.contains("8 of 8 singular values above the noise threshold"),
        "{stdout}"
    );
    assert!(model.exists());

    // The same flight with μ_n,ref held at 0 in every command (the states as flown).
    let log = hexa_log::read_log(&good).expect("log");
    let held = dir.join("held.mcap");
    rewrite_log(&log, &held, |c| c.u[2] = 0.0, false);
    let refused = dir.join("refused.toml");
    let (ok, stdout, stderr) = sysid(&[held.as_os_str(), "--out".as_ref(), refused.as_os_str()]);
    assert!(!ok, "{stdout}\n{stderr}");
    for needle in [
        "held.mcap",
        "command channel u[2] (μ_n,ref) is not excited",
        "σ = 0 m/s",
        "0.00 % of its bound 1 m/s",
        "--allow-poor-excitation",
    ] {
        assert!(stderr.contains(needle), "{needle}: {stderr}");
    }
    assert!(!refused.exists(), "no model is written");
    // Told to, it fits with a warning.
    let (ok, stdout, stderr) = sysid(&[
        held.as_os_str(),
        "--method".as_ref(),
        "dmdc".as_ref(),
        "--allow-poor-excitation".as_ref(),
    ]);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(
        stderr.contains("warning") && stderr.contains("u[2] (μ_n,ref)"),
        "{stderr}"
    );
}

#[test]
fn sysid_refuses_a_truncated_log_unless_allowed() {
    let dir = tmp("sysid-truncated");
    let good = excitation_log(&dir.join("excite"));
    let bytes = std::fs::read(&good).expect("log");
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("cut copy");
    let model = dir.join("id.toml");
    let (ok, stdout, stderr) = sysid(&[cut.as_os_str(), "--out".as_ref(), model.as_os_str()]);
    assert!(!ok, "{stdout}\n{stderr}");
    for needle in [
        "cut.mcap",
        "is truncated",
        "hexa log recover",
        "--allow-truncated",
    ] {
        assert!(stderr.contains(needle), "{needle}: {stderr}");
    }
    assert!(!model.exists(), "no model is written");
    // A truncated validation log is refused the same way.
    let (ok, _, stderr) = sysid(&[good.as_os_str(), "--validate".as_ref(), cut.as_os_str()]);
    assert!(
        !ok && stderr.contains("cut.mcap") && stderr.contains("is truncated"),
        "{stderr}"
    );
    // Told to, it fits the readable first half with a warning.
    let (ok, stdout, stderr) = sysid(&[
        cut.as_os_str(),
        "--method".as_ref(),
        "dmdc".as_ref(),
        "--allow-truncated".as_ref(),
        "--out".as_ref(),
        model.as_os_str(),
    ]);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(
        stderr.contains("warning") && stderr.contains("is truncated"),
        "{stderr}"
    );
    let samples: usize = stdout
        .lines()
        .find_map(|l| {
            l.strip_prefix("data ")?
                .split(": ")
                .nth(1)?
                .split(' ')
                .next()?
                .parse()
                .ok()
        })
        .expect("the data line");
    assert!(samples > 100 && samples < 1000, "{samples}: {stdout}");
    assert!(model.exists(), "{stdout}");
}

#[test]
fn sysid_refuses_a_log_with_unreadable_messages_unless_allowed() {
    let dir = tmp("sysid-unreadable");
    let good = excitation_log(&dir.join("excite"));
    let log = hexa_log::read_log(&good).expect("log");
    let damaged = dir.join("damaged.mcap");
    rewrite_log(&log, &damaged, |_| {}, true);
    let (ok, stdout, stderr) = sysid(&[damaged.as_os_str(), "--method".as_ref(), "dmdc".as_ref()]);
    assert!(!ok, "{stdout}\n{stderr}");
    for needle in [
        "damaged.mcap",
        "is damaged: 1 of its",
        "unreadable",
        "--allow-truncated",
    ] {
        assert!(stderr.contains(needle), "{needle}: {stderr}");
    }
    let (ok, stdout, stderr) = sysid(&[
        damaged.as_os_str(),
        "--method".as_ref(),
        "dmdc".as_ref(),
        "--allow-truncated".as_ref(),
    ]);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(stderr.contains("warning"), "{stderr}");
}

#[test]
fn log_info_tells_a_complete_log_from_a_cut_one_and_recover_mends_it() {
    let dir = tmp("log-info");
    let good = excitation_log(&dir.join("flight"));
    let info = |path: &std::path::Path| {
        let out = hexa()
            .args(["log", "info"])
            .arg(path)
            .output()
            .expect("runs");
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
        )
    };
    let (code, text) = info(&good);
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains(": complete") && text.contains("/hexa/hexa1/state"),
        "{text}"
    );
    // Cut in the middle of a record: truncated, exit 3, and recover writes it complete.
    let bytes = std::fs::read(&good).expect("log");
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).expect("cut copy");
    let (code, text) = info(&cut);
    assert_eq!(code, Some(3), "{text}");
    assert!(text.contains("truncated"), "{text}");
    let mended = dir.join("mended.mcap");
    let out = hexa()
        .args(["log", "recover"])
        .arg(&cut)
        .arg("-o")
        .arg(&mended)
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("read up to the first damaged record"),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let (code, text) = info(&mended);
    assert_eq!(code, Some(0), "{text}");
    let (cut_log, mended_log) = (
        hexa_log::read_log(&cut).expect("cut"),
        hexa_log::read_log(&mended).expect("mended"),
    );
    assert_eq!(
        cut_log.counts, mended_log.counts,
        "every readable message kept"
    );
    assert!(mended_log.complete && !cut_log.complete);
    // Recovering onto the input itself is refused.
    let out = hexa()
        .args(["log", "recover"])
        .arg(&cut)
        .arg("-o")
        .arg(&cut)
        .output()
        .expect("runs");
    assert!(!out.status.success());
}

#[test]
fn bench_control_flies_other_nmpc_settings_and_refuses_a_bad_file_by_name() {
    let dir = tmp("bench-nmpc");
    let good = dir.join("good.toml");
    std::fs::write(
        &good,
        "max_sqp_iterations = 1\n[margin]\nresidual_lags = 3\n",
    )
    .expect("write");
    let out = hexa()
        .args(["bench-control", "--seeds", "0..1", "--obstacles", "1"])
        .args(["--duration", "20", "--nmpc"])
        .arg(&good)
        .output()
        .expect("runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains("hexa: 1 runs"),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for (name, body, field) in [
        (
            "zero.toml",
            "max_sqp_iterations = 0\n",
            "max_sqp_iterations",
        ),
        ("typo.toml", "max_sqp_iteration = 3\n", "max_sqp_iteration"),
        (
            "decay.toml",
            "[margin]\nobstacle_residual_decay = 2.0\n",
            "margin.obstacle_residual_decay",
        ),
        (
            "prediction.toml",
            "[margin]\nobstacle_prediction = \"oracle\"\n",
            "obstacle_prediction",
        ),
    ] {
        let bad = dir.join(name);
        std::fs::write(&bad, body).expect("write");
        let out = hexa()
            .args(["bench-control", "--seeds", "0..1", "--nmpc"])
            .arg(&bad)
            .output()
            .expect("runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{name}: accepted");
        assert!(err.contains(name) && err.contains(field), "{name}: {err}");
        assert!(out.stdout.is_empty(), "{name}: flew before refusing");
    }
}

#[test]
fn swaps_of_four_and_eight_vehicles_with_the_papers_noise_keep_apart_and_arrive() {
    let dir = tmp("swap");
    for vehicles in ["4", "8"] {
        let file = dir.join(format!("swap{vehicles}.toml"));
        let json = dir.join(format!("swap{vehicles}.json"));
        let out = hexa()
            .args([
                "scenario",
                "swap",
                "--vehicles",
                vehicles,
                "--noise",
                "paper",
                "--out",
            ])
            .arg(&file)
            .output()
            .expect("runs");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let figures_dir = dir.join(format!("figures{vehicles}"));
        let out = hexa()
            .arg("sim")
            .arg(&file)
            .args(["-q", "--json"])
            .arg(&json)
            .arg("--out")
            .arg(&figures_dir)
            .output()
            .expect("runs");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{text}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(text.contains("separation  least"), "{text}");
        for figure in [
            "fleet_top.svg",
            "fleet_top.png",
            "separation.svg",
            "separation.png",
        ] {
            let size = std::fs::metadata(figures_dir.join(figure)).map_or(0, |m| m.len());
            assert!(size > 1000, "{vehicles}: {figure} has {size} bytes");
        }
        let figures: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("parses");
        assert_eq!(figures["separation_violations"], 0, "{vehicles}: {text}");
        let least = figures["least_separation_m"].as_f64().expect("number");
        assert!(least >= 0.8, "{vehicles}: least separation {least}");
        let fleet = figures["vehicles"].as_array().expect("vehicles");
        assert_eq!(fleet.len().to_string(), vehicles);
        for v in fleet {
            let off = v["goal_error_m"].as_f64().expect("number");
            assert!(
                off < 0.1,
                "{vehicles}: {} ended {off} m from its goal",
                v["id"]
            );
        }
    }
    // A request that cannot be flown is refused by its option; a fleet file with an id given
    // twice by its field.
    let out = hexa()
        .args(["scenario", "swap", "--vehicles", "16", "--radius", "1"])
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("--radius"), "{err}");
    let twice = dir.join("twice.toml");
    let text = std::fs::read_to_string(dir.join("swap4.toml"))
        .expect("swap file")
        .replace("id = \"uav1\"", "id = \"uav0\"");
    std::fs::write(&twice, text).expect("write");
    let out = hexa().arg("sim").arg(&twice).output().expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("vehicles") && err.contains("uav0"),
        "{err}"
    );
}

/// The other fleet benchmarks as a user writes them, their bad options refused by name, and
/// `hexa bench-fleet` on the smallest fleet of each layout (lockstep, as processes).
#[test]
fn crossing_and_random_fleets_are_written_and_bench_fleet_flies_them() {
    let dir = tmp("fleet-layouts");
    for (args, file) in [
        (
            vec!["scenario", "crossing", "--vehicles", "4"],
            "crossing.toml",
        ),
        (
            vec!["scenario", "random-fleet", "--seed", "7", "--vehicles", "4"],
            "random.toml",
        ),
    ] {
        let path = dir.join(file);
        let out = hexa()
            .args(&args)
            .arg("-o")
            .arg(&path)
            .output()
            .expect("runs");
        assert!(out.status.success(), "{args:?}: {out:?}");
        let text = std::fs::read_to_string(&path).expect("written");
        assert_eq!(text.matches("[[vehicles]]").count(), 4, "{file}");
    }
    for (args, field) in [
        (
            vec![
                "scenario",
                "crossing",
                "--vehicles",
                "4",
                "--spacing",
                "0.1",
            ],
            "--spacing",
        ),
        (
            vec![
                "scenario",
                "random-fleet",
                "--seed",
                "1",
                "--vehicles",
                "40",
                "--area",
                "4",
            ],
            "--area",
        ),
        (vec!["bench-fleet", "--vehicles", "1"], "--vehicles"),
    ] {
        let out = hexa().args(&args).output().expect("runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} was accepted");
        assert!(err.contains(field), "{args:?}: {err}");
    }
    for layout in ["crossing", "random"] {
        let json = dir.join(format!("{layout}.json"));
        let out = hexa()
            .args([
                "bench-fleet",
                "--vehicles",
                "2",
                "--layout",
                layout,
                "--noise",
                "none",
            ])
            .arg("--out")
            .arg(dir.join(layout))
            .arg("--json")
            .arg(&json)
            .output()
            .expect("runs");
        assert!(out.status.success(), "bench-fleet {layout}: {out:?}");
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("parses");
        let row = &v["rows"][0];
        assert_eq!(row["vehicles"], 2);
        assert_eq!(row["separation_violations"], 0, "{layout}: {row}");
        assert_eq!(row["obstacle_violations"], 0, "{layout}: {row}");
        assert!(
            row["messages_per_s"].as_f64().is_some_and(|m| m > 100.0),
            "{row}"
        );
        assert!(row["cpu_s"].as_f64().is_some_and(|c| c > 0.0), "{row}");
        assert!(
            row["farthest_from_goal_m"]
                .as_f64()
                .is_some_and(|g| g < 0.1),
            "{row}"
        );
    }
}
