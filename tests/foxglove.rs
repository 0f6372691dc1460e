//! The Foxglove-native view (issue 19), checked by readers nobody here wrote: the reference MCAP
//! reader (Python `mcap`) with Foxglove's official schemas (`foxglove-schemas-protobuf`) on the
//! logs, and a client of the Foxglove WebSocket protocol on the live viewer.
//!
//! * `a_sim_logs_view_decodes_with_foxglove_schemas` — `hexa sim --out`: every message of the
//!   Foxglove channels decodes, the counts match the file's summary and our reader, the scene
//!   holds every entity, its clearances agree with the run's metrics, and the shipped layout
//!   names only channels the log has.
//! * `the_live_view_serves_the_flight_and_a_stalled_client_holds_nothing_up` — `hexa run
//!   --live`: two clients receive the scene and the state as the flight makes them while a
//!   third never reads; the logger's log of the same run decodes as above.

use hexa_tests::python::PythonEnv;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The reference reader and Foxglove's official schemas.
const FOXGLOVE_PYTHON: &[&str] = &["mcap==1.6.0", "foxglove-schemas-protobuf==0.4.0"];

/// The view's channels and their schemas.
const VIEW_CHANNELS: [(&str, &str); 4] = [
    ("/hexa/hexa1/foxglove/tf", "foxglove.FrameTransform"),
    ("/hexa/hexa1/foxglove/pose", "foxglove.PoseInFrame"),
    ("/hexa/hexa1/foxglove/scene", "foxglove.SceneUpdate"),
    ("/hexa/hexa1/foxglove/metrics", "hexa.view_metrics"),
];

fn repo() -> PathBuf {
    hexa_tests::stack::root()
}

/// What `tests/python/foxglove_log.py` read from `log`.
fn read_with_foxglove_schemas(py: &PythonEnv, log: &Path) -> serde_json::Value {
    py.run_json(
        &repo().join("tests/python/foxglove_log.py"),
        &[log.as_os_str()],
    )
}

/// Checks what the reader found against our own reader of the same file.
fn check_view(found: &serde_json::Value, log: &Path, obstacles: usize) {
    let ours = hexa_log::read_log(log).expect("our reader");
    for (topic, schema) in VIEW_CHANNELS {
        let c = &found["channels"][topic];
        assert_eq!(c["schema"], schema, "{topic}");
        let (schema_encoding, message_encoding) = if schema.starts_with("foxglove.") {
            ("protobuf", "protobuf")
        } else {
            ("jsonschema", "json")
        };
        assert_eq!(c["schema_encoding"], schema_encoding, "{topic}");
        assert_eq!(c["message_encoding"], message_encoding, "{topic}");
        let n = c["count"].as_u64().expect("a count");
        assert!(n > 0, "{topic}: no messages");
        assert_eq!(c["decoded"], n, "{topic}: every message decodes");
        assert_eq!(
            found["summary_counts"][topic], n,
            "{topic}: the summary's count"
        );
        assert_eq!(
            ours.counts.get(topic),
            Some(&n),
            "{topic}: our reader's count"
        );
    }
    let ids: BTreeSet<String> = found["entity_ids"]
        .as_array()
        .expect("ids")
        .iter()
        .filter_map(|v| v.as_str().map(str::to_string))
        .collect();
    for id in ["vehicle", "reference", "flown", "plan"] {
        assert!(ids.contains(id), "the scene has no {id:?}: {ids:?}");
    }
    let obstacle_ids = ids.iter().filter(|i| i.starts_with("obstacle/")).count();
    assert_eq!(obstacle_ids, obstacles, "{ids:?}");
    assert_eq!(found["frames"], serde_json::json!(["world"]));
    assert_eq!(ours.unreadable, 0);
}

/// The channels the shipped layout plots or shows (`/topic.field` paths and topic keys).
fn layout_topics() -> BTreeSet<String> {
    let text = std::fs::read_to_string(repo().join("deploy/foxglove/hexa-layout.json"))
        .expect("the layout");
    let layout: serde_json::Value = serde_json::from_str(&text).expect("layout JSON");
    let mut topics = BTreeSet::new();
    for panel in layout["configById"].as_object().expect("panels").values() {
        for path in panel["paths"].as_array().into_iter().flatten() {
            let value = path["value"].as_str().expect("a path");
            let topic = value.split_once('.').map_or(value, |(t, _)| t);
            topics.insert(topic.to_string());
        }
        for topic in panel["topics"]
            .as_object()
            .into_iter()
            .flatten()
            .map(|(k, _)| k)
        {
            topics.insert(topic.clone());
        }
    }
    topics
}

