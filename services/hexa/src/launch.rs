//! One typed description of the one-host stack: which services it has, in which order they
//! start and stop, how each may be restarted, and the command line each gets. `hexa run`
//! launches from it, and so do the fault and soak tests (`tests/src/stack.rs`), so the two
//! cannot drift apart.

use hexa_service::Clock;
pub use hexa_service::{RestartPolicy, ServiceName};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// A one-host stack: every service on one iceoryx2 domain, flying one scenario.
#[derive(Debug, Clone)]
pub struct StackSpec {
    /// The scenario file.
    pub scenario: PathBuf,
    /// The clock.
    pub clock: Clock,
    /// Real-time speed-up.
    pub speed: f64,
    /// The iceoryx2 domain (unique per stack).
    pub domain: String,
    /// The logger's output file.
    pub log: PathBuf,
    /// Record the scenario in the log's metadata (so a report needs only the log).
    pub record_scenario: bool,
    /// Extra flags per service, after the common ones.
    pub extra: BTreeMap<ServiceName, Vec<String>>,
    /// The live viewer's `--listen` address (a stack run with `--live`).
    pub live: Option<String>,
}

/// The vehicle-link's UDP address, from its `ready` line (`… (local 127.0.0.1:PORT) …`): the
/// link binds an OS-assigned port and says which.
pub fn local_address(ready: &str) -> Option<String> {
    let rest = ready.split("(local ").nth(1)?;
    let addr = rest.split(')').next()?;
    addr.parse::<std::net::SocketAddr>().ok()?;
    Some(addr.to_string())
}

impl StackSpec {
    /// A lockstep stack's domain is lossless: a lagging logger slows the run down instead of
    /// losing messages (the run's log then holds every message of the flight).
    pub fn lossless(&self) -> bool {
        self.clock == Clock::Lockstep
    }

    /// The stack's iceoryx2 settings, as every one of its processes opens them.
    pub fn iceoryx(&self) -> hexa_bus::IceoryxSettings {
        hexa_bus::IceoryxSettings::new(self.domain.clone(), self.lossless())
    }

    /// The command line of `service`: `hexa <service> <flags>`' arguments, subcommand first.
    pub fn argv(&self, service: ServiceName) -> Vec<String> {
        let mut v = vec![service.as_str().to_string()];
        let scenario = self.scenario.display().to_string();
        match service {
            ServiceName::Logger => {
                v.extend(["--out".into(), self.log.display().to_string()]);
                if self.record_scenario {
                    v.extend(["--scenario".into(), scenario]);
                }
                v.extend([
                    "--clock".into(),
                    self.clock.flag_value(),
                    "--speed".into(),
                    self.speed.to_string(),
                ]);
            }
            ServiceName::Viewer => v.extend([
                "--scenario".into(),
                scenario,
                "--listen".into(),
                self.live
                    .clone()
                    .unwrap_or_else(|| hexa_viewer::DEFAULT_LISTEN.to_string()),
            ]),
            ServiceName::VehicleLink => v.extend([
                "--scenario".into(),
                scenario,
                "--speed".into(),
                self.speed.to_string(),
                // A simulated autopilot: it boots when the scenario starts, on loopback.
                "--mavlink".into(),
                "udpin:127.0.0.1:0".into(),
                "--time-origin".into(),
                "boot".into(),
                "--arm".into(),
                "--offboard".into(),
            ]),
            _ => v.extend([
                "--scenario".into(),
                scenario,
                "--clock".into(),
                self.clock.flag_value(),
                "--speed".into(),
                self.speed.to_string(),
            ]),
        }
        v.extend(["--domain".into(), self.domain.clone()]);
        if self.lossless() {
            v.push("--lossless".into());
        }
        if let Some(extra) = self.extra.get(&service) {
            v.extend(extra.iter().cloned());
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    fn spec() -> StackSpec {
        StackSpec {
            scenario: "s.toml".into(),
            clock: Clock::Lockstep,
            speed: 2.0,
            domain: "d1".into(),
            log: "out/log.mcap".into(),
            record_scenario: true,
            extra: BTreeMap::from([(
                ServiceName::ObstacleGen,
                vec!["--random".into(), "3".into()],
            )]),
            live: Some("127.0.0.1:0".into()),
        }
    }

    /// Every command line parses as the service's own flags (so a renamed flag fails here).
    #[test]
    fn every_services_command_line_parses() {
        let s = spec();
        for name in ServiceName::START_ORDER_MAVLINK
            .into_iter()
            .chain([ServiceName::Viewer])
        {
            let mut argv = vec!["hexa".to_string()];
            argv.extend(s.argv(name));
            let cli = crate::cli::Cli::try_parse_from(&argv)
                .unwrap_or_else(|e| panic!("{name}: {argv:?}: {e}"));
            let parsed = format!("{:?}", cli.command);
            assert!(parsed.contains("d1"), "{name}: {parsed}");
            // A lockstep stack's every process opens its domain lossless.
            assert!(parsed.contains("lossless: true"), "{name}: {parsed}");
        }
        let og = s.argv(ServiceName::ObstacleGen);
        assert_eq!(&og[og.len() - 2..], ["--random", "3"]);
        assert!(
            s.argv(ServiceName::Logger)
                .contains(&"--scenario".to_string())
        );
    }

    #[test]
    fn the_links_address_is_read_from_its_ready_line() {
        assert_eq!(
            local_address(
                "ready: vehicle-link on MAVLink udpin:127.0.0.1:0 (local 127.0.0.1:40211), system 1"
            )
            .as_deref(),
            Some("127.0.0.1:40211")
        );
        assert_eq!(local_address("ready: vehicle-link (local -)"), None);
    }

    #[test]
    fn the_plant_is_never_restarted_and_starts_last_stops_first() {
        assert_eq!(ServiceName::PlantSim.restart_policy(), RestartPolicy::Never);
        assert_eq!(
            ServiceName::START_ORDER.last(),
            Some(&ServiceName::PlantSim)
        );
        assert_eq!(
            ServiceName::STOP_ORDER.first(),
            Some(&ServiceName::PlantSim)
        );
        assert_eq!(ServiceName::STOP_ORDER.last(), Some(&ServiceName::Logger));
    }
}
