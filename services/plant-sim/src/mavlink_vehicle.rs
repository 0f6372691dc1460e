//! `plant-sim --mavlink ENDPOINT`: the same plant, flown by a simulated PX4 ([`Autopilot`]) and
//! reached only over MAVLink, in real time.
//!
//! It sends `HEARTBEAT` (hexarotor, `MAV_AUTOPILOT_PX4`, PX4's custom modes) and `SYS_STATUS`
//! at 1 Hz, `LOCAL_POSITION_NED` and `ATTITUDE` of the measured state (the scenario's noise) at
//! the control period unless `MAV_CMD_SET_MESSAGE_INTERVAL` says otherwise, and answers every
//! command. The true state still goes on the bus (`true_state`, for the log's metrics), and so
//! does its health, with the control-loop latency measured from each `LOCAL_POSITION_NED` sent
//! to the first setpoint that echoes its `time_boot_ms` — the whole loop through the link.

use crate::autopilot::{Autopilot, OFFBOARD_LOSS_S};
use crate::loop_latency::LoopLatency;
use crate::pacer::Pacer;
use anyhow::{Context, bail};
use hexa_bus::{Bus, topics};
use hexa_mavlink::dialect::{
    ATTITUDE_DATA, HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA, MavAutopilot, MavMessage, MavModeFlag,
    MavState, MavSysStatusSensor, MavType, SYS_STATUS_DATA,
};
use hexa_mavlink::frames::ned_state;
use hexa_mavlink::{Endpoint, Firmware, FlightMode, LinkConfig, SigningKey};
use hexa_msgs::{HealthState, ServiceKind, StateSource, VehicleState};
use hexa_service::{Clock, Heartbeat, StopFlag};
use hexa_sim::PlantRunner;
use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;
use std::time::{Duration, Instant};

const ID_HEARTBEAT: u32 = 0;
const ID_SYS_STATUS: u32 = 1;
const ID_ATTITUDE: u32 = 30;
const ID_LOCAL_POSITION_NED: u32 = 32;

/// The simulated autopilot's flags.
#[derive(Debug, Clone, clap::Args)]
pub struct MavlinkArgs {
    /// Fly as a simulated PX4 reached over MAVLink at this endpoint (`udpin:ADDR:PORT`,
    /// `udpout:ADDR:PORT`, `tcpin:…`, `tcpout:…`, `serial:PORT:BAUD`) instead of over the bus;
    /// real time only.
    #[arg(long, value_name = "ENDPOINT")]
    pub mavlink: Option<Endpoint>,
    /// The autopilot's MAVLink system id.
    #[arg(long, default_value_t = 1)]
    pub mavlink_system_id: u8,
    /// The autopilot's MAVLink component id (1: MAV_COMP_ID_AUTOPILOT1).
    #[arg(long, default_value_t = 1)]
    pub mavlink_component_id: u8,
    /// `COM_OF_LOSS_T`: offboard setpoints missing this long → hold \[s, simulated\].
    #[arg(long, default_value_t = OFFBOARD_LOSS_S)]
    pub offboard_loss_s: f64,
    /// MAVLink 2 signing key file (64 hex digits or 32 bytes): sign everything, refuse
    /// anything not signed with it.
    #[arg(long, value_name = "FILE")]
    pub signing_key: Option<PathBuf>,
}

/// When each telemetry message is next due.
struct Schedule {
    next_s: BTreeMap<u32, f64>,
}

impl Schedule {
    fn new() -> Self {
        Self {
            next_s: BTreeMap::new(),
        }
    }

    /// True when `id` (default interval `default_s`, overridden by the autopilot's setting) is
    /// due at `t`; then schedules the next one.
    fn due(&mut self, ap: &Autopilot, id: u32, default_s: f64, t: f64) -> bool {
        let interval = ap.interval_s(id).unwrap_or(default_s);
        if interval < 0.0 {
            return false;
        }
        let next = self.next_s.entry(id).or_insert(t);
        if t + 1e-9 < *next {
            return false;
        }
        // Keep the phase on the grid the interval makes, skipping missed slots.
        while *next <= t + 1e-9 {
            *next += interval.max(1e-3);
        }
        true
    }
}

