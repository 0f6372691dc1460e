//! The other vehicles of a fleet as one vehicle's controller sees them.
//!
//! Every controller publishes its plan (`hexa/<vehicle>/plan`: the positions it plans over
//! the horizon, stamped, with the vehicle's radius). [`Peers`] keeps the newest plan of each
//! other vehicle and turns it, at a tick's time `t`, into an [`ObstaclePath`] for the NMPC —
//! another vehicle is a mover whose future is its plan, not an extrapolation of its velocity:
//!
//! * **fresh** (age `a = t − stamp ≤ fresh_s`): the plan as it is, with the radius of both
//!   vehicles (the planner keeps its own centre `r_other + r_own + r_safe` from the other's);
//! * **stale** (`fresh_s < a ≤ hover_after_s`): the plan, its radius grown by
//!   `growth_m_per_s · (a − fresh_s)` — how far the vehicle can have strayed from a plan it
//!   has not renewed;
//! * **silent** (`a > hover_after_s`): a hovering sphere where the plan put the vehicle at
//!   `stamp + hover_after_s`, with the radius grown to that age, and no longer moving — a
//!   vehicle whose controller stopped hovers by its own watchdog, after at most that long on
//!   its last plan.
//!
//! A plan that cannot be used (no points, a count beyond the capacity, a non-finite or
//! out-of-range number, a non-positive step) is refused, counted and changes nothing; a plan
//! older than the one kept for its vehicle (a late delivery) is ignored; the vehicle's own
//! plans are not kept.

#![warn(missing_docs)]

use hexa_msgs::Plan;
use hexa_nmpc::ObstaclePath;
use serde::{Deserialize, Serialize};

/// How the others' plans age.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PeerSettings {
    /// A plan this old is taken as it is \[s\].
    pub fresh_s: f64,
    /// Growth of a stale plan's radius per second of age beyond `fresh_s` \[m/s\]: at least
    /// the vehicles' top speed.
    pub growth_m_per_s: f64,
    /// A plan older than this is a hovering sphere \[s\].
    pub hover_after_s: f64,
}

impl Default for PeerSettings {
    fn default() -> Self {
        Self {
            fresh_s: 0.15,
            growth_m_per_s: 1.0,
            hover_after_s: 1.0,
        }
    }
}

impl PeerSettings {
    /// Checks every value's domain; the error names the field.
    pub fn validate(&self) -> Result<(), PeerError> {
        let finite_nonneg = |v: f64| v.is_finite() && v >= 0.0;
        if !finite_nonneg(self.fresh_s) {
            return Err(PeerError::Settings("fresh_s: must be finite and ≥ 0"));
        }
        if !finite_nonneg(self.growth_m_per_s) {
            return Err(PeerError::Settings(
                "growth_m_per_s: must be finite and ≥ 0",
            ));
        }
        if !(self.hover_after_s.is_finite() && self.hover_after_s >= self.fresh_s) {
            return Err(PeerError::Settings(
                "hover_after_s: must be finite and ≥ fresh_s",
            ));
        }
        Ok(())
    }
}

/// Why a plan or the settings were refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PeerError {
    /// A settings value is out of its domain (names the field).
    #[error("peer settings {0}")]
    Settings(&'static str),
    /// A received plan cannot be used (names the vehicle and what is wrong).
    #[error("plan of {vehicle}: {problem}")]
    Plan {
        /// The vehicle that sent it.
        vehicle: String,
        /// What is wrong with it.
        problem: String,
    },
}

/// One other vehicle's newest plan.
#[derive(Debug, Clone)]
struct Peer {
    vehicle: String,
    plan: Plan,
    /// Where the plan puts the vehicle at `stamp + hover_after_s`.
    hover_at: [f64; 3],
}

/// The newest plan of every other vehicle, and what they are at a tick's time.
#[derive(Debug, Clone)]
pub struct Peers {
    own: String,
    own_radius_m: f64,
    settings: PeerSettings,
    peers: Vec<Peer>,
    refused: u64,
}

