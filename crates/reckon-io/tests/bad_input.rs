//! The bad-input corpus (issue 6): every case gives a clear error naming the file (and topic,
//! offset or line where there is one) or a counted skip — never a panic, never a partial
//! output file, never silently changed numbers. Fixtures are built here with reckon's own
//! writers; no binary files live in the repository.

mod common;

use reckon_core::msg::{Header, Message, Record, Twist, TwistStamped};
use reckon_io::fixtures::{sample_records, synthetic_drive};
use reckon_io::mcap_io::{McapCompression, McapWriteOptions, McapWriter};
use reckon_io::{IoError, TopicMap, open_recording};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn write_mcap(path: &Path, recs: &[Record], compression: McapCompression) {
    let mut w = McapWriter::create_with(
        path,
        McapWriteOptions {
            compression,
            chunk_size: 4096,
            ..Default::default()
        },
    )
    .unwrap();
    w.write_all(recs).unwrap();
    w.finish().unwrap();
}

fn drive(seconds: f64) -> Vec<Record> {
    synthetic_drive(seconds, 100.0, 50.0).collect()
}

/// Reads everything: Ok(records) or the first error.
fn read_all(path: &Path) -> Result<Vec<Record>, IoError> {
    open_recording(path)?.collect()
}

fn err_text(path: &Path) -> String {
    match read_all(path) {
        Ok(r) => panic!("{} read fine ({} records)", path.display(), r.len()),
        Err(e) => e.to_string(),
    }
}

#[test]
fn truncated_mcap_at_many_offsets_is_an_error_naming_the_file() {
    let dir = common::tmpdir("trunc");
    let full = dir.join("full.mcap");
    let recs = drive(3.0);
    write_mcap(&full, &recs, McapCompression::Zstd);
    let bytes = std::fs::read(&full).unwrap();
    let n = bytes.len();
    let cuts = [
        1,
        7,
        8,
        20,
        100,
        n / 5,
        n / 3,
        n / 2,
        2 * n / 3,
        n - 200,
        n - 40,
        n - 9,
        n - 1,
    ];
    for cut in cuts {
        let p = dir.join(format!("cut{cut}.mcap"));
        std::fs::write(&p, &bytes[..cut]).unwrap();
        let e = err_text(&p);
        assert!(e.contains(&p.display().to_string()), "cut {cut}: {e}");
        if cut >= 8 {
            // past the magic: the message says where the data ends
            assert!(
                e.contains("truncated") || e.contains("byte") || e.contains("magic"),
                "cut {cut}: {e}"
            );
        }
    }
    // Records before a truncation are delivered, never wrong ones: what comes before the
    // error is a prefix of the full recording.
    let p = dir.join("half.mcap");
    std::fs::write(&p, &bytes[..n / 2]).unwrap();
    let mut got = Vec::new();
    for r in open_recording(&p).unwrap() {
        match r {
            Ok(r) => got.push(r),
            Err(_) => break,
        }
    }
    assert!(got.len() < recs.len());
    // (file order = log-time order here, since the drive was written in time order)
    assert!(common::same(&got, &recs[..got.len()]));
}

/// The top-level records of an MCAP file: (offset, opcode, total length), walked by their
/// length prefixes (opcode, u64 length, body) after the 8-byte magic, up to the footer.
fn top_level_records(bytes: &[u8]) -> Vec<(usize, u8, usize)> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() - 8 {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        out.push((pos, bytes[pos], 9 + len));
        pos += 9 + len;
    }
    out
}

