//! A controller in another process, flown in the lockstep loop in place of hexa's NMPC: it
//! reads one JSON object per line on its stdin and answers one per line on its stdout.
//!
//! The first line is the setup, `{"model": <model file>, "settings": <NMPC settings>,
//! "obstacle_slots": M}`, answered by `{"ready": true, ...}`. Then each tick sends
//! `{"t", "x": [8], "u_prev": [4], "reference": [[x, y, z, ψ]; N], "obstacles": [...]}` and
//! reads `{"u": [4], "status", "cost", "solve_time_s", "iterations", "max_slack",
//! "min_clearance"}`; `{"error": "..."}` ends the run with that message. The command is checked
//! here (finite, within the input bounds) before it reaches the plant, as hexa's own is.
//!
//! The IPOPT reference (`services/ipopt-reference/ipopt_reference.py`) speaks this protocol.

use crate::SimError;
use crate::closed_loop::{LoopController, reference_window};
use hexa_model::{Input, ModelFile, State};
use hexa_nmpc::{
    CommandMode, NmpcSettings, ObstacleEstimate, Pose, Telemetry, TickError, TickOutcome,
    TickResult,
};
use hexa_scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::io::{BufRead, BufReader, Write};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

/// How long a peer that stopped answering is given to exit before it is killed.
pub const EXIT_GRACE: std::time::Duration = std::time::Duration::from_secs(2);

/// A controller process and the scenario whose reference it is given.
pub struct ExternalController {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
    scenario: Scenario,
    settings: NmpcSettings,
    reference: Vec<Pose>,
    line: String,
    name: String,
    /// What the process announced in its `ready` line.
    pub banner: serde_json::Value,
}

#[derive(Serialize)]
struct Setup<'a> {
    model: ModelFile,
    settings: &'a NmpcSettings,
    obstacle_slots: usize,
}

#[derive(Serialize)]
struct TickRequest<'a> {
    t: f64,
    x: [f64; 8],
    u_prev: [f64; 4],
    reference: &'a [[f64; 4]],
    obstacles: &'a [ObstacleEstimate],
}

#[derive(Deserialize)]
struct TickReply {
    u: Option<[f64; 4]>,
    status: Option<String>,
    #[serde(default)]
    cost: f64,
    #[serde(default)]
    solve_time_s: f64,
    #[serde(default)]
    iterations: u32,
    #[serde(default)]
    max_slack: f64,
    min_clearance: Option<f64>,
    error: Option<String>,
}

impl ExternalController {
    /// Starts `command` (called `name` in messages) and sends it the scenario's controller
    /// model and NMPC settings, with `obstacle_slots` obstacles per tick at most.
    pub fn spawn(
        name: &str,
        mut command: Command,
        scenario: &Scenario,
        obstacle_slots: usize,
    ) -> Result<Self, SimError> {
        let what = name.to_string();
        let mut child = command
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .map_err(|e| SimError::External(format!("cannot start {what}: {e}")))?;
        let (Some(stdin), Some(stdout)) = (child.stdin.take(), child.stdout.take()) else {
            return Err(SimError::External(format!("{what}: no pipes")));
        };
        let settings = scenario.spec.controller.nmpc.clone();
        let mut me = Self {
            child,
            stdin,
            stdout: BufReader::new(stdout),
            scenario: scenario.clone(),
            settings,
            reference: Vec::new(),
            line: String::new(),
            banner: serde_json::Value::Null,
            name: what.clone(),
        };
        let settings = me.settings.clone();
        let setup = Setup {
            model: ModelFile::from_model(&scenario.controller_model),
            settings: &settings,
            obstacle_slots,
        };
        let reply: serde_json::Value = me.exchange(&setup)?;
        if let Some(e) = reply.get("error") {
            return Err(SimError::External(format!("{what} refused its setup: {e}")));
        }
        if reply.get("ready") != Some(&serde_json::Value::Bool(true)) {
            return Err(SimError::External(format!(
                "{what}: expected a ready line, got {reply}"
            )));
        }
        me.banner = reply;
        Ok(me)
    }

