//! Random OCP instances for `hexa bench-solve`: one seed names one problem on any machine.
//! The kinds are those an independent check of the solver used — free flight, an obstacle
//! near the way, on it (tight), grazing it, crossing it (moving), five obstacles for four
//! slots, a rate-limited turn-around, and a start inside a sphere (infeasible-hard) — each
//! with random speeds, headings, models, radii and placements.

use crate::solve_cmd::Problem;
use hexa_nmpc::{NmpcSettings, ObstacleEstimate};
use hexa_scenario::Draw;
use std::path::PathBuf;

/// What an instance tries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum InstanceKind {
    /// No obstacle.
    Free,
    /// One obstacle beside the straight way, within a metre of touching it.
    Near,
    /// One obstacle on the way.
    Tight,
    /// One obstacle whose sphere just touches the way.
    Grazing,
    /// One or two obstacles crossing the way while the vehicle gets there.
    Moving,
    /// Five obstacles near the way, four slots.
    FiveObstacles,
    /// The last command is near full speed on the horizontal axes: the rate limits bind.
    RateLimited,
    /// The start is inside a sphere: no plan meets every row.
    InfeasibleHard,
}

impl InstanceKind {
    /// Every kind, in the order seeds cycle through them.
    pub const ALL: [InstanceKind; 8] = [
        InstanceKind::Free,
        InstanceKind::Near,
        InstanceKind::Tight,
        InstanceKind::Grazing,
        InstanceKind::Moving,
        InstanceKind::FiveObstacles,
        InstanceKind::RateLimited,
        InstanceKind::InfeasibleHard,
    ];
}

/// The model files instances draw from (in `--models`; the paper's EL model with `a = b = 0`
/// has a yaw time constant of 7 ms, which RK4 at the 0.1 s sample time cannot integrate).
pub const INSTANCE_MODELS: [&str; 2] = ["paper-dmd.toml", "mismatch-el.toml"];

