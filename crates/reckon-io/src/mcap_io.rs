//! MCAP reader and writer for ROS 2 recordings (profile `ros2`, `ros2msg` schemas, CDR payloads).
//!
//! **Writer** ([`McapWriter`]): one schema per message type (text from [`cdr::schema_text`](crate::cdr::schema_text)),
//! one channel per topic (message encoding `cdr`, metadata `offered_qos_profiles` as rosbag2
//! writes it), zstd-compressed chunks of about 1 MiB, message indexes, chunk indexes and a
//! statistics record (rosbag2's reader needs the statistics). `log_time` is the record's log
//! time, `publish_time` the header stamp (the log time for header-less types). Output is atomic
//! ([`crate::atomic::AtomicFile`]): the file appears under its name only after
//! [`McapWriter::finish`]; a writer dropped before that leaves nothing behind. Compression runs
//! on the calling thread, so the bytes depend only on the records written.
//!
//! **Reader** ([`open`] → [`McapReader`], an iterator of `Result<Record, IoError>`): streams
//! chunk by chunk, never holding the file in memory. With a summary section (every finished
//! MCAP) it visits chunks by their start time and merges overlapping ones, so records come out
//! in log-time order (ties in file order); without one (an unfinished recording) it reads the
//! file front to back and yields records in file order. Every chunk is decompressed and its CRC
//! checked before any of its records is yielded, so a corrupt chunk gives an error, never
//! half-wrong data. Channels whose type reckon does not know, or whose encoding is not
//! `cdr`/`ros2msg`, are skipped and counted ([`McapReader::skipped`]); a known type whose
//! payload does not decode is an error naming the file, topic, message index and byte offset.

mod chunks;
mod reader;
mod writer;

pub use reader::{McapReader, Source, open};
pub use writer::{McapCompression, McapWriteOptions, McapWriter, qos_profile_yaml};