impl Peers {
    /// No plans yet, for the vehicle `own` of radius `own_radius_m` (whose plans are not
    /// kept).
    pub fn new(own: &str, own_radius_m: f64, settings: PeerSettings) -> Result<Self, PeerError> {
        settings.validate()?;
        if !(own_radius_m.is_finite() && own_radius_m >= 0.0) {
            return Err(PeerError::Settings("own radius: must be finite and ≥ 0"));
        }
        Ok(Self {
            own: own.to_owned(),
            own_radius_m,
            settings,
            peers: Vec::new(),
            refused: 0,
        })
    }

    /// Takes `plan` from `vehicle`: kept when it is usable and newer than the one kept; a
    /// usable plan of this vehicle's own, or an older one, is passed over (`Ok`); an unusable
    /// one is refused and counted.
    pub fn receive(&mut self, vehicle: &str, plan: &Plan) -> Result<(), PeerError> {
        if let Err(problem) = usable(plan) {
            self.refused += 1;
            return Err(PeerError::Plan {
                vehicle: vehicle.to_owned(),
                problem,
            });
        }
        if vehicle == self.own {
            return Ok(());
        }
        let hover_at = path(plan, plan.radius_m)
            .centre(plan.stamp_s + self.settings.hover_after_s)
            .into();
        match self.peers.iter_mut().find(|p| p.vehicle == vehicle) {
            Some(p) if p.plan.stamp_s >= plan.stamp_s => {}
            Some(p) => {
                p.plan = *plan;
                p.hover_at = hover_at;
            }
            None => self.peers.push(Peer {
                vehicle: vehicle.to_owned(),
                plan: *plan,
                hover_at,
            }),
        }
        Ok(())
    }

    /// The other vehicles at time `now`, as paths for the NMPC (fresh, stale or hovering).
    pub fn paths<'s>(&'s self, now: f64, out: &mut Vec<ObstaclePath<'s>>) {
        out.clear();
        let s = &self.settings;
        for p in &self.peers {
            let age = (now - p.plan.stamp_s).max(0.0);
            let grown = |age: f64| {
                p.plan.radius_m + self.own_radius_m + s.growth_m_per_s * (age - s.fresh_s).max(0.0)
            };
            out.push(if age <= s.hover_after_s {
                path(&p.plan, grown(age))
            } else {
                ObstaclePath {
                    radius: grown(s.hover_after_s),
                    start_s: now,
                    dt_s: 1.0,
                    positions: std::slice::from_ref(&p.hover_at),
                }
            });
        }
    }

    /// True when every other vehicle heard from so far is silent at `now` (its newest plan
    /// older than `hover_after_s`) — none heard yet is not silence. One vehicle going quiet is
    /// a vehicle whose controller stopped (it hovers by its watchdog); all of them at once is
    /// most likely this vehicle's own link (with one other vehicle the two look the same).
    pub fn all_silent(&self, now: f64) -> bool {
        !self.peers.is_empty()
            && self
                .peers
                .iter()
                .all(|p| now - p.plan.stamp_s > self.settings.hover_after_s)
    }

    /// The vehicles whose plans are kept.
    pub fn vehicles(&self) -> impl Iterator<Item = &str> {
        self.peers.iter().map(|p| p.vehicle.as_str())
    }

    /// Plans refused so far.
    pub fn refused(&self) -> u64 {
        self.refused
    }
}

/// The plan's points as a path of `radius`.
fn path(plan: &Plan, radius: f64) -> ObstaclePath<'_> {
    ObstaclePath {
        radius,
        start_s: plan.stamp_s,
        dt_s: plan.dt_s,
        positions: plan.as_slice(),
    }
}