/// Instance `seed`: its kind (seeds cycle through [`InstanceKind::ALL`]) and the problem.
/// The chord term is off and the horizon is the paper's: the instances pose the paper's OCP,
/// the problem IPOPT is given.
pub fn instance(seed: u64) -> (InstanceKind, Problem) {
    let kind = InstanceKind::ALL[(seed % InstanceKind::ALL.len() as u64) as usize];
    let mut draw = Draw::new(seed ^ 0x6f63_702d_696e_7374);
    let mut settings = NmpcSettings {
        horizon: hexa_nmpc::PAPER_HORIZON,
        ..NmpcSettings::default()
    };
    settings.margin.between_samples = false;
    let n = settings.horizon;
    let ts = settings.sample_time_s;
    let model = INSTANCE_MODELS[(draw.next_u64() % INSTANCE_MODELS.len() as u64) as usize];

    // The vehicle and a straight reference through it at a random speed and heading.
    let heading = draw.uniform(-std::f64::consts::PI, std::f64::consts::PI);
    let climb = draw.uniform(-0.15, 0.15);
    let speed = draw.uniform(0.3, 1.0);
    let dir = [heading.cos(), heading.sin(), climb];
    let start = [
        draw.uniform(-5.0, 5.0),
        draw.uniform(-5.0, 5.0),
        draw.uniform(2.0, 8.0),
    ];
    let yaw = draw.uniform(-std::f64::consts::PI, std::f64::consts::PI);
    let yaw_rate = draw.uniform(-0.2, 0.2);
    let mut x0 = [start[0], start[1], start[2], yaw, 0.0, 0.0, 0.0, 0.0];
    // Already moving roughly along the way, in the body frame.
    let v = speed * draw.uniform(0.0, 1.0);
    let (s, c) = yaw.sin_cos();
    x0[4] = v * (c * dir[0] + s * dir[1]);
    x0[5] = v * (-s * dir[0] + c * dir[1]);
    let along = |t: f64| [0, 1, 2].map(|i| start[i] + speed * t * dir[i]);
    let reference: Vec<[f64; 4]> = (1..=n)
        .map(|k| {
            let t = k as f64 * ts;
            let p = along(t);
            [p[0], p[1], p[2], yaw + yaw_rate * t]
        })
        .collect();
    let u_max = settings.input_max;
    let mut last_command = [0.0; 4];
    for (i, u) in last_command.iter_mut().enumerate() {
        *u = draw.uniform(-0.3, 0.3) * u_max[i];
    }

    let side = |draw: &mut Draw| -> [f64; 3] {
        // A unit vector at right angles to the way.
        let r = draw.unit_vector();
        let dot: f64 = (0..3).map(|i| r[i] * dir[i]).sum::<f64>()
            / (0..3).map(|i| dir[i] * dir[i]).sum::<f64>();
        let p = [0, 1, 2].map(|i| r[i] - dot * dir[i]);
        let norm = p.iter().map(|a| a * a).sum::<f64>().sqrt().max(1e-9);
        p.map(|a| a / norm)
    };
    let r_safe = settings.safety_radius_m;
    let static_at = |t: f64, offset: f64, radius: f64, draw: &mut Draw, id: u32| {
        let p = along(t);
        let s = side(draw);
        ObstacleEstimate {
            id,
            position: [0, 1, 2].map(|i| p[i] + offset * s[i]),
            velocity: [0.0; 3],
            acceleration: [0.0; 3],
            radius,
            stamp_s: None,
        }
    };
    let horizon_s = n as f64 * ts;
    let mut obstacles = Vec::new();
    match kind {
        InstanceKind::Free => {}
        InstanceKind::Near => {
            let radius = draw.uniform(0.0, 0.5);
            let offset = radius + r_safe + draw.uniform(-0.3, 0.5);
            let t = draw.uniform(0.4, 0.9) * horizon_s;
            obstacles.push(static_at(t, offset, radius, &mut draw, 1));
        }
        InstanceKind::Tight => {
            let radius = draw.uniform(0.2, 0.5);
            let offset = draw.uniform(0.0, 0.15);
            let t = draw.uniform(0.5, 0.9) * horizon_s;
            obstacles.push(static_at(t, offset, radius, &mut draw, 1));
        }
        InstanceKind::Grazing => {
            let radius = draw.uniform(0.0, 0.5);
            let offset = radius + r_safe + draw.uniform(-0.05, 0.05);
            let t = draw.uniform(0.4, 0.9) * horizon_s;
            obstacles.push(static_at(t, offset, radius, &mut draw, 1));
        }
        InstanceKind::Moving => {
            let count = 1 + (draw.next_u64() % 2) as u32;
            for id in 1..=count {
                let radius = draw.uniform(0.0, 0.4);
                let t = draw.uniform(0.4, 0.9) * horizon_s;
                let s = side(&mut draw);
                let crossing = draw.uniform(0.2, 0.8);
                let p = along(t);
                // On the way at t, coming from the side.
                obstacles.push(ObstacleEstimate {
                    id,
                    position: [0, 1, 2].map(|i| p[i] + crossing * t * s[i]),
                    velocity: s.map(|a| -crossing * a),
                    acceleration: [0.0; 3],
                    radius,
                    stamp_s: None,
                });
            }
        }
        InstanceKind::FiveObstacles => {
            for id in 1..=5 {
                let radius = draw.uniform(0.0, 0.4);
                let offset = draw.uniform(0.0, radius + r_safe + 0.6);
                let t = draw.uniform(0.2, 1.0) * horizon_s;
                obstacles.push(static_at(t, offset, radius, &mut draw, id));
            }
        }
        InstanceKind::RateLimited => {
            for (i, u) in last_command.iter_mut().enumerate().take(3) {
                // Full speed the other way.
                *u = -u_max[i] * draw.uniform(0.6, 1.0) * if i < 2 { 1.0 } else { 0.0 };
            }
            if draw.next_u64().is_multiple_of(2) {
                let radius = draw.uniform(0.0, 0.4);
                let t = draw.uniform(0.5, 0.9) * horizon_s;
                obstacles.push(static_at(t, draw.uniform(0.0, 0.3), radius, &mut draw, 1));
            }
        }
        InstanceKind::InfeasibleHard => {
            let radius = draw.uniform(0.1, 0.5);
            let depth = draw.uniform(0.05, 0.8) * (radius + r_safe);
            obstacles.push(static_at(0.0, depth, radius, &mut draw, 1));
        }
    }
    (
        kind,
        Problem {
            model: PathBuf::from(model),
            time_s: 0.0,
            x0,
            last_command,
            reference,
            obstacles,
            settings: Some(settings),
        },
    )
}