/// The 8 bytes every MCAP file starts (and ends) with.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::sample_messages;
    use mcap::records::op;
    use reckon_core::msg::Record;
    use std::path::PathBuf;

    pub(crate) fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("reckon-io-mcap-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d.join(name)
    }

    fn same(a: &[Record], b: &[Record]) -> bool {
        format!("{a:?}") == format!("{b:?}")
    }

    #[test]
    fn write_read_round_trip_all_compressions() {
        // topics must keep one type each: use the type name as topic
        let recs: Vec<Record> = sample_messages()
            .into_iter()
            .enumerate()
            .map(|(i, msg)| Record {
                topic: format!("/{}", msg.ros2_type().replace('/', "_")),
                log_time_ns: 1_000 + (i as i64) * 10,
                msg,
            })
            .collect();
        for (k, c) in [
            McapCompression::None,
            McapCompression::Zstd,
            McapCompression::Lz4,
        ]
        .into_iter()
        .enumerate()
        {
            let p = tmp(&format!("rt{k}.mcap"));
            let mut w = McapWriter::create_with(
                &p,
                McapWriteOptions {
                    compression: c,
                    chunk_size: 256, // several chunks
                    ..Default::default()
                },
            )
            .unwrap();
            w.write_all(&recs).unwrap();
            assert!(!p.exists(), "file visible before finish");
            w.finish().unwrap();
            let r = open(&p).unwrap();
            assert_eq!(r.profile(), "ros2");
            assert_eq!(r.topics().len(), recs.len());
            assert!(r.topics().iter().all(|t| t.message_count == Some(1)));
            let back: Vec<Record> = r.collect::<Result<_, _>>().unwrap();
            assert!(same(&recs, &back), "{c:?}");
        }
    }

    #[test]
    fn log_time_order_across_overlapping_chunks() {
        // Two topics written out of order: topic A at t = 0,2,4,..., then topic B at 1,3,5...;
        // small chunks so the chunks of A and B overlap in time.
        let p = tmp("order.mcap");
        let mut w = McapWriter::create_with(
            &p,
            McapWriteOptions {
                chunk_size: 400,
                ..Default::default()
            },
        )
        .unwrap();
        let tw = sample_messages()[3].clone();
        for i in 0..50 {
            w.write(&Record {
                topic: "/a".into(),
                log_time_ns: 2 * i,
                msg: tw.clone(),
            })
            .unwrap();
        }
        for i in 0..50 {
            w.write(&Record {
                topic: "/b".into(),
                log_time_ns: 2 * i + 1,
                msg: tw.clone(),
            })
            .unwrap();
        }
        w.finish().unwrap();
        let times: Vec<i64> = open(&p).unwrap().map(|r| r.unwrap().log_time_ns).collect();
        assert_eq!(times, (0..100).collect::<Vec<_>>());
    }

    /// Issue 16: a wanted-topic filter passes the other topics over undecoded; the records it
    /// delivers are exactly the wanted ones of a full read, and the passed-over log times are
    /// reported before the record that follows them (through `Recording`, remapped names).
    #[test]
    fn issue16_wanted_topics_skip_the_rest_and_report_their_times() {
        let recs: Vec<Record> = crate::fixtures::synthetic_drive(3.0, 100.0, 50.0).collect();
        let p = tmp("wanted.mcap");
        let mut w = McapWriter::create(&p).unwrap();
        w.write_all(&recs).unwrap();
        w.finish().unwrap();
        let imu = reckon_core::msg::topics::IMU;
        let full: Vec<Record> = crate::open_recording(&p)
            .unwrap()
            .map(|r| r.unwrap())
            .collect();
        assert_eq!(full.len(), recs.len());
        let map = crate::TopicMap::default().rename(imu, "/renamed_imu");
        let mut r = crate::open_recording(&p)
            .unwrap()
            .with_topic_map(map)
            .with_wanted(|t| t == "/renamed_imu");
        let (mut got, mut passed, mut last_t) = (Vec::new(), 0u64, i64::MIN);
        loop {
            let next = r.next();
            if let Some(u) = r.take_unwanted() {
                // every passed-over message came after the previous delivered record and
                // before (or with) the next one
                assert!(u.first_ns >= last_t && u.first_ns <= u.last_ns, "{u:?}");
                if let Some(Ok(n)) = &next {
                    assert!(u.last_ns <= n.log_time_ns, "{u:?}");
                }
                passed += u.count;
            }
            match next {
                Some(rec) => {
                    let rec = rec.unwrap();
                    last_t = rec.log_time_ns;
                    got.push(rec);
                }
                None => break,
            }
        }
        let want: Vec<&Record> = full.iter().filter(|x| x.topic == imu).collect();
        assert!(!want.is_empty());
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(want) {
            assert_eq!(g.topic, "/renamed_imu");
            assert_eq!(g.log_time_ns, w.log_time_ns);
            assert_eq!(format!("{:?}", g.msg), format!("{:?}", w.msg));
        }
        assert_eq!(passed as usize + got.len(), full.len());
    }

    /// Issue 17: read in memory; a bit-flipped chunk size or record length is an error, never
    /// an allocation of the size it claims.
    #[test]
    fn issue17_in_memory_and_corrupt_sizes() {
        let recs: Vec<Record> = crate::fixtures::synthetic_drive(3.0, 100.0, 50.0).collect();
        let p = tmp("mem.mcap");
        let mut w = McapWriter::create(&p).unwrap();
        w.write_all(&recs).unwrap();
        w.finish().unwrap();
        let bytes = std::fs::read(&p).unwrap();
        let n = McapReader::from_bytes(&p, bytes.clone())
            .unwrap()
            .filter(|r| r.is_ok())
            .count();
        assert_eq!(n, recs.len());
        // the first chunk: opcode 0x06, u64 length, start, end, then uncompressed_size
        let mut i = 8;
        while bytes[i] != op::CHUNK {
            i += 9 + u64::from_le_bytes(bytes[i + 1..i + 9].try_into().unwrap()) as usize;
        }
        let mut flipped = bytes.clone();
        flipped[i + 25 + 3] ^= 0x40; // bit 30 of uncompressed_size
        let e = McapReader::from_bytes(&p, flipped)
            .unwrap()
            .find_map(|r| r.err())
            .expect("an error");
        assert!(e.to_string().contains("corrupt"), "{e}");
        // no summary (cut), record length flipped to 8 GiB more: read as far as the file goes
        let mut cut = bytes[..bytes.len() * 2 / 3].to_vec();
        cut[i + 1 + 4] ^= 0x02;
        let r = McapReader::from_bytes(&p, cut).unwrap();
        assert!(r.into_iter().any(|r| r.is_err()));
    }

    #[test]
    fn same_records_give_identical_bytes() {
        let recs: Vec<Record> = crate::fixtures::synthetic_drive(5.0, 100.0, 50.0).collect();
        let (a, b) = (tmp("det-a.mcap"), tmp("det-b.mcap"));
        for p in [&a, &b] {
            let mut w = McapWriter::create(p).unwrap();
            w.write_all(&recs).unwrap();
            w.finish().unwrap();
        }
        let (x, y) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
        assert!(x.len() > 1000);
        assert!(x == y, "two writes of the same records differ");
    }

    #[test]
    fn dropped_writer_leaves_nothing() {
        let p = tmp("dropped.mcap");
        let dir = p.parent().unwrap().to_path_buf();
        let before = std::fs::read_dir(&dir).unwrap().count();
        {
            let mut w = McapWriter::create(&p).unwrap();
            w.write(&Record {
                topic: "/x".into(),
                log_time_ns: 5,
                msg: sample_messages()[3].clone(),
            })
            .unwrap();
        }
        assert!(!p.exists());
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), before);
    }

    #[test]
    fn topic_type_change_and_negative_time_are_errors() {
        let p = tmp("typechange.mcap");
        let mut w = McapWriter::create(&p).unwrap();
        w.write(&Record {
            topic: "/x".into(),
            log_time_ns: 5,
            msg: sample_messages()[3].clone(),
        })
        .unwrap();
        let e = w
            .write(&Record {
                topic: "/x".into(),
                log_time_ns: 6,
                msg: sample_messages()[0].clone(),
            })
            .unwrap_err();
        assert!(e.to_string().contains("/x"), "{e}");
        let e = w
            .write(&Record {
                topic: "/y".into(),
                log_time_ns: -1,
                msg: sample_messages()[3].clone(),
            })
            .unwrap_err();
        assert!(e.to_string().contains("negative"), "{e}");
    }

    #[test]
    fn publish_time_is_header_stamp() {
        let p = tmp("pubtime.mcap");
        let mut w = McapWriter::create(&p).unwrap();
        let imu = sample_messages()[0].clone();
        let stamp = imu.stamp_ns().unwrap();
        w.write(&Record {
            topic: "/imu".into(),
            log_time_ns: stamp + 26_000_000,
            msg: imu,
        })
        .unwrap();
        w.finish().unwrap();
        let bytes = std::fs::read(&p).unwrap();
        let msgs: Vec<_> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .collect();
        assert_eq!(msgs.len(), 1);
        assert_eq!(msgs[0].publish_time, stamp as u64);
        assert_eq!(msgs[0].log_time, stamp as u64 + 26_000_000);
        assert_eq!(msgs[0].channel.message_encoding, "cdr");
        let schema = msgs[0].channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "ros2msg");
        assert_eq!(schema.name, "sensor_msgs/msg/Imu");
        assert!(
            msgs[0]
                .channel
                .metadata
                .contains_key("offered_qos_profiles")
        );
    }
}
