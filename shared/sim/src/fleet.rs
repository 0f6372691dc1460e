//! A fleet in one process on the lockstep clock: one plant and one controller per vehicle
//! (each vehicle's own scenario, [`Scenario::vehicles`]), the shared obstacles, and the plans.
//! At each tick every vehicle is measured, and every controller plans among the obstacles and
//! the other vehicles' plans of the tick before (taken through [`hexa_fleet::Peers`] as `Plan`
//! messages, as the services exchange them); then every plant flies one period. Deterministic
//! like [`run_lockstep`](crate::run_lockstep).

use crate::closed_loop::{Progress, SimError, obstacles_at, record_sample};
use crate::metrics::{Metrics, MetricsAccumulator};
use crate::runners::{ControllerRunner, PlantRunner};
use hexa_fleet::{PeerSettings, Peers};
use hexa_model::Input;
use hexa_msgs::Plan;
use hexa_nmpc::{Deadline, ObstaclePath};
use hexa_scenario::Scenario;
use nalgebra::Vector3;

/// One vehicle's flight in a fleet.
#[derive(Debug, Clone)]
pub struct VehicleRun {
    /// The vehicle's id.
    pub id: String,
    /// Its tracking, obstacle clearance and solve figures.
    pub metrics: Metrics,
    /// How far it ended from where its reference ends \[m\].
    pub goal_error_m: f64,
}

/// What a fleet's flight produced.
#[derive(Debug, Clone)]
pub struct FleetResult {
    /// Every vehicle's flight, in the scenario's order.
    pub vehicles: Vec<VehicleRun>,
    /// The least distance between two vehicles' centres at any plant substep \[m\].
    pub least_separation_m: f64,
    /// The distance two centres must keep: both radii and `r_safe` \[m\].
    pub required_separation_m: f64,
    /// Plant substeps at which some pair was closer than that.
    pub separation_violations: u64,
    /// `(t, least separation then)` at every control period, for plots.
    pub separation: Vec<(f64, f64)>,
    /// Every vehicle's true position at every control period (`[vehicle][tick]`), for plots.
    pub paths: Vec<Vec<[f64; 3]>>,
    /// Plans refused by the vehicles (malformed), summed.
    pub plans_refused: u64,
}

