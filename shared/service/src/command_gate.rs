//! What a vehicle (the simulated plant, the MAVLink link) lets through of the commands it
//! receives: one commanding source at a time, and only commands inside its envelope.
//!
//! **Values.** A command with a non-finite value or an unknown mode is refused. A channel
//! beyond [`IMPLAUSIBLE_FACTOR`] × its input bound is refused as well: a controller that obeys
//! its bounds never sends one, and such a value means other units or garbage (`1e6`, `1e300`),
//! which clamping would turn into full speed in an arbitrary direction. Within that, each
//! channel is clamped to `±input_max`, then the step from the last command let through is
//! limited to the rate limit of one control period (`|u_k − u_{k−1}| ≤ rate_max`, the same
//! constraint the NMPC plans with). A zero-velocity `hover` command is exempt from the rate
//! limit: stopping is the safe behaviour. Excesses below [`TOLERANCE`] of a bound (a solver's
//! rounding) are clamped without being counted.
//!
//! **Sources.** Each command names its source ([`VelocityCommand::source`]). The first valid
//! command's source takes control. A command from another source while the one in control is
//! live (its last valid command within `timeout_s`) is refused and counted as *foreign*; once
//! the source in control has been silent longer than `timeout_s` (the vehicle is hovering on
//! its watchdog), the next valid command's source takes over — a restarted controller is a new
//! source and gets control back that way. That is the hand-over, and the only one.

use hexa_msgs::{CommandMode, IMPLAUSIBLE_FACTOR, VelocityCommand};
/// Relative excess over a bound clamped without being counted.
pub const TOLERANCE: f64 = 1e-3;

/// The vehicle's command envelope.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandEnvelope {
    /// `|u_i| ≤ input_max_i`.
    pub input_max: [f64; 4],
    /// `|u_i(k) − u_i(k−1)| ≤ rate_max_i` between consecutive commands.
    pub rate_max: [f64; 4],
}

/// The channels' names, for messages.
const CHANNELS: [&str; 4] = ["u[0] (μ_l)", "u[1] (μ_m)", "u[2] (μ_n)", "u[3] (ω)"];

/// Why a command was not let through.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Refusal {
    /// A value is NaN or infinite, or the mode is unknown.
    Invalid,
    /// A channel is beyond [`IMPLAUSIBLE_FACTOR`] × its bound.
    BeyondEnvelope {
        /// The channel's index.
        channel: usize,
        /// Its value.
        value: f64,
    },
    /// Another source is in control.
    Foreign {
        /// The command's source.
        source: u32,
        /// The source in control.
        in_control: u32,
    },
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Refusal::Invalid => write!(f, "non-finite value or unknown mode"),
            Refusal::BeyondEnvelope { channel, value } => write!(
                f,
                "{} = {value:e} is beyond {IMPLAUSIBLE_FACTOR} × its bound",
                CHANNELS[*channel]
            ),
            Refusal::Foreign { source, in_control } => write!(
                f,
                "source {source:#010x} while {in_control:#010x} is in control"
            ),
        }
    }
}

/// What the gate did with a command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// Let through, as these inputs (bounded).
    Accepted {
        /// The inputs to apply.
        u: [f64; 4],
        /// True when the envelope changed the command.
        clamped: bool,
        /// True when this command's source just took control.
        took_control: bool,
    },
    /// Not let through.
    Refused(Refusal),
}

/// Counters, as the health message carries them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GateCounts {
    /// Commands refused for their values.
    pub refused: u64,
    /// Commands bounded by the envelope.
    pub clamped: u64,
    /// Commands from a source not in control.
    pub foreign: u64,
    /// Distinct sources seen.
    pub sources: u32,
}

/// The gate (see the module doc).
#[derive(Debug, Clone)]
pub struct CommandGate {
    envelope: CommandEnvelope,
    timeout_s: f64,
    in_control: Option<(u32, f64)>,
    last: [f64; 4],
    seen: Vec<u32>,
    last_foreign_s: Option<f64>,
    counts: GateCounts,
}

/// Sources remembered for [`GateCounts::sources`].
const SOURCES_REMEMBERED: usize = 64;

impl CommandGate {
    /// A gate for `envelope` whose source in control loses it after `timeout_s` of silence.
    pub fn new(envelope: CommandEnvelope, timeout_s: f64) -> Self {
        Self {
            envelope,
            timeout_s,
            in_control: None,
            last: [0.0; 4],
            seen: Vec::new(),
            last_foreign_s: None,
            counts: GateCounts::default(),
        }
    }

    /// The counters so far.
    pub fn counts(&self) -> GateCounts {
        self.counts
    }

    /// The source in control, if any.
    pub fn in_control(&self) -> Option<u32> {
        self.in_control.map(|(s, _)| s)
    }

    /// True when a foreign command arrived within `timeout_s` before `now_s` (a second
    /// commander is active).
    pub fn contested(&self, now_s: f64) -> bool {
        self.last_foreign_s
            .is_some_and(|t| now_s - t <= self.timeout_s + 1e-9)
    }

    /// The vehicle applied zero (its watchdog hovers): the next step is limited from there.
    pub fn hovering(&mut self) {
        self.last = [0.0; 4];
    }

