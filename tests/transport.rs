//! Transport across real processes: every message of a 10,000-message burst at 1 kHz arrives in
//! order over iceoryx2, over Zenoh and through the bridge; a publisher killed with SIGKILL and
//! restarted is received again within a second; two bridged "hosts" (two iceoryx2 domains)
//! exchange state and commands without echo loops; garbage on a hexa Zenoh key is counted and
//! dropped while the subscriber keeps running.

use hexa_tests::{free_port, hexa, message, summary, unique};
use std::time::{Duration, Instant};

const BURST: &str = "10000";
const BURST_N: u64 = 10_000;

fn assert_complete(s: &serde_json::Value, n: u64) {
    assert_eq!(s["received"], n, "{s}");
    assert_eq!(s["gaps"], 0, "{s}");
    assert_eq!(s["restarts"], 0, "in order, no duplicates: {s}");
    assert_eq!(s["malformed"], 0, "{s}");
}

#[test]
fn burst_arrives_whole_and_in_order_over_iceoryx2() {
    let domain = unique("iox");
    let mut echo = hexa(
        "echo",
        &[
            "bus", "echo", "state", "--quiet", "--count", BURST, "--domain", &domain,
        ],
    );
    echo.wait_line("ready", Duration::from_secs(10))
        .expect("echo ready");
    let burst = hexa(
        "burst",
        &[
            "bus", "burst", "--count", BURST, "--rate", "1000", "--domain", &domain,
        ],
    );
    assert_complete(&summary(&mut echo, Duration::from_secs(60)), BURST_N);
    assert!(burst.wait().expect("burst ends").success());
}

#[test]
fn burst_arrives_whole_and_in_order_over_zenoh() {
    let ep = format!("tcp/127.0.0.1:{}", free_port().expect("port"));
    let mut echo = hexa(
        "echo",
        &[
            "bus",
            "echo",
            "state",
            "--quiet",
            "--count",
            BURST,
            "--transport",
            "zenoh",
            "--listen",
            &ep,
        ],
    );
    echo.wait_line("ready", Duration::from_secs(10))
        .expect("echo ready");
    let burst = hexa(
        "burst",
        &[
            "bus",
            "burst",
            "--count",
            BURST,
            "--rate",
            "1000",
            "--transport",
            "zenoh",
            "--connect",
            &ep,
            "--settle",
            "1",
        ],
    );
    assert_complete(&summary(&mut echo, Duration::from_secs(60)), BURST_N);
    assert!(burst.wait().expect("burst ends").success());
}

/// Two bridges joined over Zenoh: `a` forwards `to` from its domain, `b` forwards into its own.
fn bridges(
    tag: &str,
    to_zenoh_a: &[&str],
    to_zenoh_b: &[&str],
) -> (String, String, hexa_tests::Proc, hexa_tests::Proc) {
    let ep = format!("tcp/127.0.0.1:{}", free_port().expect("port"));
    let (dom_a, dom_b) = (unique(&format!("{tag}a")), unique(&format!("{tag}b")));
    let (node_a, node_b) = (unique(&format!("{tag}bra")), unique(&format!("{tag}brb")));
    let mut args_b = vec![
        "bridge", "--node", &node_b, "--domain", &dom_b, "--listen", &ep,
    ];
    for t in to_zenoh_a {
        args_b.extend(["--from-zenoh", t]);
    }
    for t in to_zenoh_b {
        args_b.extend(["--to-zenoh", t]);
    }
    let mut b = hexa("bridge-b", &args_b);
    b.wait_line("ready", Duration::from_secs(15))
        .expect("bridge b ready");
    let mut args_a = vec![
        "bridge",
        "--node",
        &node_a,
        "--domain",
        &dom_a,
        "--connect",
        &ep,
        "--wait-peer",
        &node_b,
    ];
    for t in to_zenoh_a {
        args_a.extend(["--to-zenoh", t]);
    }
    for t in to_zenoh_b {
        args_a.extend(["--from-zenoh", t]);
    }
    let mut a = hexa("bridge-a", &args_a);
    a.wait_line("ready", Duration::from_secs(15))
        .expect("bridge a ready");
    (dom_a, dom_b, a, b)
}

#[test]
fn burst_arrives_whole_and_in_order_through_the_bridge() {
    let (dom_a, dom_b, a, b) = bridges("brg", &["state"], &[]);
    let mut echo = hexa(
        "echo",
        &[
            "bus", "echo", "state", "--quiet", "--count", BURST, "--domain", &dom_b,
        ],
    );
    echo.wait_line("ready", Duration::from_secs(10))
        .expect("echo ready");
    let burst = hexa(
        "burst",
        &[
            "bus", "burst", "--count", BURST, "--rate", "1000", "--domain", &dom_a, "--settle",
            "0.5",
        ],
    );
    assert_complete(&summary(&mut echo, Duration::from_secs(60)), BURST_N);
    assert!(burst.wait().expect("burst ends").success());
    a.terminate().expect("bridge a stops");
    b.terminate().expect("bridge b stops");
}

