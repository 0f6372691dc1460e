//! `hexa sysid` as a user runs it: identify from an excitation log and from the documented CSV,
//! write model files that load, fly them, and refuse bad input with the file and field named.

use hexa_model::{Dynamics, ModelFile};
use std::path::{Path, PathBuf};
use std::process::Output;

mod support;

use support::tmp as scratch;

fn tmp(name: &str) -> PathBuf {
    scratch("sysid", name)
}

fn hexa(args: &[&str]) -> Output {
    support::hexa().args(args).output().expect("runs")
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

#[test]
fn help_documents_the_csv_columns() {
    let out = hexa(&["sysid", "--help"]);
    let (stdout, _) = text(&out);
    assert!(out.status.success());
    for needle in [
        "mu_l_ref",
        "omega_ref",
        "energy:F",
        "--validate",
        "--compare",
        "MCAP",
    ] {
        assert!(stdout.contains(needle), "{needle}: {stdout}");
    }
}

#[test]
fn excite_identify_validate_and_fly_from_the_command_line() {
    let dir = tmp("e2e");
    let (excite, validate) = (dir.join("excite"), dir.join("validate"));
    for (scenario, out) in [
        ("deploy/scenarios/sysid-excite-clean.toml", &excite),
        ("deploy/scenarios/sysid-validate.toml", &validate),
    ] {
        let o = hexa(&["sim", scenario, "--out", s(out), "-q"]);
        assert!(o.status.success(), "{:?}", text(&o));
    }
    let model = dir.join("id.toml");
    let series = dir.join("series.csv");
    let o = hexa(&[
        "sysid",
        s(&excite.join("log.mcap")),
        "--compare",
        "--truth",
        "deploy/models/paper-dmd.toml",
        "--validate",
        s(&validate.join("log.mcap")),
        "--out",
        s(&model),
        "--series-csv",
        s(&series),
        "--fly",
        "deploy/scenarios/clear.toml",
        "--fly-seeds",
        "1,2",
        "--plot",
        s(&dir),
    ]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    // The noise-free [A B] error, as printed.
    let err: f64 = stdout
        .lines()
        .find_map(|l| l.split("‖[A₀ B₀]‖_F = ").nth(1))
        .and_then(|v| v.trim_end_matches(" %").trim().parse().ok())
        .expect("the [A B] error line");
    assert!(err < 1.0, "{err} %");
    for needle in [
        "not identifiable: multiplied by a = 0",
        "ISE",
        "lower ISE",
        "closed loop",
        "seed 1, 2",
    ] {
        assert!(stdout.contains(needle), "{needle}: {stdout}");
    }
    // Both model files load as model files, with the family they say.
    let dmdc = ModelFile::load(&dir.join("id-dmdc.toml")).expect("dmdc model loads");
    let el = ModelFile::load(&dir.join("id-el.toml")).expect("el model loads");
    assert!(matches!(dmdc.dynamics, Dynamics::Dmdc(_)));
    assert!(matches!(el.dynamics, Dynamics::EulerLagrange(_)));
    let csv = std::fs::read_to_string(&series).expect("series");
    assert!(csv.starts_with("t_s,mu_l,mu_m,mu_n,omega,dmdc_mu_l"));
    assert_eq!(csv.lines().count(), 1001);
    for ext in ["png", "svg"] {
        let f = dir.join(format!("sysid_validation.{ext}"));
        assert!(
            std::fs::metadata(&f).is_ok_and(|m| m.len() > 1000),
            "{}",
            f.display()
        );
    }
}

#[test]
fn csv_data_is_read_and_bad_input_is_refused_with_the_field_named() {
    let dir = tmp("csv");
    let o = hexa(&[
        "sim",
        "deploy/scenarios/sysid-excite.toml",
        "--out",
        s(&dir),
        "-q",
    ]);
    assert!(o.status.success());
    // The log as the documented CSV: columns in another order, a comment, an extra column.
    let log = hexa_log::read_log(&dir.join("log.mcap")).expect("log");
    let mut csv = String::from(
        "# exported\nomega_ref,t_s,mu_l,mu_m,mu_n,omega,mu_l_ref,mu_m_ref,mu_n_ref,extra\n",
    );
    for (st, c) in log.state.iter().zip(&log.command) {
        let (x, u) = (st.x, c.u);
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},7\n",
            u[3], st.stamp_s, x[4], x[5], x[6], x[7], u[0], u[1], u[2]
        ));
    }
    let data = dir.join("flight.csv");
    std::fs::write(&data, &csv).expect("csv");
    let model = dir.join("dmd.toml");
    let o = hexa(&[
        "sysid",
        s(&data),
        "--method",
        "dmdc",
        "--rank",
        "energy:0.999",
        "--truth",
        "deploy/models/paper-dmd.toml",
        "--out",
        s(&model),
    ]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    assert!(ModelFile::load(&model).is_ok());
    assert!(stdout.contains("rank energy:0.999"), "{stdout}");

    let broken = dir.join("broken.csv");
    std::fs::write(&broken, csv.replace("mu_n_ref", "mu_n_rf")).expect("csv");
    let o = hexa(&["sysid", s(&broken), "--out", s(&model)]);
    let (_, stderr) = text(&o);
    assert!(!o.status.success());
    assert!(
        stderr.contains("broken.csv") && stderr.contains("mu_n_ref"),
        "{stderr}"
    );

    let o = hexa(&["sysid", s(&data), "--rank", "energy:2"]);
    let (_, stderr) = text(&o);
    assert!(!o.status.success());
    assert!(stderr.contains("--rank"), "{stderr}");

    let o = hexa(&["sysid", s(&data), "--zeta-bound", "25:0:1"]);
    let (_, stderr) = text(&o);
    assert!(!o.status.success());
    assert!(stderr.contains("--zeta-bound"), "{stderr}");
}
