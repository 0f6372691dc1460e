//! `hexa sim --out` writes a log and its report; the report's files are real PNG and SVG
//! images, and its `metrics.json` equals the metrics the run printed (`--json`). Then
//! `hexa compare` and `hexa export` on the same log, and `hexa report` on a log without a
//! recorded scenario.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn tempdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hexa-report-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// paper-sim shortened to `seconds` (obstacle #3 is met at 7.5 s), written into `dir` with
/// absolute model paths.
fn short_scenario(dir: &Path, seconds: f64) -> PathBuf {
    let models = root().join("deploy/models");
    let text = std::fs::read_to_string(root().join("deploy/scenarios/paper-sim.toml"))
        .expect("paper-sim.toml")
        .replace("duration_s = 100.0", &format!("duration_s = {seconds}"))
        .replace("metrics_from_s = 20.0", "metrics_from_s = 2.0")
        .replace("\"../models/", &format!("\"{}/", models.display()));
    assert!(
        text.contains(&format!("duration_s = {seconds}")),
        "paper-sim.toml changed its duration line"
    );
    let path = dir.join("short.toml");
    std::fs::write(&path, text).expect("write scenario");
    path
}

fn hexa(args: &[&str]) -> String {
    let out = Command::new(hexa_tests::hexa_exe())
        .args(args)
        .output()
        .expect("run hexa");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "hexa {args:?} failed: {}\n{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

fn assert_png(path: &Path) {
    let img = image::open(path).unwrap_or_else(|e| panic!("{}: not a PNG: {e}", path.display()));
    assert!(
        img.width() >= 800 && img.height() >= 600,
        "{}: tiny image",
        path.display()
    );
    // Not blank: a figure has many colours.
    let rgb = img.to_rgb8();
    let distinct: std::collections::HashSet<[u8; 3]> =
        rgb.pixels().map(|p| p.0).step_by(7).collect();
    assert!(
        distinct.len() > 20,
        "{}: {} colours only",
        path.display(),
        distinct.len()
    );
}

fn assert_svg(path: &Path) {
    let text = std::fs::read_to_string(path).expect("read svg");
    let doc = roxmltree::Document::parse(&text)
        .unwrap_or_else(|e| panic!("{}: not XML: {e}", path.display()));
    let svg = doc.root_element();
    assert_eq!(svg.tag_name().name(), "svg", "{}", path.display());
    let drawn = svg.descendants().filter(|n| n.is_element()).count();
    let texts = svg.descendants().filter(|n| n.has_tag_name("text")).count();
    assert!(
        drawn > 50 && texts > 5,
        "{}: {drawn} elements, {texts} texts",
        path.display()
    );
}

#[test]
fn sim_writes_a_report_whose_metrics_equal_the_printed_ones() {
    let dir = tempdir("sim");
    let scenario = short_scenario(&dir, 12.0);
    let out = dir.join("run");
    let printed = dir.join("printed.json");
    let stdout = hexa(&[
        "sim",
        scenario.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
        "--json",
        printed.to_str().expect("utf-8"),
        "--quiet",
    ]);
    assert!(stdout.contains("report: "), "{stdout}");
    for (stem, _) in hexa_report::FIGURES {
        assert_png(&out.join(format!("{stem}.png")));
        assert_svg(&out.join(format!("{stem}.svg")));
    }
    let read = |p: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).expect("read json")).expect("json")
    };
    let metrics = read(&out.join("metrics.json"));
    assert_eq!(
        metrics,
        read(&printed),
        "metrics.json differs from the run's --json"
    );
    assert_eq!(metrics["ticks"], 120);
    let md = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    for (stem, _) in hexa_report::FIGURES {
        assert!(
            md.contains(&format!("({stem}.png)")),
            "report.md lacks {stem}"
        );
    }
    assert!(md.contains("| position RMSE [m] |"), "{md}");

    // The same log compared with a second run of another seed, and exported.
    let out_b = dir.join("seed7");
    hexa(&[
        "sim",
        scenario.to_str().expect("utf-8"),
        "--out",
        out_b.to_str().expect("utf-8"),
        "--seed",
        "7",
        "--no-report",
        "--quiet",
    ]);
    assert!(
        !out_b.join("report.md").exists(),
        "--no-report wrote a report"
    );
    let cmp = dir.join("cmp");
    let table = hexa(&[
        "compare",
        out.join("log.mcap").to_str().expect("utf-8"),
        out_b.join("log.mcap").to_str().expect("utf-8"),
        "--out",
        cmp.to_str().expect("utf-8"),
    ]);
    assert!(table.contains("run") && table.contains("seed7"), "{table}");
    let both = read(&cmp.join("compare.json"));
    assert_eq!(both[0]["metrics"], metrics);
    assert_ne!(both[1]["metrics"], metrics, "another seed flew the same");
    for (stem, _) in hexa_report::FIGURES {
        assert_png(&cmp.join(format!("{stem}.png")));
    }

    let csv = dir.join("csv");
    hexa(&[
        "export",
        out.join("log.mcap").to_str().expect("utf-8"),
        "--csv",
        csv.to_str().expect("utf-8"),
    ]);
    for topic in hexa_msgs::TopicName::ALL {
        let columns = hexa_report::columns(topic);
        let text = std::fs::read_to_string(csv.join(format!("{topic}.csv"))).expect("csv");
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().expect("header").split(',').collect();
        let names: Vec<&str> = columns.iter().map(|c| c.0).collect();
        assert_eq!(header, names, "{topic}.csv header");
        for line in lines {
            assert_eq!(
                line.split(',').count(),
                names.len(),
                "{topic}.csv row {line}"
            );
        }
    }
    let commands = std::fs::read_to_string(csv.join("command.csv")).expect("command.csv");
    assert_eq!(
        commands.lines().count(),
        121,
        "a header and one row per tick"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_log_without_its_scenario_needs_one_named() {
    let dir = tempdir("bare");
    let scenario = short_scenario(&dir, 3.0);
    // A logger run by hand records no scenario: write such a log with the library.
    let log = dir.join("bare.mcap");
    {
        let mut rec =
            hexa_log::Recorder::create(&log, std::time::Duration::from_secs(1)).expect("create");
        let s = hexa_msgs::VehicleState::new(0.0, 0, [0.0; 8], hexa_msgs::StateSource::True);
        let channel = hexa_log::Channel::new(
            &hexa_msgs::VehicleId::default(),
            hexa_msgs::topic::TRUE_STATE,
        );
        rec.record(&channel, &s, 0).expect("record");
        rec.finish().expect("finish");
    }
    let out = Command::new(hexa_tests::hexa_exe())
        .args([
            "report",
            log.to_str().expect("utf-8"),
            "--out",
            dir.join("r").to_str().expect("utf-8"),
        ])
        .output()
        .expect("run hexa");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("records no scenario") && err.contains("--scenario"),
        "{err}"
    );
    hexa(&[
        "report",
        log.to_str().expect("utf-8"),
        "--scenario",
        scenario.to_str().expect("utf-8"),
        "--out",
        dir.join("r").to_str().expect("utf-8"),
    ]);
    assert!(dir.join("r/report.md").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
