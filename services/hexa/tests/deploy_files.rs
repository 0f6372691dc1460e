//! `hexa deploy fleet`: the committed compose fleet is its output, a fleet of other ids gets
//! an ACL that Zenoh accepts and that names exactly those vehicles, and bad ids are refused
//! with the flag named.

use std::path::PathBuf;
use std::process::Command;

mod support;

use support::{hexa, root, tmp as scratch};

fn tmp(name: &str) -> PathBuf {
    scratch("deploy", name)
}

fn read(path: PathBuf) -> String {
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `hexa deploy fleet ARGS --out OUT`, which must succeed.
fn deploy_fleet(args: &[&str], out: &std::path::Path) {
    let run = hexa()
        .args(["deploy", "fleet"])
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("runs");
    assert!(
        run.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&run.stderr)
    );
}

#[test]
fn the_committed_fleet_files_are_what_the_generator_writes() {
    let out = tmp("four");
    deploy_fleet(&["--vehicles", "4"], &out);
    for file in ["compose.fleet.yaml", "zenoh/router-fleet.json5"] {
        assert!(
            read(out.join(file)) == read(root().join("deploy").join(file)),
            "deploy/{file} differs from `hexa deploy fleet --vehicles 4`: edit the generator \
             (services/hexa/src/deploy_cmd.rs) and write it again"
        );
    }
}

#[test]
fn a_fleet_of_other_ids_gets_an_acl_zenoh_accepts_naming_each_vehicle() {
    let out = tmp("ids");
    let ids = [
        "alpha", "bravo", "charlie", "delta", "echo", "fox", "golf", "hotel",
    ];
    deploy_fleet(&["--name", "fleet8", "--ids", &ids.join(",")], &out);
    let router = read(out.join("zenoh/router-fleet8.json5"));
    let config = zenoh::Config::from_json5(&router).expect("Zenoh parses the router's file");
    let acl: serde_json::Value = serde_json::from_str(
        &config
            .get_json("access_control")
            .expect("an access_control section"),
    )
    .expect("json");
    assert_eq!(acl["enabled"], true);
    assert_eq!(acl["default_permission"], "deny");
    let rules = acl["rules"].as_array().expect("rules");
    for id in ids {
        let publish = rules
            .iter()
            .find(|r| r["id"] == format!("{id}-publish"))
            .unwrap_or_else(|| panic!("{id}-publish"));
        let keys: Vec<&str> = publish["key_exprs"]
            .as_array()
            .expect("keys")
            .iter()
            .filter_map(|k| k.as_str())
            .collect();
        assert_eq!(keys.len(), 5, "{id}: {keys:?}");
        assert!(
            keys.iter().all(|k| k.starts_with(&format!("hexa/{id}/"))),
            "{id} may publish only its own keys: {keys:?}"
        );
        let policy = acl["policies"]
            .as_array()
            .expect("policies")
            .iter()
            .find(|p| p["subjects"] == serde_json::json!([id]))
            .unwrap_or_else(|| panic!("{id}'s policy"));
        assert_eq!(
            policy["rules"],
            serde_json::json!([format!("{id}-publish"), format!("{id}-announce")])
        );
    }
    assert!(!router.contains("uav0"), "only the ids asked for");
    let compose = read(out.join("compose.fleet8.yaml"));
    for id in ids {
        // One container per vehicle, its supervisor running the vehicle's services.
        assert!(
            compose.contains(&format!("\n  {id}:\n")),
            "{id}'s container"
        );
        assert!(
            compose.contains(&format!(
                "command: [\"vehicle\", \"--scenario\", *scenario, \"--vehicle\", \"{id}\","
            )),
            "{id} runs `hexa vehicle`"
        );
        assert!(compose.contains(&format!("\"--log\", \"/log/{id}.mcap\"]")));
        assert!(
            !compose.contains(&format!("{id}-shm")),
            "no shared memory across containers"
        );
    }
    assert!(compose.contains("/etc/hexa/zenoh/router-fleet8.json5"));
    // docker-compose itself reads the file, where it is installed.
    if let Ok(check) = Command::new("docker-compose")
        .args(["-f"])
        .arg(out.join("compose.fleet8.yaml"))
        .args(["config", "-q"])
        .env("HEXA_CERTS", &out)
        .output()
    {
        assert!(
            check.status.success(),
            "docker-compose config: {}",
            String::from_utf8_lossy(&check.stderr)
        );
    }
}

#[test]
fn bad_ids_are_refused_with_the_flag_named() {
    for (ids, why) in [
        ("uav0,uav0", "given twice"),
        ("ground", "ground"),
        ("a b", "--ids"),
        ("", "--ids"),
    ] {
        let out = tmp("bad");
        let run = hexa()
            .args(["deploy", "fleet", "--ids", ids, "--out"])
            .arg(&out)
            .output()
            .expect("runs");
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{ids:?} accepted");
        assert!(err.contains("--ids") && err.contains(why), "{ids:?}: {err}");
        assert!(
            !out.join("compose.fleet.yaml").exists(),
            "{ids:?}: nothing written"
        );
    }
}
