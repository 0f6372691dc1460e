//! `hexa deploy`: `fleet` writes the compose file and the router's access-control list of a
//! fleet, for any set of vehicle ids; `up` is in [`crate::deploy_up`].
//!
//! Zenoh's ACL has no per-identity key template, so a rule that lets a vehicle publish only its
//! own keys names the vehicle; written by hand for N vehicles that is N copies of two rules,
//! N subjects, N policies and a compose service each — easy to get wrong in a way that
//! opens a key to the wrong certificate. This writes both from the list of ids. The committed
//! `deploy/compose.fleet.yaml` and `deploy/zenoh/router-fleet.json5` are its output for
//! `uav0 … uav3` (a test checks they are, byte for byte).

use anyhow::Context;
use hexa_msgs::VehicleId;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `hexa deploy`.
#[derive(Debug, clap::Subcommand)]
pub enum DeployCommand {
    /// Write a fleet's compose file and its router's ACL (each vehicle's certificate may
    /// publish only its own keys).
    Fleet(FleetDeployArgs),
    /// Bring a compose deployment up and supervise it from the host: a container that dies
    /// non-zero is started again by its own restart policy, after a `docker kill` too.
    Up(crate::deploy_up::DeployUpArgs),
}

/// `hexa deploy fleet`.
#[derive(Debug, clap::Args)]
pub struct FleetDeployArgs {
    /// Vehicles uav0 … uav(N−1) (or name them with --ids).
    #[arg(long, default_value_t = 4, conflicts_with = "ids")]
    pub vehicles: usize,
    /// The vehicles' ids, comma-separated (each also its certificate's common name).
    #[arg(long, value_delimiter = ',')]
    pub ids: Vec<String>,
    /// The scenario every service flies, as a path inside the image (its vehicles must be
    /// these ids; `deploy/scenarios` is copied to /etc/hexa/scenarios when the image is built).
    #[arg(long, default_value = "/etc/hexa/scenarios/swap-4.toml")]
    pub scenario: String,
    /// The files' name: `compose.NAME.yaml` and `zenoh/router-NAME.json5`.
    #[arg(long, default_value = "fleet")]
    pub name: String,
    /// The folder to write into: the repository's `deploy/`, so that the image (which copies
    /// `deploy/zenoh`) carries the router's file and the compose file's build context holds.
    #[arg(long, default_value = "deploy")]
    pub out: PathBuf,
}

/// The topics a vehicle publishes to the fleet (its bridge's `to_zenoh`,
/// `deploy/bridge/fleet-vehicle.toml`): the ACL lets its certificate publish these under its
/// own id and nothing else.
const VEHICLE_PUBLISHES: [&str; 5] = ["state", "true_state", "telemetry", "plan", "health"];