#[test]
fn two_bridged_hosts_exchange_state_and_commands_without_echo() {
    // "air" (domain a) publishes state; "ground" (domain b) publishes commands. Both topics are
    // bridged in both directions on both bridges: without echo suppression every message
    // would come back and circulate.
    let (air, ground, a, b) = bridges("hosts", &["state", "command"], &["state", "command"]);
    let mut state_on_ground = hexa(
        "echo-state",
        &[
            "bus", "echo", "state", "--quiet", "--count", "500", "--domain", &ground,
        ],
    );
    let mut cmd_in_air = hexa(
        "echo-cmd",
        &[
            "bus", "echo", "command", "--quiet", "--count", "500", "--domain", &air,
        ],
    );
    // Subscribers on the publishing side must see each message once: no echo from the bridge.
    let mut state_in_air = hexa(
        "echo-state-air",
        &[
            "bus",
            "echo",
            "state",
            "--quiet",
            "--idle-timeout",
            "3",
            "--domain",
            &air,
        ],
    );
    let mut cmd_on_ground = hexa(
        "echo-cmd-ground",
        &[
            "bus",
            "echo",
            "command",
            "--quiet",
            "--idle-timeout",
            "3",
            "--domain",
            &ground,
        ],
    );
    for p in [
        &mut state_on_ground,
        &mut cmd_in_air,
        &mut state_in_air,
        &mut cmd_on_ground,
    ] {
        p.wait_line("ready", Duration::from_secs(10))
            .expect("echo ready");
    }
    let s = hexa(
        "burst-state",
        &[
            "bus", "burst", "--count", "500", "--rate", "500", "--domain", &air, "--settle", "0.5",
        ],
    );
    let c = hexa(
        "burst-cmd",
        &[
            "bus", "burst", "--topic", "command", "--count", "500", "--rate", "500", "--domain",
            &ground, "--settle", "0.5",
        ],
    );
    assert_complete(&summary(&mut state_on_ground, Duration::from_secs(30)), 500);
    assert_complete(&summary(&mut cmd_in_air, Duration::from_secs(30)), 500);
    // These two end when idle for 3 s: whatever came back would have been counted.
    assert_complete(&summary(&mut state_in_air, Duration::from_secs(30)), 500);
    assert_complete(&summary(&mut cmd_on_ground, Duration::from_secs(30)), 500);
    assert!(s.wait().expect("ends").success() && c.wait().expect("ends").success());
    a.terminate().expect("bridge a stops");
    b.terminate().expect("bridge b stops");
}

#[test]
fn publisher_killed_with_sigkill_is_received_again_within_a_second() {
    let domain = unique("kill");
    let mut echo = hexa(
        "echo",
        &[
            "bus",
            "echo",
            "state",
            "--idle-timeout",
            "10",
            "--domain",
            &domain,
        ],
    );
    echo.wait_line("ready", Duration::from_secs(10))
        .expect("echo ready");
    let first = hexa(
        "publisher-1",
        &[
            "bus", "burst", "--count", "100000", "--rate", "200", "--marker", "1", "--domain",
            &domain,
        ],
    );
    // Let it run, then kill it mid-stream (it may hold a loaned sample).
    let mut seen = 0;
    while seen < 40 {
        let line = echo
            .next_line(Duration::from_secs(10))
            .expect("messages from the first publisher");
        if message(&line).is_some() {
            seen += 1;
        }
    }
    first.kill().expect("SIGKILL");
    let restarted_at = Instant::now();
    let second = hexa(
        "publisher-2",
        &[
            "bus", "burst", "--count", "100000", "--rate", "200", "--marker", "2", "--domain",
            &domain,
        ],
    );
    let first_from_second = loop {
        let line = echo
            .next_line(Duration::from_secs(5))
            .expect("messages after the restart");
        if let Some(m) = message(&line)
            && m["msg"]["x"][0] == 2.0
        {
            break restarted_at.elapsed();
        }
    };
    assert!(
        first_from_second < Duration::from_secs(1),
        "the restarted publisher reached the subscriber after {first_from_second:?}"
    );
    second.kill().expect("SIGKILL");
    let s = summary(&mut echo, Duration::from_secs(30));
    assert!(
        s["restarts"].as_u64().expect("count") >= 1,
        "the restart is seen as a sequence reset: {s}"
    );
    assert_eq!(s["malformed"], 0);
}

