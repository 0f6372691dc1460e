//! The NMPC's plan: the positions the vehicle is predicted to pass over the horizon, with the
//! vehicle's radius, so viewers draw it and other vehicles can treat it as a moving obstacle.

use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// Plan points one message can carry.
pub const PLAN_CAPACITY: usize = 64;

/// The predicted positions of one solve: point `k` is the position at `stamp_s + k · dt_s`
/// (point 0 is the state the plan started from); entries past `count` are unused.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("hexa::Plan")]
pub struct Plan {
    /// Simulated time of the state the plan starts from \[s\].
    pub stamp_s: f64,
    /// Wall-clock time of publication \[ns since the epoch\].
    pub wall_ns: u64,
    /// Sequence number, consecutive per publisher.
    pub seq: u64,
    /// The sequence number of the state the plan starts from.
    pub state_seq: u64,
    /// Time between points \[s\].
    pub dt_s: f64,
    /// The vehicle's radius \[m\].
    pub radius_m: f64,
    /// Points in use.
    pub count: u32,
    /// Reserved, zero.
    pub reserved: u32,
    /// The positions \[m\] (the first `count`).
    pub positions: [[f64; 3]; PLAN_CAPACITY],
}

/// More points than [`PLAN_CAPACITY`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{count} plan points exceed the message capacity of {PLAN_CAPACITY}")]
pub struct PlanTooLong {
    /// The count asked for.
    pub count: usize,
}

impl Plan {
    /// A plan through `positions`, `dt_s` apart, from the state `state_seq` at `stamp_s`;
    /// refused beyond the capacity.
    pub fn new(
        stamp_s: f64,
        seq: u64,
        state_seq: u64,
        dt_s: f64,
        radius_m: f64,
        positions: &[[f64; 3]],
    ) -> Result<Self, PlanTooLong> {
        if positions.len() > PLAN_CAPACITY {
            return Err(PlanTooLong {
                count: positions.len(),
            });
        }
        let mut plan = Self {
            stamp_s,
            wall_ns: crate::wall_ns(),
            seq,
            state_seq,
            dt_s,
            radius_m,
            count: positions.len() as u32,
            reserved: 0,
            positions: [[0.0; 3]; PLAN_CAPACITY],
        };
        plan.positions[..positions.len()].copy_from_slice(positions);
        Ok(plan)
    }

    /// The points in use (empty if `count` is out of range).
    pub fn as_slice(&self) -> &[[f64; 3]] {
        let n = self.count as usize;
        if n <= PLAN_CAPACITY {
            &self.positions[..n]
        } else {
            &[]
        }
    }

    /// Why the plan is unusable, if it is: a count beyond the capacity, a non-finite or
    /// negative step or radius, a non-finite position.
    pub fn problem(&self) -> Option<String> {
        if self.count as usize > PLAN_CAPACITY {
            return Some(format!("plan count {}", self.count));
        }
        if !(self.dt_s.is_finite() && self.dt_s >= 0.0) {
            return Some(format!("plan dt_s {}", self.dt_s));
        }
        if !(self.radius_m.is_finite() && self.radius_m >= 0.0) {
            return Some(format!("plan radius_m {}", self.radius_m));
        }
        self.as_slice()
            .iter()
            .position(|p| !p.iter().all(|v| v.is_finite()))
            .map(|k| format!("plan position {k} not finite"))
    }
}

/// The wire form carries only the points in use.
#[derive(Deserialize)]
struct PlanWire {
    stamp_s: f64,
    wall_ns: u64,
    seq: u64,
    state_seq: u64,
    dt_s: f64,
    radius_m: f64,
    positions: Vec<[f64; 3]>,
}

impl Serialize for Plan {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Borrowed<'a> {
            stamp_s: f64,
            wall_ns: u64,
            seq: u64,
            state_seq: u64,
            dt_s: f64,
            radius_m: f64,
            positions: &'a [[f64; 3]],
        }
        Borrowed {
            stamp_s: self.stamp_s,
            wall_ns: self.wall_ns,
            seq: self.seq,
            state_seq: self.state_seq,
            dt_s: self.dt_s,
            radius_m: self.radius_m,
            positions: self.as_slice(),
        }
        .serialize(s)
    }
}

impl<'de> Deserialize<'de> for Plan {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let w = PlanWire::deserialize(d)?;
        let mut plan = Plan::new(
            w.stamp_s,
            w.seq,
            w.state_seq,
            w.dt_s,
            w.radius_m,
            &w.positions,
        )
        .map_err(serde::de::Error::custom)?;
        plan.wall_ns = w.wall_ns;
        Ok(plan)
    }
}
