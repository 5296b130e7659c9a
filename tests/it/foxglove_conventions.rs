//! The conventions Foxglove users expect (SPEC §11): self-contained JSON schemas on every
//! topic, `/log` as `foxglove.Log`, the `run` metadata record and the source TOML as
//! attachments; and the command-line habits: `-v`/`-q`/`RUST_LOG`, `run --json`,
//! `completions`, `man`.

use crate::common;

use std::collections::BTreeMap;
use std::path::Path;

use common::log_fixtures::{log_time, records_of_tick, servo_state};
use common::process::{assert_success, precess};
use common::{repo, scratch};
use precess::log::{LogOptions, LogWriter, Record, topics};
use serde_json::Value;
use sha2::{Digest, Sha256};

/// `$ref`, `$defs` or `definitions` anywhere in `v` (written here, independently of
/// `precess::log::schema`).
fn references(v: &Value, at: &str, found: &mut Vec<String>) {
    match v {
        Value::Object(m) => {
            for (k, c) in m {
                if k == "$ref" || k == "$defs" || k == "definitions" {
                    found.push(format!("{at}/{k}"));
                }
                references(c, &format!("{at}/{k}"), found);
            }
        }
        Value::Array(a) => {
            for (i, c) in a.iter().enumerate() {
                references(c, &format!("{at}/{i}"), found);
            }
        }
        _ => {}
    }
}

/// Every channel of a finished file: topic → (schema name, schema JSON).
fn schemas(path: &Path) -> BTreeMap<String, (String, Value)> {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().unwrap();
            assert_eq!(s.encoding, "jsonschema", "{}", c.topic);
            (
                c.topic.clone(),
                (s.name.clone(), serde_json::from_slice(&s.data).unwrap()),
            )
        })
        .collect()
}

#[test]
fn every_schema_in_the_file_is_self_contained() {
    let dir = scratch("schemas");
    let path = dir.join("all.mcap");
    // Every optional channel on: the scene and the servo's.
    let options = LogOptions {
        scene: true,
        servo: true,
        ..LogOptions::default()
    };
    let (writer, tx) = LogWriter::create(&path, options).unwrap();
    for r in records_of_tick(0) {
        tx.send_blocking(r);
    }
    tx.send_blocking(Record::servo_state(log_time(0), servo_state(0)));
    writer.finish().unwrap();
    let all = schemas(&path);
    // Every topic of the log, whatever gets added later: the check is over the file's list.
    assert!(all.len() >= 9, "{:?}", all.keys());
    assert!(all.contains_key(topics::SERVO_STATE), "{:?}", all.keys());
    for (topic, (name, schema)) in &all {
        let mut found = Vec::new();
        references(schema, "", &mut found);
        assert!(found.is_empty(), "{topic} ({name}): {found:?}");
        assert_eq!(precess::log::schema::first_reference(schema), None);
        assert_eq!(schema["type"], "object", "{topic}");
    }
    // Nested types are written out where they are used.
    let (_, scene) = &all["/shell/scene"];
    let entity = &scene["properties"]["entities"]["items"];
    assert_eq!(
        entity["properties"]["timestamp"]["properties"]["nsec"]["type"],
        "integer"
    );
    let (_, events) = &all["/events"];
    assert!(
        events["properties"]["data"]
            .to_string()
            .contains("dtheta_rad")
    );
}

