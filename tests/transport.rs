//! Transport across real processes: every message of a 10,000-message burst at 1 kHz arrives in
//! order over iceoryx2, over Zenoh and through the bridge; a publisher killed with SIGKILL and
//! restarted is received again within a second; two bridged "hosts" (two iceoryx2 domains)
//! exchange state and commands without echo loops; garbage on a hexa Zenoh key is counted and
//! dropped while the subscriber keeps running.

use hexa::topology::{BridgePair, Burst, Echo, Link, router_argv};
use hexa_msgs::TopicName;
use hexa_tests::{Proc, free_port, hexa, message, spawn, summary, unique};
use std::time::{Duration, Instant};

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
    let link = Link::iceoryx(&domain);
    let mut echo = spawn(
        "echo",
        &counted_echo(TopicName::State, link.clone(), BURST_N),
    );
    echo.wait_line("ready", Duration::from_secs(10))
        .expect("echo ready");
    let burst = spawn(
        "burst",
        &Burst::new(TopicName::State, link, BURST_N, 1000.0).argv(),
    );
    assert_complete(&summary(&mut echo, Duration::from_secs(60)), BURST_N);
    assert!(burst.wait().expect("burst ends").success());
}

#[test]
fn burst_arrives_whole_and_in_order_over_zenoh() {
    let ep = format!("tcp/127.0.0.1:{}", free_port().expect("port"));
    let listen = Link::ZenohListen {
        endpoint: ep.clone(),
    };
    let mut echo = spawn("echo", &counted_echo(TopicName::State, listen, BURST_N));
    echo.wait_line("ready", Duration::from_secs(10))
        .expect("echo ready");
    let connect = Link::ZenohConnect { endpoint: ep };
    let burst = spawn(
        "burst",
        &Burst::new(TopicName::State, connect, BURST_N, 1000.0)
            .settled(1.0)
            .argv(),
    );
    assert_complete(&summary(&mut echo, Duration::from_secs(60)), BURST_N);
    assert!(burst.wait().expect("burst ends").success());
}

/// A quiet echo of `topic` on `link` that ends after `count` messages.
fn counted_echo(topic: TopicName, link: Link, count: u64) -> Vec<String> {
    Echo {
        count: Some(count),
        ..Echo::new(topic, link)
    }
    .argv()
}

/// A quiet echo of `topic` on `link` that ends after `idle_s` without a message.
fn idle_echo(topic: TopicName, link: Link, idle_s: f64) -> Vec<String> {
    Echo {
        idle_timeout_s: Some(idle_s),
        ..Echo::new(topic, link)
    }
    .argv()
}

/// Two bridges joined over Zenoh: `a` forwards `a_to_b` from its domain into `b`'s, `b` sends
/// `b_to_a` back; both ready (a has seen b). Returns (domain a, domain b, bridge a, bridge b).
fn bridges(tag: &str, a_to_b: &[TopicName], b_to_a: &[TopicName]) -> (String, String, Proc, Proc) {
    let pair = BridgePair {
        endpoint: format!("tcp/127.0.0.1:{}", free_port().expect("port")),
        domain_a: unique(&format!("{tag}a")),
        node_a: unique(&format!("{tag}bra")),
        domain_b: unique(&format!("{tag}b")),
        node_b: unique(&format!("{tag}brb")),
        a_to_b: a_to_b.to_vec(),
        b_to_a: b_to_a.to_vec(),
    };
    let mut b = spawn("bridge-b", &pair.argv_b());
    b.wait_line("ready", Duration::from_secs(15))
        .expect("bridge b ready");
    let mut a = spawn("bridge-a", &pair.argv_a());
    a.wait_line("ready", Duration::from_secs(15))
        .expect("bridge a ready");
    (pair.domain_a, pair.domain_b, a, b)
}

