//! The shipped service configuration parses (it cannot rot), and a bad one names the field.

use hexa_service::ServiceConfig;

#[test]
fn default_service_config_parses() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/services/default.toml");
    let text = std::fs::read_to_string(&path).expect("read");
    let cfg: ServiceConfig = toml::from_str(&text).expect("parses");
    assert_eq!(cfg.bus.vehicle.as_str(), "hexa1");
    assert_eq!(cfg.bus.zenoh.lease_ms, Some(3000));
    assert!(!cfg.bus.iceoryx2.lossless, "real time overflows");
}

#[test]
fn bad_service_config_names_the_field() {
    let err = toml::from_str::<ServiceConfig>("[bus]\ntransport = \"carrier-pigeon\"\n")
        .expect_err("refused");
    assert!(err.to_string().contains("carrier-pigeon"), "{err}");
    let err =
        toml::from_str::<ServiceConfig>("[bus]\nvehicle = \"no spaces\"\n").expect_err("refused");
    assert!(
        err.to_string().contains("vehicle") || err.to_string().contains("no spaces"),
        "{err}"
    );
    let err =
        toml::from_str::<ServiceConfig>("[bus.zenoh]\nlisten_on = []\n").expect_err("refused");
    assert!(err.to_string().contains("listen_on"), "{err}");
}
