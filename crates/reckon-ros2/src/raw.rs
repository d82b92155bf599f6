//! Raw CDR payloads on DDS: the bridge between RustDDS readers/writers and reckon-io's codec.
//!
//! A ROS 2 sample on the wire is a 4-byte encapsulation header (representation identifier
//! `00 01` for little-endian CDR, `00 00` for big-endian, then two option bytes) followed by the
//! CDR body. RustDDS hands a reader the body and the representation identifier separately and
//! expects a writer's adapter to return the body only. [`Payload`] holds the *whole* payload,
//! header included, exactly as reckon-io's `cdr::encode`/`cdr::decode` and MCAP files use it,
//! so the transport never re-encodes: bytes received are the bytes recorded, and the bytes sent
//! are the bytes reckon-io writes.

use bytes::Bytes;
use reckon_io::cdr::ENCAPSULATION_LE;
use rustdds::RepresentationIdentifier;
use rustdds::no_key::{Decode, DefaultDecoder, DeserializerAdapter, SerializerAdapter};

/// One serialized ROS 2 message: encapsulation header + CDR body.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Payload(pub Vec<u8>);

/// Why a payload could not be handed to or taken from DDS.
#[derive(Debug, thiserror::Error)]
pub enum RawError {
    #[error("payload of {0} bytes is shorter than the 4-byte encapsulation header")]
    Short(usize),
    #[error("payload encapsulation {0:02x?} is not little-endian CDR (00 01)")]
    Encoding([u8; 2]),
}

/// The RustDDS (de)serializer adapter for [`Payload`].
pub struct RawAdapter;

const ENCODINGS: [RepresentationIdentifier; 2] = [
    RepresentationIdentifier::CDR_LE,
    RepresentationIdentifier::CDR_BE,
];

impl DeserializerAdapter<Payload> for RawAdapter {
    type Error = RawError;
    type Decoded = Payload;

    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &ENCODINGS
    }

    fn transform_decoded(decoded: Payload) -> Payload {
        decoded
    }
}

/// Decoder for [`RawAdapter`]: prepends the encapsulation header to the body.
#[derive(Clone, Copy)]
pub struct RawDecoder;

impl<'de> Decode<'de, Payload> for RawDecoder {
    type Error = RawError;

    fn decode_bytes(
        self,
        input_bytes: &'de [u8],
        encoding: RepresentationIdentifier,
    ) -> Result<Payload, RawError> {
        let mut v = Vec::with_capacity(input_bytes.len() + 4);
        v.extend_from_slice(&encoding.to_bytes());
        v.extend_from_slice(&[0, 0]);
        v.extend_from_slice(input_bytes);
        Ok(Payload(v))
    }
}

impl DefaultDecoder<Payload> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

impl SerializerAdapter<Payload> for RawAdapter {
    type Error = RawError;

    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }

    fn to_bytes(value: &Payload) -> Result<Bytes, RawError> {
        let p = &value.0;
        if p.len() < 4 {
            return Err(RawError::Short(p.len()));
        }
        if p[..2] != ENCAPSULATION_LE[..2] {
            return Err(RawError::Encoding([p[0], p[1]]));
        }
        Ok(Bytes::copy_from_slice(&p[4..]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn body_round_trips_with_header() {
        let p = Payload(vec![0, 1, 0, 0, 7, 0, 0, 0, 1, 2, 3]);
        let body = RawAdapter::to_bytes(&p).unwrap();
        assert_eq!(&body[..], &[7, 0, 0, 0, 1, 2, 3]);
        let back = RawDecoder
            .decode_bytes(&body, RepresentationIdentifier::CDR_LE)
            .unwrap();
        assert_eq!(back, p);
        let be = RawDecoder
            .decode_bytes(&body, RepresentationIdentifier::CDR_BE)
            .unwrap();
        assert_eq!(&be.0[..4], &[0, 0, 0, 0]);
    }

    #[test]
    fn short_or_big_endian_payloads_are_refused_for_sending() {
        assert!(matches!(
            RawAdapter::to_bytes(&Payload(vec![0, 1])),
            Err(RawError::Short(2))
        ));
        assert!(matches!(
            RawAdapter::to_bytes(&Payload(vec![0, 0, 0, 0, 1])),
            Err(RawError::Encoding([0, 0]))
        ));
    }
}
