//! The `hexa` command as a library: each subcommand is a module with a `run` taking its
//! parsed arguments, so tests drive them in-process.
//!
//! * `hexa run SCENARIO [--clock realtime|lockstep]` — the four services as processes;
//! * `hexa sim SCENARIO [--json FILE] [--out DIR]` — the closed loop in one process, lockstep
//!   clock, optionally logged to MCAP like a service run;
//! * `hexa report LOG`, `hexa compare LOG…`, `hexa export LOG --csv DIR` — figures, metrics,
//!   comparisons and CSV from MCAP logs;
//! * `hexa solve PROBLEM.json` — one OCP solved to convergence, printed as JSON;
//! * `hexa scenario random --seed S …` — write a random scenario;
//! * `hexa bench-control --seeds A..B …` — fly many random scenarios, print the distribution;
//! * `hexa bus echo|burst|router|nodes` — look at and exercise the transport;
//! * `hexa sysid DATA --method dmdc|el|both` — identify models from a log or CSV, validate;
//! * `hexa bench-transport` — one-way latency between processes per transport;
//! * `hexa bench-fleet` — a fleet's solve time, CPU, bus traffic and latency against its size;
//! * `hexa vehicle --scenario S --vehicle ID --log L` — one fleet vehicle's services,
//!   supervised (what a vehicle's container runs);
//! * `hexa deploy fleet|up` — write a fleet's deployment files; bring a compose deployment up
//!   under a supervisor that restarts what `docker kill` stopped.

#![warn(missing_docs)]

pub mod bench_control;
pub mod bench_fleet;
pub mod bench_link;
pub mod bench_live;
pub mod bench_solve;
pub mod bench_transport;
pub mod bus_cmd;
pub mod cli;
pub mod cpu_latency;
pub mod deploy_cmd;
pub mod deploy_up;
pub mod fleet_summary;
pub mod launch;
pub mod live_client;
pub mod log_cmd;
pub mod pause_probe;
pub mod procs;
pub mod raw_transport;
pub mod reference;
pub mod report_cmd;
pub mod router_audit;
pub mod run_cmd;
pub mod run_fleet;
pub mod run_progress;
pub mod scenario_cmd;
pub mod sim_cmd;
pub mod sim_log;
pub mod solve_cmd;
pub mod solve_instances;
pub mod sysid_cmd;
pub mod topology;
pub mod vehicle_cmd;
