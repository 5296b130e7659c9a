//! MCAP round trips through the public `precess::log` API: what the writer writes, the mcap
//! crate (streaming and indexed readers), `precess::log::read` and `summarize` read back;
//! truncated files from killed runs; a full queue counted in the file.

use crate::common;

use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::time::Duration;

use common::log_fixtures::*;
use common::scratch;
use precess::log::read::{self, Entry};
use precess::log::{
    ActuationCommand, DacWrite, Event, EventKind, EventRecord, LogError, LogLine, LogOptions,
    LogWriter, LoopTiming, McapTracingLayer, ReadStatus, Record, SceneUpdate, ShellMeasured,
    ShellState, TopicMessage, summarize, topics,
};
use serde::de::DeserializeOwned;

const ALL_TOPICS: [&str; 8] = [
    topics::ACTUATION_COMMAND,
    topics::DAC_WRITE,
    topics::SHELL_STATE,
    topics::SHELL_MEASURED,
    topics::LOOP_TIMING,
    topics::EVENTS,
    topics::LOG,
    topics::SHELL_SCENE,
];

fn config_metadata() -> BTreeMap<String, String> {
    let json = serde_json::json!({
        "backend": {"kind": "slcan"},
        "waveform": {"amplitude_v": 1200.0, "rate_rad_per_s": 0.0209439510},
        "loop": {"rate_hz": 1000},
    });
    BTreeMap::from([
        (
            "toml".to_owned(),
            "[backend]\nkind = \"slcan\"\n".to_owned(),
        ),
        ("json".to_owned(), json.to_string()),
    ])
}

/// Writes `n` ticks of every topic; returns the finished file's bytes.
fn write_run(path: &Path, n: u64, chunk_size: u64) -> (precess::log::LogStats, Vec<u8>) {
    let options = LogOptions {
        chunk_size,
        scene: true,
        metadata: config_metadata(),
        ..LogOptions::default()
    };
    let (writer, tx) = LogWriter::create(path, options).unwrap();
    for i in 0..n {
        for rec in records_of_tick(i) {
            assert!(tx.send(rec), "queue of 65536 must not fill here");
        }
    }
    let stats = writer.finish().unwrap();
    (stats, std::fs::read(path).unwrap())
}

