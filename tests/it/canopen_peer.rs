//! The CANopen module hil-sim plays, driven the way the community would: the `canopen`
//! Python package (with python-can's `slcan` interface) as master, through the shipped EDS
//! `config/precess-cia401.eds`, against `hil-sim --pty --protocol slcan`
//! (`tests/canopen/master.py`, installed by `tests/canopen/setup.sh` into
//! `target/canopen-venv`, pinned by `tests/canopen/requirements.txt`).
//!
//! Needs python3 (≥ 3.9, venv) and PyPI. Without python the test says so and passes, unless
//! `PRECESS_PEER_TESTS=require` (set by `.ci/run`).

use crate::common;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::hil::{HilSim, serial_guard};
use common::{repo, scratch};
use precess::log::{DacWrite, ShellState};
use precess::wire::canopen::THETA_RAD_PER_LSB;
use precess::wire::peer::canopen_od;
use serde_json::Value;

fn master_python() -> Option<String> {
    let out = Command::new("bash")
        .arg(repo("tests/canopen/setup.sh"))
        .env(
            "CARGO_TARGET_DIR",
            std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
                .parent()
                .unwrap(),
        )
        .stderr(Stdio::inherit())
        .output()
        .expect("run tests/canopen/setup.sh");
    let required = std::env::var("PRECESS_PEER_TESTS").as_deref() == Ok("require");
    if out.status.code() == Some(3) && !required {
        eprintln!("skipped: python3 with venv not available (PRECESS_PEER_TESTS=require fails)");
        return None;
    }
    assert!(
        out.status.success(),
        "tests/canopen/setup.sh failed: {}",
        out.status
    );
    let text = String::from_utf8_lossy(&out.stdout);
    Some(text.lines().last().unwrap().to_owned())
}

#[test]
fn canopen_master_drives_hil_sim_through_the_eds() {
    let _g = serial_guard();
    let Some(python) = master_python() else {
        return;
    };
    let dir = scratch("master");
    let log = dir.join("sim.mcap");
    let mut sim = HilSim::start("slcan", "config/hil-slcan.toml", Some(&log));
    let since = Instant::now();
    let venv = std::path::Path::new(&python)
        .parent()
        .unwrap()
        .parent()
        .unwrap();
    let out = Command::new(&python)
        .arg(venv.join("master.py"))
        .arg(&sim.port)
        .arg(repo("config/precess-cia401.eds"))
        .arg("1")
        .stderr(Stdio::inherit())
        .output()
        .expect("run the master");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "master failed: {} {text}", out.status);
    let m: Value = serde_json::from_str(text.trim()).unwrap();

    // SDO reads of the identity and device type, through the EDS's names, agree with the EDS
    // and with the module's dictionary.
    assert_eq!(m["device_type"], canopen_od::DEVICE_TYPE);
    assert_eq!(m["error_register"], 0);
    let id = &m["identity"];
    assert_eq!(id["vendor_id"], canopen_od::VENDOR_ID);
    assert_eq!(id["product_code"], canopen_od::PRODUCT_CODE);
    assert_eq!(id["revision_number"], canopen_od::REVISION_NUMBER);
    assert_eq!(id["serial_number"], canopen_od::SERIAL_NUMBER);
    assert_eq!(m["eds_identity"]["product_code"], canopen_od::PRODUCT_CODE);
    // 0x6443/0x6444: defaults, written, read back.
    assert_eq!(m["error_mode_before"], serde_json::json!([0, 0, 0]));
    assert_eq!(m["error_value"], serde_json::json!([-5, -10, -15]));
    assert_eq!(m["error_mode"], serde_json::json!([1, 1, 1]));
    // The PDO configuration read by SDO is the EDS's (and the codec's COB-IDs, node 1).
    assert_eq!(m["rpdo2"]["cob_id"], 0x301);
    assert_eq!(m["tpdo1"]["cob_id"], 0x181);
    let names = |v: &Value| {
        v.as_array()
            .unwrap()
            .iter()
            .map(|n| n.as_str().unwrap().to_owned())
            .collect::<Vec<_>>()
    };
    assert_eq!(
        names(&m["rpdo2"]["map"]),
        (1..=3)
            .map(|i| format!("Write analogue output 16-bit.Analogue output {i}"))
            .collect::<Vec<_>>()
    );
    assert_eq!(names(&m["tpdo1"]["map"])[0], "Measured state.Theta");
    // RPDO2 writes reached the outputs (read back by SDO, and in hil-sim's log).
    assert_eq!(m["outputs"], m["written"]);
    assert!(
        sim.wait_for(since, Duration::from_secs(5), |l| l == "nmt Start")
            .is_some(),
        "{:?}",
        sim.seen
    );
    // TPDO1 feedback received and decodable: θ within the shell's range of the session.
    let tpdo = m["tpdo1_values"].as_array().unwrap();
    assert_eq!(tpdo.len(), 3);
    let theta_rad = tpdo[0][0].as_u64().unwrap() as f64 * THETA_RAD_PER_LSB;
    assert_eq!(
        m["measured_state_sdo"], "abort 0x06010000",
        "0x2001 is PDO-only"
    );
    sim.stop();

    let written: Vec<[i32; 3]> = precess::log::read::topic::<DacWrite>(&log)
        .unwrap()
        .map(|w| w.unwrap().message.codes)
        .collect();
    assert!(written.contains(&[1000, -2000, 3000]), "{written:?}");
    let thetas: Vec<f64> = precess::log::read::topic::<ShellState>(&log)
        .unwrap()
        .map(|s| s.unwrap().message.theta_rad)
        .collect();
    let lo = thetas.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = thetas.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    assert!(
        lo - THETA_RAD_PER_LSB <= theta_rad && theta_rad <= hi + THETA_RAD_PER_LSB,
        "TPDO1 θ {theta_rad} outside the logged [{lo}, {hi}]"
    );
}

