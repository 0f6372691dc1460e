//! Vehicles kept apart by each other's plans, in lockstep on the exact model (with and without
//! the paper's measurement noise):
//! each controller publishes its plan as a `Plan` message every tick, and every other vehicle
//! takes it through [`Peers`] and plans around it on its next tick. Two vehicles swap places
//! head-on (each passing the other on its right), four and eight swap through the centre of a circle, and in one swap a controller
//! is killed halfway (its vehicle hovers, as its watchdog makes it) while the others pass it.

use hexa_fleet::{PeerSettings, Peers};
use hexa_model::{Disturbance, Input, ModelFile, Rk4, State, VehicleModel};
use hexa_msgs::Plan;
use hexa_nmpc::{Deadline, Nmpc, NmpcSettings, ObstaclePath, Pose, TickInput};
use nalgebra::Vector3;
use std::path::PathBuf;

/// The vehicles' radius \[m\]: two keep their centres `2 r + r_safe` apart.
const RADIUS: f64 = 0.2;
/// Cruise speed along the reference \[m/s\].
const SPEED: f64 = 0.6;

fn model() -> VehicleModel {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../deploy/models/paper-dmd.toml");
    ModelFile::load(&path).expect("model loads")
}

/// A reference from `from` to `to` at `SPEED`, as poses at `t + k t_s`, k = 1..=n.
fn reference(from: Vector3<f64>, to: Vector3<f64>, t: f64, n: usize, ts: f64) -> Vec<Pose> {
    let length = (to - from).norm();
    (1..=n)
        .map(|k| {
            let s = (SPEED * (t + k as f64 * ts) / length).min(1.0);
            let p = from + (to - from) * s;
            Pose::new(p.x, p.y, p.z, 0.0)
        })
        .collect()
}

struct Vehicle {
    name: String,
    nmpc: Nmpc,
    peers: Peers,
    state: State,
    command: Input,
    from: Vector3<f64>,
    to: Vector3<f64>,
    seq: u64,
}

/// What a flight showed.
struct Outcome {
    /// The least distance between two vehicles' centres at any plant substep \[m\].
    least: f64,
    /// The largest distance of a live vehicle from its goal at the end \[m\].
    off_goal: f64,
    /// Every vehicle's position when the least distance was reached.
    at_least: Vec<Vector3<f64>>,
}

/// The paper's measurement noise, uniform ±0.05 m / rad on the pose and ±0.01 on the
/// velocities, from a fixed seed.
struct PaperNoise(u64);

impl PaperNoise {
    fn uniform(&mut self, half_width: f64) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * half_width
    }

    fn measure(&mut self, x: &State) -> State {
        State::from_fn(|i, _| x[i] + self.uniform(if i < 4 { 0.05 } else { 0.01 }))
    }
}

/// Flies vehicles from `starts[i]` to `goals[i]` for `seconds`, measured exactly or with
/// `noise`; the controller of vehicle `killed.0` stops at `killed.1` seconds (the vehicle
/// then hovers and publishes nothing).
fn fly(
    starts: &[Vector3<f64>],
    goals: &[Vector3<f64>],
    seconds: f64,
    mut noise: Option<PaperNoise>,
    killed: Option<(usize, f64)>,
) -> Outcome {
    let settings = NmpcSettings::default();
    let (n, ts) = (settings.horizon, settings.sample_time_s);
    let model = model();
    let rk_plant = Rk4::new(0.01, 1).expect("rk4");
    let mut fleet: Vec<Vehicle> = starts
        .iter()
        .zip(goals)
        .enumerate()
        .map(|(i, (s, g))| Vehicle {
            name: format!("uav{i}"),
            nmpc: Nmpc::new(model.clone(), settings.clone()).expect("controller builds"),
            peers: Peers::new(&format!("uav{i}"), RADIUS, PeerSettings::default()).expect("valid"),
            state: State::from([s.x, s.y, s.z, 0.0, 0.0, 0.0, 0.0, 0.0]),
            command: Input::zeros(),
            from: *s,
            to: *g,
            seq: 0,
        })
        .collect();
    let mut least = f64::INFINITY;
    let mut at_least = Vec::new();
    let ticks = (seconds / ts).round() as usize;
    let mut published: Vec<(String, Plan)> = Vec::new();
    for tick in 0..ticks {
        let t = tick as f64 * ts;
        // Last tick's plans are delivered to everyone (the vehicle's own is passed over).
        for v in fleet.iter_mut() {
            for (sender, plan) in &published {
                v.peers.receive(sender, plan).expect("usable plans");
            }
        }
        published.clear();
        for (i, v) in fleet.iter_mut().enumerate() {
            if killed.is_some_and(|(k, at)| k == i && t >= at) {
                v.command = Input::zeros();
                continue;
            }
            let mut paths: Vec<ObstaclePath<'_>> = Vec::new();
            v.peers.paths(t, &mut paths);
            let reference = reference(v.from, v.to, t, n, ts);
            let r = v
                .nmpc
                .tick(
                    &TickInput {
                        time_s: t,
                        state: noise.as_mut().map_or(v.state, |n| n.measure(&v.state)),
                        last_command: v.command,
                        reference: &reference,
                        obstacles: &[],
                        paths: &paths,
                    },
                    Deadline::IterationsOnly,
                )
                .expect("tick runs");
            v.command = r.command;
            if let Some(plan) = v.nmpc.plan() {
                let points: Vec<[f64; 3]> = plan.x.iter().map(|x| [x[0], x[1], x[2]]).collect();
                v.seq += 1;
                let message = Plan::new(t, v.seq, 0, ts, RADIUS, &points).expect("fits");
                published.push((v.name.clone(), message));
            }
        }
        for _ in 0..10 {
            for v in fleet.iter_mut() {
                v.state = rk_plant.step(&model, &v.state, &v.command, &Disturbance::zeros());
            }
            for a in 0..fleet.len() {
                for b in a + 1..fleet.len() {
                    let d = (fleet[a].state.fixed_rows::<3>(0) - fleet[b].state.fixed_rows::<3>(0))
                        .norm();
                    if d < least {
                        least = d;
                        at_least = fleet
                            .iter()
                            .map(|v| v.state.fixed_rows::<3>(0).into())
                            .collect();
                    }
                }
            }
        }
    }
    let off_goal = fleet
        .iter()
        .enumerate()
        .filter(|(i, _)| killed.is_none_or(|(k, _)| k != *i))
        .map(|(_, v)| (v.state.fixed_rows::<3>(0).into_owned() - v.to).norm())
        .fold(0.0, f64::max);
    Outcome {
        least,
        off_goal,
        at_least,
    }
}