fn decode_all<T: DeserializeOwned>(msgs: &[mcap::Message<'static>]) -> Vec<T> {
    msgs.iter()
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect()
}

/// `T`'s topic read by [`typed_messages`] equals what the mcap crate's stream decoded.
fn same_through_log_read<T>(path: &Path, by_topic: &HashMap<String, Vec<mcap::Message<'static>>>)
where
    T: TopicMessage + DeserializeOwned + PartialEq + std::fmt::Debug,
{
    assert_eq!(
        typed_messages::<T>(path),
        decode_all::<T>(&by_topic[T::TOPIC]),
        "{}",
        T::TOPIC
    );
}

#[test]
fn every_topic_round_trips_through_streaming_and_indexed_readers() {
    const N: u64 = 500;
    let dir = scratch("roundtrip");
    // A nested directory that does not exist yet: create() makes it.
    let path = dir.join("nested/run.mcap");
    let (stats, bytes) = write_run(&path, N, 16 * 1024);
    assert_eq!(stats.records_written, 8 * N);
    assert_eq!(stats.records_dropped, 0);
    assert_eq!(stats.bytes, bytes.len() as u64);

    // Streaming reader: counts, order, schemas, JSON back to the same values.
    let mut by_topic: HashMap<String, Vec<mcap::Message<'static>>> = HashMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        by_topic.entry(m.channel.topic.clone()).or_default().push(m);
    }
    for topic in ALL_TOPICS {
        let msgs = &by_topic[topic];
        assert_eq!(msgs.len() as u64, N, "{topic}");
        let ch = &msgs[0].channel;
        assert_eq!(ch.message_encoding, "json", "{topic}");
        let schema = ch.schema.as_ref().expect("every channel has a schema");
        assert_eq!(schema.encoding, "jsonschema", "{topic}");
        let schema_json: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
        assert!(
            schema_json["properties"].is_object(),
            "{topic}: {schema_json}"
        );
        for w in msgs.windows(2) {
            assert!(w[0].log_time <= w[1].log_time, "{topic} out of order");
            assert_eq!(w[0].log_time, w[0].publish_time);
            assert_eq!(w[1].sequence, w[0].sequence + 1, "{topic}");
        }
        assert_eq!(msgs[0].log_time, log_time(0));
        assert_eq!(msgs[N as usize - 1].log_time, log_time(N - 1));
    }
    let schema_name = |t: &str| by_topic[t][0].channel.schema.as_ref().unwrap().name.clone();
    assert_eq!(schema_name(topics::SHELL_SCENE), "foxglove.SceneUpdate");
    assert_eq!(
        schema_name(topics::ACTUATION_COMMAND),
        "precess.ActuationCommand"
    );
    assert_eq!(schema_name(topics::EVENTS), "precess.Event");
    let cmd_schema: serde_json::Value = serde_json::from_slice(
        &by_topic[topics::ACTUATION_COMMAND][0]
            .channel
            .schema
            .as_ref()
            .unwrap()
            .data,
    )
    .unwrap();
    for field in [
        "t_s",
        "phase_rad",
        "amplitude_v",
        "envelope",
        "raw_v",
        "out_v",
        "clamped",
        "slew_limited",
    ] {
        assert!(cmd_schema["properties"].get(field).is_some(), "{field}");
    }

    let ids: Vec<u64> = (0..N).collect();
    assert_eq!(
        decode_all::<ActuationCommand>(&by_topic[topics::ACTUATION_COMMAND]),
        ids.iter().map(|&i| command(i)).collect::<Vec<_>>()
    );
    assert_eq!(
        decode_all::<DacWrite>(&by_topic[topics::DAC_WRITE]),
        ids.iter().map(|&i| dac_write(i)).collect::<Vec<_>>()
    );
    assert_eq!(
        decode_all::<ShellState>(&by_topic[topics::SHELL_STATE]),
        ids.iter().map(|&i| shell_state(i)).collect::<Vec<_>>()
    );
    assert_eq!(
        decode_all::<ShellMeasured>(&by_topic[topics::SHELL_MEASURED]),
        ids.iter().map(|&i| shell_measured(i)).collect::<Vec<_>>()
    );
    assert_eq!(
        decode_all::<LoopTiming>(&by_topic[topics::LOOP_TIMING]),
        ids.iter().map(|&i| timing(i)).collect::<Vec<_>>()
    );
    assert_eq!(
        decode_all::<LogLine>(&by_topic[topics::LOG]),
        ids.iter().map(|&i| log_line(i)).collect::<Vec<_>>()
    );
    assert_eq!(
        decode_all::<SceneUpdate>(&by_topic[topics::SHELL_SCENE]),
        ids.iter().map(|&i| scene(i)).collect::<Vec<_>>()
    );
    // The typed reader of `precess::log::read` gives the same messages, at the same times.
    same_through_log_read::<ActuationCommand>(&path, &by_topic);
    same_through_log_read::<DacWrite>(&path, &by_topic);
    same_through_log_read::<ShellState>(&path, &by_topic);
    same_through_log_read::<ShellMeasured>(&path, &by_topic);
    same_through_log_read::<LoopTiming>(&path, &by_topic);
    same_through_log_read::<LogLine>(&path, &by_topic);
    same_through_log_read::<SceneUpdate>(&path, &by_topic);
    same_through_log_read::<Event>(&path, &by_topic);
    let events = decode_all::<Event>(&by_topic[topics::EVENTS]);
    for (ev, &i) in events.iter().zip(&ids) {
        let (kind, detail) = event_parts(i);
        assert_eq!(
            *ev,
            EventRecord::new(t_s(i), kind, detail).to_event(),
            "#{i}"
        );
    }
    // The detail text as a user (or a script) reads it.
    assert_eq!(events[1].kind, EventKind::Snap);
    assert_eq!(events[1].detail, "phase_rad=0.5 dtheta_rad=-2");
    assert_eq!(events[4].detail, "channel=0 reason=nonfinite_command");
    assert_eq!(events[6].detail, "note 6");
    assert!(events[6].data.is_none());
    let raw_event: serde_json::Value =
        serde_json::from_slice(&by_topic[topics::EVENTS][2].data).unwrap();
    assert_eq!(raw_event["kind"], "clamp");
    let raw_dac: serde_json::Value =
        serde_json::from_slice(&by_topic[topics::DAC_WRITE][7].data).unwrap();
    assert_eq!(raw_dac["backend"], "slcan");
    assert_eq!(raw_dac["result"], "bus_off");

    // Indexed reader: summary section, statistics, metadata, every chunk.
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("finished file has a summary");
    let st = summary.stats.as_ref().unwrap();
    assert_eq!(st.message_count, 8 * N);
    assert_eq!(st.channel_count, 8);
    assert_eq!(st.schema_count, 8);
    assert_eq!(st.metadata_count, 1);
    assert_eq!(st.message_start_time, log_time(0));
    assert_eq!(st.message_end_time, log_time(N - 1));
    assert_eq!(summary.channels.len(), 8);
    assert!(summary.schemas.values().all(|s| s.encoding == "jsonschema"));
    assert_eq!(summary.metadata_indexes.len(), 1);
    assert_eq!(summary.metadata_indexes[0].name, "config");
    let meta = mcap::read::metadata(&bytes, &summary.metadata_indexes[0]).unwrap();
    assert_eq!(meta.name, "config");
    assert_eq!(meta.metadata, config_metadata());
    assert!(summary.chunk_indexes.len() > 3, "16 KiB chunks: several");
    assert!(
        summary
            .chunk_indexes
            .iter()
            .all(|c| c.compression == "zstd")
    );
    let mut in_chunks = 0;
    for idx in &summary.chunk_indexes {
        for m in summary.stream_chunk(&bytes, idx).unwrap() {
            let m = m.unwrap();
            assert!(idx.message_start_time <= m.log_time && m.log_time <= idx.message_end_time);
            in_chunks += 1;
        }
    }
    assert_eq!(in_chunks, 8 * N);

    // summarize() on the complete file.
    let s = summarize(&path).unwrap();
    assert!(!s.truncated, "{:?}", s.read_error);
    for topic in ALL_TOPICS {
        assert_eq!(s.message_counts[topic], N, "{topic}");
    }
    assert_eq!(s.messages, 8 * N);
    assert_eq!(s.ticks, N);
    assert_eq!(s.first_log_time_ns, Some(0));
    assert_eq!(s.last_log_time_ns, Some(log_time(N - 1)));
    assert!((s.duration_s - 0.499).abs() < 1e-12);
    assert_eq!(s.backend.as_deref(), Some("slcan"));
    assert_eq!(s.amplitude_v, Some(1200.0));
    assert_eq!(s.loop_rate_hz, Some(1000.0));
    assert_eq!(
        s.config.as_ref().unwrap()["waveform"]["rate_rad_per_s"],
        0.0209439510
    );
    let lat = s.lateness_us.unwrap();
    // Lateness is i µs for i in 0..500.
    assert!((lat.p50 - 249.5).abs() < 2.0, "{lat:?}");
    assert!((lat.p99 - 494.0).abs() < 2.0, "{lat:?}");
    assert!((lat.max - 499.0).abs() < 1.0, "{lat:?}");
    assert!(lat.p50 <= lat.p99 && lat.p99 <= lat.p999 && lat.p999 <= lat.max);
    assert!((s.work_us.unwrap().p50 - 2.0).abs() < 0.01);
    assert_eq!(s.overruns, 49);
    assert_eq!(s.clamped_ticks, [50, 0, 100]);
    assert_eq!(s.slew_limited_ticks, [0, 125, 0]);
    // Snap events at i % 7 == 1 (72), states with snap at i % 100 == 42 (5): the larger.
    assert_eq!(s.snaps, 72);
    assert_eq!(s.faults.len(), 71);
    assert_eq!(s.faults[0].detail, "channel=0 reason=nonfinite_command");
    assert!((s.faults[0].t_s - t_s(4)).abs() < 1e-15);
    assert_eq!(s.events["start"], 72);
    assert_eq!(s.events["info"], 71);
    assert_eq!(s.dropped_records, 0);
    assert_eq!(s.last_out_v, Some([0.0; 3]));
    assert_eq!(s.undecodable, 0);
    let text = s.to_string();
    for needle in [
        "status       complete",
        "backend slcan",
        "500 ticks",
        "/actuation/command",
        "faults       71",
        "last output  [0.000, 0.000, 0.000] V",
        "dropped      0 records",
        "... and 61 more",
    ] {
        assert!(text.contains(needle), "missing {needle:?} in\n{text}");
    }
    let json = serde_json::to_value(&s).unwrap();
    assert_eq!(json["truncated"], false);
    assert_eq!(json["ticks"], N);
    assert!(json["lateness_us"]["p999"].is_number());
}

/// Sends tick records for `range` on every topic but the scene.
fn send_ticks(tx: &precess::log::LogSender, range: std::ops::Range<u64>) {
    for i in range {
        for rec in records_of_tick(i).into_iter().take(7) {
            assert!(tx.send(rec));
        }
    }
}

#[test]
fn copy_of_an_open_log_is_summarised_up_to_the_last_flush() {
    let dir = scratch("killed");
    let path = dir.join("run.mcap");
    let options = LogOptions {
        // Only explicit flushes during the test; small chunks so a partial chunk is on disk.
        flush_interval: Duration::from_secs(3600),
        chunk_size: 8 * 1024,
        ..LogOptions::default()
    }
    .with_config(
        config_metadata()["toml"].clone(),
        config_metadata()["json"].clone(),
    );
    assert_eq!(options.metadata, config_metadata());
    let (writer, tx) = LogWriter::create(&path, options).unwrap();

    // Straight after creation the header, channels and config are on disk.
    let empty = dir.join("empty.mcap");
    std::fs::copy(&path, &empty).unwrap();
    let s = summarize(&empty).unwrap();
    assert!(s.truncated);
    assert_eq!(s.messages, 0);
    assert_eq!(s.backend.as_deref(), Some("slcan"));

    send_ticks(&tx, 0..300);
    writer.flush().unwrap();
    let flushed = dir.join("flushed.mcap");
    std::fs::copy(&path, &flushed).unwrap();

    // More records, no flush: the copy has full chunks and maybe a half-written one.
    send_ticks(&tx, 300..1000);
    std::thread::sleep(Duration::from_millis(50));
    let killed = dir.join("killed.mcap");
    std::fs::copy(&path, &killed).unwrap();

    // The streaming mcap reader recovers the flushed messages, then reports the damage.
    let bytes = std::fs::read(&flushed).unwrap();
    assert!(mcap::Summary::read(&bytes).is_err() || mcap::Summary::read(&bytes).unwrap().is_none());
    let mut ok = 0;
    let mut failed = false;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        match m {
            Ok(_) => ok += 1,
            Err(_) => {
                failed = true;
                break;
            }
        }
    }
    assert_eq!(ok, 7 * 300);
    assert!(failed, "an unfinished file ends in an error");
    // `precess::log::read` too, and says so.
    let mut timings = read::topic::<LoopTiming>(&flushed).unwrap();
    assert_eq!(timings.by_ref().map(Result::unwrap).count(), 300);
    assert!(matches!(timings.status(), ReadStatus::Truncated { .. }));
    assert!(matches!(
        timings.require_complete(),
        Err(LogError::Truncated { .. })
    ));

    let s = summarize(&flushed).unwrap();
    assert!(s.truncated);
    assert!(s.read_error.is_some());
    assert_eq!(s.messages, 7 * 300);
    assert_eq!(s.ticks, 300);
    assert_eq!(s.message_counts[topics::LOOP_TIMING], 300);
    assert_eq!(s.last_log_time_ns, Some(log_time(299)));
    assert_eq!(s.last_out_v, Some([0.0; 3]), "tick 299 ends at 0 V");
    assert!(s.to_string().contains("TRUNCATED"), "{s}");

    let s = summarize(&killed).unwrap();
    assert!(s.truncated);
    assert!(s.messages >= 7 * 300, "{}", s.messages);
    assert!(s.messages <= 7 * 1000);

    let stats = writer.finish().unwrap();
    assert_eq!(stats.records_written, 7 * 1000);
    let s = summarize(&path).unwrap();
    assert!(!s.truncated);
    assert_eq!(s.messages, 7 * 1000);
}