#[test]
fn the_eds_lists_what_the_module_serves() {
    // Every object and subindex of the EDS is either readable from the module's dictionary
    // with the EDS's default (for constants) or documented as PDO-only (0x2001 subs).
    let eds = std::fs::read_to_string(repo("config/precess-cia401.eds")).unwrap();
    let cfg = precess::config::Config::load(&repo("config/hil-slcan.toml")).unwrap();
    let cal = precess::config::calibration_from(cfg.backend.calibration.as_ref().unwrap()).unwrap();
    let node =
        precess::wire::peer::CanOpenNode::new(precess::wire::canopen::NodeId::new(1).unwrap(), cal);
    let mut checked = 0;
    let mut section = String::new();
    let mut fields = std::collections::BTreeMap::new();
    let mut check = |section: &str, fields: &std::collections::BTreeMap<String, String>| {
        let (index, sub) = match section.split_once("sub") {
            Some((i, s)) => (i, s.parse::<u8>().unwrap()),
            None if fields.get("ObjectType").map(String::as_str) == Some("0x7") => (section, 0),
            None => return,
        };
        let Ok(index) = u16::from_str_radix(index, 16) else {
            return;
        };
        let default = fields["DefaultValue"].replace("$NODEID+", "");
        let expected = match default.strip_prefix("0x") {
            Some(h) => i64::from_str_radix(h, 16).unwrap(),
            None => default.parse::<i64>().unwrap(),
        };
        let expected = if fields["DefaultValue"].starts_with("$NODEID+") {
            expected + 1
        } else {
            expected
        };
        match canopen_od::upload(&node, index, sub) {
            Ok(data) => {
                let raw = i64::from(data.as_u32());
                let signed = match data.len() {
                    2 => i64::from(data.as_u32() as u16 as i16),
                    4 => i64::from(data.as_u32() as i32),
                    _ => raw,
                };
                assert!(
                    expected == raw || expected == signed,
                    "{index:#06x} sub {sub}: EDS {expected}, module {raw}"
                );
            }
            Err(code) => assert!(
                index == canopen_od::OBJ_MEASURED_STATE && code == 0x0601_0000,
                "{index:#06x} sub {sub}: abort {code:#x}"
            ),
        }
        checked += 1;
    };
    for line in eds.lines().chain(std::iter::once("[end]")) {
        let line = line.trim();
        if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            check(&section, &fields);
            section = name.to_owned();
            fields.clear();
        } else if let Some((k, v)) = line.split_once('=') {
            fields.insert(k.to_owned(), v.to_owned());
        }
    }
    assert_eq!(checked, 49, "entries checked");
}
