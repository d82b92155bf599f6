#![no_main]
//! CDR decoding of every message type from arbitrary bytes; a successful decode must
//! re-encode to a payload that decodes to the same message.
use libfuzzer_sys::fuzz_target;
use reckon_io::cdr::{MsgKind, decode, encode};

fuzz_target!(|data: &[u8]| {
    let Some((&k, payload)) = data.split_first() else {
        return;
    };
    let kind = MsgKind::ALL[k as usize % MsgKind::ALL.len()];
    if let Ok(m) = decode(kind, payload) {
        let again = decode(kind, &encode(&m)).expect("re-encoded payload decodes");
        assert_eq!(format!("{m:?}"), format!("{again:?}"));
    }
});