#[test]
fn a_sim_logs_view_decodes_with_foxglove_schemas() {
    let py = PythonEnv::for_tests_with(FOXGLOVE_PYTHON);
    let dir = hexa_tests::stack::tmp_dir("foxglove-sim");
    let json = dir.join("metrics.json");
    let out = Command::new(hexa_tests::hexa_exe())
        .arg("sim")
        .arg(hexa_tests::stack::paper_sim())
        .arg("--out")
        .arg(&dir)
        .args(["--no-report", "--quiet", "--json"])
        .arg(&json)
        .output()
        .expect("hexa sim runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let log = dir.join("log.mcap");
    let found = read_with_foxglove_schemas(&py, &log);
    check_view(&found, &log, 3);

    // The scene's clearance is the metrics' (distance to the obstacle's surface minus r_safe),
    // sampled at the poses drawn: not below the run's minimum (but for the obstacles' motion
    // within a tick, which the view extrapolates at constant velocity), close to it.
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("metrics")).expect("JSON");
    let true_min = metrics["min_clearance_m"].as_f64().expect("a clearance")
        - metrics["safety_radius_m"].as_f64().expect("r_safe");
    let view_min = found["min_view_clearance_m"]
        .as_f64()
        .expect("view clearances");
    assert!(
        view_min >= true_min - 1e-3 && view_min - true_min < 0.02,
        "view {view_min} against the run's {true_min}"
    );
    assert_eq!(metrics["safety_violations"], 0);
    assert_eq!(
        found["red_safety_spheres"], 0,
        "no sphere entered, none drawn red"
    );

    let channels: BTreeSet<String> = found["channels"]
        .as_object()
        .expect("channels")
        .keys()
        .cloned()
        .collect();
    let missing: Vec<String> = layout_topics().difference(&channels).cloned().collect();
    assert!(
        missing.is_empty(),
        "the layout names channels the log lacks: {missing:?}"
    );
}

