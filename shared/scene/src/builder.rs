//! From hexa's messages to the view's channel messages.

use crate::channels::{SceneChannel, SceneMessage};
use crate::entities::{self, FLOWN_COLOUR, REFERENCE_COLOUR, WORLD_FRAME};
use foxglove::Encode;
use foxglove::messages::{
    FrameTransform, PoseInFrame, SceneEntity, SceneEntityDeletion, SceneUpdate,
    scene_entity_deletion,
};
use hexa_msgs::{
    Message, Obstacle, ObstacleSet, Plan, StateSource, TopicName, VehicleId, VehicleState,
};
use hexa_scenario::{Reference, Scenario};
use std::collections::BTreeSet;

/// What the view draws and how often.
#[derive(Debug, Clone)]
pub struct SceneSettings {
    /// The vehicle (its channels' topics, its frame's name).
    pub vehicle: VehicleId,
    /// `r_safe` \[m\]: the safety spheres are `r + r_safe`.
    pub safety_radius_m: f64,
    /// The vehicle's own radius \[m\] (0: none drawn).
    pub vehicle_radius_m: f64,
    /// The reference the vehicle tracks, if known.
    pub reference: Option<Reference>,
    /// The span of the reference drawn \[s\].
    pub duration_s: f64,
    /// Least time between two poses \[s\].
    pub pose_interval_s: f64,
    /// Time between re-sendings of the flown path \[s\].
    pub path_interval_s: f64,
    /// Time between re-sendings of the reference (it does not change) \[s\].
    pub reference_interval_s: f64,
    /// Time between two points of the flown path and of the drawn reference \[s\].
    pub path_spacing_s: f64,
    /// Most points of the flown path (beyond, every other point is dropped).
    pub max_path_points: usize,
}

impl SceneSettings {
    /// The view of `vehicle` flying an unknown scenario: no reference, no safety spheres (only
    /// the obstacles' bodies).
    pub fn bare(vehicle: &VehicleId) -> Self {
        Self {
            vehicle: vehicle.clone(),
            safety_radius_m: 0.0,
            vehicle_radius_m: 0.0,
            reference: None,
            duration_s: 0.0,
            pose_interval_s: 0.05,
            path_interval_s: 1.0,
            reference_interval_s: 5.0,
            path_spacing_s: 0.2,
            max_path_points: 2000,
        }
    }

    /// The view of `scenario` flown by `vehicle`.
    pub fn from_scenario(scenario: &Scenario, vehicle: &VehicleId) -> Self {
        Self {
            safety_radius_m: scenario.spec.controller.nmpc.safety_radius_m,
            vehicle_radius_m: scenario.spec.plant.radius_m,
            reference: Some(scenario.spec.reference.clone()),
            duration_s: scenario.spec.run.duration_s,
            ..Self::bare(vehicle)
        }
    }
}

/// Builds the view's messages, one source message at a time.
pub struct SceneBuilder {
    settings: SceneSettings,
    reference_points: Vec<[f64; 3]>,
    /// True once a `true_state` came: poses come from it alone.
    has_truth: bool,
    last_pose_s: Option<f64>,
    last_path_s: Option<f64>,
    last_reference_s: Option<f64>,
    last_flown_s: Option<f64>,
    position: Option<[f64; 3]>,
    flown: Vec<[f64; 3]>,
    flown_spacing_s: f64,
    obstacles: Vec<Obstacle>,
    obstacles_stamp_s: f64,
    drawn_obstacles: BTreeSet<u32>,
}

/// A stamp this far behind the newest pose is a new run (a restarted plant) \[s\].
const RESTART_JUMP_S: f64 = 1.0;

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn encode<T: Encode>(channel: SceneChannel, stamp_ns: u64, msg: &T) -> Option<SceneMessage> {
    let mut data = Vec::with_capacity(msg.encoded_len().unwrap_or(256));
    // Encoding into a Vec only fails when it cannot grow.
    msg.encode(&mut data).ok()?;
    Some(SceneMessage {
        channel,
        stamp_ns,
        data,
    })
}

fn scene(stamp_ns: u64, update: &SceneUpdate) -> Option<SceneMessage> {
    encode(SceneChannel::Scene, stamp_ns, update)
}

impl SceneBuilder {
    /// A builder with nothing seen yet.
    pub fn new(settings: SceneSettings) -> Self {
        let reference_points = match &settings.reference {
            Some(r) if settings.path_spacing_s > 0.0 && settings.duration_s.is_finite() => {
                let n = (settings.duration_s / settings.path_spacing_s).ceil() as usize;
                (0..=n.min(100_000))
                    .map(|k| {
                        let p = r.pose_at(k as f64 * settings.path_spacing_s);
                        [p[0], p[1], p[2]]
                    })
                    .filter(|p| finite(p))
                    .collect()
            }
            _ => Vec::new(),
        };
        let flown_spacing_s = settings.path_spacing_s;
        Self {
            settings,
            reference_points,
            has_truth: false,
            last_pose_s: None,
            last_path_s: None,
            last_reference_s: None,
            last_flown_s: None,
            position: None,
            flown: Vec::new(),
            flown_spacing_s,
            obstacles: Vec::new(),
            obstacles_stamp_s: 0.0,
            drawn_obstacles: BTreeSet::new(),
        }
    }

