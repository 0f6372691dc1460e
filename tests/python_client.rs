//! The Python client (`clients/python`, issue 19) against the Rust side.
//!
//! * The codec: golden vectors from `hexa_msgs::encode`
//!   (`clients/python/tests/golden_vectors.json`, which this test checks and, with
//!   `HEXA_BLESS=1`, rewrites) decode in Python to the same fields and re-encode to the same
//!   bytes; thousands of corrupted payloads get the same verdict from both decoders
//!   (`tests/python/client_crosscheck.py`); messages and bad payloads made in Python are
//!   decoded (or refused with the same error kind) by `hexa_msgs::decode`; the version, tags,
//!   code tables, topic keys and vehicle-id rule agree; the examples in `docs/wire-format.md`
//!   are what the encoder writes.
//! * The package: installed with pip from a copy of `clients/python` (no network once the
//!   `setuptools` wheel and `eclipse-zenoh` are cached under `target/python`), and its unit
//!   tests pass.
//! * A running stack over Zenoh (a router, controller, logger and plant-sim as clients, no
//!   obstacle-gen): `clients/python/examples/print_state.py` receives every state in order, the
//!   same messages the logger logged; `examples/obstacle_source.py` puts a sphere on the
//!   reference path and the controller avoids it (0 violations on the true trajectory); bad
//!   payloads published from Python (`tests/python/client_bad_payloads.py`) are each counted as
//!   malformed by every service subscribed to their topic.

use hexa_bus::VehicleId;
use hexa_msgs::topic::check_name;
use hexa_msgs::{
    CommandMode, ControllerTelemetry, DecodeError, Health, HealthState, Message, Obstacle,
    ObstacleSet, Plan, SCHEMA_VERSION, ServiceKind, SolveOutcome, StateSource, Topic, TopicName,
    TopicVisitor, VehicleMode, VehicleState, VelocityCommand, decode, encode,
};
use hexa_scenario::{Motion, ObstacleSpec, Scenario};
use hexa_tests::observe::{Observer, zenoh_peer};
use hexa_tests::python::PythonEnv;
use hexa_tests::stack::{clearance, root, tmp_dir};
use hexa_tests::{Proc, free_port, hexa, unique};
use serde_json::{Value, json};
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

/// The Python binding of the Zenoh the Rust side links (zenoh 1.10.2 in Cargo.lock).
const ZENOH: &str = "eclipse-zenoh==1.10.2";
/// The client's build backend (its pyproject's `build-system`), kept as a wheel so the install
/// runs with `--no-index`.
const SETUPTOOLS: &str = "setuptools==80.9.0";

const GUARD: Duration = Duration::from_secs(120);

/// One flight at a time on the machine's two cores.
static FLIGHT: Mutex<()> = Mutex::new(());

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn unhex(s: &str) -> Vec<u8> {
    assert!(s.len().is_multiple_of(2), "odd hex length");
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).expect("hex"))
        .collect()
}

// --- the Python environment -----------------------------------------------------------------

/// `PYTHONPATH` for the installed client and eclipse-zenoh.
fn client_path() -> &'static OsString {
    static PATH: OnceLock<OsString> = OnceLock::new();
    PATH.get_or_init(|| {
        let zenoh = PythonEnv::for_tests_with(&[ZENOH]);
        let parent = zenoh.site().parent().expect("target/python").to_path_buf();
        let wheels = cached(
            &parent,
            &format!(
                "wheels-{:016x}",
                hexa::reference::fnv1a(SETUPTOOLS.as_bytes())
            ),
            |staging| {
                pip(&[
                    "download".into(),
                    "--no-deps".into(),
                    "--dest".into(),
                    staging.into(),
                    SETUPTOOLS.into(),
                ])
            },
        );
        let source = root().join("clients/python");
        let installed = cached(
            &parent,
            &format!("hexa-client-{:016x}", source_hash(&source)),
            |staging| {
                // pip builds in the source tree: build from a copy, never in the repository.
                let copy = staging.with_extension("src");
                let _ = std::fs::remove_dir_all(&copy);
                for part in ["pyproject.toml", "README.md", "src"] {
                    copy_tree(&source.join(part), &copy.join(part));
                }
                pip(&[
                    "install".into(),
                    "--no-deps".into(),
                    "--no-index".into(),
                    "--find-links".into(),
                    wheels.clone().into(),
                    "--target".into(),
                    staging.into(),
                    copy.clone().into(),
                ]);
                let _ = std::fs::remove_dir_all(&copy);
            },
        );
        std::env::join_paths([installed, zenoh.site().to_path_buf()]).expect("PYTHONPATH")
    })
}