#[test]
fn issue34_an_mcap_cut_between_records_before_data_end_is_read_in_file_order() {
    const CHUNK: u8 = 0x06;
    const DATA_END: u8 = 0x0F;
    let dir = common::tmpdir("cut-clean");
    let full = dir.join("full.mcap");
    let recs = drive(3.0);
    write_mcap(&full, &recs, McapCompression::Zstd);
    let bytes = std::fs::read(&full).unwrap();
    let top = top_level_records(&bytes);
    let data_end = top.iter().find(|r| r.1 == DATA_END).unwrap().0;
    let chunks: Vec<usize> = top.iter().filter(|r| r.1 == CHUNK).map(|r| r.0).collect();
    assert!(chunks.len() >= 3, "{} chunks", chunks.len());
    // What a crashed writer leaves: the file cut just before DataEnd has every message.
    let p = dir.join("no-data-end.mcap");
    std::fs::write(&p, &bytes[..data_end]).unwrap();
    let got = read_all(&p).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(got.len(), recs.len());
    assert!(common::same(&got, &recs));
    // Cut after any record boundary of the data section: exactly the messages of the chunks
    // before the cut, a prefix of the recording (written in time order).
    let mut previous = 0;
    for (i, &(at, _, _)) in top.iter().enumerate().filter(|(_, r)| r.0 <= data_end) {
        if i == 0 {
            continue; // the cut before the first record leaves the magic only: refused below
        }
        let p = dir.join(format!("boundary{at}.mcap"));
        std::fs::write(&p, &bytes[..at]).unwrap();
        let got = read_all(&p).unwrap_or_else(|e| panic!("cut at {at}: {e}"));
        assert!(got.len() >= previous, "cut at {at}");
        assert!(common::same(&got, &recs[..got.len()]), "cut at {at}");
        previous = got.len();
    }
    assert_eq!(previous, recs.len());
    // Cut inside a record (its header or its body): refused, naming the record's offset.
    let second = chunks[1];
    // the middle of the second chunk's body
    let middle = second + top.iter().find(|r| r.0 == second).unwrap().2 / 2;
    for cut in [second + 1, second + 8, second + 9, middle, data_end + 3] {
        let p = dir.join(format!("inside{cut}.mcap"));
        std::fs::write(&p, &bytes[..cut]).unwrap();
        let e = err_text(&p);
        let record = if cut > data_end { data_end } else { second };
        assert!(
            e.contains(&format!("file ends inside a record at byte {record}")),
            "cut {cut}: {e}"
        );
    }
    // the magic alone, or the magic and a cut header record: not a recording
    for cut in [8, 12] {
        let p = dir.join(format!("head{cut}.mcap"));
        std::fs::write(&p, &bytes[..cut]).unwrap();
        assert!(err_text(&p).contains("truncated"), "cut {cut}");
    }
}

#[test]
fn corrupted_chunk_is_an_error_naming_the_chunk_offset() {
    let dir = common::tmpdir("corrupt");
    for (name, c) in [
        ("z.mcap", McapCompression::Zstd),
        ("l.mcap", McapCompression::Lz4),
        ("n.mcap", McapCompression::None),
    ] {
        let p = dir.join(name);
        write_mcap(&p, &drive(2.0), c);
        let mut bytes = std::fs::read(&p).unwrap();
        // Flip bytes in the middle of the first chunk's data (well past the header records).
        let first_chunk = bytes.iter().position(|b| *b == 0x06).unwrap();
        let at = first_chunk + 600;
        for b in &mut bytes[at..at + 8] {
            *b ^= 0x5a;
        }
        let bad = dir.join(format!("bad-{name}"));
        std::fs::write(&bad, &bytes).unwrap();
        let e = err_text(&bad);
        assert!(e.contains("chunk") && e.contains("bad-"), "{name}: {e}");
    }
}

#[test]
fn wrong_magic_and_empty_files() {
    let dir = common::tmpdir("magic");
    for ext in ["mcap", "bag", "db3"] {
        let p = dir.join(format!("junk.{ext}"));
        std::fs::write(&p, b"this is not a recording at all").unwrap();
        let e = open_recording(&p).err().unwrap().to_string();
        assert!(
            e.contains("wrong magic") && e.contains(&format!("junk.{ext}")),
            "{e}"
        );
        let p = dir.join(format!("empty.{ext}"));
        std::fs::write(&p, b"").unwrap();
        let e = open_recording(&p).err().unwrap().to_string();
        assert!(e.contains("empty file"), "{e}");
    }
    let p = dir.join("noext");
    std::fs::write(&p, b"garbage").unwrap();
    let e = open_recording(&p).err().unwrap().to_string();
    assert!(e.contains("unrecognised recording format"), "{e}");
    // MCAP magic but the rest is garbage
    let p = dir.join("half-magic.mcap");
    std::fs::write(&p, b"\x89MCAP0\r\nxxxxxxxxxxxxxxxxxxxxxxxx").unwrap();
    assert!(read_all(&p).is_err());
    // An empty folder
    let empty = dir.join("emptydir");
    std::fs::create_dir_all(&empty).unwrap();
    let e = open_recording(&empty).err().unwrap().to_string();
    assert!(e.contains("no recording"), "{e}");
    // The right content under the wrong extension is read by content.
    let p = dir.join("really-mcap.bag");
    write_mcap(&p, &drive(0.1), McapCompression::Zstd);
    assert_eq!(read_all(&p).unwrap().len(), 15);
}