/// Flies the fleet scenario on the lockstep clock; `progress` is called once per simulated
/// second.
pub fn run_fleet_lockstep(
    scenario: &Scenario,
    mut progress: impl FnMut(Progress),
) -> Result<FleetResult, SimError> {
    let vehicles = scenario.vehicles();
    let spec = &scenario.spec;
    let radius = spec.plant.radius_m;
    let r_safe = spec.controller.nmpc.safety_radius_m;
    let ts = spec.controller.nmpc.sample_time_s;
    let mut fleet = Vec::with_capacity(vehicles.len());
    for (id, own) in &vehicles {
        fleet.push(Member {
            plant: PlantRunner::new(own)?,
            controller: ControllerRunner::new(own)?,
            peers: Peers::new(id, radius, PeerSettings::default())
                .map_err(|e| SimError::External(e.to_string()))?,
            metrics: MetricsAccumulator::new(spec.run.metrics_from_s, r_safe),
            last_command: Input::zeros(),
            seq: 0,
            path: Vec::new(),
        });
    }
    let required = 2.0 * radius + r_safe;
    let mut least = f64::INFINITY;
    let mut violations = 0;
    let mut separation = Vec::new();
    let mut obstacles = Vec::new();
    let mut obstacles_true = Vec::new();
    let mut published: Vec<Plan> = Vec::new();
    let mut next_progress = 1.0;
    let period = spec.run.period_s;
    for tick in 0..scenario.ticks() {
        let t = tick as f64 * period;
        obstacles_at(scenario, t, &mut obstacles);
        // The plans of the tick before reach everyone (a vehicle's own is passed over).
        for m in fleet.iter_mut() {
            for (plan, (sender, _)) in published.iter().zip(&vehicles) {
                // A refused plan is counted by `Peers`; the others' plans stand.
                let _ = m.peers.receive(sender, plan);
            }
        }
        let mut plans = Vec::with_capacity(fleet.len());
        let mut last_solve_ms = 0.0;
        for m in fleet.iter_mut() {
            let measured = m.plant.measure();
            let mut paths: Vec<ObstaclePath<'_>> = Vec::new();
            m.peers.paths(t, &mut paths);
            let command = match m.controller.tick_among(
                t,
                measured,
                m.last_command,
                &obstacles,
                &paths,
                Deadline::IterationsOnly,
            ) {
                Ok(r) => {
                    m.metrics.add_tick(&r.telemetry);
                    last_solve_ms = r.telemetry.solve_time_s * 1e3;
                    r.command
                }
                Err(_) => {
                    m.metrics.add_rejected_state();
                    Input::zeros()
                }
            };
            m.last_command = command;
            // Without a plan this tick the vehicle announces where it is, hovering.
            m.seq += 1;
            let meta = hexa_convert::TickMeta {
                stamp_s: t,
                seq: m.seq,
                state_seq: tick as u64,
                obstacle_age_s: 0.0,
                degraded: false,
            };
            let here = [measured[0], measured[1], measured[2]];
            plans.push(
                hexa_convert::announced_plan(
                    m.controller.nmpc().plan_made_at(t),
                    here,
                    &meta,
                    ts,
                    radius,
                )
                .ok_or_else(|| SimError::External(format!("no plan to announce at t = {t}")))?,
            );
        }
        published = plans;
        // Every plant flies one period, substep by substep, the pairs measured at each.
        let substeps = scenario.substeps_per_period();
        let mut least_now = f64::INFINITY;
        let mut positions: Vec<Vector3<f64>> = vec![Vector3::zeros(); fleet.len()];
        for _ in 0..substeps {
            for (i, (m, (_, own))) in fleet.iter_mut().zip(&vehicles).enumerate() {
                let command = m.last_command;
                m.plant.advance_substeps(&command, 1, |s| {
                    obstacles_at(own, s.t_s, &mut obstacles_true);
                    let p = Vector3::new(s.x[0], s.x[1], s.x[2]);
                    let r = own.spec.reference.pose_at(s.t_s);
                    m.metrics
                        .add_state(s.t_s, p, Vector3::new(r[0], r[1], r[2]), &obstacles_true);
                    positions[i] = p;
                });
            }
            let mut closest = f64::INFINITY;
            for a in 0..positions.len() {
                for b in a + 1..positions.len() {
                    closest = closest.min((positions[a] - positions[b]).norm());
                }
            }
            violations += u64::from(closest < required);
            least_now = least_now.min(closest);
        }
        least = least.min(least_now);
        separation.push((t, least_now));
        for m in fleet.iter_mut() {
            let x = m.plant.true_sample().x;
            m.path.push([x[0], x[1], x[2]]);
        }
        if t + period >= next_progress {
            progress(Progress {
                t_s: t + period,
                duration_s: spec.run.duration_s,
                last_solve_ms,
            });
            next_progress += 1.0;
        }
    }
    let end = spec.run.duration_s;
    let plans_refused = fleet.iter().map(|m| m.peers.refused()).sum();
    let mut paths = Vec::with_capacity(fleet.len());
    let runs = fleet
        .into_iter()
        .zip(&vehicles)
        .map(|(mut m, (id, own))| {
            // The last state counts once more, as in a one-vehicle flight (its plant
            // publishes it again at the end).
            let last = m.plant.true_sample();
            record_sample(own, &last, &mut obstacles_true, &mut m.metrics);
            let x = last.x;
            let goal = own.spec.reference.pose_at(end);
            let goal_error_m = Vector3::new(x[0] - goal[0], x[1] - goal[1], x[2] - goal[2]).norm();
            paths.push(m.path);
            VehicleRun {
                id: id.clone(),
                metrics: m.metrics.finish(&own.spec.name),
                goal_error_m,
            }
        })
        .collect();
    Ok(FleetResult {
        vehicles: runs,
        least_separation_m: least,
        required_separation_m: required,
        separation_violations: violations,
        separation,
        paths,
        plans_refused,
    })
}

/// One vehicle of the loop.
struct Member {
    plant: PlantRunner,
    controller: ControllerRunner,
    peers: Peers,
    metrics: MetricsAccumulator,
    last_command: Input,
    seq: u64,
    path: Vec<[f64; 3]>,
}