#[test]
fn log_topic_is_foxglove_log() {
    let dir = scratch("foxglove-log");
    let path = dir.join("log.mcap");
    let (writer, tx) = LogWriter::create(&path, LogOptions::default()).unwrap();
    use tracing_subscriber::layer::SubscriberExt;
    let layer = precess::log::McapTracingLayer::new(tx.clone())
        .with_clock(|| (1_700_000_000_250_000_000, 0.25));
    tracing::subscriber::with_default(tracing_subscriber::registry().with(layer), || {
        tracing::warn!(channel = 2, "clamp active");
    });
    writer.finish().unwrap();
    let all = schemas(&path);
    let (name, schema) = &all["/log"];
    assert_eq!(name, "foxglove.Log");
    let props = &schema["properties"];
    for field in [
        "timestamp",
        "level",
        "message",
        "name",
        "file",
        "line",
        "t_s",
        "target",
    ] {
        assert!(
            props.get(field).is_some(),
            "foxglove.Log field {field}: {schema:#}"
        );
    }
    assert_eq!(props["timestamp"]["properties"]["sec"]["type"], "integer");
    let levels: Vec<i64> = props["level"]["oneOf"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["const"].as_i64().unwrap())
        .collect();
    assert_eq!(levels, [0, 1, 2, 3, 4, 5]);
    let msgs = common::logs::read_mcap(&path);
    let line = &msgs["/log"][0];
    assert_eq!(line["level"], 3, "WARNING: {line}");
    assert_eq!(line["timestamp"]["sec"], 1_700_000_000u64);
    assert_eq!(line["timestamp"]["nsec"], 250_000_000);
    assert_eq!(line["message"], "clamp active channel=2");
    assert_eq!(line["name"], format!("precess/{}", module_path!()));
    assert!(
        line["file"]
            .as_str()
            .unwrap()
            .ends_with("foxglove_conventions.rs")
    );
    assert!(line["line"].as_u64().unwrap() > 0);
    // The typed reader reads it back, the level comparing to its name.
    let back: Vec<_> = precess::log::read::topic::<precess::log::LogLine>(&path)
        .unwrap()
        .map(|l| l.unwrap().message)
        .collect();
    assert_eq!(back[0].level, "WARN");
    // And so does `log summary`.
    let s = precess::log::summarize(&path).unwrap();
    assert_eq!(s.log_levels.get("WARN"), Some(&1));
}

#[test]
fn a_run_records_its_metadata_and_source_toml() {
    let dir = scratch("run-meta");
    let log = dir.join("run.mcap");
    let out = precess()
        .args([
            "run",
            "config/sim.toml",
            "--virtual-time",
            "--duration",
            "1",
            "--log",
        ])
        .arg(&log)
        .output()
        .unwrap();
    assert_success(&out);
    let mut run = None;
    let mut config = None;
    let mut reader = precess::log::read::open(&log).unwrap();
    while let Some(e) = reader.next_entry() {
        if let precess::log::read::Entry::Metadata(m) = e.unwrap() {
            match m.name.as_str() {
                "run" => run = Some(m.metadata),
                "config" => config = Some(m.metadata),
                _ => {}
            }
        }
    }
    let run = run.expect("a run metadata record");
    let config = config.expect("the config record");
    assert_eq!(run["precess_version"], env!("CARGO_PKG_VERSION"));
    let rev = &run["git_revision"];
    assert!(
        (rev.len() == 40 && rev.chars().all(|c| c.is_ascii_hexdigit()))
            || rev.starts_with("unknown"),
        "{rev}"
    );
    assert!(!run["host"].is_empty());
    assert_eq!(run["armed"], "false");
    assert_eq!(run["virtual_time"], "true");
    assert!(run["realtime"].contains("virtual"), "{}", run["realtime"]);
    let hash: String = Sha256::digest(config["toml"].as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(run["config_sha256"], hash);
    // The source files as written, the file given first.
    let attachments = precess::log::read::attachments(&log).unwrap();
    let names: Vec<&str> = attachments.iter().map(|a| a.name.as_str()).collect();
    assert_eq!(names, ["config/sim.toml", "config/paper.toml"]);
    for a in &attachments {
        assert_eq!(a.media_type, "application/toml");
        assert_eq!(a.data, std::fs::read(repo(&a.name)).unwrap(), "{}", a.name);
    }
    let summary = precess()
        .args(["log", "summary"])
        .arg(&log)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&summary.stdout);
    assert!(text.contains("precess      0.1.0 (git "), "{text}");
}

fn virtual_run(args: &[&str], env: &[(&str, &str)], log: &Path) -> std::process::Output {
    let mut c = precess();
    c.args(args)
        .args(["run", "--virtual-time", "--duration", "1", "--log"])
        .arg(log)
        .env_remove("RUST_LOG");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().unwrap()
}