#[test]
fn the_live_view_serves_the_flight_and_a_stalled_client_holds_nothing_up() {
    use hexa::live_client::LiveClient;
    use std::io::BufRead;
    let py = PythonEnv::for_tests_with(FOXGLOVE_PYTHON);
    let dir = hexa_tests::stack::tmp_dir("foxglove-live");
    let json = dir.join("metrics.json");
    let mut run = Command::new(hexa_tests::hexa_exe())
        .arg("run")
        .arg(hexa_tests::stack::paper_sim())
        .args([
            "--speed",
            "4",
            "--quiet",
            "--no-report",
            "--live",
            "127.0.0.1:0",
        ])
        .arg("--out")
        .arg(&dir)
        .arg("--json")
        .arg(&json)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("hexa run starts");
    let stderr = run.stderr.take().expect("stderr");
    let (url_tx, url_rx) = std::sync::mpsc::channel();
    let echo = std::thread::spawn(move || {
        let mut text = String::new();
        for line in std::io::BufReader::new(stderr)
            .lines()
            .map_while(Result::ok)
        {
            if let Some(url) = hexa::live_client::url_in(&line) {
                let _ = url_tx.send(url.to_string());
            }
            text.push_str(&line);
            text.push('\n');
        }
        text
    });
    let url = url_rx
        .recv_timeout(Duration::from_secs(60))
        .expect("hexa run prints the viewer's address");
    assert!(
        url.starts_with("ws://127.0.0.1:"),
        "bound to loopback: {url}"
    );

    // The stalled client subscribes to everything and never reads again.
    let mut stalled = LiveClient::connect(&url, Duration::from_secs(20)).expect("connects");
    let all: Vec<String> = stalled.channels().keys().cloned().collect();
    let all: Vec<&str> = all.iter().map(String::as_str).collect();
    for (topic, schema) in VIEW_CHANNELS {
        let c = &stalled.channels()[topic];
        assert_eq!(c.schema_name, schema, "{topic}");
    }
    assert_eq!(stalled.channels()["/hexa/hexa1/state"].encoding, "json");
    stalled.subscribe(&all).expect("subscribes");

    let watched = [
        "/hexa/hexa1/state",
        "/hexa/hexa1/foxglove/scene",
        "/hexa/hexa1/plan",
    ];
    let readers: Vec<_> = (0..2)
        .map(|_| {
            let url = url.clone();
            std::thread::spawn(move || {
                let mut c = LiveClient::connect(&url, Duration::from_secs(20)).expect("connects");
                c.subscribe(&watched).expect("subscribes");
                let mut counts: BTreeMap<String, u64> = BTreeMap::new();
                let mut last_state_seq: Option<u64> = None;
                let mut state_out_of_order = 0u64;
                let mut scenes_decoded = 0u64;
                // Until the run ends and the server goes away.
                let deadline = Instant::now() + Duration::from_secs(240);
                while Instant::now() < deadline {
                    match c.next(Duration::from_millis(500)) {
                        Ok(Some(m)) => {
                            if m.topic.ends_with("/state") {
                                let v: serde_json::Value =
                                    serde_json::from_slice(&m.payload).expect("state JSON");
                                let seq = v["seq"].as_u64().expect("seq");
                                state_out_of_order +=
                                    u64::from(last_state_seq.is_some_and(|l| seq <= l));
                                last_state_seq = Some(seq);
                            } else if m.topic.ends_with("/scene") {
                                use prost::Message as _;
                                foxglove::messages::SceneUpdate::decode(m.payload.as_slice())
                                    .expect("a SceneUpdate");
                                scenes_decoded += 1;
                            }
                            *counts.entry(m.topic).or_insert(0) += 1;
                        }
                        Ok(None) => {}
                        Err(_) => break,
                    }
                }
                (counts, state_out_of_order, scenes_decoded)
            })
        })
        .collect();
    let status = run.wait().expect("hexa run ends");
    let text = echo.join().expect("stderr");
    assert!(status.success(), "hexa run --live failed:\n{text}");
    drop(stalled);

    let log = dir.join("log.mcap");
    let ours = hexa_log::read_log(&log).expect("the run's log");
    let logged = |topic: &str| ours.counts.get(topic).copied().unwrap_or(0);
    for r in readers {
        let (counts, out_of_order, scenes_decoded) = r.join().expect("a reader");
        assert_eq!(out_of_order, 0, "states arrive in order");
        for topic in watched {
            let (got, want) = (counts.get(topic).copied().unwrap_or(0), logged(topic));
            // The clients connect before the plant starts: they see the flight the logger saw,
            // but for the frames a busy moment of this 2-core machine drops.
            assert!(
                want > 0 && got as f64 >= 0.9 * want as f64 && got <= want,
                "{topic}: a live client got {got}, the log holds {want}"
            );
        }
        assert_eq!(scenes_decoded, counts["/hexa/hexa1/foxglove/scene"]);
    }
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("metrics")).expect("JSON");
    assert_eq!(metrics["safety_violations"], 0);
    assert_eq!(metrics["ticks"], 1000);

    // The logger recorded the same view beside the topics.
    let found = read_with_foxglove_schemas(&py, &log);
    check_view(&found, &log, 3);
}

/// `hexa bench-live` on a short paper-sim: both runs flown, a stalled and a reading client
/// connected, both latencies and the change printed.
#[test]
fn bench_live_flies_both_runs_and_prints_both_latencies() {
    let dir = hexa_tests::stack::tmp_dir("benchlive");
    let models = repo().join("deploy/models");
    let short = std::fs::read_to_string(hexa_tests::stack::paper_sim())
        .expect("paper-sim")
        .replace("duration_s = 100.0", "duration_s = 6.0")
        .replace("metrics_from_s = 20.0", "metrics_from_s = 1.0")
        .replace("\"../models/", &format!("\"{}/", models.display()));
    let scenario = dir.join("short.toml");
    std::fs::write(&scenario, short).expect("scenario");
    let out = Command::new(hexa_tests::hexa_exe())
        .args([
            "bench-live",
            "--rounds",
            "1",
            "--clients",
            "2",
            "--stalled",
            "1",
        ])
        .arg("--scenario")
        .arg(&scenario)
        .output()
        .expect("hexa bench-live");
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{stdout}\n{stderr}");
    assert!(
        !stderr.contains("bench-live: client"),
        "a client failed:\n{stderr}"
    );
    for want in [
        "without viewer",
        "with viewer",
        "median p50: without the viewer",
    ] {
        assert!(stdout.contains(want), "{want:?} missing:\n{stdout}");
    }
    // The stalled client is first; the reading one received the flight's states.
    let reading = stdout
        .lines()
        .find(|l| l.contains("client 2 received"))
        .unwrap_or_else(|| panic!("no row for the reading client:\n{stdout}"));
    assert!(!reading.contains("received 0 messages"), "{reading}");
}
