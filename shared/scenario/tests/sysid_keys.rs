//! The identification keys of a scenario — `[controller] mode`, `[excitation]`,
//! `[plant.mismatch]` — parse as documented and refuse bad values with the field named.

use hexa_scenario::{ControllerMode, Scenario, SignalKind};
use std::path::PathBuf;

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../deploy/scenarios")
}

fn text(name: &str) -> String {
    std::fs::read_to_string(dir().join(name)).expect("scenario text")
}

fn parse(text: &str) -> Result<Scenario, String> {
    Scenario::parse(text, &dir().join("edited.toml")).map_err(|e| e.to_string())
}

#[test]
fn the_shipped_identification_scenarios_load_as_documented() {
    for (name, signal) in [
        ("sysid-excite.toml", SignalKind::Multisine),
        ("sysid-excite-clean.toml", SignalKind::Multisine),
        ("sysid-validate.toml", SignalKind::Prbs),
        ("mismatch-excite.toml", SignalKind::Multisine),
        ("mismatch-validate.toml", SignalKind::Prbs),
    ] {
        let sc = parse(&text(name)).expect(name);
        assert_eq!(
            sc.spec.controller.mode,
            ControllerMode::Excitation,
            "{name}"
        );
        assert_eq!(sc.spec.excitation.map(|e| e.signal), Some(signal), "{name}");
    }
    let sim = parse(&text("mismatch-sim.toml")).expect("mismatch-sim");
    assert_eq!(sim.spec.controller.mode, ControllerMode::Nmpc);
    assert_eq!(sim.spec.plant.mismatch.actuator_lag_s, 0.15);
    assert!(parse(&text("paper-sim.toml")).is_ok_and(|s| s.spec.plant.mismatch.is_none()));
}

#[test]
fn bad_identification_keys_are_refused_with_the_field_named() {
    let base = text("mismatch-excite.toml");
    for (from, to, field) in [
        (
            "amplitude_fraction = 0.6",
            "amplitude_fraction = 1.5",
            "excitation.amplitude_fraction",
        ),
        (
            "band_hz = [0.01, 0.15]",
            "band_hz = [0.2, 0.1]",
            "excitation.band_hz",
        ),
        ("signal = \"multisine\"", "signal = \"chirp\"", "chirp"),
        (
            "actuator_lag_s = 0.15",
            "actuator_lag_s = -1.0",
            "plant.mismatch.actuator_lag_s",
        ),
        (
            "quadratic_drag = [0.1, 0.1, 0.0, 0.0]",
            "quadratic_drag = [0.1, -0.1, 0.0, 0.0]",
            "plant.mismatch.quadratic_drag",
        ),
        (
            "actuator_lag_s = 0.15",
            "actuator_lag = 0.15",
            "actuator_lag",
        ),
        (
            "mode = \"excitation\"",
            "mode = \"nmpc\"",
            "controller.mode",
        ),
        ("mode = \"excitation\"", "mode = \"random\"", "random"),
    ] {
        assert!(base.contains(from), "{from}");
        let err = parse(&base.replacen(from, to, 1)).err().unwrap_or_default();
        assert!(
            err.contains("edited.toml") && err.contains(field),
            "{to}: {err}"
        );
    }
}