#[test]
fn truncated_at_any_byte_recovers_exactly_the_complete_chunks() {
    let dir = scratch("cut");
    let path = dir.join("run.mcap");
    let (_, bytes) = write_run(&path, 400, 8 * 1024);
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    // Messages per chunk, from the index.
    let chunks: Vec<(u64, u64)> = summary
        .chunk_indexes
        .iter()
        .map(|idx| {
            let n = summary.stream_chunk(&bytes, idx).unwrap().count() as u64;
            (idx.chunk_start_offset + idx.chunk_length, n)
        })
        .collect();
    assert!(chunks.len() > 10);
    let data_end = chunks.last().unwrap().0 as usize;
    let meta = &summary.metadata_indexes[0];
    let metadata_end = (meta.offset + meta.length) as usize;
    let expected_at = |cut: usize| -> u64 {
        chunks
            .iter()
            .filter(|(end, _)| *end as usize <= cut)
            .map(|(_, n)| n)
            .sum()
    };
    let mut cuts: Vec<usize> = chunks.iter().map(|(end, _)| *end as usize).collect();
    cuts.extend(chunks.iter().map(|(end, _)| *end as usize - 1));
    cuts.extend(chunks.iter().map(|(end, _)| *end as usize + 5));
    cuts.extend((1..40).map(|k| k * bytes.len() / 40));
    cuts.push(bytes.len() - 1);
    let cut_path = dir.join("cut.mcap");
    for cut in cuts {
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        let s = summarize(&cut_path).unwrap_or_else(|e| panic!("cut at {cut}: {e}"));
        assert!(s.truncated, "cut at {cut}");
        let expected = expected_at(cut.min(data_end));
        assert_eq!(s.messages, expected, "cut at {cut} of {}", bytes.len());
        if cut >= metadata_end {
            assert_eq!(s.backend.as_deref(), Some("slcan"), "cut at {cut}");
        } else {
            assert_eq!(s.config, None, "cut at {cut}");
        }
    }
    // Not an MCAP file at all: an error naming the file.
    for cut in [0, 5] {
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        let err = summarize(&cut_path).unwrap_err();
        assert!(matches!(err, LogError::NotMcap { .. }), "{err}");
        assert!(err.to_string().contains("cut.mcap"), "{err}");
    }
    let err = summarize(&dir.join("missing.mcap")).unwrap_err();
    assert!(matches!(err, LogError::Read { .. }));
    assert!(err.to_string().contains("missing.mcap"), "{err}");
}

