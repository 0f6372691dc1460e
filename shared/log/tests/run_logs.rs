//! A run's log split over a killed logger's file and its restart's (`log.mcap`, `log-1.mcap`)
//! reads back as one log in time order, with the scenario metadata of the first.

use hexa_log::{Channel, Recorder, read_log, read_run_logs};
use hexa_msgs::{StateSource, VehicleId, VehicleState, topic};
use std::path::Path;
use std::time::Duration;

fn write(path: &Path, times: &[f64], scenario: bool) {
    let mut rec = Recorder::create(path, Duration::from_secs(1)).expect("create");
    if scenario {
        rec.record_scenario(Path::new("s.toml"), "name = \"x\"")
            .expect("metadata");
    }
    let channel = Channel::new(&VehicleId::default(), topic::TRUE_STATE);
    for (i, &t) in times.iter().enumerate() {
        let s = VehicleState::new(t, i as u64, [t; 8], StateSource::True);
        rec.record(&channel, &s, (t * 1e9) as u64).expect("record");
    }
    rec.finish().expect("finish");
}

#[test]
fn a_restarted_loggers_files_merge_in_time_order() {
    let dir = std::env::temp_dir().join(format!("hexa-run-logs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let first = dir.join("log.mcap");
    write(&first, &[0.0, 0.1, 0.2], true);
    write(&dir.join("log-1.mcap"), &[0.5, 0.6], false);
    write(&dir.join("log-2.mcap"), &[0.9], false);
    // A gap in the numbering ends the run's files.
    write(&dir.join("log-4.mcap"), &[9.0], false);

    assert_eq!(read_log(&first).expect("read").true_state.len(), 3);
    let log = read_run_logs(&first).expect("read all");
    let stamps: Vec<f64> = log.true_state.iter().map(|s| s.stamp_s).collect();
    assert_eq!(stamps, [0.0, 0.1, 0.2, 0.5, 0.6, 0.9]);
    assert_eq!(log.counts["/hexa/hexa1/true_state"], 6);
    assert_eq!(log.scenario(), Some(("s.toml", "name = \"x\"")));
    assert!(log.complete);
    let _ = std::fs::remove_dir_all(&dir);
}