/// An MCAP whose channel claims `schema_name` but carries `payloads`.
fn mcap_with_schema(path: &Path, topic: &str, schema_name: &str, payloads: &[Vec<u8>]) {
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new().profile("ros2").create(f).unwrap();
    let sid = w.add_schema(schema_name, "ros2msg", b"int32 x\n").unwrap();
    let cid = w.add_channel(sid, topic, "cdr", &BTreeMap::new()).unwrap();
    for (i, p) in payloads.iter().enumerate() {
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: cid,
                sequence: i as u32,
                log_time: 1000 + i as u64,
                publish_time: 1000 + i as u64,
            },
            p,
        )
        .unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn schema_not_matching_payload_names_topic_and_message() {
    let dir = common::tmpdir("schema");
    let twist = reckon_io::cdr::encode(&Message::Twist(Twist::default()));
    let imu = reckon_io::cdr::encode(&sample_records()[0].msg);
    // Two good Imu payloads, then a Twist payload under the Imu schema.
    let p = dir.join("mismatch.mcap");
    mcap_with_schema(
        &p,
        "/imu",
        "sensor_msgs/msg/Imu",
        &[imu.clone(), imu, twist],
    );
    let mut it = open_recording(&p).unwrap();
    assert!(it.next().unwrap().is_ok());
    assert!(it.next().unwrap().is_ok());
    let e = it.next().unwrap().unwrap_err();
    match &e {
        IoError::Decode { topic, index, .. } => {
            assert_eq!(topic, "/imu");
            assert_eq!(*index, 2);
        }
        other => panic!("{other}"),
    }
    let s = e.to_string();
    assert!(s.contains("mismatch.mcap") && s.contains("byte"), "{s}");
    assert!(it.next().is_none(), "reader must stop after an error");
}

#[test]
fn unknown_types_and_encodings_are_skipped_and_counted() {
    let dir = common::tmpdir("unknown");
    let p = dir.join("unknown.mcap");
    mcap_with_schema(
        &p,
        "/camera/image",
        "sensor_msgs/msg/Image",
        &vec![vec![0, 1, 0, 0, 1, 2, 3, 4]; 5],
    );
    let mut rec = open_recording(&p).unwrap();
    assert_eq!(rec.topics()[0].type_name, "sensor_msgs/msg/Image");
    assert_eq!(rec.by_ref().count(), 0);
    let sk = rec.skipped();
    assert_eq!(sk.total(), 5);
    assert!(
        sk.by_topic["/camera/image"]
            .reason
            .contains("unknown message type")
    );
    let info = reckon_io::info::summarize(&p).unwrap();
    assert_eq!(info.skipped["/camera/image"].count, 5);
    assert_eq!(info.topics["/camera/image"].count, 5);

    // Same in a .db3, next to a known topic.
    let db = dir.join("unknown.db3");
    let good = drive(0.1);
    common::write_db3(
        &db,
        &good,
        &[(
            "/camera/image",
            "sensor_msgs/msg/Image",
            vec![(5, vec![0, 1, 0, 0])],
        )],
    );
    let mut rec = open_recording(&db).unwrap();
    let got: Vec<Record> = rec.by_ref().collect::<Result<_, _>>().unwrap();
    assert!(common::same(&got, &good));
    assert_eq!(rec.skipped().total(), 1);
}