/// `count` vehicles on a circle of `radius` at 7 m, each flying to the antipodal point.
fn antipodal(count: usize, radius: f64) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    let at = |a: f64| Vector3::new(radius * a.cos(), radius * a.sin(), 7.0);
    (0..count)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / count as f64;
            (at(a), at(a + std::f64::consts::PI))
        })
        .unzip()
}

/// Two vehicles' centres must stay `2 r + r_safe` apart.
const KEPT_APART: f64 = 2.0 * RADIUS + 0.4;

#[test]
fn two_vehicles_meeting_head_on_pass_each_other_on_the_right() {
    let a = Vector3::new(-4.0, 0.0, 7.0);
    let b = Vector3::new(4.0, 0.0, 7.0);
    let o = fly(&[a, b], &[b, a], 30.0, None, None);
    eprintln!(
        "2 head-on: least distance {:.3} m, farthest from its goal {:.3} m",
        o.least, o.off_goal
    );
    assert!(o.least >= KEPT_APART - 1e-3, "least distance {}", o.least);
    assert!(
        o.off_goal < 0.1,
        "a vehicle ended {} m from its goal",
        o.off_goal
    );
    // Vehicle 0 flies +x, so its right is −y; vehicle 1 flies −x, its right is +y.
    let (y0, y1) = (o.at_least[0].y, o.at_least[1].y);
    eprintln!("2 head-on: passed at y {y0:.3} and {y1:.3} m");
    assert!(y0 < -0.1 && y1 > 0.1, "passed at y {y0} and {y1}");
}

#[test]
fn four_and_eight_vehicles_swap_through_the_centre() {
    for count in [4, 8] {
        let (starts, goals) = antipodal(count, 4.0);
        let o = fly(&starts, &goals, 40.0, None, None);
        eprintln!(
            "{count} antipodal: least distance {:.3} m, farthest from its goal {:.3} m",
            o.least, o.off_goal
        );
        assert!(
            o.least >= KEPT_APART - 1e-3,
            "{count}: least distance {}",
            o.least
        );
        assert!(
            o.off_goal < 0.1,
            "{count}: a vehicle ended {} m from its goal",
            o.off_goal
        );
    }
}

#[test]
fn the_others_pass_a_vehicle_whose_controller_was_killed_mid_swap() {
    // Vehicle 0's controller stops 5 s in, on its way to the centre: its last plan goes
    // stale, grows, and after a second is a hovering sphere; the vehicle itself hovers.
    let (starts, goals) = antipodal(4, 4.0);
    let o = fly(&starts, &goals, 50.0, None, Some((0, 5.0)));
    eprintln!(
        "4 antipodal, one killed at 5 s: least distance {:.3} m, farthest live vehicle from its goal {:.3} m",
        o.least, o.off_goal
    );
    assert!(o.least >= KEPT_APART - 1e-3, "least distance {}", o.least);
    assert!(
        o.off_goal < 0.1,
        "a live vehicle ended {} m from its goal",
        o.off_goal
    );
}

#[test]
fn eight_vehicles_swap_with_the_papers_measurement_noise() {
    let (starts, goals) = antipodal(8, 4.0);
    let o = fly(&starts, &goals, 40.0, Some(PaperNoise(7)), None);
    eprintln!(
        "8 antipodal, paper noise: least distance {:.3} m, farthest from its goal {:.3} m",
        o.least, o.off_goal
    );
    assert!(o.least >= KEPT_APART - 1e-3, "least distance {}", o.least);
    assert!(
        o.off_goal < 0.15,
        "a vehicle ended {} m from its goal",
        o.off_goal
    );
}