/// Runs `hexa deploy`.
pub fn run(cmd: &DeployCommand) -> anyhow::Result<ExitCode> {
    match cmd {
        DeployCommand::Up(args) => crate::deploy_up::run(args),
        DeployCommand::Fleet(args) => {
            let ids = fleet_ids(args)?;
            let name = VehicleId::new(&args.name)
                .map_err(|e| anyhow::anyhow!("--name {:?}: {e}", args.name))?;
            let compose = args.out.join(format!("compose.{}.yaml", name.as_str()));
            let router = args
                .out
                .join("zenoh")
                .join(format!("router-{}.json5", name.as_str()));
            let command = generating_command(args, &ids);
            write(
                &compose,
                &compose_file(
                    &ids,
                    &args.scenario,
                    &router_name(&name),
                    &compose_name(&name),
                    &command,
                ),
            )?;
            write(&router, &router_file(&ids, &compose_name(&name), &command))?;
            println!(
                "wrote {} and {} for {} vehicles ({}); certificates: deploy/certs.sh DIR ground {}",
                compose.display(),
                router.display(),
                ids.len(),
                ids.join(", "),
                ids.join(" ")
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn compose_name(name: &VehicleId) -> String {
    format!("deploy/compose.{}.yaml", name.as_str())
}

fn router_name(name: &VehicleId) -> String {
    format!("router-{}.json5", name.as_str())
}

/// The ids asked for, checked: valid vehicle ids, distinct, not `ground` (the ground's
/// identity), at least one.
pub fn fleet_ids(args: &FleetDeployArgs) -> anyhow::Result<Vec<String>> {
    let ids: Vec<String> = if args.ids.is_empty() {
        (0..args.vehicles).map(|k| format!("uav{k}")).collect()
    } else {
        args.ids.clone()
    };
    anyhow::ensure!(
        !ids.is_empty(),
        "--vehicles: a fleet needs at least one vehicle"
    );
    for (k, id) in ids.iter().enumerate() {
        VehicleId::new(id).map_err(|e| anyhow::anyhow!("--ids: {id:?}: {e}"))?;
        anyhow::ensure!(
            id != "ground" && id != "router",
            "--ids: {id:?} is the name of the ground's or the router's certificate"
        );
        anyhow::ensure!(!ids[..k].contains(id), "--ids: {id:?} is given twice");
    }
    Ok(ids)
}

/// The command line that writes these files, for their headers.
fn generating_command(args: &FleetDeployArgs, ids: &[String]) -> String {
    let default_ids: Vec<String> = (0..ids.len()).map(|k| format!("uav{k}")).collect();
    let mut c = String::from("hexa deploy fleet");
    if ids == default_ids {
        let _ = write!(c, " --vehicles {}", ids.len());
    } else {
        let _ = write!(c, " --ids {}", ids.join(","));
    }
    if args.scenario != "/etc/hexa/scenarios/swap-4.toml" {
        let _ = write!(c, " --scenario {}", args.scenario);
    }
    if args.name != "fleet" {
        let _ = write!(c, " --name {}", args.name);
    }
    c
}

fn write(path: &Path, text: &str) -> anyhow::Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// A section rule of the compose file: `  # ---- TITLE ----…` to column 95.
fn section(title: &str) -> String {
    let head = format!("  # ---- {title} ");
    format!(
        "{head}{}\n",
        "-".repeat(95usize.saturating_sub(head.chars().count()))
    )
}

/// The compose file.
/// `router` is the router's file name (in `deploy/zenoh`), `compose` this file's path from the
/// repository's root, `command` the command line that writes it.
pub fn compose_file(
    ids: &[String],
    scenario: &str,
    router: &str,
    compose: &str,
    command: &str,
) -> String {
    let list = ids.join(", ");
    let mut s = format!(
        r#"# A fleet of {n} vehicles,
#   {list},
# each on a network of its own, joined to the others and to the ground only through our Zenoh
# router (QUIC, mutual TLS, an ACL by certificate identity: deploy/zenoh/{router} lets
# each vehicle publish only its own keys). A vehicle is a container, as it would be a
# computer: `hexa vehicle` runs its bridge, its controller (onboard), a logger of its own and
# its plant as processes over the container's shared memory (iceoryx2), and starts again any
# of them that fails (the plant excepted: its end is the flight's). Its bridge sends its
# states, plans, telemetry and health out and brings the obstacles and the other vehicles'
# plans in. The ground runs one obstacle-gen and one logger for the fleet, as Zenoh clients of
# the router. The vehicle's own log (`<id>.mcap`) is complete when the link is not: what the
# ground's (`fleet.mcap`) misses while the router is down.
#
# Written by `{command}`: edit that, not this file.
#
#   deploy/certs.sh deploy/certs ground {spaced}    # test certificates (never commit)
#   HEXA_CERTS=$PWD/deploy/certs HEXA_LOG_DIR=$PWD/runs/fleet \
#     docker-compose -f {compose} up
#   hexa export runs/fleet/fleet.mcap --csv runs/fleet/csv     # one folder per vehicle
#
# Each vehicle flies the scenario in real time, and its container exits when its plant's
# flight ends; `docker-compose down` stops the rest.

x-service: &service
  image: ${{HEXA_IMAGE:-hexa:local}}
  build: {{ context: .., dockerfile: deploy/Dockerfile }}
  user: "10001:10001"
  # Restarted by Docker when the process dies of a fault; `docker kill`/`stop` leave it down
  # (under `hexa deploy up`, a container stopped so with a non-zero status is started again).
  restart: on-failure
  security_opt: ["no-new-privileges:true"]
  cap_drop: [ALL]
  read_only: true

x-scenario: &scenario ${{HEXA_SCENARIO:-{scenario}}}

services:
  router:
    <<: *service
    init: true
    environment:
      RUST_LOG: "warn,zenoh::net::routing::interceptor::access_control=info"
    command: ["bus", "router", "--listen", "quic/0.0.0.0:7447",
              "--zenoh-config", "/etc/hexa/zenoh/{router}"]
    volumes: ["${{HEXA_CERTS:?HEXA_CERTS: the folder deploy/certs.sh wrote}}/router:/etc/hexa/certs:ro"]
    networks: [ground, {list}]

"#,
        n = ids.len(),
        spaced = ids.join(" "),
    );
    s.push_str(&section(
        "ground: one obstacle-gen and one logger for the fleet",
    ));
    s.push_str(
        r#"  obstacle-gen:
    <<: *service
    command: ["obstacle-gen", "--scenario", *scenario, "--vehicle", "ground",
              "--transport", "zenoh", "--zenoh-config", "/etc/hexa/zenoh/client.json5"]
    volumes: ["${HEXA_CERTS}/ground:/etc/hexa/certs:ro"]
    networks: [ground]
    depends_on: [router]
  logger:
    <<: *service
    command: ["logger", "--out", "/log/fleet.mcap", "--scenario", *scenario, "--vehicle", "ground",
              "--transport", "zenoh", "--zenoh-config", "/etc/hexa/zenoh/client.json5"]
    volumes: ["${HEXA_CERTS}/ground:/etc/hexa/certs:ro", "${HEXA_LOG_DIR:-./runs}:/log"]
    networks: [ground]
    depends_on: [router]
"#,
    );
    for v in ids {
        s.push('\n');
        s.push_str(&section(v));
        let _ = write!(
            s,
            r#"  {v}:
    <<: *service
    init: true
    # The vehicle (its supervisor restarts its services): a new container would be a new
    # flight from the start, so it is never restarted.
    restart: "no"
    command: ["vehicle", "--scenario", *scenario, "--vehicle", "{v}",
              "--config", "/etc/hexa/services/default.toml",
              "--bridge-config", "/etc/hexa/bridge/fleet-vehicle.toml", "--log", "/log/{v}.mcap"]
    volumes: ["${{HEXA_CERTS}}/{v}:/etc/hexa/certs:ro", "${{HEXA_LOG_DIR:-./runs}}:/log"]
    tmpfs: ["/tmp/iceoryx2:uid=10001,gid=10001,mode=0700"]
    shm_size: 268435456
    networks: [{v}]
    depends_on: [router, obstacle-gen, logger]
"#
        );
    }
    s.push_str("\nnetworks:\n  ground:\n    internal: true\n");
    for v in ids {
        let _ = writeln!(s, "  {v}:\n    internal: true");
    }
    s
}

/// The router's configuration with the ACL.
pub fn router_file(ids: &[String], compose: &str, command: &str) -> String {
    let mut rules = String::new();
    let rule = |id: &str, messages: &str, keys: &[String]| {
        let keys: Vec<String> = keys.iter().map(|k| format!("\"{k}\"")).collect();
        format!(
            "      {{\n        id: \"{id}\",\n        messages: [{messages}],\n        flows: [\"ingress\"],\n        permission: \"allow\",\n        key_exprs: [{}],\n      }},\n",
            keys.join(", ")
        )
    };
    rules.push_str(&rule(
        "ground-publish",
        "\"put\", \"delete\"",
        &["hexa/*/obstacles".into(), "hexa/*/health".into()],
    ));
    rules.push_str(&rule(
        "ground-announce",
        "\"liveliness_token\"",
        &[
            "hexa/*/alive/ground-$*".into(),
            "hexa/*/alive/logger".into(),
            "hexa/*/alive/obstacle-gen".into(),
        ],
    ));
    for v in ids {
        let own: Vec<String> = VEHICLE_PUBLISHES
            .iter()
            .map(|t| format!("hexa/{v}/{t}"))
            .collect();
        rules.push_str(&rule(&format!("{v}-publish"), "\"put\", \"delete\"", &own));
        rules.push_str(&rule(
            &format!("{v}-announce"),
            "\"liveliness_token\"",
            &[format!("hexa/{v}/alive/{v}-$*")],
        ));
    }
    let mut subjects = String::from("      { id: \"ground\", cert_common_names: [\"ground\"] },\n");
    let mut policies = String::from(
        "      { rules: [\"ground-publish\", \"ground-announce\"], subjects: [\"ground\"] },\n",
    );
    for v in ids {
        let _ = writeln!(
            subjects,
            "      {{ id: \"{v}\", cert_common_names: [\"{v}\"] }},"
        );
        let _ = writeln!(
            policies,
            "      {{ rules: [\"{v}-publish\", \"{v}-announce\"], subjects: [\"{v}\"] }},"
        );
    }
    let everyone: Vec<String> = std::iter::once("ground")
        .chain(ids.iter().map(String::as_str))
        .map(|s| format!("\"{s}\""))
        .collect();
    let _ = writeln!(
        policies,
        "      {{ rules: [\"receive\", \"subscribe\", \"liveliness-watch\", \"liveliness-deliver\"], subjects: [{}] }},",
        everyone.join(", ")
    );
    format!(
        r#"// The Zenoh router of the compose fleet {compose}: {n} vehicles,
//   {list},
// and the ground (obstacle-gen and the logger). QUIC with mutual TLS as in router.json5; the
// certificate's common name is the identity. The access-control list is default-deny:
//   * each vehicle may publish only its own keys, hexa/<its id>/<topic> for
//     {topics}
//     (its command never leaves it: the controller flies onboard), and announce only its own
//     nodes named after it (hexa/<its id>/alive/<its id>-…: its bridge);
//   * the ground may publish obstacles and health (of any vehicle: one obstacle-gen serves the
//     fleet) and announce its logger and obstacle-gen;
//   * every identity may subscribe to and receive every hexa topic (a vehicle needs the
//     others' plans) and watch liveliness; any other identity may do nothing.
// Zenoh's ACL has no per-identity key template, so the rules name each vehicle.
// Written by `{command}`: edit that, not this file.
{{
  mode: "router",
  listen: {{ endpoints: ["quic/0.0.0.0:7447"] }},
  scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }},
  transport: {{
    link: {{
      tx: {{ lease: 3000, keep_alive: 4 }},
      tls: {{
        root_ca_certificate: "/etc/hexa/certs/ca.pem",
        listen_certificate: "/etc/hexa/certs/node.pem",
        listen_private_key: "/etc/hexa/certs/node.key",
        enable_mtls: true,
      }},
    }},
  }},
  access_control: {{
    enabled: true,
    default_permission: "deny",
    rules: [
{rules}      {{
        id: "receive",
        messages: ["put", "delete"],
        flows: ["egress"],
        permission: "allow",
        key_exprs: ["hexa/**"],
      }},
      {{
        id: "subscribe",
        messages: ["declare_subscriber"],
        flows: ["ingress", "egress"],
        permission: "allow",
        key_exprs: ["hexa/**"],
      }},
      {{
        id: "liveliness-watch",
        messages: ["declare_liveliness_subscriber", "liveliness_query", "reply"],
        flows: ["ingress", "egress"],
        permission: "allow",
        key_exprs: ["hexa/*/alive/**"],
      }},
      {{
        id: "liveliness-deliver",
        messages: ["liveliness_token"],
        flows: ["egress"],
        permission: "allow",
        key_exprs: ["hexa/*/alive/**"],
      }},
    ],
    subjects: [
{subjects}    ],
    policies: [
{policies}    ],
  }},
}}
"#,
        n = ids.len(),
        list = ids.join(", "),
        topics = VEHICLE_PUBLISHES.join(", "),
    )
}
