//! Transport configuration: which backend, and its settings.
//!
//! ```toml
//! [bus]
//! vehicle = "hexa1"
//! transport = "iceoryx2"          # or "zenoh"
//! [bus.iceoryx2]
//! domain = "hexa"                 # processes see each other only within one domain
//! [bus.zenoh]
//! config_file = "deploy/zenoh/peer.json5"   # optional; the keys below override it
//! mode = "peer"                   # peer | client | router
//! listen = ["tcp/127.0.0.1:7447"]
//! connect = []
//! multicast_scouting = false
//! lease_ms = 3000
//! ```

use crate::topics::{InvalidName, VehicleId, check_name};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Which transport.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum TransportKind {
    /// iceoryx2 shared memory (peers on this host, same domain).
    #[default]
    Iceoryx2,
    /// Zenoh (peers anywhere).
    Zenoh,
}

/// iceoryx2 settings.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IceoryxSettings {
    /// Domain: processes see each other only within one (it sets iceoryx2's prefix and root path).
    pub domain: String,
    /// Lossless delivery, for a lockstep run's domain: a publisher facing a subscriber whose
    /// buffer is full waits for it to read (up to [`LOSSLESS_WAIT`](crate::LOSSLESS_WAIT))
    /// instead of overwriting its oldest sample, so a lagging reader (the logger) slows the
    /// run down instead of losing messages. Every process of a domain must agree: one of the
    /// other kind is refused the topic, with an error that says so.
    pub lossless: bool,
}

impl Default for IceoryxSettings {
    fn default() -> Self {
        Self {
            domain: "hexa".into(),
            lossless: false,
        }
    }
}

impl IceoryxSettings {
    /// The settings of `domain`, lossless or not.
    pub fn new(domain: impl Into<String>, lossless: bool) -> Self {
        Self {
            domain: domain.into(),
            lossless,
        }
    }
}

/// Zenoh session role.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum ZenohMode {
    /// Talks to peers directly (and to routers).
    Peer,
    /// Talks only through a router.
    Client,
    /// Routes for clients and peers.
    Router,
}

impl ZenohMode {
    fn as_str(self) -> &'static str {
        match self {
            ZenohMode::Peer => "peer",
            ZenohMode::Client => "client",
            ZenohMode::Router => "router",
        }
    }
}

/// Zenoh settings.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ZenohSettings {
    /// A Zenoh json5 configuration file; the settings below override its keys.
    pub config_file: Option<PathBuf>,
    /// Session role (Zenoh's default: peer).
    pub mode: Option<ZenohMode>,
    /// Endpoints to listen on, e.g. `tcp/127.0.0.1:7447`.
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// Multicast scouting (off by default: unreliable in containers and CI).
    pub multicast_scouting: bool,
    /// Link lease \[ms\]: a silent peer is declared gone after it.
    pub lease_ms: Option<u64>,
}

/// The bus of one process.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BusConfig {
    /// The vehicle whose topics this process uses.
    pub vehicle: VehicleId,
    /// The transport.
    pub transport: TransportKind,
    /// iceoryx2 settings (with `transport = "iceoryx2"`).
    pub iceoryx2: IceoryxSettings,
    /// Zenoh settings (with `transport = "zenoh"`).
    pub zenoh: ZenohSettings,
}

/// A configuration that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// A name with characters iceoryx2 or Zenoh do not accept.
    #[error("{field}: {source}")]
    Name {
        /// The field.
        field: &'static str,
        /// What is wrong.
        source: InvalidName,
    },
    /// iceoryx2 refused a setting.
    #[error("iceoryx2 setting {field}: {reason}")]
    Iceoryx {
        /// The field.
        field: &'static str,
        /// iceoryx2's reason.
        reason: String,
    },
    /// Zenoh refused a setting or the file.
    #[error("zenoh setting {field}: {reason}")]
    Zenoh {
        /// The key or file.
        field: String,
        /// Zenoh's reason.
        reason: String,
    },
}

impl IceoryxSettings {
    /// The iceoryx2 configuration for this domain: its own prefix (shared-memory names) and
    /// root path (files), dead-node cleanup on node creation and service open.
    pub fn iceoryx_config(&self) -> Result<iceoryx2::config::Config, ConfigError> {
        use iceoryx2::prelude::*;
        check_name(&self.domain).map_err(|source| ConfigError::Name {
            field: "iceoryx2.domain",
            source,
        })?;
        let mut cfg = iceoryx2::config::Config::default();
        let bad = |field: &'static str, e: &dyn std::fmt::Debug| ConfigError::Iceoryx {
            field,
            reason: format!("{e:?}"),
        };
        cfg.global.prefix = FileName::new(format!("hexa_{}_", self.domain).as_bytes())
            .map_err(|e| bad("iceoryx2.domain", &e))?;
        let root = Path::new(format!("/tmp/iceoryx2/hexa/{}/", self.domain).as_bytes())
            .map_err(|e| bad("iceoryx2.domain", &e))?;
        cfg.global.set_root_path(&root);
        cfg.global.node.cleanup_dead_nodes_on_creation = true;
        cfg.global.node.cleanup_dead_nodes_on_destruction = true;
        cfg.global.service.cleanup_dead_nodes_on_open = true;
        // The domain's delivery: the topics are opened with this overflow behaviour.
        cfg.defaults.publish_subscribe.enable_safe_overflow = !self.lossless;
        Ok(cfg)
    }
}

impl ZenohSettings {
    /// The Zenoh configuration: the file (if any), then these settings on top.
    pub fn zenoh_config(&self) -> Result<zenoh::Config, ConfigError> {
        let zerr = |field: &str, e: zenoh::Error| ConfigError::Zenoh {
            field: field.to_string(),
            reason: e.to_string(),
        };
        let mut c = match &self.config_file {
            Some(path) => {
                zenoh::Config::from_file(path).map_err(|e| zerr(&path.display().to_string(), e))?
            }
            None => zenoh::Config::default(),
        };
        if let Some(mode) = self.mode {
            c.insert_json5("mode", &format!("\"{}\"", mode.as_str()))
                .map_err(|e| zerr("mode", e))?;
        }
        let list = |v: &[String]| {
            format!(
                "[{}]",
                v.iter()
                    .map(|e| format!("\"{e}\""))
                    .collect::<Vec<_>>()
                    .join(",")
            )
        };
        if !self.listen.is_empty() {
            c.insert_json5("listen/endpoints", &list(&self.listen))
                .map_err(|e| zerr("listen", e))?;
        }
        if !self.connect.is_empty() {
            c.insert_json5("connect/endpoints", &list(&self.connect))
                .map_err(|e| zerr("connect", e))?;
        }
        c.insert_json5(
            "scouting/multicast/enabled",
            if self.multicast_scouting {
                "true"
            } else {
                "false"
            },
        )
        .map_err(|e| zerr("multicast_scouting", e))?;
        if let Some(lease) = self.lease_ms {
            c.insert_json5("transport/link/tx/lease", &lease.to_string())
                .map_err(|e| zerr("lease_ms", e))?;
        }
        Ok(c)
    }
}