/// Why `plan` cannot be used, if it cannot.
fn usable(plan: &Plan) -> Result<(), String> {
    if let Some(problem) = plan.problem() {
        return Err(problem);
    }
    path(plan, plan.radius_m).check().map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plan of `vehicle` along x at 1 m/s from `x0`, stamped `t`, 21 points 0.1 s apart.
    fn plan(t: f64, x0: f64) -> Plan {
        let points: Vec<[f64; 3]> = (0..21).map(|k| [x0 + 0.1 * k as f64, 0.0, 7.0]).collect();
        Plan::new(t, (t * 10.0) as u64, 0, 0.1, 0.2, &points).expect("fits")
    }

    fn at(peers: &Peers, now: f64, t: f64) -> (f64, [f64; 3]) {
        let mut out = Vec::new();
        peers.paths(now, &mut out);
        assert_eq!(out.len(), 1);
        (out[0].radius, out[0].centre(t).into())
    }

    #[test]
    fn a_fresh_plan_is_followed_a_stale_one_grows_and_a_silent_one_hovers() {
        let mut peers = Peers::new("uav0", 0.0, PeerSettings::default()).expect("valid");
        peers.receive("uav1", &plan(10.0, 0.0)).expect("usable");
        // Fresh: the plan's own radius and points.
        let (r, c) = at(&peers, 10.1, 10.5);
        assert!(
            (r - 0.2).abs() < 1e-12 && (c[0] - 0.5).abs() < 1e-12,
            "{r} {c:?}"
        );
        // Stale: 0.5 s old, grown by 1 m/s over the 0.35 s beyond fresh.
        let (r, _) = at(&peers, 10.5, 10.6);
        assert!((r - 0.55).abs() < 1e-12, "{r}");
        // Silent: hovering where the plan put it 1 s after its stamp, whatever the time.
        let (r, c) = at(&peers, 12.0, 13.0);
        assert!(
            (r - 1.05).abs() < 1e-12 && (c[0] - 1.0).abs() < 1e-12,
            "{r} {c:?}"
        );
        let (_, later) = at(&peers, 12.0, 20.0);
        assert_eq!(c, later);
    }

    #[test]
    fn own_late_and_broken_plans_change_nothing_and_broken_ones_are_counted() {
        let mut peers = Peers::new("uav0", 0.0, PeerSettings::default()).expect("valid");
        peers
            .receive("uav0", &plan(10.0, 5.0))
            .expect("own: passed over");
        assert_eq!(peers.vehicles().count(), 0);
        peers.receive("uav1", &plan(10.0, 0.0)).expect("usable");
        peers
            .receive("uav1", &plan(9.0, 3.0))
            .expect("late: passed over");
        assert!((at(&peers, 10.0, 10.0).1[0]).abs() < 1e-12);
        let mut broken = plan(11.0, 0.0);
        broken.positions[4][1] = f64::NAN;
        let e = peers.receive("uav1", &broken).expect_err("refused");
        assert!(e.to_string().contains("uav1"), "{e}");
        let mut zero_step = plan(11.0, 0.0);
        zero_step.dt_s = 0.0;
        assert!(peers.receive("uav2", &zero_step).is_err());
        assert_eq!(peers.refused(), 2);
        assert_eq!(peers.vehicles().collect::<Vec<_>>(), ["uav1"]);
        assert!((at(&peers, 10.0, 10.0).1[0]).abs() < 1e-12);
    }

    #[test]
    fn all_silent_only_when_every_vehicle_heard_has_gone_quiet() {
        let mut peers = Peers::new("uav0", 0.0, PeerSettings::default()).expect("valid");
        assert!(!peers.all_silent(100.0), "none heard yet is not silence");
        peers.receive("uav1", &plan(10.0, 0.0)).expect("usable");
        peers.receive("uav2", &plan(10.5, 0.0)).expect("usable");
        assert!(!peers.all_silent(11.2), "uav2 is 0.7 s old");
        assert!(peers.all_silent(11.6), "both older than hover_after_s");
        peers.receive("uav2", &plan(11.5, 0.0)).expect("usable");
        assert!(!peers.all_silent(11.6), "uav2 heard again");
    }

    #[test]
    fn settings_out_of_their_domain_are_refused_by_name() {
        let bad = PeerSettings {
            hover_after_s: 0.1,
            ..PeerSettings::default()
        };
        let e = Peers::new("uav0", 0.1, bad).expect_err("refused");
        assert!(e.to_string().contains("hover_after_s"), "{e}");
        let e = Peers::new("uav0", -0.1, PeerSettings::default()).expect_err("refused");
        assert!(e.to_string().contains("own radius"), "{e}");
    }

    #[test]
    fn the_paths_carry_both_radii() {
        let mut peers = Peers::new("uav0", 0.3, PeerSettings::default()).expect("valid");
        peers.receive("uav1", &plan(10.0, 0.0)).expect("usable");
        assert!((at(&peers, 10.0, 10.0).0 - 0.5).abs() < 1e-12);
    }
}