#[test]
fn a_full_queue_is_counted_in_the_file() {
    let dir = scratch("dropped");
    let path = dir.join("run.mcap");
    let options = LogOptions {
        queue_capacity: 4,
        ..LogOptions::default()
    };
    let (writer, tx) = LogWriter::create(&path, options).unwrap();
    let start = std::time::Instant::now();
    let accepted = (0..2000u64)
        .filter(|&i| tx.send(Record::loop_timing(log_time(i), timing(i))))
        .count() as u64;
    assert!(
        start.elapsed() < Duration::from_millis(500),
        "send never waits"
    );
    let dropped = tx.dropped();
    assert_eq!(accepted + dropped, 2000);
    assert!(
        dropped > 0,
        "a burst of 2000 into a queue of 4 must overflow"
    );
    assert_eq!(writer.dropped(), dropped);
    let stats = writer.finish().unwrap();
    assert_eq!(stats.records_dropped, dropped);

    let mut timings = 0;
    let mut dropped_events = Vec::new();
    let mut reader = read::open(&path).unwrap();
    while let Some(entry) = reader.next_entry() {
        let Entry::Message(m) = entry.unwrap() else {
            continue;
        };
        match m.channel.topic.as_str() {
            topics::LOOP_TIMING => timings += 1,
            topics::EVENTS => {
                let ev: Event = m.decode().unwrap();
                assert_eq!(ev.kind, EventKind::DroppedRecords);
                dropped_events.push(ev);
            }
            t => panic!("unexpected topic {t}"),
        }
    }
    reader.require_complete().unwrap();
    assert_eq!(timings, accepted);
    let last = dropped_events.last().expect("a dropped_records event");
    assert_eq!(last.detail, format!("n={dropped}"));
    assert_eq!(
        stats.records_written,
        accepted + dropped_events.len() as u64
    );
    let s = summarize(&path).unwrap();
    assert_eq!(s.dropped_records, dropped);
    assert!(
        s.to_string()
            .contains(&format!("dropped      {dropped} records"))
    );
}

