//! Every shipped scenario parses (so the documented files cannot rot), and bad scenarios get an
//! error that names the file and the field.

use hexa_scenario::{Scenario, ScenarioError};
use std::path::{Path, PathBuf};

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../deploy/scenarios")
}

#[test]
fn shipped_scenarios_load() {
    let mut n = 0;
    for entry in std::fs::read_dir(dir()).expect("dir") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            Scenario::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            n += 1;
        }
    }
    assert!(n >= 4);
}

#[test]
fn paper_sim_obstacles_sit_on_the_reference_when_the_paper_says() {
    let s = Scenario::load(&dir().join("paper-sim.toml")).expect("loads");
    for (id, t) in [(1, 39.269908), (2, 15.0), (3, 70.685835)] {
        let o = s
            .spec
            .obstacles
            .iter()
            .find(|o| o.id == id)
            .expect("obstacle");
        let (p, _) = o.state_at(t);
        let r = s.spec.reference.pose_at(t);
        let d = ((p[0] - r[0]).powi(2) + (p[1] - r[1]).powi(2) + (p[2] - r[2]).powi(2)).sqrt();
        assert!(
            d < 0.05,
            "obstacle {id} at t = {t}: {d} m from the reference"
        );
    }
}

/// Replaces `from` by `to` in paper-sim.toml and returns the load error's message.
fn broken(from: &str, to: &str) -> String {
    let base = std::fs::read_to_string(dir().join("paper-sim.toml")).expect("read");
    assert!(
        base.contains(from),
        "fixture text {from:?} not in paper-sim.toml"
    );
    let text = base.replacen(from, to, 1);
    let path = dir().join("broken.toml");
    match Scenario::parse(&text, Path::new(&path)) {
        Ok(_) => panic!("{from:?} → {to:?} should be refused"),
        Err(e) => {
            assert!(matches!(
                e,
                ScenarioError::Parse { .. }
                    | ScenarioError::Invalid { .. }
                    | ScenarioError::Model { .. }
            ));
            e.to_string()
        }
    }
}

#[test]
fn bad_scenarios_name_file_and_field() {
    let cases: &[(&str, &str, &str)] = &[
        ("duration_s = 100.0", "duration_s = -1.0", "run.duration_s"),
        (
            "duration_s = 100.0",
            "duration_s = 100.0\nlength = 3",
            "length",
        ),
        (
            "plant_substep_s = 0.01",
            "plant_substep_s = 0.03",
            "run.plant_substep_s",
        ),
        ("horizon = 30", "horizon = 0", "controller.nmpc.horizon"),
        (
            "input_max = [1.0, 1.0, 1.0, 1.5]",
            "input_max = [1.0, 1.0, 1.0]",
            "input_max",
        ),
        (
            "safety_radius_m = 0.4",
            "safety_radius_m = -0.4",
            "safety_radius_m",
        ),
        (
            "half_width = 0.05 }",
            "half_width = -0.05 }",
            "noise.position",
        ),
        (
            "gust_time_constant_s = 2.0",
            "gust_time_constant_s = 0.0",
            "wind.gust_time_constant_s",
        ),
        (
            "omega = 0.1 }\n\n# o2",
            "omega = 0.0 }\n\n# o2",
            "obstacles[0].motion.omega",
        ),
        ("id = 3", "id = 2", "obstacles: ids must be unique"),
        (
            "[reference]\nkind = \"sinusoids\"",
            "[reference]\nkind = \"spline\"",
            "spline",
        ),
        (
            "model = \"../models/paper-dmd.toml\"       # the simulated",
            "model = \"../models/nope.toml\"       # the simulated",
            "nope.toml",
        ),
        ("backend = \"riccati\"", "backend = \"ipopt\"", "ipopt"),
        (
            "command_delay_s = 0.0",
            "command_delay_s = -0.1",
            "plant.command_delay_s",
        ),
    ];
    for (from, to, field) in cases {
        let msg = broken(from, to);
        assert!(msg.contains("broken.toml"), "{msg}");
        assert!(msg.contains(field), "expected {field:?} in: {msg}");
    }
}

/// paper-sim.toml (3 spheres) as a fleet of `n` vehicles written by hand, its
/// `obstacle_slots` line replaced by `slots_line`.
fn hand_written_fleet(n: usize, slots_line: &str) -> Scenario {
    let base = std::fs::read_to_string(dir().join("paper-sim.toml")).expect("read");
    let line = base
        .lines()
        .find(|l| l.starts_with("obstacle_slots"))
        .expect("paper-sim.toml names its obstacle slots");
    let mut text = base.replacen(line, slots_line, 1);
    for i in 0..n {
        text.push_str(&format!("\n[[vehicles]]\nid = \"v{i}\"\n"));
    }
    Scenario::parse(&text, &dir().join("hand-written-fleet.toml")).expect("parses")
}

#[test]
fn a_hand_written_fleet_gets_the_fleets_obstacle_slots_unless_it_names_them() {
    // One slot per other vehicle and sphere, between the default and the most.
    assert_eq!(
        hand_written_fleet(2, "")
            .spec
            .controller
            .nmpc
            .obstacle_slots,
        4
    );
    assert_eq!(
        hand_written_fleet(4, "")
            .spec
            .controller
            .nmpc
            .obstacle_slots,
        6
    );
    assert_eq!(
        hand_written_fleet(16, "")
            .spec
            .controller
            .nmpc
            .obstacle_slots,
        hexa_scenario::FLEET_SLOTS_MAX
    );
    // Named, the file's count stands.
    let named = hand_written_fleet(16, "obstacle_slots = 3");
    assert_eq!(named.spec.controller.nmpc.obstacle_slots, 3);
    // One vehicle is not a fleet: the default stands.
    let base = std::fs::read_to_string(dir().join("paper-sim.toml")).expect("read");
    let line = base
        .lines()
        .find(|l| l.starts_with("obstacle_slots"))
        .expect("named");
    let one =
        Scenario::parse(&base.replacen(line, "", 1), &dir().join("one.toml")).expect("parses");
    assert_eq!(
        one.spec.controller.nmpc.obstacle_slots,
        hexa_nmpc::NmpcSettings::default().obstacle_slots
    );
}