/// `parent/name`, made by `make` in a staging folder and renamed into place on first use.
fn cached(parent: &Path, name: &str, make: impl FnOnce(&Path)) -> PathBuf {
    let dir = parent.join(name);
    if dir.join(".complete").exists() {
        return dir;
    }
    static N: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let staging = parent.join(format!(".{name}.{}.{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&staging);
    std::fs::create_dir_all(&staging).expect("staging dir");
    make(&staging);
    std::fs::write(staging.join(".complete"), name).expect("marker");
    if std::fs::rename(&staging, &dir).is_err() {
        // Another test process made it first.
        let _ = std::fs::remove_dir_all(&staging);
        assert!(
            dir.join(".complete").exists(),
            "{} is incomplete",
            dir.display()
        );
    }
    dir
}

fn pip(args: &[OsString]) {
    let out = Command::new("python3")
        .args(["-m", "pip"])
        .arg(&args[0])
        .args(["--quiet", "--disable-pip-version-check", "--no-input"])
        .args(&args[1..])
        .output()
        .expect("python3 -m pip");
    assert!(
        out.status.success(),
        "pip {:?} failed (the first run needs PyPI for {SETUPTOOLS} and {ZENOH}):\n{}",
        args,
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A hash of what the package installs from (so an edit reinstalls it).
fn source_hash(dir: &Path) -> u64 {
    let mut files = Vec::new();
    for part in ["pyproject.toml", "README.md", "src"] {
        list_files(&dir.join(part), &mut files);
    }
    files.sort();
    let mut all = Vec::new();
    for f in files {
        all.extend(
            f.strip_prefix(dir)
                .expect("inside")
                .to_string_lossy()
                .bytes(),
        );
        all.push(0);
        all.extend(std::fs::read(&f).expect("read source"));
        all.push(0);
    }
    hexa::reference::fnv1a(&all)
}

fn skipped(p: &Path) -> bool {
    p.file_name()
        .is_some_and(|n| n == "__pycache__" || n.to_string_lossy().ends_with(".egg-info"))
}

fn list_files(p: &Path, out: &mut Vec<PathBuf>) {
    if skipped(p) {
        return;
    }
    if p.is_dir() {
        for e in std::fs::read_dir(p).expect("read dir") {
            list_files(&e.expect("entry").path(), out);
        }
    } else if p.is_file() {
        out.push(p.to_path_buf());
    }
}

fn copy_tree(from: &Path, to: &Path) {
    if skipped(from) {
        return;
    }
    if from.is_dir() {
        std::fs::create_dir_all(to).expect("mkdir");
        for e in std::fs::read_dir(from).expect("read dir") {
            let e = e.expect("entry");
            copy_tree(&e.path(), &to.join(e.file_name()));
        }
    } else {
        if let Some(parent) = to.parent() {
            std::fs::create_dir_all(parent).expect("mkdir");
        }
        std::fs::copy(from, to).expect("copy");
    }
}

/// `python3 ARGS…` with the client importable.
fn python(args: &[&std::ffi::OsStr]) -> Command {
    let mut c = Command::new("python3");
    c.args(args)
        .env("PYTHONPATH", client_path())
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .env("PYTHONUNBUFFERED", "1");
    c
}

/// A long-running Python script as a [`Proc`] (stdout read line by line).
fn python_proc(name: &str, script: &Path, args: &[String]) -> Proc {
    let path = client_path().to_str().expect("a UTF-8 PYTHONPATH");
    let mut argv = vec![
        format!("PYTHONPATH={path}"),
        "PYTHONDONTWRITEBYTECODE=1".into(),
        "PYTHONUNBUFFERED=1".into(),
        "python3".into(),
        script.display().to_string(),
    ];
    argv.extend(args.iter().cloned());
    Proc::spawn_exe(Path::new("env"), name, &argv).expect("spawn python3")
}

fn example(name: &str) -> PathBuf {
    root().join("clients/python/examples").join(name)
}

fn script(name: &str) -> PathBuf {
    root().join("tests/python").join(name)
}

// --- golden vectors -------------------------------------------------------------------------

const WALL: u64 = 1_700_000_000_123_456_789;

fn obstacle(id: u32, position: [f64; 3], velocity: [f64; 3], radius: f64) -> Obstacle {
    Obstacle {
        id,
        reserved: 0,
        position,
        velocity,
        radius,
    }
}

fn telemetry() -> ControllerTelemetry {
    ControllerTelemetry {
        stamp_s: 12.3,
        wall_ns: WALL,
        seq: 121,
        state_seq: 123,
        solve_time_s: 0.0021,
        cost: 3.25,
        max_slack: 0.0,
        constraint_violation: 1e-9,
        min_predicted_clearance: 1e6,
        primal_residual: 2e-5,
        dual_residual: 3e-4,
        obstacle_age_s: 0.1,
        margin_m: 0.05,
        outcome: SolveOutcome::IterationLimit.code(),
        mode: CommandMode::Tracking.code(),
        sqp_iterations: 2,
        qp_iterations: 21,
        qp_failures: 0,
        obstacles_considered: 3,
        degraded: 0,
        sides_tried: 1,
        side_switched: 1,
        dead_time_samples: 2,
    }
}

fn health() -> Health {
    let mut h = Health::new(ServiceKind::Controller, HealthState::Ok, 4242, 12.0);
    h.wall_ns = WALL;
    h.seq = 12;
    h.received = 1230;
    h.malformed = 4;
    h.gaps = 1;
    h.published = 120;
    h
}

fn plan(points: usize) -> Plan {
    let positions: Vec<[f64; 3]> = (0..points)
        .map(|k| {
            let k = k as f64;
            [4.18 + 0.1 * k, 1.88 - 0.05 * k, 3.97 + 0.2 * k]
        })
        .collect();
    let mut p = Plan::new(12.3, 121, 123, 0.1, 0.25, &positions).expect("within capacity");
    p.wall_ns = WALL;
    p
}

fn set(obstacles: &[Obstacle]) -> ObstacleSet {
    let mut s = ObstacleSet::from_slice(12.3, 9, obstacles).expect("within capacity");
    s.wall_ns = WALL;
    s
}

fn vector<T: Message>(name: &str, m: &T) -> Value {
    json!({
        "name": name,
        "type": T::NAME,
        "hex": hex(&encode(m)),
        "fields": serde_json::to_value(m).expect("json"),
    })
}

/// Messages of every type, typical and at the edges of their fields' domains.
fn golden() -> Vec<Value> {
    let x = [4.18, 1.88, 3.97, 1.05, 0.1, -0.2, 0.3, -0.04];
    let state = VehicleState {
        stamp_s: 12.3,
        wall_ns: WALL,
        seq: 123,
        x,
        source: StateSource::Measured.code(),
        reserved: 0,
    };
    let edges = VehicleState {
        stamp_s: -0.0,
        wall_ns: u64::MAX,
        seq: 1 << 63,
        x: [
            f64::MIN_POSITIVE / 2.0, // subnormal
            f64::MAX,
            -1e300,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            -0.0,
            f64::EPSILON,
        ],
        source: StateSource::Estimated.code(),
        reserved: u32::MAX,
    };
    let command = VelocityCommand {
        stamp_s: 12.3,
        wall_ns: WALL + 1,
        seq: 122,
        state_seq: 123,
        state_wall_ns: WALL,
        u: [0.5, -0.25, 0.125, 1.5],
        mode: CommandMode::Tracking.code(),
        source: 0,
    };
    let hover = VelocityCommand {
        seq: 127,
        state_seq: 16_383,
        state_wall_ns: 16_384,
        u: [0.0; 4],
        mode: CommandMode::Hover.code(),
        ..command
    };
    let full: Vec<Obstacle> = (0..hexa_msgs::OBSTACLE_CAPACITY as u32)
        .map(|i| obstacle(i, [f64::from(i), -f64::from(i), 7.0], [0.0, 0.1, 0.0], 0.05))
        .collect();
    let mut limits = telemetry();
    limits.outcome = SolveOutcome::StateRefused.code();
    limits.mode = CommandMode::Fallback.code();
    limits.sqp_iterations = u32::MAX;
    limits.qp_iterations = 128;
    limits.min_predicted_clearance = f64::INFINITY;
    let mut vehicle = health();
    vehicle.service = ServiceKind::VehicleLink.code();
    vehicle.state = HealthState::Degraded.code();
    vehicle.vehicle_mode = VehicleMode::Offboard.code();
    vehicle.vehicle_armed = 1;
    vehicle.loop_latency_samples = 118;
    vehicle.loop_latency_p50_ms = 1.3;
    vehicle.loop_latency_p99_ms = 9.25;
    vehicle.loop_latency_max_ms = 38.0;
    vehicle.loop_latency_mean_ms = 2.1;
    vec![
        vector("state", &state),
        vector("state-edges", &edges),
        vector("command", &command),
        vector("command-hover", &hover),
        vector("obstacles-empty", &set(&[])),
        vector(
            "obstacles-two",
            &set(&[
                obstacle(1, [7.98, 1.85, 7.33], [0.0; 3], 0.3),
                obstacle(2, [-4.2, 7.0, 7.2], [0.2, 0.0, -0.1], 0.15),
            ]),
        ),
        vector("obstacles-full", &set(&full)),
        vector("telemetry", &telemetry()),
        vector("telemetry-limits", &limits),
        vector("health", &health()),
        vector("health-vehicle", &vehicle),
        vector("plan-empty", &plan(0)),
        vector("plan-horizon", &plan(21)),
        vector("plan-full", &plan(hexa_msgs::PLAN_CAPACITY)),
    ]
}

/// The message type name and tag of every topic's message, as the Rust side has them.
struct NameAndTag;
impl TopicVisitor for NameAndTag {
    type Output = (&'static str, u8);
    fn visit<T: Message>(self, _: Topic<T>) -> Self::Output {
        (T::NAME, T::TAG)
    }
}

fn rust_tags() -> serde_json::Map<String, Value> {
    TopicName::ALL
        .into_iter()
        .map(|t| t.visit(NameAndTag))
        .map(|(name, tag)| (name.to_string(), json!(tag)))
        .collect()
}

/// Decodes bytes as a message type and gives its re-encoding and serde JSON.
struct Decode<'a>(&'a [u8]);
impl TopicVisitor for Decode<'_> {
    type Output = Result<(Vec<u8>, Value), DecodeError>;
    fn visit<T: Message>(self, _: Topic<T>) -> Self::Output {
        let m = decode::<T>(self.0)?;
        Ok((encode(&m), serde_json::to_value(m).expect("json")))
    }
}

fn rust_decode(ty: &str, bytes: &[u8]) -> Result<(Vec<u8>, Value), DecodeError> {
    let topic = TopicName::ALL
        .into_iter()
        .find(|t| t.visit(NameAndTag).0 == ty)
        .unwrap_or_else(|| panic!("no message type {ty}"));
    topic.visit(Decode(bytes))
}

fn kind(e: &DecodeError) -> &'static str {
    match e {
        DecodeError::Version { .. } => "version",
        DecodeError::Tag { .. } => "tag",
        DecodeError::Malformed(_) => "malformed",
        DecodeError::Trailing(_) => "trailing",
        DecodeError::Invalid(_) => "invalid",
    }
}

/// ("ok", re-encoding) or (the error kind, none).
fn verdict(ty: &str, bytes: &[u8]) -> (String, Option<String>) {
    match rust_decode(ty, bytes) {
        Ok((b, _)) => ("ok".into(), Some(hex(&b))),
        Err(e) => (kind(&e).into(), None),
    }
}

fn golden_file() -> Value {
    json!({
        "schema_version": SCHEMA_VERSION,
        "tags": rust_tags(),
        "vectors": golden(),
    })
}

#[test]
fn golden_vectors_file_is_what_the_rust_encoder_writes() {
    let path = root().join("clients/python/tests/golden_vectors.json");
    let want = golden_file();
    if std::env::var_os("HEXA_BLESS").is_some() {
        let text = serde_json::to_string_pretty(&want).expect("json") + "\n";
        std::fs::write(&path, text).expect("write the golden vectors");
        eprintln!("wrote {}", path.display());
        return;
    }
    let text = std::fs::read_to_string(&path).expect("the golden vectors file");
    let have: Value = serde_json::from_str(&text).expect("golden JSON");
    assert!(
        have == want,
        "{} is not what hexa_msgs::encode writes now (the wire format changed?): check the \
         Python client against the change, then rewrite the file with \
         `HEXA_BLESS=1 cargo test --release -p hexa-tests --test python_client golden`",
        path.display()
    );
}

/// A deterministic stream of numbers (xorshift64*).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// Corruptions of a valid payload: truncations, trailing bytes, other versions and tags
/// (non-minimal varints among them), flipped and random bytes.
fn corruptions(good: &[u8], rng: &mut Rng) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    for n in 0..good.len() {
        if n < 48 || n.is_multiple_of(11) || n + 3 > good.len() {
            out.push(good[..n].to_vec());
        }
    }
    for extra in [&[0u8][..], &[0xff, 0xff, 0xff]] {
        out.push([good, extra].concat());
    }
    let body = &good[2..];
    for version in [
        &[0x04][..],
        &[0x06],
        &[0x85, 0x00],             // 5, non-minimal: accepted
        &[0x85, 0x80, 0x00],       // 5 in three bytes: accepted
        &[0x85, 0x80, 0x80, 0x00], // four bytes: too long for a u16
        &[0xff, 0xff, 0x03],       // 65535
        &[0xff, 0xff, 0x04],       // overflows a u16
    ] {
        out.push([version, &good[1..2], body].concat());
    }
    for tag in [0u8, 1, 2, 3, 4, 5, 6, 7, 128, 255] {
        out.push([&good[..1], &[tag], body].concat());
    }
    for _ in 0..40 {
        let mut b = good.to_vec();
        let i = rng.below(b.len());
        b[i] = if rng.next().is_multiple_of(2) {
            b[i] ^ (1 << rng.below(8))
        } else {
            rng.next() as u8
        };
        out.push(b);
    }
    for _ in 0..5 {
        let n = rng.below(good.len() + 8);
        out.push((0..n).map(|_| rng.next() as u8).collect());
    }
    out
}

/// Well-formed postcard each decoder must refuse for the message's own rules.
fn invalid_payloads() -> Vec<(&'static str, Vec<u8>)> {
    #[derive(serde::Serialize)]
    struct SetWire {
        stamp_s: f64,
        wall_ns: u64,
        seq: u64,
        obstacles: Vec<Obstacle>,
    }
    let over = SetWire {
        stamp_s: 0.0,
        wall_ns: WALL,
        seq: 0,
        obstacles: vec![obstacle(1, [0.0, 0.0, 7.0], [0.0; 3], 0.1); 65],
    };
    let over_set = postcard::to_allocvec(&(SCHEMA_VERSION, ObstacleSet::TAG, over)).expect("enc");
    let mut state = VehicleState::new(0.0, 0, [0.0; 8], StateSource::Measured);
    state.source = 3;
    let command = VelocityCommand {
        stamp_s: 0.0,
        wall_ns: 0,
        seq: 0,
        state_seq: 0,
        state_wall_ns: 0,
        u: [0.0; 4],
        mode: 3,
        source: 0,
    };
    let mut outcome = telemetry();
    outcome.outcome = 5;
    let mut mode = telemetry();
    mode.mode = 3;
    let mut service = health();
    service.service = 99;
    let mut hstate = health();
    hstate.state = 5;
    let mut vmode = health();
    vmode.vehicle_mode = 9;
    let mut armed = health();
    armed.vehicle_armed = 2;
    let mut dt = plan(3);
    dt.dt_s = f64::NAN;
    let mut radius = plan(3);
    radius.radius_m = -0.5;
    let mut point = plan(3);
    point.positions[2][1] = f64::INFINITY;
    let nan_trailing = [encode(&dt), vec![0]].concat();
    vec![
        ("state", encode(&state)),
        ("command", encode(&command)),
        ("obstacles", over_set),
        ("telemetry", encode(&outcome)),
        ("telemetry", encode(&mode)),
        ("health", encode(&service)),
        ("health", encode(&hstate)),
        ("health", encode(&vmode)),
        ("health", encode(&armed)),
        ("plan", encode(&dt)),
        ("plan", encode(&radius)),
        ("plan", encode(&point)),
        ("plan", nan_trailing),
    ]
}

/// Every valid code of an enumeration (of the first 1024) with its name in hexa's JSON.
fn code_table<E: serde::Serialize>(
    from_code: impl Fn(u32) -> Result<E, hexa_msgs::UnknownCode>,
) -> Value {
    let table: serde_json::Map<String, Value> = (0..1024)
        .filter_map(|c| from_code(c).ok().map(|e| (c.to_string(), json!(e))))
        .collect();
    Value::Object(table)
}

const NAMES: &[&str] = &[
    "hexa1",
    "v-7",
    "V_7-x",
    "-",
    "_",
    "",
    "a/b",
    "a*",
    "a b",
    "é",
    "hexa1\n",
    "a.b",
    "0123456789abcdef0123456789abcdef",
    "0123456789abcdef0123456789abcdef0",
];

fn run_crosscheck(input: &Value) -> Value {
    let dir = tmp_dir("pycross");
    let (inp, out) = (dir.join("in.json"), dir.join("out.json"));
    std::fs::write(&inp, serde_json::to_vec(input).expect("json")).expect("write");
    let run = python(&[
        script("client_crosscheck.py").as_os_str(),
        inp.as_os_str(),
        out.as_os_str(),
    ])
    .output()
    .expect("python3");
    assert!(
        run.status.success(),
        "client_crosscheck.py failed:\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let v = serde_json::from_slice(&std::fs::read(&out).expect("its output")).expect("JSON");
    let _ = std::fs::remove_dir_all(&dir);
    v
}

#[test]
fn rust_and_python_agree_on_every_message_and_every_bad_payload() {
    let vectors = golden();
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut payloads = Vec::new();
    for v in &vectors {
        let ty = v["type"].as_str().expect("type");
        for b in corruptions(&unhex(v["hex"].as_str().expect("hex")), &mut rng) {
            payloads.push((ty.to_string(), b));
        }
    }
    for (ty, b) in invalid_payloads() {
        payloads.push((ty.to_string(), b));
    }
    let vehicle = VehicleId::new("v-7").expect("id");
    let input = json!({
        "vectors": vectors,
        "payloads": payloads
            .iter()
            .map(|(ty, b)| json!({"type": ty, "hex": hex(b)}))
            .collect::<Vec<_>>(),
        "topics": TopicName::ALL.map(|t| t.as_str()),
        "vehicle": vehicle.as_str(),
        "names": NAMES,
        "seed": 19,
    });
    let out = run_crosscheck(&input);

    // The frame and the vocabulary.
    assert_eq!(
        out["schema_version"],
        json!(SCHEMA_VERSION),
        "schema version"
    );
    assert_eq!(out["tags"], Value::Object(rust_tags()), "message tags");
    for (t, py) in TopicName::ALL
        .iter()
        .zip(out["topics"].as_array().expect("topics"))
    {
        assert_eq!(py["key"], json!(t.key(&vehicle)), "key of {t}");
        assert_eq!(
            py["message"],
            json!(t.visit(NameAndTag).0),
            "message type of {t}"
        );
    }
    for (name, py) in NAMES.iter().zip(out["names"].as_array().expect("names")) {
        assert_eq!(py, &json!(check_name(name).is_ok()), "vehicle id {name:?}");
    }
    let codes = json!({
        "StateSource": code_table(StateSource::from_code),
        "CommandMode": code_table(CommandMode::from_code),
        "SolveOutcome": code_table(SolveOutcome::from_code),
        "ServiceKind": code_table(ServiceKind::from_code),
        "HealthState": code_table(HealthState::from_code),
        "VehicleMode": code_table(VehicleMode::from_code),
    });
    assert_eq!(out["codes"], codes, "the code tables (values and names)");

    // Rust-encoded messages: same fields in Python, same bytes back, also from the JSON alone.
    for (v, py) in vectors
        .iter()
        .zip(out["vectors"].as_array().expect("vectors"))
    {
        let name = &v["name"];
        assert_eq!(py["name"], *name);
        assert_eq!(py["fields_match"], json!(true), "{name}: {py}");
        assert_eq!(
            py["reencoded"], v["hex"],
            "{name}: Python re-encodes other bytes"
        );
        if !py["from_fields"].is_null() {
            assert_eq!(py["from_fields"], v["hex"], "{name}: from its JSON fields");
        }
    }

    // Every corrupted or hand-made payload: the same verdict from both decoders.
    let py_verdicts = out["payloads"].as_array().expect("payloads");
    assert_eq!(py_verdicts.len(), payloads.len());
    let mut by_kind = std::collections::BTreeMap::<String, usize>::new();
    for ((ty, b), py) in payloads.iter().zip(py_verdicts) {
        let (k, re) = verdict(ty, b);
        assert_eq!(
            (py["kind"].as_str(), py["reencoded"].as_str()),
            (Some(k.as_str()), re.as_deref()),
            "{ty} payload {}: Rust says {k}, Python {py}",
            hex(b)
        );
        *by_kind.entry(k).or_default() += 1;
    }
    for k in ["ok", "version", "tag", "malformed", "trailing", "invalid"] {
        assert!(
            by_kind.get(k).is_some_and(|n| *n > 0),
            "no {k} case: {by_kind:?}"
        );
    }

    // Messages Python encoded: Rust decodes them to the same fields, and writes the same bytes.
    let py_msgs = out["python_messages"].as_array().expect("python messages");
    assert!(py_msgs.len() >= 600);
    for m in py_msgs {
        let ty = m["type"].as_str().expect("type");
        let bytes = unhex(m["hex"].as_str().expect("hex"));
        let (re, fields) = rust_decode(ty, &bytes)
            .unwrap_or_else(|e| panic!("Rust refuses a Python {ty}: {e} ({})", hex(&bytes)));
        assert_eq!(re, bytes, "{ty}: Rust re-encodes other bytes");
        assert_eq!(fields, m["fields"], "{ty}: other fields");
    }
    // Bad payloads Python made: Rust refuses each with the error kind Python's decoder gave.
    let py_bad = out["python_bad"].as_array().expect("python bad payloads");
    for b in py_bad {
        let ty = b["type"].as_str().expect("type");
        let (k, _) = verdict(ty, &unhex(b["hex"].as_str().expect("hex")));
        assert_eq!(json!(k), b["kind"], "{ty}: {}", b["what"]);
    }
    eprintln!(
        "FIGURE python-codec: {} golden vectors, {} payloads with the same verdict {by_kind:?}, \
         {} Python messages decoded by Rust, {} Python bad payloads refused alike",
        vectors.len(),
        payloads.len(),
        py_msgs.len(),
        py_bad.len()
    );
}

#[test]
fn python_client_unit_tests_pass() {
    let tests = root().join("clients/python/tests");
    let out = python(&[
        "-m".as_ref(),
        "unittest".as_ref(),
        "discover".as_ref(),
        "-s".as_ref(),
        tests.as_os_str(),
        "-t".as_ref(),
        tests.as_os_str(),
    ])
    .output()
    .expect("python3 -m unittest");
    let err = String::from_utf8_lossy(&out.stderr);
    let ran = err.lines().find(|l| l.starts_with("Ran ")).unwrap_or("?");
    eprintln!(
        "FIGURE python-unit-tests: {ran}; {}",
        err.lines().last().unwrap_or("")
    );
    assert!(
        out.status.success(),
        "the Python client's unit tests:\n{err}"
    );
    assert!(
        !err.contains("skipped"),
        "no test may be skipped here:\n{err}"
    );
}

/// One `<!-- wire-example: NAME -->` block of `docs/wire-format.md`: the bytes of each line
/// (hex before two spaces).
fn doc_example(doc: &str, name: &str) -> Vec<u8> {
    let marker = format!("<!-- wire-example: {name} -->");
    let at = doc.find(&marker).unwrap_or_else(|| panic!("no {marker}"));
    let block = doc[at..]
        .split("```")
        .nth(1)
        .expect("a fenced block after the marker");
    let mut bytes = Vec::new();
    for line in block.lines().skip(1) {
        let data = line.split("  ").next().unwrap_or("");
        bytes.extend(data.split_whitespace().flat_map(unhex));
    }
    bytes
}

/// The examples of `docs/wire-format.md`.
fn doc_messages() -> (VehicleState, ObstacleSet) {
    let state = VehicleState {
        stamp_s: 1.5,
        wall_ns: 1_700_000_000_000_000_000,
        seq: 300,
        x: [4.18, 1.88, 3.97, 1.05, 0.5, 0.0, -0.25, 0.0],
        source: StateSource::Measured.code(),
        reserved: 0,
    };
    let mut set = ObstacleSet::from_slice(
        1.5,
        15,
        &[obstacle(100, [7.98, 1.85, 7.33], [0.0, 0.08, 0.0], 0.3)],
    )
    .expect("one obstacle");
    set.wall_ns = 1_700_000_000_000_000_000;
    (state, set)
}

#[test]
fn the_wire_format_examples_are_what_the_encoder_writes() {
    let doc = std::fs::read_to_string(root().join("docs/wire-format.md")).expect("the spec");
    let (state, set) = doc_messages();
    assert_eq!(hex(&doc_example(&doc, "state")), hex(&encode(&state)));
    assert_eq!(hex(&doc_example(&doc, "obstacles")), hex(&encode(&set)));
    assert!(
        doc.contains(&format!("SCHEMA_VERSION = {SCHEMA_VERSION}")),
        "the spec names the current schema version"
    );
}

// --- a running stack ------------------------------------------------------------------------

/// `deploy/scenarios/clear.toml` (no noise, no obstacles) cut to `duration_s`, written to
/// `dir` (model paths made absolute); with the scenario it loads to.
fn short_clear(dir: &Path, duration_s: f64) -> (PathBuf, Scenario) {
    let clear = root().join("deploy/scenarios/clear.toml");
    let mut spec = Scenario::load(&clear).expect("clear.toml").spec;
    spec.name = "python-client".into();
    spec.run.duration_s = duration_s;
    let models = clear.parent().expect("scenarios dir");
    spec.plant.model = models.join(&spec.plant.model);
    spec.controller.model = models.join(&spec.controller.model);
    assert!(
        spec.obstacles.is_empty(),
        "clear.toml has no obstacles of its own"
    );
    let path = dir.join("scenario.toml");
    std::fs::write(&path, toml::to_string(&spec).expect("scenario TOML")).expect("write");
    let scenario = Scenario::load(&path).expect("the short scenario loads");
    (path, scenario)
}

/// A router on an OS-assigned port and the flags that make a service its client.
fn router(vehicle: &str) -> (Proc, String, Vec<String>) {
    let ep = format!("tcp/127.0.0.1:{}", free_port().expect("port"));
    let mut r = hexa("router", &["bus", "router", "--listen", &ep]);
    r.wait_line("ready", Duration::from_secs(20))
        .expect("router ready");
    let flags = [
        "--transport",
        "zenoh",
        "--zenoh-mode",
        "client",
        "--connect",
        &ep,
    ]
    .iter()
    .map(|s| s.to_string())
    .chain(["--vehicle".to_string(), vehicle.to_string()])
    .collect();
    (r, ep, flags)
}

fn service(name: &str, args: &[String]) -> Proc {
    let argv: Vec<&str> = std::iter::once(name)
        .chain(args.iter().map(String::as_str))
        .collect();
    let mut p = hexa(name, &argv);
    p.wait_line("ready", GUARD)
        .unwrap_or_else(|e| panic!("{name}: {e:#}"));
    p
}

fn sim_args(scenario: &Path, speed: f64, flags: &[String]) -> Vec<String> {
    let mut v: Vec<String> = [
        "--scenario",
        &scenario.display().to_string(),
        "--clock",
        "realtime",
        "--speed",
        &speed.to_string(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    v.extend(flags.iter().cloned());
    v
}

/// SIGTERM, then the lines it prints until one starts with `last` (its summary).
fn stop_and_read(mut p: Proc, last: &str) -> Vec<String> {
    let _ = Command::new("kill")
        .arg("-TERM")
        .arg(p.pid().to_string())
        .status();
    let mut lines = Vec::new();
    while let Some(l) = p.next_line(Duration::from_secs(20)) {
        let done = l.starts_with(last);
        lines.push(l);
        if done {
            break;
        }
    }
    assert!(p.wait().expect("exits").success(), "exit 0 after SIGTERM");
    lines
}

fn wait_exit(p: &mut Proc, what: &str) {
    let deadline = Instant::now() + GUARD;
    loop {
        match p.try_wait().expect("try_wait") {
            Some(s) => {
                assert!(s.success(), "{what} exits 0");
                return;
            }
            None if Instant::now() > deadline => panic!("{what} still running after {GUARD:?}"),
            None => std::thread::sleep(Duration::from_millis(50)),
        }
    }
}

fn summary_of(lines: &[String]) -> Value {
    let l = lines
        .iter()
        .rfind(|l| l.starts_with("summary "))
        .unwrap_or_else(|| panic!("no summary in {lines:?}"));
    serde_json::from_str(&l["summary ".len()..]).expect("summary JSON")
}

#[test]
fn python_subscriber_and_obstacle_source_fly_with_a_running_stack() {
    let _one = FLIGHT.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tmp_dir("pyflight");
    let (scenario_path, scenario) = short_clear(&dir, 22.0);
    let ticks = scenario.ticks();
    let vehicle = unique("pyfly");
    // A sphere crossing the reference path at t = 15 s (where the reference is then).
    let crossing = scenario.spec.reference.pose_at(15.0);
    let velocity = [0.0, 0.08, 0.0];
    let p0: [f64; 3] = std::array::from_fn(|i| crossing[i] - velocity[i] * 15.0);
    let radius = 0.3;

    let (router, ep, flags) = router(&vehicle);
    let log = dir.join("log.mcap");
    let mut logger_args = vec!["--out".to_string(), log.display().to_string()];
    logger_args.extend(flags.iter().cloned());
    let logger = service("logger", &logger_args);
    let controller = service("controller", &sim_args(&scenario_path, 2.0, &flags));
    let client = ["--mode", "client", "--connect", &ep, "--vehicle", &vehicle];
    let mut printer_args: Vec<String> = client.iter().map(|s| s.to_string()).collect();
    printer_args.extend(
        [
            "--json",
            "--count",
            &ticks.to_string(),
            "--idle-timeout",
            "30",
        ]
        .map(String::from),
    );
    let mut printer = python_proc("print_state", &example("print_state.py"), &printer_args);
    printer
        .wait_line("ready", GUARD)
        .expect("print_state.py subscribes");
    let mut source_args: Vec<String> = client.iter().map(|s| s.to_string()).collect();
    source_args.push("--position".into());
    source_args.extend(p0.iter().map(|v| v.to_string()));
    source_args.push("--velocity".into());
    source_args.extend(velocity.iter().map(|v| v.to_string()));
    source_args.extend(
        [
            "--radius",
            &radius.to_string(),
            "--id",
            "100",
            "--rate",
            "20",
        ]
        .map(String::from),
    );
    let mut source = python_proc(
        "obstacle_source",
        &example("obstacle_source.py"),
        &source_args,
    );
    let ready = source
        .wait_line("ready", GUARD)
        .expect("obstacle_source.py ready");
    assert!(ready.contains("(a subscriber)"), "{ready}");
    // The subscriptions reach the router before the plant's first state.
    std::thread::sleep(Duration::from_secs(1));
    let mut plant = service("plant-sim", &sim_args(&scenario_path, 2.0, &flags));
    wait_exit(&mut plant, "plant-sim");

    let mut states = Vec::new();
    let deadline = Instant::now() + GUARD;
    let printed = loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let l = printer
            .next_line(left)
            .expect("print_state.py prints its summary");
        if let Some(s) = l.strip_prefix("summary ") {
            break serde_json::from_str::<Value>(s).expect("summary JSON");
        }
        states.push(serde_json::from_str::<Value>(&l).expect("a JSON state"));
    };
    assert!(
        printer.wait().expect("exits").success(),
        "print_state.py exits 0"
    );
    let source_summary = summary_of(&stop_and_read(source, "summary "));
    let ctl_ok = controller.terminate().expect("controller stops").success();
    let logged = stop_and_read(logger, "logged ");
    let _ = router.terminate();

    let log = hexa_log::read_log(&log).expect("the log");
    // (a) Every state, in order, the same the plant published and the logger logged.
    let plant_published = log
        .health
        .iter()
        .filter(|h| h.service == ServiceKind::PlantSim.code())
        .map(|h| h.published)
        .max()
        .expect("the plant's health");
    let seqs: Vec<u64> = states
        .iter()
        .map(|s| s["seq"].as_u64().expect("seq"))
        .collect();
    assert_eq!(
        plant_published, ticks as u64,
        "the plant published one state a tick"
    );
    assert_eq!(
        seqs,
        (0..ticks as u64).collect::<Vec<_>>(),
        "every state, in order, no gap"
    );
    assert_eq!(printed["received"], json!(ticks), "{printed}");
    assert_eq!(printed["malformed"], json!(0));
    assert_eq!(printed["gaps"], json!(0));
    assert_eq!(log.state.len(), ticks, "the logger logged as many");
    for (py, rs) in states.iter().zip(&log.state) {
        assert_eq!(
            py,
            &serde_json::to_value(rs).expect("json"),
            "the same message"
        );
    }

    // (b) The Python obstacle reached the controller, and the flight kept clear of it.
    let published = source_summary["published"].as_u64().expect("published");
    assert!(published > 0, "{source_summary}");
    assert_eq!(log.obstacles.len() as u64, published, "every set logged");
    assert!(
        log.obstacles
            .iter()
            .all(|s| s.as_slice().len() == 1 && s.as_slice()[0].id == 100)
    );
    let considered = log
        .telemetry
        .iter()
        .filter(|t| t.obstacles_considered >= 1)
        .count();
    let mut with_sphere = scenario.clone();
    with_sphere.spec.obstacles = vec![ObstacleSpec {
        id: 100,
        position: p0,
        radius,
        motion: Motion::ConstantVelocity { velocity },
    }];
    let r_safe = scenario.spec.controller.nmpc.safety_radius_m;
    // Without avoidance the vehicle would fly through it: the reference passes its centre.
    let reference_clearance = (0..=ticks)
        .map(|k| {
            let t = k as f64 * scenario.spec.run.period_s;
            let r = scenario.spec.reference.pose_at(t);
            let (c, _) = with_sphere.spec.obstacles[0].state_at(t);
            ((r[0] - c[0]).powi(2) + (r[1] - c[1]).powi(2) + (r[2] - c[2]).powi(2)).sqrt() - radius
        })
        .fold(f64::INFINITY, f64::min);
    let (min_clearance, violations) = clearance(&with_sphere, &log.true_state);
    eprintln!(
        "FIGURE python-flight: {} states received in order by print_state.py (plant published \
         {plant_published}, logged {}); {published} obstacle sets from obstacle_source.py, \
         {considered} ticks planned with the sphere; reference clearance \
         {reference_clearance:.3} m, \
         flown min clearance {min_clearance:.3} m, violations {violations} (r_safe {r_safe} m); \
         logger: {}",
        states.len(),
        log.state.len(),
        logged.last().map_or("", String::as_str)
    );
    assert!(
        reference_clearance < 0.0,
        "the sphere sits on the reference path"
    );
    assert!(considered > 0, "the controller planned with the sphere");
    assert_eq!(violations, 0, "no sample inside r_safe of the sphere");
    assert!(min_clearance >= r_safe, "min clearance {min_clearance}");
    assert!(ctl_ok, "the controller exits 0");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_payloads_from_python_are_counted_malformed_by_the_services() {
    let _one = FLIGHT.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tmp_dir("pybad");
    let (scenario_path, _) = short_clear(&dir, 60.0);
    let vehicle = unique("pybad");
    let (router, ep, flags) = router(&vehicle);
    let mut obs_config = zenoh_peer(&ep);
    obs_config.vehicle = VehicleId::new(&vehicle).expect("vehicle id");
    let obs = Observer::start(obs_config, &unique("pybadobs"));
    let mut logger_args = vec![
        "--out".to_string(),
        dir.join("log.mcap").display().to_string(),
    ];
    logger_args.extend(flags.iter().cloned());
    let logger = service("logger", &logger_args);
    let controller = service("controller", &sim_args(&scenario_path, 1.0, &flags));
    let plant = service("plant-sim", &sim_args(&scenario_path, 1.0, &flags));
    let sent_file = dir.join("sent.json");
    let run = python(&[
        script("client_bad_payloads.py").as_os_str(),
        "--connect".as_ref(),
        ep.as_ref(),
        "--vehicle".as_ref(),
        vehicle.as_ref(),
        "--out".as_ref(),
        sent_file.as_os_str(),
    ])
    .output()
    .expect("python3");
    assert!(
        run.status.success(),
        "client_bad_payloads.py:\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let sent: Value =
        serde_json::from_slice(&std::fs::read(&sent_file).expect("sent.json")).expect("JSON");
    let count = |t: TopicName| sent["sent"][t.as_str()].as_array().expect("kinds").len() as u64;
    let total: u64 = TopicName::ALL.into_iter().map(count).sum();
    let expect = [
        (
            ServiceKind::Controller,
            count(TopicName::State) + count(TopicName::Obstacles),
        ),
        (ServiceKind::PlantSim, count(TopicName::Command)),
        (ServiceKind::Logger, total),
    ];
    let mut counted = Vec::new();
    for (kind, n) in expect {
        let h = obs.wait_for(&format!("{kind:?} health counting {n}"), GUARD, |s| {
            s.health_of(kind)
                .filter(|h| h.malformed >= n)
                .last()
                .copied()
        });
        counted.push((kind, n, h.malformed));
    }
    let seen = obs.wait_for("the observer's counts", GUARD, |s| {
        let done = hexa_tests::observe::STAT_TOPICS
            .iter()
            .zip(&s.stats)
            .all(|(t, st)| st.malformed >= count(*t));
        done.then(|| s.clone())
    });
    drop(obs);
    for p in [plant, controller] {
        assert!(p.terminate().expect("stops").success(), "exits 0: no panic");
    }
    let _ = stop_and_read(logger, "logged ");
    let _ = router.terminate();
    eprintln!(
        "FIGURE python-bad-payloads: {total} bad payloads from Python ({}); malformed counted \
         {counted:?}",
        sent["sent"]
    );
    for (kind, n, malformed) in counted {
        assert_eq!(
            malformed, n,
            "{kind:?}: every bad payload on its topics counted once"
        );
    }
    for (t, st) in hexa_tests::observe::STAT_TOPICS.iter().zip(&seen.stats) {
        assert_eq!(st.malformed, count(*t), "the observer's {t} subscription");
    }
    let kinds: Vec<&str> = TopicName::ALL
        .iter()
        .flat_map(|t| sent["sent"][t.as_str()].as_array().expect("kinds"))
        .filter_map(Value::as_str)
        .collect();
    for k in ["version", "tag", "malformed", "trailing", "invalid"] {
        assert!(kinds.contains(&k), "no {k} payload sent");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