#[test]
fn blocking_send_loses_nothing_through_a_tiny_queue() {
    let dir = scratch("blocking");
    let path = dir.join("run.mcap");
    let options = LogOptions {
        queue_capacity: 8,
        ..LogOptions::default()
    };
    let (writer, tx) = LogWriter::create(&path, options).unwrap();
    let producers: Vec<_> = (0..2u64)
        .map(|p| {
            let tx = tx.clone();
            std::thread::spawn(move || {
                for i in 0..3000u64 {
                    let tick = p * 10_000 + i;
                    assert!(tx.send_blocking(Record::loop_timing(log_time(tick), timing(tick))));
                }
            })
        })
        .collect();
    for p in producers {
        p.join().unwrap();
    }
    let stats = writer.finish().unwrap();
    assert_eq!(stats.records_dropped, 0);
    assert_eq!(stats.records_written, 6000);
    assert_eq!(summarize(&path).unwrap().ticks, 6000);
    // After finish, senders are refused and counted, never block.
    assert!(!tx.send(Record::loop_timing(0, timing(0))));
    assert!(!tx.send_blocking(Record::loop_timing(0, timing(0))));
}

#[test]
fn tracing_events_at_info_and_above_go_to_the_log_topic() {
    use tracing_subscriber::layer::SubscriberExt;
    let dir = scratch("tracing");
    let path = dir.join("run.mcap");
    let (writer, tx) = LogWriter::create(&path, LogOptions::default()).unwrap();
    let layer = McapTracingLayer::new(tx.clone()).with_clock(|| (7_000, 0.007));
    let subscriber = tracing_subscriber::registry().with(layer);
    tracing::subscriber::with_default(subscriber, || {
        tracing::info!(backend = "sim", "run started");
        tracing::debug!("not forwarded");
        tracing::warn!(channel = 2, "clamp active");
        tracing::error!("backend lost");
    });
    writer.finish().unwrap();
    let lines: Vec<(u64, LogLine)> = read_typed::<LogLine>(&path)
        .into_iter()
        .map(|s| (s.log_time_ns, s.message))
        .collect();
    assert_eq!(lines.len(), 3, "{lines:?}");
    assert!(lines.iter().all(|(t, l)| *t == 7_000 && l.t_s == 0.007));
    assert_eq!(lines[0].1.level, "INFO");
    assert_eq!(lines[0].1.message, "run started backend=sim");
    assert_eq!(lines[0].1.target, module_path!());
    assert_eq!(lines[1].1.level, "WARN");
    assert_eq!(lines[1].1.message, "clamp active channel=2");
    assert_eq!(lines[2].1.level, "ERROR");
}

