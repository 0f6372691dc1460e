//! The services' default settings, named once: the flags' defaults, the tests' bars and the
//! compose files' assumptions all read them from here.

/// The plant's watchdog: hover after this long without a valid command \[s, simulated\]. The
/// controller's `--plant-command-timeout-s` defaults to it too (after a longer gap the plant
/// has hovered, so planning restarts from a zero last command).
pub const COMMAND_TIMEOUT_S: f64 = 0.3;
/// Real time: obstacle data older than this puts the controller in degraded mode
/// \[s, simulated\].
pub const OBSTACLE_TIMEOUT_S: f64 = 0.5;
/// Degraded mode: obstacle radii grow by this rate × the data's age \[m/s\].
pub const STALE_MARGIN_RATE: f64 = 0.3;
/// Real time: the controller refuses states older than this \[s, simulated\].
pub const MAX_STATE_AGE_S: f64 = 0.25;
/// Real time: wall seconds the controller waits for the obstacle set stamped with the state's
/// time before planning on the newest one.
pub const OBSTACLE_GRACE_S: f64 = 0.005;
/// Lockstep: wall seconds a service waits for the message of a tick.
pub const LOCKSTEP_WAIT_S: f64 = 10.0;