fn heartbeat(ap: &Autopilot) -> MavMessage {
    let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED;
    if ap.armed() {
        base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    if ap.mode() == FlightMode::Offboard {
        base |= MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
    }
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: ap.mode().encode(Firmware::Px4).unwrap_or(0),
        mavtype: MavType::MAV_TYPE_HEXAROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        base_mode: base,
        system_status: if ap.armed() {
            MavState::MAV_STATE_ACTIVE
        } else {
            MavState::MAV_STATE_STANDBY
        },
        mavlink_version: 3,
    })
}

fn sys_status() -> MavMessage {
    let sensors = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_MAG
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS;
    MavMessage::SYS_STATUS(SYS_STATUS_DATA {
        onboard_control_sensors_present: sensors,
        onboard_control_sensors_enabled: sensors,
        onboard_control_sensors_health: sensors,
        voltage_battery: 16_800,
        current_battery: -1,
        battery_remaining: 100,
        ..Default::default()
    })
}

/// The MAVLink link's counters as the health message carries them: frames decoded, and every
/// frame refused by the scan or the autopilot (setpoints with NaN or the wrong frame or mask,
/// frames addressed to another system) as malformed.
fn link_stats(rx: &hexa_mavlink::FrameChannel, ap: &Autopilot) -> hexa_bus::LinkStats {
    let scan = rx.counts();
    let c = ap.counts();
    hexa_bus::LinkStats {
        received: scan.frames,
        malformed: scan.rejected() + c.setpoints_refused + c.other_target,
        ..Default::default()
    }
}