#[test]
fn dropping_the_writer_still_finishes_the_file() {
    let dir = scratch("drop");
    let path = dir.join("run.mcap");
    {
        let (_writer, tx) = LogWriter::create(&path, LogOptions::default()).unwrap();
        send_ticks(&tx, 0..10);
    }
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("finished by Drop");
    assert_eq!(summary.stats.unwrap().message_count, 70);
    // Scene disabled: no /shell/scene channel, and scene records are ignored.
    assert!(
        summary
            .channels
            .values()
            .all(|c| c.topic != topics::SHELL_SCENE)
    );
    assert!(!summarize(&path).unwrap().truncated);
}

#[test]
fn scene_records_are_ignored_unless_enabled() {
    let dir = scratch("scene_off");
    let path = dir.join("run.mcap");
    let (writer, tx) = LogWriter::create(&path, LogOptions::default()).unwrap();
    assert!(tx.send(Record::scene(0, scene(0))));
    assert!(tx.send(Record::loop_timing(0, timing(0))));
    let stats = writer.finish().unwrap();
    assert_eq!(stats.records_written, 1);
    let s = summarize(&path).unwrap();
    assert_eq!(s.message_counts.get(topics::SHELL_SCENE), None);
    assert_eq!(s.config, None, "empty metadata: no config");
}