    /// The stamp of the newest pose drawn \[s\].
    pub fn last_stamp_s(&self) -> Option<f64> {
        self.last_pose_s
    }

    /// The settings.
    pub fn settings(&self) -> &SceneSettings {
        &self.settings
    }

    /// The newest obstacles propagated to `t` (centre, radius, id).
    fn obstacles_at(&self, t: f64) -> impl Iterator<Item = ([f64; 3], f64, u32)> + '_ {
        let dt = t - self.obstacles_stamp_s;
        self.obstacles.iter().map(move |o| {
            let c = [
                o.position[0] + o.velocity[0] * dt,
                o.position[1] + o.velocity[1] * dt,
                o.position[2] + o.velocity[2] * dt,
            ];
            (c, o.radius, o.id)
        })
    }

    /// The clearance of the vehicle at `p` from obstacle `(c, r)`: its distance from the
    /// safety sphere's surface.
    fn clearance(&self, p: [f64; 3], c: [f64; 3], r: f64) -> f64 {
        distance(p, c) - r - self.settings.safety_radius_m
    }

    fn obstacle_entities(&self, ns: u64, t: f64) -> Vec<SceneEntity> {
        self.obstacles_at(t)
            .map(|(c, r, id)| {
                let clearance = self.position.map(|p| self.clearance(p, c, r));
                entities::obstacle(ns, id, c, r, self.settings.safety_radius_m, clearance)
            })
            .collect()
    }

    /// The view's messages after `msg` of `topic` (none for topics the view does not draw).
    pub fn feed<T: Message>(&mut self, topic: TopicName, msg: &T) -> Vec<SceneMessage> {
        let msg = msg as &dyn std::any::Any;
        match topic {
            TopicName::State | TopicName::TrueState => msg.downcast_ref().map(|m| self.state(m)),
            TopicName::Obstacles => msg.downcast_ref().map(|m| self.obstacles(m)),
            TopicName::Plan => msg.downcast_ref().map(|m| self.plan(m)),
            TopicName::Command | TopicName::Telemetry | TopicName::Health => None,
        }
        .unwrap_or_default()
    }

    /// The view's messages after a state (`true_state` or `state`).
    pub fn state(&mut self, m: &VehicleState) -> Vec<SceneMessage> {
        let is_truth = m.source() == Ok(StateSource::True);
        let t = m.stamp_s;
        if !t.is_finite() || !finite(&m.x[..4]) {
            return Vec::new();
        }
        self.has_truth |= is_truth;
        if self.has_truth && !is_truth {
            return Vec::new();
        }
        if let Some(last) = self.last_pose_s {
            if t < last - RESTART_JUMP_S {
                // A new run (a restarted plant): start the paths again.
                self.flown.clear();
                self.last_flown_s = None;
                self.last_path_s = None;
                self.last_reference_s = None;
                self.flown_spacing_s = self.settings.path_spacing_s;
            } else if t - last < self.settings.pose_interval_s - 1e-9 {
                // Too soon, or a little out of order: the next pose redraws.
                return Vec::new();
            }
        }
        self.last_pose_s = Some(t);
        let (p, yaw, ns) = ([m.x[0], m.x[1], m.x[2]], m.x[3], m.wall_ns);
        self.position = Some(p);
        self.extend_flown(t, p);

        let mut out = Vec::with_capacity(4);
        let rotation = entities::yaw_rotation(yaw);
        let translation = entities::vector(p);
        out.extend(encode(
            SceneChannel::Transform,
            ns,
            &FrameTransform {
                timestamp: Some(entities::timestamp(ns)),
                parent_frame_id: WORLD_FRAME.to_string(),
                child_frame_id: self.settings.vehicle.to_string(),
                translation: Some(translation),
                rotation: Some(rotation),
            },
        ));
        out.extend(encode(
            SceneChannel::Pose,
            ns,
            &PoseInFrame {
                timestamp: Some(entities::timestamp(ns)),
                frame_id: WORLD_FRAME.to_string(),
                pose: Some(entities::pose(p, yaw)),
            },
        ));
        let mut update = SceneUpdate::default();
        update.entities.push(entities::vehicle(
            ns,
            p,
            yaw,
            self.settings.vehicle_radius_m,
        ));
        update.entities.extend(self.obstacle_entities(ns, t));
        let paths_due = self
            .last_path_s
            .is_none_or(|last| t - last >= self.settings.path_interval_s - 1e-9);
        let reference_due = self
            .last_reference_s
            .is_none_or(|last| t - last >= self.settings.reference_interval_s - 1e-9);
        if reference_due && !self.reference_points.is_empty() {
            self.last_reference_s = Some(t);
            update.entities.push(entities::path(
                "reference",
                ns,
                &self.reference_points,
                REFERENCE_COLOUR,
                0.03,
            ));
        }
        if paths_due {
            self.last_path_s = Some(t);
            // The stored points, then where the vehicle is now.
            let mut flown = self.flown.clone();
            if flown.last() != Some(&p) {
                flown.push(p);
            }
            update
                .entities
                .push(entities::path("flown", ns, &flown, FLOWN_COLOUR, 0.03));
        }
        out.extend(scene(ns, &update));
        out.extend(self.metrics(t, ns, p));
        out
    }

    fn extend_flown(&mut self, t: f64, p: [f64; 3]) {
        if self
            .last_flown_s
            .is_some_and(|last| t - last < self.flown_spacing_s - 1e-9)
        {
            return;
        }
        self.last_flown_s = Some(t);
        self.flown.push(p);
        if self.flown.len() > self.settings.max_path_points.max(2) {
            // Keep the whole flight at half the resolution.
            let mut k = 0;
            self.flown.retain(|_| {
                k += 1;
                k % 2 == 1
            });
            self.flown_spacing_s *= 2.0;
        }
    }

    fn metrics(&self, t: f64, ns: u64, p: [f64; 3]) -> Option<SceneMessage> {
        let mut m = serde_json::Map::new();
        m.insert("stamp_s".into(), t.into());
        if let Some(r) = &self.settings.reference {
            let q = r.pose_at(t);
            let e = distance(p, [q[0], q[1], q[2]]);
            if e.is_finite() {
                m.insert("tracking_error_m".into(), e.into());
            }
        }
        let nearest = self
            .obstacles_at(t)
            .map(|(c, r, id)| (self.clearance(p, c, r), id))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((c, id)) = nearest.filter(|(c, _)| c.is_finite()) {
            m.insert("clearance_m".into(), c.into());
            m.insert("nearest_obstacle".into(), id.into());
        }
        let data = serde_json::to_vec(&serde_json::Value::Object(m)).ok()?;
        Some(SceneMessage {
            channel: SceneChannel::Metrics,
            stamp_ns: ns,
            data,
        })
    }

    /// The view's messages after an obstacle set: every obstacle redrawn, vanished ones deleted.
    pub fn obstacles(&mut self, m: &ObstacleSet) -> Vec<SceneMessage> {
        if !m.stamp_s.is_finite() {
            return Vec::new();
        }
        self.obstacles.clear();
        self.obstacles
            .extend(m.as_slice().iter().filter(|o| o.is_valid()).copied());
        self.obstacles_stamp_s = m.stamp_s;
        let ns = m.wall_ns;
        let now: BTreeSet<u32> = self.obstacles.iter().map(|o| o.id).collect();
        let mut update = SceneUpdate::default();
        for gone in self.drawn_obstacles.difference(&now) {
            update.deletions.push(SceneEntityDeletion {
                timestamp: Some(entities::timestamp(ns)),
                r#type: scene_entity_deletion::Type::MatchingId as i32,
                id: entities::obstacle_id(*gone),
            });
        }
        self.drawn_obstacles = now;
        // Drawn where they are at the newest pose (a set may come after later states).
        let t = self.last_pose_s.map_or(m.stamp_s, |p| p.max(m.stamp_s));
        update.entities = self.obstacle_entities(ns, t);
        scene(ns, &update).into_iter().collect()
    }

    /// The view's messages after a plan: the plan's polyline.
    pub fn plan(&mut self, m: &Plan) -> Vec<SceneMessage> {
        if m.problem().is_some() || !m.stamp_s.is_finite() {
            return Vec::new();
        }
        let update = SceneUpdate {
            deletions: Vec::new(),
            entities: vec![entities::plan(m.wall_ns, m.as_slice())],
        };
        scene(m.wall_ns, &update).into_iter().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use prost::Message as _;

    fn settings() -> SceneSettings {
        SceneSettings {
            vehicle: VehicleId::default(),
            safety_radius_m: 0.4,
            vehicle_radius_m: 0.0,
            reference: None,
            duration_s: 10.0,
            pose_interval_s: 0.05,
            path_interval_s: 1.0,
            reference_interval_s: 5.0,
            path_spacing_s: 0.2,
            max_path_points: 8,
        }
    }

    fn state(t: f64, x: f64, source: StateSource) -> VehicleState {
        let mut s = VehicleState::new(t, 0, [x, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0], source);
        s.wall_ns = (t * 1e9) as u64;
        s
    }

    fn decode_scene(m: &SceneMessage) -> SceneUpdate {
        assert_eq!(m.channel, SceneChannel::Scene);
        SceneUpdate::decode(m.data.as_slice()).expect("a SceneUpdate")
    }

    #[test]
    fn poses_come_from_the_truth_once_seen_and_are_throttled() {
        let mut b = SceneBuilder::new(settings());
        let first = b.state(&state(0.0, 1.0, StateSource::Measured));
        let channels: Vec<_> = first.iter().map(|m| m.channel).collect();
        assert_eq!(
            channels,
            [
                SceneChannel::Transform,
                SceneChannel::Pose,
                SceneChannel::Scene,
                SceneChannel::Metrics
            ]
        );
        assert!(
            b.state(&state(0.01, 1.0, StateSource::True)).is_empty(),
            "throttled"
        );
        assert!(!b.state(&state(0.06, 1.0, StateSource::True)).is_empty());
        assert!(
            b.state(&state(0.2, 1.0, StateSource::Measured)).is_empty(),
            "truth wins"
        );
        let tf = b.state(&state(0.2, 2.0, StateSource::True));
        let t = FrameTransform::decode(tf[0].data.as_slice()).expect("a FrameTransform");
        assert_eq!(t.translation.map(|v| v.x), Some(2.0));
        assert_eq!(
            (t.parent_frame_id.as_str(), t.child_frame_id.as_str()),
            ("world", "hexa1")
        );
        let mut nan = state(0.4, f64::NAN, StateSource::True);
        nan.x[0] = f64::NAN;
        assert!(b.state(&nan).is_empty());
    }

    #[test]
    fn obstacles_are_coloured_by_clearance_and_deleted_when_gone() {
        let mut b = SceneBuilder::new(settings());
        b.state(&state(0.0, 0.0, StateSource::True));
        let o = |id, x| Obstacle {
            id,
            reserved: 0,
            position: [x, 0.0, 1.0],
            velocity: [0.0; 3],
            radius: 0.2,
        };
        let set = ObstacleSet::from_slice(0.0, 0, &[o(1, 0.5), o(2, 3.0)]).expect("two");
        let u = decode_scene(&b.obstacles(&set)[0]);
        assert_eq!(u.entities.len(), 2);
        // Obstacle 1: 0.5 m away, inside r + r_safe = 0.6 m.
        assert_eq!(
            u.entities[0].spheres[1].color,
            Some(entities::clearance_colour(-0.1))
        );
        assert!(u.entities[0].texts[0].text.starts_with("o1 -0.10"));
        let set = ObstacleSet::from_slice(0.1, 1, &[o(2, 3.0)]).expect("one");
        let u = decode_scene(&b.obstacles(&set)[0]);
        assert_eq!(u.deletions.len(), 1);
        assert_eq!(u.deletions[0].id, "obstacle/1");
        let metrics = b.state(&state(0.1, 0.0, StateSource::True));
        let m: serde_json::Value = serde_json::from_slice(&metrics[3].data).expect("JSON metrics");
        assert!((m["clearance_m"].as_f64().expect("a clearance") - 2.4).abs() < 1e-12);
        assert_eq!(m["nearest_obstacle"], 2);
    }

    #[test]
    fn the_flown_path_keeps_the_whole_flight_within_its_bound() {
        let mut b = SceneBuilder::new(settings());
        let mut last = None;
        for k in 0..200 {
            let t = k as f64 * 0.05;
            for m in b.state(&state(t, t, StateSource::True)) {
                if m.channel == SceneChannel::Scene {
                    let u = decode_scene(&m);
                    if let Some(e) = u.entities.iter().find(|e| e.id == "flown") {
                        last = Some(e.lines[0].points.clone());
                    }
                }
            }
        }
        let points = last.expect("the flown path was sent");
        assert!(points.len() <= 10, "{}", points.len());
        assert_eq!(points[0].x, 0.0, "it still starts at the start");
        assert!(points.last().is_some_and(|p| p.x > 8.0));
    }

    #[test]
    fn a_plan_is_drawn_and_a_bad_one_ignored() {
        let mut b = SceneBuilder::new(settings());
        let mut plan = Plan::new(0.0, 0, 0, 0.1, 0.0, &[[0.0; 3], [1.0, 0.0, 0.0]]).expect("two");
        let u = decode_scene(&b.plan(&plan)[0]);
        assert_eq!(u.entities[0].id, "plan");
        assert_eq!(u.entities[0].lines[0].points.len(), 2);
        plan.positions[1][0] = f64::INFINITY;
        assert!(b.plan(&plan).is_empty());
    }
}
