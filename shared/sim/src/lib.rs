//! The closed loop in one process: plant, obstacles, noise, wind and the NMPC on a lockstep
//! clock, and the run metrics.
//!
//! Contract: for a given scenario (and so seed) [`run_lockstep`] is deterministic — it never
//! reads the clock except to *measure* solve time, which feeds only the solve-time figures.
//! The plant integrates RK4 at `plant_substep_s` holding each command for one period;
//! measurement noise and wind gusts draw from separate seeded ChaCha streams.

#![warn(missing_docs)]

mod closed_loop;
mod external;
mod fleet;
mod metrics;
mod model_comparison;
mod plant;
mod random;
mod reference_clock;
mod runners;

pub use closed_loop::{
    LoopController, Progress, SimError, SimResult, TickRecord, obstacles_at, reference_window,
    run_lockstep, run_lockstep_with,
};
pub use external::ExternalController;
pub use fleet::{FleetResult, VehicleRun, run_fleet_lockstep};
pub use metrics::{ControlLoopLatency, Metrics, MetricsAccumulator, SolveTimes};
pub use model_comparison::{ModelComparison, ModelRow, compare_models};
pub use plant::{Plant, TrueSample};
pub use random::{MeasurementNoise, Wind};
pub use reference_clock::ReferenceClock;
pub use runners::{ControllerRunner, PlantRunner};