#[test]
fn creation_errors_name_the_file() {
    let dir = scratch("create_err");
    let blocker = dir.join("a_file");
    std::fs::write(&blocker, b"x").unwrap();
    let path = blocker.join("run.mcap");
    let err = LogWriter::create(&path, LogOptions::default()).unwrap_err();
    assert!(matches!(err, LogError::Create { .. }), "{err}");
    assert!(err.to_string().contains("a_file/run.mcap"), "{err}");
    let err = LogWriter::create(
        &dir.join("x.mcap"),
        LogOptions {
            queue_capacity: 0,
            ..LogOptions::default()
        },
    )
    .unwrap_err();
    assert!(matches!(err, LogError::InvalidOptions { .. }), "{err}");
}

/// Not a timed test: prints the writer's throughput for a virtual-time run with full logging
/// (`cargo test --test it log_roundtrip:: -- --ignored --nocapture`).
#[test]
#[ignore]
fn writer_throughput() {
    let dir = scratch("throughput");
    let path = dir.join("run.mcap");
    let (writer, tx) = LogWriter::create(&path, LogOptions::default()).unwrap();
    let ticks = 100_000u64;
    let start = std::time::Instant::now();
    for i in 0..ticks {
        let lt = log_time(i);
        tx.send_blocking(Record::command(lt, command(i)));
        tx.send_blocking(Record::dac_write(lt, dac_write(i)));
        tx.send_blocking(Record::shell_state(lt, shell_state(i)));
        tx.send_blocking(Record::loop_timing(lt, timing(i)));
    }
    let stats = writer.finish().unwrap();
    let write_s = start.elapsed().as_secs_f64();
    let start = std::time::Instant::now();
    let s = summarize(&path).unwrap();
    let read_s = start.elapsed().as_secs_f64();
    println!(
        "{ticks} ticks, {} records, {} bytes: write {write_s:.3} s ({:.0} ticks/s), summarize {read_s:.3} s",
        stats.records_written,
        stats.bytes,
        ticks as f64 / write_s
    );
    assert_eq!(s.ticks, ticks);
}