#[test]
fn burst_arrives_whole_and_in_order_through_the_bridge() {
    let (dom_a, dom_b, a, b) = bridges("brg", &[TopicName::State], &[]);
    let mut echo = spawn(
        "echo",
        &counted_echo(TopicName::State, Link::iceoryx(&dom_b), BURST_N),
    );
    echo.wait_line("ready", Duration::from_secs(10))
        .expect("echo ready");
    let burst = spawn(
        "burst",
        &Burst::new(TopicName::State, Link::iceoryx(&dom_a), BURST_N, 1000.0)
            .settled(0.5)
            .argv(),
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
    let both = [TopicName::State, TopicName::Command];
    let (air, ground, a, b) = bridges("hosts", &both, &both);
    let (air, ground) = (Link::iceoryx(&air), Link::iceoryx(&ground));
    let mut state_on_ground = spawn(
        "echo-state",
        &counted_echo(TopicName::State, ground.clone(), 500),
    );
    let mut cmd_in_air = spawn(
        "echo-cmd",
        &counted_echo(TopicName::Command, air.clone(), 500),
    );
    // Subscribers on the publishing side must see each message once: no echo from the bridge.
    let mut state_in_air = spawn(
        "echo-state-air",
        &idle_echo(TopicName::State, air.clone(), 3.0),
    );
    let mut cmd_on_ground = spawn(
        "echo-cmd-ground",
        &idle_echo(TopicName::Command, ground.clone(), 3.0),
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
    let s = spawn(
        "burst-state",
        &Burst::new(TopicName::State, air, 500, 500.0)
            .settled(0.5)
            .argv(),
    );
    let c = spawn(
        "burst-cmd",
        &Burst::new(TopicName::Command, ground, 500, 500.0)
            .settled(0.5)
            .argv(),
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
    let link = Link::iceoryx(&domain);
    let mut echo = spawn(
        "echo",
        &Echo {
            idle_timeout_s: Some(10.0),
            quiet: false,
            ..Echo::new(TopicName::State, link.clone())
        }
        .argv(),
    );
    echo.wait_line("ready", Duration::from_secs(10))
        .expect("echo ready");
    let publisher = |marker: f64| Burst {
        marker,
        ..Burst::new(TopicName::State, link.clone(), 100_000, 200.0)
    };
    let first = spawn("publisher-1", &publisher(1.0).argv());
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
    let second = spawn("publisher-2", &publisher(2.0).argv());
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
    let listen = Link::ZenohListen {
        endpoint: ep.clone(),
    };
    let mut echo = spawn("echo", &idle_echo(TopicName::State, listen, 3.0));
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
    let connect = Link::ZenohConnect {
        endpoint: ep.clone(),
    };
    let burst = spawn(
        "burst",
        &Burst::new(TopicName::State, connect, 200, 500.0)
            .settled(1.0)
            .argv(),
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
    let mut router = spawn("router", &router_argv(&ep));
    router
        .wait_line("ready", Duration::from_secs(10))
        .expect("router ready");
    let client = Link::ZenohClient { endpoint: ep };
    let mut echo = spawn(
        "echo",
        &counted_echo(TopicName::State, client.clone(), 2000),
    );
    echo.wait_line("ready", Duration::from_secs(10))
        .expect("echo ready");
    let burst = spawn(
        "burst",
        &Burst::new(TopicName::State, client, 2000, 1000.0)
            .settled(1.0)
            .argv(),
    );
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
    let mut echo = spawn(
        "echo",
        &idle_echo(TopicName::State, Link::iceoryx(&domain), 30.0),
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
            "--throughput-messages",
            "3000",
        ],
    );
    let (mut latency_rows, mut throughput_rows) = (Vec::new(), Vec::new());
    let (mut floor, mut waits, mut in_throughput) = (false, false, false);
    let (mut latency_ratios, mut throughput_ratios) = (None, None);
    let ours = ["iceoryx2", "zenoh-p2p", "zenoh-router", "bridged"];
    let raw = ["raw-iceoryx2", "raw-zenoh-p2p"];
    while let Some(line) = bench.next_line(Duration::from_secs(60)) {
        floor |= line.starts_with("machine floor (");
        waits |= line.contains("iceoryx2 timed wait") && line.contains("asked 1 ms: p50");
        in_throughput |= line.starts_with("throughput:");
        if let Some(r) = line.strip_prefix("  our API's p50 over the raw library's: ") {
            latency_ratios = Some(r.to_string());
        }
        if let Some(r) = line.strip_prefix("  our API's throughput over the raw library's: ") {
            throughput_ratios = Some(r.to_string());
        }
        let path = line.split_whitespace().next().unwrap_or("");
        let base = path.strip_suffix("-spin").unwrap_or(path);
        if !(ours.contains(&base) || raw.contains(&base)) || !line.contains('|') {
            continue;
        }
        assert!(!line.contains("failed"), "{line}");
        if in_throughput {
            // msgs/s, MB/s and the share delivered (a back-to-back burst may overrun the
            // subscriber's buffer on iceoryx2; Zenoh blocks the publisher instead).
            // published/s | received/s, MB/s, delivered %.
            let cells: Vec<f64> = line
                .split('|')
                .skip(1)
                .flat_map(str::split_whitespace)
                .filter_map(|c| c.trim_end_matches('%').parse().ok())
                .collect();
            assert!(
                cells.len() == 4 && cells[0] > 0.0 && cells[1] > 0.0 && cells[3] > 0.0,
                "{line}"
            );
            assert!(cells[3] <= 100.0, "{line}");
            if base.contains("zenoh") {
                assert_eq!(cells[3], 100.0, "Zenoh blocks rather than drops: {line}");
            }
            throughput_rows.push(path.to_string());
        } else {
            assert!(line.contains(" 300 "), "every message delivered: {line}");
            latency_rows.push(path.to_string());
        }
    }
    assert_eq!(
        latency_rows,
        [
            "iceoryx2",
            "raw-iceoryx2",
            "iceoryx2-spin",
            "raw-iceoryx2-spin",
            "zenoh-p2p",
            "raw-zenoh-p2p",
            "zenoh-p2p-spin",
            "raw-zenoh-p2p-spin",
            "zenoh-router",
            "bridged"
        ],
        "one latency row per path, ours and the raw libraries'"
    );
    assert_eq!(
        throughput_rows,
        ["iceoryx2", "raw-iceoryx2", "zenoh-p2p", "raw-zenoh-p2p"],
        "one throughput row per path"
    );
    let latency_ratios = latency_ratios.expect("the ratios to the raw libraries");
    for path in [
        "iceoryx2 ",
        "iceoryx2-spin ",
        "zenoh-p2p ",
        "zenoh-p2p-spin ",
    ] {
        assert!(latency_ratios.contains(path), "{path}in {latency_ratios}");
    }
    let throughput_ratios = throughput_ratios.expect("the throughput ratios");
    assert!(
        throughput_ratios.contains("iceoryx2 ") && throughput_ratios.contains("zenoh-p2p "),
        "{throughput_ratios}"
    );
    assert!(floor, "the machine's floor is printed first");
    assert!(waits, "and how long a timed wait takes");
    assert!(bench.wait().expect("ends").success());
}