    /// Judges `c`, received at `now_s`.
    pub fn offer(&mut self, c: &VelocityCommand, now_s: f64) -> Verdict {
        let mode = match c.mode() {
            Ok(m) if c.is_finite() => m,
            _ => {
                self.counts.refused += 1;
                return Verdict::Refused(Refusal::Invalid);
            }
        };
        let env = self.envelope;
        if let Some(channel) = c.implausible_channel(&env.input_max) {
            self.counts.refused += 1;
            return Verdict::Refused(Refusal::BeyondEnvelope {
                channel,
                value: c.u[channel],
            });
        }
        self.note_source(c.source);
        let took_control = match self.in_control {
            Some((s, _)) if s == c.source => false,
            Some((s, last_s)) if now_s - last_s <= self.timeout_s + 1e-9 => {
                self.counts.foreign += 1;
                self.last_foreign_s = Some(now_s);
                return Verdict::Refused(Refusal::Foreign {
                    source: c.source,
                    in_control: s,
                });
            }
            _ => true,
        };
        self.in_control = Some((c.source, now_s));
        let stop = mode == CommandMode::Hover && c.u.iter().all(|&v| v == 0.0);
        let mut u = c.u;
        let mut clamped = false;
        for i in 0..4 {
            let bound = env.input_max[i];
            let bounded = u[i].clamp(-bound, bound);
            clamped |= (u[i] - bounded).abs() > TOLERANCE * bound;
            u[i] = bounded;
            let rate = env.rate_max[i];
            let step = u[i] - self.last[i];
            if !stop && step.abs() > rate {
                clamped |= step.abs() - rate > TOLERANCE * rate;
                u[i] = self.last[i] + rate.copysign(step);
            }
        }
        self.counts.clamped += u64::from(clamped);
        self.last = u;
        Verdict::Accepted {
            u,
            clamped,
            took_control,
        }
    }

    fn note_source(&mut self, source: u32) {
        if !self.seen.contains(&source) {
            self.counts.sources = self.counts.sources.saturating_add(1);
            if self.seen.len() >= SOURCES_REMEMBERED {
                self.seen.remove(0);
            }
            self.seen.push(source);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ENV: CommandEnvelope = CommandEnvelope {
        input_max: [1.0, 1.0, 1.0, 1.5],
        rate_max: [0.05; 4],
    };

    fn cmd(source: u32, u: [f64; 4]) -> VelocityCommand {
        VelocityCommand {
            stamp_s: 0.0,
            wall_ns: 0,
            seq: 0,
            state_seq: 0,
            state_wall_ns: 0,
            u,
            mode: CommandMode::Tracking.code(),
            source,
        }
    }

    fn accepted(v: Verdict) -> [f64; 4] {
        match v {
            Verdict::Accepted { u, .. } => u,
            Verdict::Refused(r) => panic!("refused: {r}"),
        }
    }

    #[test]
    fn absurd_values_are_refused_and_large_ones_bounded() {
        let mut g = CommandGate::new(ENV, 0.3);
        for v in [1e6, 1e300, -2.5, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                g.offer(&cmd(1, [v, 0.0, 0.0, 0.0]), 0.0),
                Verdict::Refused(_)
            ));
        }
        assert_eq!(g.counts().refused, 5);
        // 1.8 m/s: within 2× the bound, clamped to 1 and rate-limited from rest.
        let u = accepted(g.offer(&cmd(1, [1.8, 0.0, 0.0, 0.0]), 0.0));
        assert_eq!(u[0], 0.05);
        let mut last = u[0];
        for k in 1..40 {
            last = accepted(g.offer(&cmd(1, [1.8, 0.0, 0.0, 0.0]), 0.1 * k as f64))[0];
        }
        assert_eq!(last, 1.0, "never beyond the bound");
        assert_eq!(g.counts().clamped, 40);
    }

    #[test]
    fn a_plan_within_the_envelope_is_let_through_untouched() {
        let mut g = CommandGate::new(ENV, 0.3);
        let mut u = [0.0; 4];
        for k in 0..100 {
            for (i, v) in u.iter_mut().enumerate() {
                *v = (*v + 0.05 * ((k + i) as f64).sin()).clamp(-1.0, 1.0);
            }
            assert_eq!(accepted(g.offer(&cmd(9, u), 0.1 * k as f64)), u);
        }
        assert_eq!(g.counts().clamped, 0);
    }

    #[test]
    fn a_second_source_is_refused_until_the_first_falls_silent() {
        let mut g = CommandGate::new(ENV, 0.3);
        accepted(g.offer(&cmd(1, [0.0; 4]), 0.0));
        assert_eq!(
            g.offer(&cmd(2, [0.05, 0.0, 0.0, 0.0]), 0.05),
            Verdict::Refused(Refusal::Foreign {
                source: 2,
                in_control: 1
            })
        );
        assert!(g.contested(0.1));
        accepted(g.offer(&cmd(1, [0.0; 4]), 0.1));
        // Source 1 silent for longer than the timeout: source 2 takes over.
        let v = g.offer(&cmd(2, [0.0; 4]), 0.5);
        assert!(matches!(
            v,
            Verdict::Accepted {
                took_control: true,
                ..
            }
        ));
        assert_eq!(g.in_control(), Some(2));
        assert!(matches!(
            g.offer(&cmd(1, [0.0; 4]), 0.55),
            Verdict::Refused(Refusal::Foreign { .. })
        ));
        let c = g.counts();
        assert_eq!((c.foreign, c.sources), (2, 2));
    }

    #[test]
    fn hover_stops_at_once() {
        let mut g = CommandGate::new(ENV, 0.3);
        let mut u = [0.0; 4];
        for k in 0..30 {
            u[0] = (u[0] + 0.05f64).min(1.0);
            accepted(g.offer(&cmd(1, u), 0.1 * k as f64));
        }
        let mut hover = cmd(1, [0.0; 4]);
        hover.mode = CommandMode::Hover.code();
        assert_eq!(accepted(g.offer(&hover, 3.0)), [0.0; 4]);
    }
}