/// Flies the plant as a MAVLink vehicle until the scenario's end (or SIGINT/SIGTERM).
pub fn run(args: &crate::Args, endpoint: &Endpoint) -> anyhow::Result<()> {
    let m = &args.mavlink;
    if args.common.clock != Clock::Realtime {
        bail!("--mavlink flies in real time: --clock lockstep is not supported with it");
    }
    if !(m.offboard_loss_s.is_finite() && m.offboard_loss_s > 0.0) {
        bail!("--offboard-loss-s must be a positive number of seconds");
    }
    let stop = StopFlag::install()?;
    let scenario = hexa_scenario::Scenario::load(&args.common.scenario)?;
    let bus = Bus::open(
        &args.common.bus_config()?,
        hexa_service::ServiceName::PlantSim.as_str(),
    )?;
    let mut true_pub = bus.publisher(topics::TRUE_STATE)?;
    let mut health = Heartbeat::new(&bus, ServiceKind::PlantSim)?;
    let signing = match &m.signing_key {
        Some(p) => Some(SigningKey::load(p)?),
        None => None,
    };
    let (tx, rx) = hexa_mavlink::open(&LinkConfig {
        endpoint: endpoint.clone(),
        system_id: m.mavlink_system_id,
        component_id: m.mavlink_component_id,
        signing,
    })?;
    let rx = rx.spawn()?;
    let mut plant = PlantRunner::new(&scenario)?;
    let mut ap = Autopilot::new(
        m.mavlink_system_id,
        m.mavlink_component_id,
        m.offboard_loss_s,
    );
    let period = scenario.spec.run.period_s;
    let h = plant.substep_s();
    let substeps = plant.substeps_per_period();
    let ticks = scenario.ticks();
    let mut schedule = Schedule::new();
    let mut sent_at: VecDeque<(u32, Instant)> = VecDeque::new();
    let mut latency = LoopLatency::new();
    let mut true_seq = 0u64;
    let mut was_offboard = false;
    let local = tx
        .local_addr()
        .map_or_else(|| "-".to_string(), |a| a.to_string());
    println!(
        "ready: plant-sim as a PX4 autopilot (system {}) on MAVLink {endpoint} (local {local}), {ticks} ticks of {period} s",
        m.mavlink_system_id
    );
    let mut pacer = Pacer::new(args.common.speed, args.max_lag_ms);
    let send = |msg: &MavMessage| tx.send(msg).context("sending MAVLink");
    'flight: for k in 0..ticks {
        for i in 0..substeps {
            if stop.is_set() {
                break 'flight;
            }
            let now_s = k as f64 * period + i as f64 * h;
            pacer.keep_up(now_s);
            let time_boot_ms = (now_s * 1e3).round() as u32;
            // Telemetry due now, of one measurement.
            let mut measured = None;
            for (id, default_s) in [(ID_ATTITUDE, period), (ID_LOCAL_POSITION_NED, period)] {
                if !schedule.due(&ap, id, default_s, now_s) {
                    continue;
                }
                let x = *measured.get_or_insert_with(|| plant.measure());
                let s = ned_state(&x.into());
                if id == ID_ATTITUDE {
                    send(&MavMessage::ATTITUDE(ATTITUDE_DATA {
                        time_boot_ms,
                        yaw: s.yaw as f32,
                        yawspeed: s.yaw_rate as f32,
                        ..Default::default()
                    }))?;
                } else {
                    send(&MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                        time_boot_ms,
                        x: s.position.x as f32,
                        y: s.position.y as f32,
                        z: s.position.z as f32,
                        vx: s.velocity.x as f32,
                        vy: s.velocity.y as f32,
                        vz: s.velocity.z as f32,
                    }))?;
                    sent_at.push_back((time_boot_ms, Instant::now()));
                    if sent_at.len() > 256 {
                        sent_at.pop_front();
                    }
                }
            }
            if schedule.due(&ap, ID_HEARTBEAT, 1.0, now_s) {
                send(&heartbeat(&ap))?;
            }
            if schedule.due(&ap, ID_SYS_STATUS, 1.0, now_s) {
                send(&sys_status())?;
            }
            // Frames until the substep is due; each takes effect from the next substep.
            let due = pacer.wall_at(now_s + h);
            while let Some(wait) = due.checked_duration_since(Instant::now()) {
                let Some(f) = rx.recv_timeout(wait)? else {
                    break;
                };
                let x = plant.true_sample().x;
                {
                    let mode_before = (ap.armed(), ap.mode());
                    for reply in ap.handle(now_s, &x, &f.header, &f.message) {
                        send(&reply)?;
                    }
                    if (ap.armed(), ap.mode()) != mode_before {
                        send(&heartbeat(&ap))?;
                    }
                    if let Some(ms) = ap.take_echo()
                        && let Some(pos) = sent_at.iter().position(|(t, _)| *t == ms)
                    {
                        let (_, at) = sent_at.remove(pos).expect("found");
                        latency.record(at.elapsed().as_nanos() as u64);
                    }
                }
            }
            let x = plant.true_sample().x;
            let mode_before = ap.mode();
            let mut u = ap.input(now_s, &x);
            if ap.mode() != mode_before {
                send(&heartbeat(&ap))?;
            }
            if plant.command_delay_s() > 0.0 {
                u = plant.delayed(&u, now_s);
            }
            let mut err = Ok(());
            plant.advance_substeps(&u, 1, |s| {
                if err.is_ok() {
                    let msg = VehicleState::new(s.t_s, true_seq, s.x.into(), StateSource::True);
                    true_seq += 1;
                    err = true_pub.publish(&msg);
                }
            });
            err?;
            was_offboard |= ap.mode() == FlightMode::Offboard;
            let state = match (ap.mode(), was_offboard) {
                (FlightMode::Offboard, _) => HealthState::Ok,
                (_, true) => HealthState::Failsafe,
                (_, false) => HealthState::Starting,
            };
            let link = link_stats(&rx, &ap);
            health.beat_with(now_s + h, state, &[&link], tx.sent(), |m| latency.fill(m))?;
        }
    }
    let last = plant.true_sample();
    let link = link_stats(&rx, &ap);
    health.beat_with(last.t_s, HealthState::Stopping, &[&link], tx.sent(), |m| {
        latency.fill(m)
    })?;
    let c = ap.counts();
    let scan = rx.counts();
    eprintln!(
        "plant-sim: done at t = {:.2} s as a MAVLink vehicle; setpoints {} (refused {}), commands {}, offboard losses {}, frames to another system {}; frames refused {} (bad CRC {}, MAVLink 1 {}, truncated {}, bad signature {}, unknown {})",
        last.t_s,
        c.setpoints,
        c.setpoints_refused,
        c.commands,
        c.offboard_losses,
        c.other_target,
        scan.rejected(),
        scan.bad_crc,
        scan.mavlink1,
        scan.truncated,
        scan.bad_signature,
        scan.unknown_message
    );
    if let Some(lat) = latency.figures() {
        eprintln!(
            "plant-sim: control-loop latency through MAVLink (LOCAL_POSITION_NED sent → the setpoint answering it received): p50 {:.3} ms  p99 {:.3} ms  max {:.3} ms  ({} setpoints)",
            lat.p50, lat.p99, lat.max, lat.commands
        );
    }
    let linger = Instant::now() + Duration::from_secs_f64(args.linger_s.max(0.0));
    while Instant::now() < linger && !stop.is_set() {
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(())
}
