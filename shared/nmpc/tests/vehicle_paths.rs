//! Vehicles kept apart by each other's plans: two controllers on the exact model swap places
//! head-on, and four and eight swap through the centre of a circle, each given the others' last
//! plans as paths (`TickInput::paths`), in lockstep on the exact model, without noise.

use hexa_model::{Disturbance, Input, ModelFile, Rk4, State, VehicleModel};
use hexa_nmpc::{Deadline, Nmpc, NmpcSettings, ObstaclePath, Pose, TickInput};
use nalgebra::Vector3;
use std::path::PathBuf;

fn model() -> VehicleModel {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../deploy/models/paper-dmd.toml");
    ModelFile::load(&path).expect("model loads")
}

/// A reference from `from` to `to` at up to `speed`, as poses at `t + k t_s`, k = 1..=n.
fn reference(from: Vector3<f64>, to: Vector3<f64>, t: f64, n: usize, ts: f64) -> Vec<Pose> {
    let length = (to - from).norm();
    let speed = 0.6;
    (1..=n)
        .map(|k| {
            let s = (speed * (t + k as f64 * ts) / length).min(1.0);
            let p = from + (to - from) * s;
            Pose::new(p.x, p.y, p.z, 0.0)
        })
        .collect()
}

struct Vehicle {
    nmpc: Nmpc,
    state: State,
    command: Input,
    from: Vector3<f64>,
    to: Vector3<f64>,
    plan: Vec<[f64; 3]>,
    plan_start_s: f64,
}

/// Flies `count` vehicles from `starts[i]` to `goals[i]` for `seconds`, each avoiding the
/// others' last plans; returns the least distance between any two over the flight (at the
/// plant's 10 ms substeps) and the largest distance of a vehicle from its goal at the end.
fn fly(starts: &[Vector3<f64>], goals: &[Vector3<f64>], seconds: f64) -> (f64, f64) {
    let settings = NmpcSettings::default();
    let (n, ts) = (settings.horizon, settings.sample_time_s);
    let model = model();
    let rk_plant = Rk4::new(0.01, 1).expect("rk4");
    let radius = 0.2;
    let mut fleet: Vec<Vehicle> = starts
        .iter()
        .zip(goals)
        .map(|(s, g)| Vehicle {
            nmpc: Nmpc::new(model.clone(), settings.clone()).expect("controller builds"),
            state: State::from([s.x, s.y, s.z, 0.0, 0.0, 0.0, 0.0, 0.0]),
            command: Input::zeros(),
            from: *s,
            to: *g,
            plan: vec![[s.x, s.y, s.z]],
            plan_start_s: 0.0,
        })
        .collect();
    let mut least = f64::INFINITY;
    let ticks = (seconds / ts).round() as usize;
    for tick in 0..ticks {
        let t = tick as f64 * ts;
        // Every vehicle plans from the others' plans of the last tick (what it would have
        // received), then all fly one period.
        let plans: Vec<(Vec<[f64; 3]>, f64)> = fleet
            .iter()
            .map(|v| (v.plan.clone(), v.plan_start_s))
            .collect();
        for (i, v) in fleet.iter_mut().enumerate() {
            let paths: Vec<ObstaclePath<'_>> = plans
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, (positions, start_s))| ObstaclePath {
                    radius,
                    start_s: *start_s,
                    dt_s: ts,
                    positions,
                })
                .collect();
            let reference = reference(v.from, v.to, t, n, ts);
            let r = v
                .nmpc
                .tick(
                    &TickInput {
                        time_s: t,
                        state: v.state,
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
                v.plan = plan.x.iter().map(|x| [x[0], x[1], x[2]]).collect();
                v.plan_start_s = t;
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
                    least = least.min(d);
                }
            }
        }
    }
    let off_goal = fleet
        .iter()
        .map(|v| (v.state.fixed_rows::<3>(0).into_owned() - v.to).norm())
        .fold(0.0, f64::max);
    (least, off_goal)
}

#[test]
fn two_vehicles_swap_head_on_without_coming_closer_than_their_radii_and_r_safe() {
    let a = Vector3::new(-4.0, 0.0, 7.0);
    let b = Vector3::new(4.0, 0.0, 7.0);
    let (least, off_goal) = fly(&[a, b], &[b, a], 30.0);
    eprintln!("least distance {least:.3} m, farthest from its goal {off_goal:.3} m");
    // Each keeps the other's centre r_other + r_safe = 0.6 m away.
    assert!(least >= 0.6 - 1e-3, "least distance {least}");
    assert!(off_goal < 0.1, "a vehicle ended {off_goal} m from its goal");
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

#[test]
fn four_and_eight_vehicles_swap_through_the_centre() {
    for count in [4, 8] {
        let (starts, goals) = antipodal(count, 4.0);
        let (least, off_goal) = fly(&starts, &goals, 40.0);
        eprintln!("{count}: least distance {least:.3} m, farthest from its goal {off_goal:.3} m");
        assert!(least >= 0.6 - 1e-3, "{count}: least distance {least}");
        assert!(
            off_goal < 0.1,
            "{count}: a vehicle ended {off_goal} m from its goal"
        );
    }
}
