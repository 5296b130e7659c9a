//! The run log's file format as other tools see it: the JSON schemas registered for every
//! topic are exactly the contract's (golden files, `tests/fixtures/schemas/`, written by the
//! build before the log's own MCAP writer and encoders replaced the `mcap` crate's writer and
//! serde_json on the hot path), the messages are serde_json's bytes, and python's `mcap`
//! package reads a run's file both ways (seeking and streaming, CRCs checked) with the same
//! messages as the Rust reader (`tests/mcap-py/read.py`, installed by
//! `tests/mcap-py/setup.sh` into `target/mcap-venv`).
//!
//! Needs python3 (≥ 3.9, venv) and PyPI for the python test. Without python the test says
//! so and passes, unless `PRECESS_PEER_TESTS=require` (set by `.ci/run`).

use crate::common;

use std::collections::BTreeMap;
use std::process::{Command, Stdio};

use common::process::{assert_success, precess};
use common::{repo, scratch};
use precess::log::schema::inline_schema_for;
use precess::log::{
    ActuationCommand, DacWrite, Event, LogLine, LoopTiming, ServoState, ShellMeasured, ShellState,
    TopicMessage,
};
use serde_json::Value;

fn golden<T: TopicMessage>() {
    let path = repo(&format!("tests/fixtures/schemas/{}.json", T::SCHEMA_NAME));
    let want = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let got = serde_json::to_vec(&inline_schema_for::<T>()).unwrap();
    assert_eq!(
        String::from_utf8(got).unwrap(),
        String::from_utf8(want).unwrap(),
        "the schema of {} changed",
        T::TOPIC
    );
}

#[test]
fn schemas_are_the_contract_byte_for_byte() {
    golden::<ActuationCommand>();
    golden::<DacWrite>();
    golden::<ShellState>();
    golden::<ShellMeasured>();
    golden::<LoopTiming>();
    golden::<ServoState>();
    golden::<Event>();
    golden::<LogLine>();
}

fn python_reader() -> Option<String> {
    let out = Command::new("bash")
        .arg(repo("tests/mcap-py/setup.sh"))
        .env(
            "CARGO_TARGET_DIR",
            std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
                .parent()
                .unwrap(),
        )
        .stderr(Stdio::inherit())
        .output()
        .expect("run tests/mcap-py/setup.sh");
    let required = std::env::var("PRECESS_PEER_TESTS").as_deref() == Ok("require");
    if out.status.code() == Some(3) && !required {
        eprintln!("skipped: python3 with venv not available (PRECESS_PEER_TESTS=require fails)");
        return None;
    }
    assert!(
        out.status.success(),
        "tests/mcap-py/setup.sh failed: {}",
        out.status
    );
    let text = String::from_utf8_lossy(&out.stdout);
    Some(text.lines().last().unwrap().to_owned())
}

#[test]
fn python_mcap_reads_a_run_log_like_the_rust_reader() {
    let Some(python) = python_reader() else {
        return;
    };
    let dir = scratch("log-format-python");
    let log = dir.join("run.mcap");
    let out = precess()
        .args([
            "run",
            "config/sim.toml",
            "--virtual-time",
            "--duration",
            "6",
            "-q",
        ])
        .arg("--log")
        .arg(&log)
        .current_dir(repo("."))
        .output()
        .unwrap();
    assert_success(&out);
    let venv = std::path::Path::new(&python)
        .parent()
        .unwrap()
        .parent()
        .unwrap();
    let out = Command::new(&python)
        .arg(venv.join("read.py"))
        .arg(&log)
        .stderr(Stdio::inherit())
        .output()
        .expect("run read.py");
    assert!(out.status.success(), "read.py failed: {}", out.status);
    let py: Value = serde_json::from_slice(&out.stdout).unwrap();

    // The Rust reader's view of the same file.
    let mut reader = precess::log::read::open(&log).unwrap();
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let mut first: BTreeMap<String, Value> = BTreeMap::new();
    let mut last: BTreeMap<String, Value> = BTreeMap::new();
    let mut metadata = Vec::new();
    while let Some(entry) = reader.next_entry() {
        match entry.unwrap() {
            precess::log::read::Entry::Message(m) => {
                let topic = m.channel.topic.clone();
                *counts.entry(topic.clone()).or_default() += 1;
                let v: Value = m.decode().unwrap();
                first.entry(topic.clone()).or_insert_with(|| v.clone());
                last.insert(topic, v);
            }
            precess::log::read::Entry::Metadata(md) => metadata.push(md.name.clone()),
        }
    }
    reader.require_complete().unwrap();
    let total: u64 = counts.values().sum();
    assert!(counts["/shell/state"] > 5000, "{counts:?}");
    assert_eq!(py["message_count"], total);
    assert_eq!(
        py["streamed_messages"], total,
        "python's stream reader (CRCs checked)"
    );
    assert_eq!(py["metadata"], serde_json::json!(metadata));
    assert_eq!(
        py["attachments"],
        serde_json::json!(["config/sim.toml", "config/paper.toml"])
    );
    for (topic, n) in &counts {
        let t = &py["topics"][topic];
        assert_eq!(t["count"], *n, "{topic}");
        assert_eq!(t["schema_encoding"], "jsonschema");
        assert_eq!(t["message_encoding"], "json");
        // Same values (python parses floats to the same doubles).
        assert_eq!(t["first"], first[topic], "{topic}");
        assert_eq!(t["last"], last[topic], "{topic}");
    }
    assert_eq!(py["topics"]["/shell/state"]["schema"], "precess.ShellState");
}