    /// Sends one line and reads the answer.
    fn exchange<T: serde::de::DeserializeOwned>(
        &mut self,
        request: &impl Serialize,
    ) -> Result<T, SimError> {
        let mut text = serde_json::to_string(request)
            .map_err(|e| SimError::External(format!("encoding a request: {e}")))?;
        text.push('\n');
        if let Err(e) = self.stdin.write_all(text.as_bytes()) {
            return Err(self.died(format!("writing to it: {e}")));
        }
        let _ = self.stdin.flush();
        self.line.clear();
        match self.stdout.read_line(&mut self.line) {
            Ok(0) => Err(self.died("it closed its output".into())),
            Ok(_) => serde_json::from_str(&self.line).map_err(|e| {
                SimError::External(format!(
                    "{}: its answer is not the protocol's: {e}: {}",
                    self.name,
                    self.line.trim()
                ))
            }),
            Err(e) => Err(self.died(format!("reading from it: {e}"))),
        }
    }

    /// The error for a process that stopped answering, with its exit status: it is given
    /// [`EXIT_GRACE`] to exit, then killed (a peer that closed its pipes but hangs on).
    fn died(&mut self, what: String) -> SimError {
        let deadline = std::time::Instant::now() + EXIT_GRACE;
        let status = loop {
            match self.child.try_wait() {
                Ok(Some(s)) => break s.to_string(),
                Ok(None) if std::time::Instant::now() < deadline => {
                    std::thread::sleep(std::time::Duration::from_millis(10));
                }
                Ok(None) => {
                    let _ = self.child.kill();
                    let _ = self.child.wait();
                    break format!("still running after {EXIT_GRACE:?}: killed");
                }
                Err(e) => break e.to_string(),
            }
        };
        SimError::External(format!("{}: {what} ({status})", self.name))
    }
}

impl Drop for ExternalController {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl LoopController for ExternalController {
    fn tick(
        &mut self,
        t: f64,
        measured: State,
        last_command: Input,
        obstacles: &[ObstacleEstimate],
    ) -> Result<Result<TickResult, TickError>, SimError> {
        if measured.iter().any(|v| !v.is_finite()) {
            return Ok(Err(TickError::NonFiniteState));
        }
        let (n, ts) = (self.settings.horizon, self.settings.sample_time_s);
        let mut reference = std::mem::take(&mut self.reference);
        reference_window(&self.scenario, t, ts, n, &mut reference);
        let poses: Vec<[f64; 4]> = reference.iter().map(|p| (*p).into()).collect();
        self.reference = reference;
        let reply: TickReply = self.exchange(&TickRequest {
            t,
            x: measured.into(),
            u_prev: last_command.into(),
            reference: &poses,
            obstacles,
        })?;
        if let Some(e) = reply.error {
            return Err(SimError::External(format!("{}: {e}", self.name)));
        }
        let (Some(u), Some(status)) = (reply.u, reply.status) else {
            return Err(SimError::External(format!(
                "{}: an answer without u or status",
                self.name
            )));
        };
        let max = self.settings.input_max;
        if !u
            .iter()
            .zip(max)
            .all(|(v, m)| v.is_finite() && v.abs() <= m + 1e-9)
        {
            return Err(SimError::External(format!(
                "{}: command {u:?} is not finite or beyond the bounds {max:?}",
                self.name
            )));
        }
        let outcome = match status.as_str() {
            "converged" => TickOutcome::Converged,
            "iteration-limit" => TickOutcome::IterationLimit,
            _ => TickOutcome::SolverFailure,
        };
        let mut telemetry = Telemetry::without_solve(outcome, CommandMode::Tracking);
        telemetry.solve_time_s = reply.solve_time_s;
        telemetry.sqp_iterations = reply.iterations;
        telemetry.cost = reply.cost;
        telemetry.max_slack = reply.max_slack.max(0.0);
        telemetry.min_predicted_clearance = reply.min_clearance.unwrap_or(f64::INFINITY);
        telemetry.obstacles_considered = obstacles.len().min(u32::MAX as usize) as u32;
        Ok(Ok(TickResult {
            command: Input::from(u),
            telemetry,
        }))
    }
}
