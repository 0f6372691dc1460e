//! Fleets: a scenario with `[[vehicles]]` flies one vehicle per entry, sharing the run, the
//! plant and controller settings, the noise, the wind and the obstacles; each entry names the
//! vehicle and may give its own initial state and reference (the scenario's `[initial]` and
//! `[reference]` are the defaults it inherits). The benchmarks that write such files (swap,
//! crossing, random) are in `fleet_benchmarks.rs`.
//!
//! **Obstacle slots.** Every controller of a fleet has one obstacle slot for each other
//! vehicle and sphere, at least the default and at most [`FLEET_SLOTS_MAX`]
//! ([`fleet_obstacle_slots`]): in a plane six vehicles fit around one at the separation
//! (hexagonal packing), so a crowd at a meeting point needs about that many rows at once, and
//! four slots let the fifth neighbour go unseen. The generators write that count; a fleet
//! file that names no `controller.nmpc.obstacle_slots` gets it when it is read.

use crate::{InitialSpec, Reference};
use hexa_nmpc::NmpcSettings;
use serde::{Deserialize, Serialize};

/// The most obstacle slots a fleet's controllers are given (six neighbours in a plane, and
/// two more for spheres or the next ring).
pub const FLEET_SLOTS_MAX: usize = 8;

/// Obstacle slots for each controller of a fleet of `vehicles` among `spheres` shared
/// obstacles: one per other vehicle and sphere, between the default and [`FLEET_SLOTS_MAX`].
pub fn fleet_obstacle_slots(vehicles: usize, spheres: usize) -> usize {
    let least = NmpcSettings::default().obstacle_slots;
    (vehicles.saturating_sub(1) + spheres).clamp(least, FLEET_SLOTS_MAX.max(least))
}

/// One `[[vehicles]]` entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleSpec {
    /// The vehicle's id: its topics are `hexa/<id>/…` (letters, digits, `-` and `_`).
    pub id: String,
    /// Its state at t = 0 (the scenario's `[initial]` when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<InitialSpec>,
    /// Its reference (the scenario's `[reference]` when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference: Option<Reference>,
}

impl VehicleSpec {
    /// Checks the entry's values; the message names the entry and the field.
    pub fn validate(&self, i: usize) -> Result<(), String> {
        let ok = |c: char| c.is_ascii_alphanumeric() || c == '-' || c == '_';
        // As topic keys allow (`hexa_msgs::check_name`).
        if self.id.is_empty() || self.id.len() > 32 || !self.id.chars().all(ok) {
            return Err(format!(
                "vehicles[{i}].id: {:?} must be 1–32 letters, digits, '-' or '_'",
                self.id
            ));
        }
        if let Some(initial) = &self.initial
            && !initial
                .pose
                .iter()
                .chain(&initial.velocity)
                .all(|v| v.is_finite())
        {
            return Err(format!(
                "vehicles[{i}].initial: pose and velocity must be finite"
            ));
        }
        if let Some(reference) = &self.reference {
            reference
                .validate()
                .map_err(|e| format!("vehicles[{i}].{e}"))?;
        }
        Ok(())
    }
}