#[test]
fn nan_inf_zero_and_negative_variances_pass_through_unchanged() {
    // Decoding does not judge values: consumers count and skip them. NaN, ±inf, zero and
    // negative variances come back bit for bit, and `info` counts the non-finite messages.
    let dir = common::tmpdir("nan");
    let mut recs = sample_records(); // its Imu has NaN and +inf, its Imu covariance is negative
    if let Message::Odometry(o) = &mut recs[1].msg {
        o.pose.covariance[(0, 0)] = 0.0;
        o.twist.covariance[(5, 5)] = -1.0;
        o.pose.pose.position.x = f64::NEG_INFINITY;
    }
    let p = dir.join("nan.mcap");
    write_mcap(&p, &recs, McapCompression::Zstd);
    let back = read_all(&p).unwrap();
    assert!(common::same(&back, &recs));
    let info = reckon_io::info::summarize(&p).unwrap();
    assert_eq!(info.topics["/sample/Imu"].non_finite, 1);
    assert_eq!(info.topics["/sample/Odometry"].non_finite, 1);
    assert_eq!(info.topics["/sample/Twist"].non_finite, 0);
}

fn stamped(topic: &str, log: i64, stamp: i64) -> Record {
    Record {
        topic: topic.into(),
        log_time_ns: log,
        msg: Message::TwistStamped(TwistStamped {
            header: Header {
                stamp_ns: stamp,
                frame_id: "base_link".into(),
            },
            twist: Twist::default(),
        }),
    }
}

#[test]
fn stamps_backwards_duplicated_or_jumping_are_delivered_as_recorded() {
    let dir = common::tmpdir("stamps");
    // Header stamps: 10, 20, 15 (backwards), 15 (duplicate), 1e12 (jump); log times rise.
    let stamps = [10, 20, 15, 15, 1_000_000_000_000];
    let recs: Vec<Record> = stamps
        .iter()
        .enumerate()
        .map(|(i, s)| stamped("/v", 100 + i as i64, *s))
        .collect();
    let p = dir.join("stamps.mcap");
    write_mcap(&p, &recs, McapCompression::Zstd);
    let back = read_all(&p).unwrap();
    assert!(common::same(&back, &recs));
    let info = reckon_io::info::summarize(&p).unwrap();
    assert_eq!(info.topics["/v"].stamp_backwards, 1);

    // Log times written out of order come back sorted by log time (stable for equal times).
    let shuffled = vec![
        stamped("/a", 30, 1),
        stamped("/a", 10, 2),
        stamped("/b", 20, 3),
        stamped("/b", 10, 4),
    ];
    let p = dir.join("shuffled.mcap");
    write_mcap(&p, &shuffled, McapCompression::None);
    let order: Vec<(i64, i64)> = read_all(&p)
        .unwrap()
        .iter()
        .map(|r| (r.log_time_ns, r.stamp_ns()))
        .collect();
    assert_eq!(order, vec![(10, 2), (10, 4), (20, 3), (30, 1)]);
}

#[test]
fn missing_topic_names_file_topic_and_what_is_there() {
    let dir = common::tmpdir("missing");
    let p = dir.join("drive.mcap");
    write_mcap(&p, &drive(0.1), McapCompression::Zstd);
    let rec = open_recording(&p).unwrap();
    rec.require_topics(&["/imu"]).unwrap();
    let e = rec
        .require_topics(&["/imu", "/gps/fix"])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("drive.mcap") && e.contains("/gps/fix") && e.contains("/odometry/wheel"),
        "{e}"
    );
    // After selection and renaming the listing and the records follow the map.
    let rec = open_recording(&p)
        .unwrap()
        .with_topic_map(TopicMap::only(["/imu"]).rename("/imu", "/imu/data"));
    assert!(rec.has_topic("/imu/data") && !rec.has_topic("/imu"));
    let recs: Vec<Record> = rec.collect::<Result<_, _>>().unwrap();
    assert_eq!(recs.len(), 10);
    assert!(recs.iter().all(|r| r.topic == "/imu/data"));
}

