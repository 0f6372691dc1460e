//! The wire decoder: every message round-trips; other versions, tags, trailing bytes, bad
//! codes and counts beyond capacity are refused; arbitrary bytes never panic.

use hexa_msgs::*;
use proptest::prelude::*;

fn state() -> VehicleState {
    VehicleState::new(
        12.5,
        7,
        [1.0, 2.0, 3.0, 0.1, 0.2, 0.3, 0.4, 0.5],
        StateSource::Measured,
    )
}

fn obstacles(n: usize) -> ObstacleSet {
    let list: Vec<Obstacle> = (0..n)
        .map(|i| Obstacle {
            id: i as u32,
            reserved: 0,
            position: [i as f64, 1.0, 2.0],
            velocity: [0.1, 0.0, -0.1],
            radius: 0.3,
        })
        .collect();
    ObstacleSet::from_slice(3.0, 9, &list).expect("within capacity")
}

#[test]
fn every_message_round_trips() {
    let s = state();
    assert_eq!(decode::<VehicleState>(&encode(&s)), Ok(s));
    let c = VelocityCommand {
        stamp_s: 1.0,
        wall_ns: 5,
        seq: 3,
        state_seq: 2,
        state_wall_ns: 4,
        u: [0.1, -0.2, 0.3, 0.0],
        mode: CommandMode::Fallback.code(),
        source: 0,
    };
    assert_eq!(decode::<VelocityCommand>(&encode(&c)), Ok(c));
    for n in [0, 1, 3, OBSTACLE_CAPACITY] {
        let o = obstacles(n);
        let back = decode::<ObstacleSet>(&encode(&o)).expect("decodes");
        assert_eq!(back, o);
        assert_eq!(back.as_slice().len(), n);
    }
    let h = Health {
        stamp_s: 1.0,
        wall_ns: 2,
        seq: 3,
        received: 4,
        malformed: 5,
        gaps: 6,
        published: 7,
        loop_latency_samples: 8,
        loop_latency_p50_ms: 0.5,
        loop_latency_p99_ms: 1.5,
        loop_latency_max_ms: 2.5,
        loop_latency_mean_ms: 0.6,
        service: ServiceKind::Controller.code(),
        state: HealthState::Degraded.code(),
        pid: 42,
        vehicle_mode: hexa_msgs::VehicleMode::Offboard.code(),
        vehicle_armed: 1,
        command_sources: 2,
        refused: 9,
        clamped: 10,
        foreign: 11,
        readers_given_up: 12,
    };
    assert_eq!(decode::<Health>(&encode(&h)), Ok(h));
    // Codes outside their domain are refused.
    let bad_mode = Health {
        vehicle_mode: 99,
        ..h
    };
    assert!(decode::<Health>(&encode(&bad_mode)).is_err());
    let bad_armed = Health {
        vehicle_armed: 2,
        ..h
    };
    assert!(decode::<Health>(&encode(&bad_armed)).is_err());
}

#[test]
fn the_wire_form_of_a_small_obstacle_set_is_small() {
    assert!(encode(&obstacles(3)).len() < 200);
    assert!(encode(&obstacles(OBSTACLE_CAPACITY)).len() < 64 * 64);
}

#[test]
fn wrong_version_tag_and_trailing_bytes_are_refused() {
    let mut bytes = encode(&state());
    bytes.push(0);
    assert_eq!(
        decode::<VehicleState>(&bytes),
        Err(DecodeError::Trailing(1))
    );
    let bytes = postcard::to_allocvec(&(SCHEMA_VERSION + 1, 1u8, state())).expect("encodes");
    assert!(matches!(
        decode::<VehicleState>(&bytes),
        Err(DecodeError::Version { .. })
    ));
    let bytes = encode(&state());
    assert!(matches!(
        decode::<VelocityCommand>(&bytes),
        Err(DecodeError::Tag { .. })
    ));
    assert!(matches!(
        decode::<VehicleState>(&bytes[..bytes.len() - 3]),
        Err(DecodeError::Malformed(_))
    ));
    assert!(matches!(
        decode::<VehicleState>(&[]),
        Err(DecodeError::Malformed(_))
    ));
}

#[test]
fn out_of_domain_codes_and_counts_are_refused() {
    let mut s = state();
    s.source = 99;
    assert!(matches!(
        decode::<VehicleState>(&encode(&s)),
        Err(DecodeError::Invalid(_))
    ));
    // A wire set with more obstacles than the capacity.
    #[derive(serde::Serialize)]
    struct Big {
        stamp_s: f64,
        wall_ns: u64,
        seq: u64,
        obstacles: Vec<Obstacle>,
    }
    let big = Big {
        stamp_s: 0.0,
        wall_ns: 0,
        seq: 0,
        obstacles: vec![Obstacle::default(); OBSTACLE_CAPACITY + 1],
    };
    let bytes = postcard::to_allocvec(&(SCHEMA_VERSION, 3u8, big)).expect("encodes");
    assert!(
        decode::<ObstacleSet>(&bytes).is_err(),
        "over capacity is refused"
    );
    assert!(ObstacleSet::from_slice(0.0, 0, &vec![Obstacle::default(); 65]).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]
    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        let _ = decode::<VehicleState>(&bytes);
        let _ = decode::<VelocityCommand>(&bytes);
        let _ = decode::<ObstacleSet>(&bytes);
        let _ = decode::<ControllerTelemetry>(&bytes);
        let _ = decode::<Health>(&bytes);
    }

    #[test]
    fn mutated_valid_messages_never_panic(flip in 0usize..4000, value in any::<u8>()) {
        let mut bytes = encode(&obstacles(5));
        let i = flip % bytes.len();
        bytes[i] = value;
        if let Ok(set) = decode::<ObstacleSet>(&bytes) {
            prop_assert!(set.as_slice().len() <= OBSTACLE_CAPACITY);
        }
    }
}
