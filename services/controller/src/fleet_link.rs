//! The controller's view of the other vehicles of a fleet: their plans, received on `plan`
//! of every vehicle, kept in [`hexa_fleet::Peers`].
//!
//! * **Lockstep**: before planning from the state at `t`, it waits (up to `--lockstep-wait-s`
//!   wall seconds) until every other vehicle has announced its plan of the tick before, and
//!   takes only plans stamped before `t` — so every vehicle plans against the others' plans
//!   of the tick before, whatever order the processes run in, and the fleet's flight is
//!   deterministic (the same as `hexa sim`'s). A vehicle that let the wait run out is not
//!   waited for again until it announces a plan again (its plan goes stale, then hovers).
//! * **Real time**: each vehicle's plant keeps its own clock, so a plan's stamp is moved into
//!   this vehicle's time by the wall clock: the plan was made at its publication's wall time,
//!   which is `t + (plan wall − state wall) × speed` here (hosts' clocks must agree, e.g. by
//!   NTP; an offset of δ moves the other vehicle by its speed × δ).

use hexa_bus::{Bus, FleetSubscriber, LinkStats, VehicleId, topics};
use hexa_fleet::{PeerSettings, Peers};
use hexa_msgs::Plan;
use hexa_nmpc::ObstaclePath;
use hexa_service::StopFlag;
use std::time::{Duration, Instant};

/// Another vehicle's plans, with whether a lockstep wait gave up on it.
struct Member {
    id: VehicleId,
    /// The newest stamp announced (in the sender's time).
    newest_s: f64,
    /// A lockstep wait ran out on it; not waited for until it announces again.
    silent: bool,
}

/// The other vehicles, as the NMPC sees them.
pub struct FleetLink {
    plans: FleetSubscriber<Plan>,
    peers: Peers,
    others: Vec<Member>,
    /// Lockstep: plans received ahead of the tick that may use them.
    pending: Vec<(VehicleId, Plan)>,
    period_s: f64,
}

impl FleetLink {
    /// Subscribes to the plans of `vehicles` (every vehicle of the fleet; this one, `own`
    /// of radius `radius_m`, is passed over).
    pub fn open(
        bus: &Bus,
        own: &VehicleId,
        vehicles: &[VehicleId],
        radius_m: f64,
        period_s: f64,
    ) -> anyhow::Result<Self> {
        let others: Vec<VehicleId> = vehicles.iter().filter(|v| *v != own).cloned().collect();
        Ok(Self {
            plans: bus.fleet_subscriber(topics::PLAN, &others)?,
            peers: Peers::new(own.as_str(), radius_m, PeerSettings::default())?,
            others: others
                .into_iter()
                .map(|id| Member {
                    id,
                    newest_s: f64::NEG_INFINITY,
                    silent: false,
                })
                .collect(),
            pending: Vec::new(),
            period_s,
        })
    }

    /// The other vehicles' ids.
    pub fn others(&self) -> impl Iterator<Item = &VehicleId> {
        self.others.iter().map(|m| &m.id)
    }

    fn note(&mut self, vehicle: &VehicleId, plan: &Plan) {
        if let Some(m) = self.others.iter_mut().find(|m| m.id == *vehicle) {
            m.newest_s = m.newest_s.max(plan.stamp_s);
            m.silent = false;
        }
    }

    /// Lockstep: waits for every other vehicle's plan of the tick before `t`, then takes the
    /// plans stamped before `t`. Returns the vehicles the wait gave up on.
    pub fn gather_lockstep(
        &mut self,
        t: f64,
        wait: Duration,
        stop: &StopFlag,
    ) -> anyhow::Result<Vec<VehicleId>> {
        let due = t - self.period_s - 1e-9;
        let until = Instant::now() + wait;
        let mut gave_up = Vec::new();
        loop {
            while let Some((v, plan)) = self.plans.try_recv()? {
                self.note(&v, &plan);
                self.pending.push((v, plan));
            }
            // At the first tick nobody has planned yet.
            let waiting = t >= 0.5 * self.period_s
                && self.others.iter().any(|m| !m.silent && m.newest_s < due);
            if !waiting || stop.is_set() {
                break;
            }
            let left = until.saturating_duration_since(Instant::now());
            if left.is_zero() {
                for m in self
                    .others
                    .iter_mut()
                    .filter(|m| !m.silent && m.newest_s < due)
                {
                    m.silent = true;
                    gave_up.push(m.id.clone());
                }
                break;
            }
            if let Some((v, plan)) = self
                .plans
                .recv_timeout(left.min(Duration::from_millis(50)))?
            {
                self.note(&v, &plan);
                self.pending.push((v, plan));
            }
        }
        let before = t - 1e-9;
        let mut later = Vec::new();
        for (v, plan) in std::mem::take(&mut self.pending) {
            if plan.stamp_s < before {
                // A refused plan is counted by `Peers`; the others' plans stand.
                let _ = self.peers.receive(v.as_str(), &plan);
            } else {
                later.push((v, plan));
            }
        }
        self.pending = later;
        Ok(gave_up)
    }

    /// Real time: takes every plan waiting, moved into this vehicle's time, where the state
    /// at `t` was measured at `state_wall_ns` and simulated time runs `speed` times the wall.
    pub fn gather_realtime(
        &mut self,
        t: f64,
        state_wall_ns: u64,
        speed: f64,
    ) -> anyhow::Result<()> {
        while let Some((v, mut plan)) = self.plans.try_recv()? {
            self.note(&v, &plan);
            let dt_wall = (plan.wall_ns as f64 - state_wall_ns as f64) * 1e-9;
            plan.stamp_s = t + dt_wall * speed;
            let _ = self.peers.receive(v.as_str(), &plan);
        }
        Ok(())
    }

    /// The other vehicles at `t` as paths for the NMPC.
    pub fn paths<'s>(&'s self, t: f64, out: &mut Vec<ObstaclePath<'s>>) {
        self.peers.paths(t, out);
    }

    /// True when every other vehicle heard from is silent at `t` (see
    /// [`Peers::all_silent`]): this vehicle has most likely lost the fleet's link.
    pub fn cut_off(&self, t: f64) -> bool {
        self.peers.all_silent(t)
    }

    /// The subscription's counters, with the plans `Peers` refused counted as malformed.
    pub fn stats(&self) -> LinkStats {
        let mut s = self.plans.stats();
        s.malformed += self.peers.refused();
        s
    }
}