#[test]
fn verbosity_flags_and_rust_log() {
    let dir = scratch("verbosity");
    let log = dir.join("v.mcap");
    let err = |o: &std::process::Output| String::from_utf8_lossy(&o.stderr).into_owned();
    let default = virtual_run(&[], &[], &log);
    assert_success(&default);
    assert!(!err(&default).contains("run starting"), "{}", err(&default));
    assert!(err(&default).contains("run completed"));
    let verbose = virtual_run(&["-v"], &[], &log);
    assert!(err(&verbose).contains("INFO") && err(&verbose).contains("run starting"));
    let quiet = virtual_run(&["-q"], &[], &log);
    assert_success(&quiet);
    assert_eq!(err(&quiet), "", "-q: errors only");
    // RUST_LOG replaces the flags' level.
    let env = virtual_run(&["-v"], &[("RUST_LOG", "warn")], &log);
    assert!(!err(&env).contains("run starting"), "{}", err(&env));
    let env = virtual_run(&[], &[("RUST_LOG", "precess=info")], &log);
    assert!(err(&env).contains("run starting"), "{}", err(&env));
    let bad = virtual_run(&[], &[("RUST_LOG", "precess=loud")], &log);
    assert_success(&bad);
    assert!(
        err(&bad).contains("ignoring RUST_LOG=\"precess=loud\""),
        "{}",
        err(&bad)
    );
    // `/log` in the file keeps INFO whatever stderr shows.
    let s = precess::log::summarize(&log).unwrap();
    assert!(s.log_levels.get("INFO").copied().unwrap_or(0) >= 1);
    let both = precess()
        .args(["-v", "-q", "uc", "threshold", "config/paper.toml"])
        .output()
        .unwrap();
    assert_eq!(both.status.code(), Some(2));
}

#[test]
fn run_json_prints_the_final_summary() {
    let dir = scratch("json");
    let log = dir.join("j.mcap");
    let out = virtual_run(&[], &[], &log);
    let text_report = String::from_utf8_lossy(&out.stderr).into_owned();
    let out = precess()
        .args([
            "run",
            "--virtual-time",
            "--duration",
            "2",
            "--json",
            "--log",
        ])
        .arg(&log)
        .output()
        .unwrap();
    assert_success(&out);
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["exit"], "completed");
    assert_eq!(v["ticks"], 2001);
    assert!(v["timing"]["lateness_us"]["p99"].is_number());
    assert!(v["timing"]["work_us"]["p99"].is_number());
    assert_eq!(v["last_out_v"], serde_json::json!([0.0, 0.0, 0.0]));
    assert_eq!(v["log"]["path"], log.display().to_string());
    assert_eq!(v["log"]["records_dropped"], 0);
    assert_eq!(v["log"]["failed"], false);
    assert_eq!(v["log"]["error"], Value::Null);
    assert_eq!(v["live"], Value::Null);
    assert_eq!(v["servo"], Value::Null);
    assert_eq!(v["feedback_lost"], Value::Null);
    assert_eq!(v["trips"], 0);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !err.contains("run completed"),
        "the report is the JSON: {err}"
    );
    assert!(text_report.contains("run completed"));
    // No file at all: no log object.
    let out = precess()
        .args([
            "run",
            "--virtual-time",
            "--duration",
            "1",
            "--no-log",
            "--json",
        ])
        .output()
        .unwrap();
    assert_success(&out);
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["exit"], "completed");
    assert_eq!(v["log"], Value::Null);
    // The live view is fed by the log writer: not without a log.
    let out = precess()
        .args(["run", "--virtual-time", "--no-log", "--live=127.0.0.1:0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn completions_and_man_page() {
    for shell in ["bash", "zsh", "fish", "elvish", "powershell"] {
        let out = precess().args(["completions", shell]).output().unwrap();
        assert_success(&out);
        let text = String::from_utf8_lossy(&out.stdout);
        for word in ["precess", "run", "--live", "--virtual-time", "completions"] {
            assert!(text.contains(word), "{shell}: no {word}");
        }
    }
    // The bash script is valid bash.
    let script = precess()
        .args(["completions", "bash"])
        .output()
        .unwrap()
        .stdout;
    let dir = scratch("completions");
    let file = dir.join("precess.bash");
    std::fs::write(&file, script).unwrap();
    let check = std::process::Command::new("bash")
        .arg("-n")
        .arg(&file)
        .output()
        .unwrap();
    assert_success(&check);
    let bad = precess().args(["completions", "tcsh"]).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("tcsh"));

    let man = precess().arg("man").output().unwrap();
    assert_success(&man);
    let roff = String::from_utf8_lossy(&man.stdout);
    assert!(
        roff.contains(".TH precess 1"),
        "{}",
        &roff[..200.min(roff.len())]
    );
    for word in [
        "Real\\-time actuation controller",
        "completions",
        "\\-\\-verbose",
        "\\-\\-quiet",
    ] {
        assert!(roff.contains(word), "man page lacks {word}");
    }
}
