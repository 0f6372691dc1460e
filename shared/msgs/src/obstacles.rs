//! The obstacle set: a fixed capacity with a count.

use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// Obstacles one message can carry.
pub const OBSTACLE_CAPACITY: usize = 64;

/// A sphere of `radius` at `position` moving with `velocity`.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("hexa::Obstacle")]
pub struct Obstacle {
    /// Identifier, stable across messages.
    pub id: u32,
    /// Reserved, zero.
    pub reserved: u32,
    /// Centre \[m\].
    pub position: [f64; 3],
    /// Velocity \[m/s\].
    pub velocity: [f64; 3],
    /// Radius \[m\].
    pub radius: f64,
}

impl Obstacle {
    /// True when every number is finite and the radius is not negative.
    pub fn is_valid(&self) -> bool {
        self.position
            .iter()
            .chain(&self.velocity)
            .all(|v| v.is_finite())
            && self.radius.is_finite()
            && self.radius >= 0.0
    }
}

/// Up to [`OBSTACLE_CAPACITY`] obstacles measured at `stamp_s`; entries past `count` are unused.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("hexa::ObstacleSet")]
pub struct ObstacleSet {
    /// Simulated time of the measurement \[s\].
    pub stamp_s: f64,
    /// Wall-clock time of publication \[ns since the epoch\].
    pub wall_ns: u64,
    /// Sequence number, consecutive per publisher.
    pub seq: u64,
    /// Obstacles in use.
    pub count: u32,
    /// Reserved, zero.
    pub reserved: u32,
    /// The obstacles (the first `count`).
    pub obstacles: [Obstacle; OBSTACLE_CAPACITY],
}

/// `count` exceeded [`OBSTACLE_CAPACITY`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{count} obstacles exceed the message capacity of {OBSTACLE_CAPACITY}")]
pub struct CapacityExceeded {
    /// The count asked for.
    pub count: usize,
}

impl ObstacleSet {
    /// An empty set.
    pub fn empty(stamp_s: f64, seq: u64) -> Self {
        Self {
            stamp_s,
            wall_ns: crate::wall_ns(),
            seq,
            count: 0,
            reserved: 0,
            obstacles: [Obstacle::default(); OBSTACLE_CAPACITY],
        }
    }

    /// A set holding `obstacles`; refused beyond the capacity.
    pub fn from_slice(
        stamp_s: f64,
        seq: u64,
        obstacles: &[Obstacle],
    ) -> Result<Self, CapacityExceeded> {
        if obstacles.len() > OBSTACLE_CAPACITY {
            return Err(CapacityExceeded {
                count: obstacles.len(),
            });
        }
        let mut set = Self::empty(stamp_s, seq);
        set.obstacles[..obstacles.len()].copy_from_slice(obstacles);
        set.count = obstacles.len() as u32;
        Ok(set)
    }

    /// The obstacles in use (empty if `count` is out of range).
    pub fn as_slice(&self) -> &[Obstacle] {
        let n = self.count as usize;
        if n <= OBSTACLE_CAPACITY {
            &self.obstacles[..n]
        } else {
            &[]
        }
    }
}

/// The wire form carries only the obstacles in use.
#[derive(Serialize, Deserialize)]
struct ObstacleSetWire {
    stamp_s: f64,
    wall_ns: u64,
    seq: u64,
    obstacles: Vec<Obstacle>,
}

impl Serialize for ObstacleSet {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Borrowed<'a> {
            stamp_s: f64,
            wall_ns: u64,
            seq: u64,
            obstacles: &'a [Obstacle],
        }
        Borrowed {
            stamp_s: self.stamp_s,
            wall_ns: self.wall_ns,
            seq: self.seq,
            obstacles: self.as_slice(),
        }
        .serialize(s)
    }
}

impl<'de> Deserialize<'de> for ObstacleSet {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let w = ObstacleSetWire::deserialize(d)?;
        let mut set = ObstacleSet::from_slice(w.stamp_s, w.seq, &w.obstacles)
            .map_err(serde::de::Error::custom)?;
        set.wall_ns = w.wall_ns;
        Ok(set)
    }
}