#[test]
fn garbage_on_a_zenoh_key_is_counted_and_dropped_and_the_subscriber_keeps_going() {
    use zenoh::Wait;
    let port = free_port().expect("port");
    let ep = format!("tcp/127.0.0.1:{port}");
    let mut echo = hexa(
        "echo",
        &[
            "bus",
            "echo",
            "state",
            "--quiet",
            "--idle-timeout",
            "3",
            "--transport",
            "zenoh",
            "--listen",
            &ep,
        ],
    );
    echo.wait_line("ready", Duration::from_secs(10))
        .expect("echo ready");
    // A rogue peer: a real Zenoh session publishing arbitrary bytes on hexa/hexa1/state.
    let mut cfg = zenoh::Config::default();
    cfg.insert_json5("connect/endpoints", &format!("[\"{ep}\"]"))
        .expect("cfg");
    cfg.insert_json5("scouting/multicast/enabled", "false")
        .expect("cfg");
    let rogue = zenoh::open(cfg).wait().expect("rogue session");
    let publisher = rogue
        .declare_publisher("hexa/hexa1/state")
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .wait()
        .expect("rogue publisher");
    std::thread::sleep(Duration::from_millis(800));
    let mut seed: u64 = 7;
    for i in 0..300usize {
        let len = i % 97;
        let bytes: Vec<u8> = (0..len)
            .map(|_| {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
                (seed >> 56) as u8
            })
            .collect();
        publisher.put(bytes).wait().expect("put");
    }
    // A valid message with trailing bytes, and one of another schema version.
    let mut bytes = hexa_msgs::encode(&hexa_msgs::VehicleState::new(
        0.0,
        0,
        [0.0; 8],
        hexa_msgs::StateSource::Measured,
    ));
    bytes.push(1);
    publisher.put(bytes).wait().expect("put");
    // Then real messages: they still get through.
    let burst = hexa(
        "burst",
        &[
            "bus",
            "burst",
            "--count",
            "200",
            "--rate",
            "500",
            "--transport",
            "zenoh",
            "--connect",
            &ep,
            "--settle",
            "1",
        ],
    );
    let s = summary(&mut echo, Duration::from_secs(30));
    assert!(burst.wait().expect("ends").success());
    assert_eq!(s["received"], 200, "{s}");
    // Random bytes can decode by chance only if they form a whole valid message; count them all.
    let malformed = s["malformed"].as_u64().expect("count");
    assert!(malformed >= 295, "{s}");
    assert!(
        echo.wait().expect("echo exits").success(),
        "no panic, clean exit"
    );
}

#[test]
fn burst_arrives_whole_through_our_zenoh_router() {
    let ep = format!("tcp/127.0.0.1:{}", free_port().expect("port"));
    let mut router = hexa("router", &["bus", "router", "--listen", &ep]);
    router
        .wait_line("ready", Duration::from_secs(10))
        .expect("router ready");
    let client = [
        "--transport",
        "zenoh",
        "--zenoh-mode",
        "client",
        "--connect",
        &ep,
    ];
    let mut args = vec!["bus", "echo", "state", "--quiet", "--count", "2000"];
    args.extend(client);
    let mut echo = hexa("echo", &args);
    echo.wait_line("ready", Duration::from_secs(10))
        .expect("echo ready");
    let mut args = vec![
        "bus", "burst", "--count", "2000", "--rate", "1000", "--settle", "1",
    ];
    args.extend(client);
    let burst = hexa("burst", &args);
    assert_complete(&summary(&mut echo, Duration::from_secs(60)), 2000);
    assert!(burst.wait().expect("burst ends").success());
    assert!(
        router.terminate().expect("router stops").success(),
        "the router exits 0 on SIGTERM"
    );
}

#[test]
fn nodes_lists_and_sweeps_a_domain() {
    let domain = unique("nodes");
    let mut echo = hexa(
        "echo",
        &[
            "bus",
            "echo",
            "state",
            "--quiet",
            "--idle-timeout",
            "30",
            "--domain",
            &domain,
        ],
    );
    echo.wait_line("ready", Duration::from_secs(10))
        .expect("echo ready");
    let mut nodes = hexa("nodes", &["bus", "nodes", "--domain", &domain]);
    let line = nodes
        .wait_line("domain", Duration::from_secs(10))
        .expect("nodes prints");
    assert!(line.contains("1 alive"), "{line}");
    echo.kill().expect("SIGKILL");
    let mut nodes = hexa("nodes", &["bus", "nodes", "--domain", &domain]);
    let line = nodes
        .wait_line("domain", Duration::from_secs(10))
        .expect("nodes prints");
    assert!(line.contains("0 alive"), "{line}");
}

#[test]
fn bench_transport_runs_every_path() {
    let mut bench = hexa(
        "bench",
        &[
            "bench-transport",
            "--messages",
            "300",
            "--rate",
            "1000",
            "--payloads",
            "state",
            "--probe-s",
            "0.2",
        ],
    );
    let mut rows = 0;
    let (mut floor, mut waits) = (false, false);
    while let Some(line) = bench.next_line(Duration::from_secs(60)) {
        floor |= line.starts_with("machine floor (");
        waits |= line.contains("iceoryx2 timed wait") && line.contains("asked 1 ms: p50");
        for path in ["iceoryx2", "zenoh-p2p", "zenoh-router", "bridged"] {
            if line.starts_with(&format!("{path} ")) || line.starts_with(&format!("{path}-spin ")) {
                assert!(!line.contains("failed"), "{line}");
                assert!(line.contains(" 300 "), "every message delivered: {line}");
                rows += 1;
            }
        }
    }
    assert_eq!(rows, 6, "one row per path");
    assert!(floor, "the machine's floor is printed first");
    assert!(waits, "and how long a timed wait takes");
    assert!(bench.wait().expect("ends").success());
}
