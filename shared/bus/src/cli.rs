//! The transport flags every hexa binary accepts (feature `cli`).

use crate::config::{BusConfig, TransportKind, ZenohMode};
use crate::topics::{InvalidName, VehicleId};
use std::path::PathBuf;

/// Transport selection and settings; each flag overrides the configuration file's value.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct TransportArgs {
    /// Transport: iceoryx2 (shared memory, this host) or zenoh (any host).
    #[arg(long, value_enum)]
    pub transport: Option<TransportKind>,
    /// Vehicle id: topics are hexa/<vehicle>/<topic>.
    #[arg(long)]
    pub vehicle: Option<String>,
    /// iceoryx2 domain: processes see each other only within one.
    #[arg(long)]
    pub domain: Option<String>,
    /// iceoryx2: lossless delivery (a lockstep run's domain): a publisher waits for a
    /// subscriber whose buffer is full instead of overwriting its oldest sample. Every
    /// process of the domain must pass it.
    #[arg(long)]
    pub lossless: bool,
    /// Zenoh json5 configuration file (the flags below override it).
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// Zenoh session mode.
    #[arg(long, value_enum)]
    pub zenoh_mode: Option<ZenohMode>,
    /// Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Zenoh endpoint to connect to (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Enable Zenoh multicast scouting (off by default).
    #[arg(long)]
    pub multicast: bool,
    /// Zenoh link lease in milliseconds (a silent peer is dropped after it).
    #[arg(long, value_name = "MS")]
    pub lease_ms: Option<u64>,
}

impl TransportArgs {
    /// `base` with these flags applied.
    pub fn apply(&self, mut base: BusConfig) -> Result<BusConfig, InvalidName> {
        if let Some(t) = self.transport {
            base.transport = t;
        }
        if let Some(v) = &self.vehicle {
            base.vehicle = VehicleId::new(v)?;
        }
        if let Some(d) = &self.domain {
            crate::topics::check_name(d)?;
            base.iceoryx2.domain = d.clone();
        }
        base.iceoryx2.lossless |= self.lossless;
        let z = &mut base.zenoh;
        if let Some(f) = &self.zenoh_config {
            z.config_file = Some(f.clone());
        }
        if let Some(m) = self.zenoh_mode {
            z.mode = Some(m);
        }
        if !self.listen.is_empty() {
            z.listen = self.listen.clone();
        }
        if !self.connect.is_empty() {
            z.connect = self.connect.clone();
        }
        z.multicast_scouting |= self.multicast;
        if let Some(l) = self.lease_ms {
            z.lease_ms = Some(l);
        }
        Ok(base)
    }
}
