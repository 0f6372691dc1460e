//! The services of a one-host stack, named once: their names (subcommand, binary, bus node),
//! start and stop order, and restart policy.

/// A service of the stack (each is a subcommand of `hexa` and a binary of its own).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ServiceName {
    /// Records every topic to MCAP.
    Logger,
    /// The NMPC.
    Controller,
    /// The obstacles.
    ObstacleGen,
    /// The simulated vehicle.
    PlantSim,
    /// The MAVLink link to an autopilot (stacks that fly through MAVLink).
    VehicleLink,
    /// The live viewer (stacks run with `--live`).
    Viewer,
    /// The iceoryx2 ↔ Zenoh bridge (a host joined to others, as a fleet's vehicle is).
    Bridge,
}

/// What a supervisor does when a service exits with an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RestartPolicy {
    /// Never: its end is the run's end.
    Never,
    /// Start it again, up to this many times in a run.
    OnFailure {
        /// Restarts allowed.
        max_restarts: u32,
    },
}

impl ServiceName {
    /// Every service, in start order: the plant last, so its clock starts when the others
    /// listen.
    pub const START_ORDER: [ServiceName; 4] = [
        ServiceName::Logger,
        ServiceName::Controller,
        ServiceName::ObstacleGen,
        ServiceName::PlantSim,
    ];

    /// Stop order: the plant first (the flight ends), the logger last (it records everything).
    pub const STOP_ORDER: [ServiceName; 4] = [
        ServiceName::PlantSim,
        ServiceName::Controller,
        ServiceName::ObstacleGen,
        ServiceName::Logger,
    ];

    /// Start order of a stack flying through MAVLink: the link before the vehicle (a simulated
    /// autopilot), so the link hears its first heartbeat.
    pub const START_ORDER_MAVLINK: [ServiceName; 5] = [
        ServiceName::Logger,
        ServiceName::Controller,
        ServiceName::ObstacleGen,
        ServiceName::VehicleLink,
        ServiceName::PlantSim,
    ];

    /// Stop order of a stack flying through MAVLink: the vehicle first, then the link.
    pub const STOP_ORDER_MAVLINK: [ServiceName; 5] = [
        ServiceName::PlantSim,
        ServiceName::VehicleLink,
        ServiceName::Controller,
        ServiceName::ObstacleGen,
        ServiceName::Logger,
    ];

    /// The subcommand and binary name.
    pub const fn as_str(self) -> &'static str {
        match self {
            ServiceName::Logger => "logger",
            ServiceName::Controller => "controller",
            ServiceName::ObstacleGen => "obstacle-gen",
            ServiceName::PlantSim => "plant-sim",
            ServiceName::VehicleLink => "vehicle-link",
            ServiceName::Viewer => "viewer",
            ServiceName::Bridge => "bridge",
        }
    }

    /// How a supervisor restarts it.
    pub const fn restart_policy(self) -> RestartPolicy {
        match self {
            // The plant is the vehicle: its end is the run's end.
            ServiceName::PlantSim => RestartPolicy::Never,
            _ => RestartPolicy::OnFailure { max_restarts: 3 },
        }
    }
}

impl std::fmt::Display for ServiceName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}