#[test]
fn no_partial_output_when_a_writer_fails_or_is_dropped() {
    let dir = common::tmpdir("partial");
    let out = dir.join("out.mcap");
    {
        let mut w = McapWriter::create(&out).unwrap();
        for r in drive(1.0) {
            w.write(&r).unwrap();
        }
        // a failing write (a topic changing type) and then the writer is dropped
        assert!(
            w.write(&stamped("/imu", 5_000_000_000_000_000_000, 0))
                .is_err()
        );
    }
    let left: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
    // An existing file is untouched until the new one is complete.
    write_mcap(&out, &drive(0.1), McapCompression::Zstd);
    let before = std::fs::read(&out).unwrap();
    {
        let mut w = McapWriter::create(&out).unwrap();
        w.write_all(&drive(0.5)).unwrap();
    }
    assert_eq!(std::fs::read(&out).unwrap(), before);
}

#[test]
fn corrupt_db3_and_bad_bag_folders_are_errors() {
    let dir = common::tmpdir("db3");
    // SQLite magic, then garbage
    let p = dir.join("garbage.db3");
    let mut bytes = b"SQLite format 3\0".to_vec();
    bytes.extend(std::iter::repeat_n(0xabu8, 4096));
    std::fs::write(&p, &bytes).unwrap();
    let e = match open_recording(&p) {
        Err(e) => e.to_string(),
        Ok(r) => r.collect::<Result<Vec<_>, _>>().unwrap_err().to_string(),
    };
    assert!(e.contains("garbage.db3"), "{e}");
    // A payload that does not decode under its declared type
    let p = dir.join("mismatch.db3");
    common::write_db3(
        &p,
        &[],
        &[(
            "/imu",
            "sensor_msgs/msg/Imu",
            vec![(7, vec![0, 1, 0, 0, 1, 2])],
        )],
    );
    let e = read_all(&p).unwrap_err().to_string();
    assert!(
        e.contains("/imu") && e.contains("message 0") && e.contains("mismatch.db3"),
        "{e}"
    );
    // A folder whose metadata.yaml lists a missing file
    let bag = dir.join("bag");
    std::fs::create_dir_all(&bag).unwrap();
    std::fs::write(
        bag.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: sqlite3\n  relative_file_paths:\n    - bag_0.db3\n",
    )
    .unwrap();
    let e = open_recording(&bag).err().unwrap().to_string();
    assert!(
        e.contains("bag_0.db3") && e.contains("does not exist"),
        "{e}"
    );
    std::fs::write(
        bag.join("metadata.yaml"),
        "rosbag2_bagfile_information: [1, 2\n",
    )
    .unwrap();
    let e = open_recording(&bag).err().unwrap().to_string();
    assert!(e.contains("metadata.yaml"), "{e}");
}

#[test]
fn an_mcap_with_no_messages_is_an_empty_recording() {
    let dir = common::tmpdir("nomsg");
    let p = dir.join("empty.mcap");
    write_mcap(&p, &[], McapCompression::Zstd);
    assert_eq!(read_all(&p).unwrap().len(), 0);
    let info = reckon_io::info::summarize(&p).unwrap();
    assert_eq!(info.messages, 0);
}

#[test]
fn truncated_or_unindexed_ros1_bags_are_errors_not_panics() {
    let dir = common::tmpdir("ros1");
    let Some(data) = common::test_data() else {
        return;
    };
    let bag = std::fs::read(data.join("robot_localization/test1.bag")).unwrap();
    for cut in [20, 100, 4000, 4200, bag.len() / 2, bag.len() - 10] {
        let p = dir.join(format!("cut{cut}.bag"));
        std::fs::write(&p, &bag[..cut]).unwrap();
        let e = match open_recording(&p) {
            Err(e) => e.to_string(),
            Ok(r) => match r.collect::<Result<Vec<_>, _>>() {
                Err(e) => e.to_string(),
                Ok(v) => panic!("cut {cut}: read {} records", v.len()),
            },
        };
        assert!(e.contains(&format!("cut{cut}.bag")), "{e}");
    }
    // index_pos = 0: a bag whose recording never finished
    let mut unindexed = bag.clone();
    let at = bag.windows(10).position(|w| w == b"index_pos=").unwrap();
    unindexed[at + 10..at + 18].copy_from_slice(&0u64.to_le_bytes());
    let p = dir.join("unindexed.bag");
    std::fs::write(&p, &unindexed).unwrap();
    let e = open_recording(&p).err().unwrap().to_string();
    assert!(e.contains("not indexed"), "{e}");
}
