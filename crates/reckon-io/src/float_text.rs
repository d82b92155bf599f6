//! `f64` as text, byte for byte what `format!("{}", v)` writes, several times faster.
//!
//! Rust's `Display` for `f64` writes the shortest decimal digits that read back to the same
//! value, positionally (never an exponent: `1e-7` is `0.0000001`, `1e20` is
//! `100000000000000000000`, `1.0` is `1`, `-0.0` is `-0`). The shortest correctly rounded
//! digits are unique, so any algorithm that finds them agrees; `zmij` (the one serde_json uses)
//! finds them faster than the standard library's Grisu, and writes them with an exponent when
//! that is shorter. [`push_f64`] takes its digits and exponent and lays them out as `Display`
//! does. Where two shortest candidates are equally near (the two break the tie differently)
//! `Display` itself writes the value. Estimates written at 100 Hz spend most of their
//! formatting time here.

/// Appends `v` to `out` exactly as `format!("{v}")` would.
pub fn push_f64(out: &mut Vec<u8>, v: f64) {
    if !v.is_finite() {
        out.extend_from_slice(v.to_string().as_bytes());
        return;
    }
    let mut buf = zmij::Buffer::new();
    let text = buf.format_finite(v).as_bytes();
    if let Some(dot) = text.iter().position(|&b| b == b'.')
        && !text.contains(&b'e')
    {
        // positional already, as `Display` lays it out, but for the ".0" of an integer
        let frac = text.len() - dot - 1;
        let integral = frac == 1 && text[dot + 1] == b'0';
        let frac = if integral { 0 } else { frac as i32 };
        if may_be_a_tie(v, frac) {
            out.extend_from_slice(v.to_string().as_bytes());
        } else {
            out.extend_from_slice(if integral { &text[..dot] } else { text });
        }
        return;
    }
    let (negative, text) = match text.split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, text),
    };
    // digits without the point, and the decimal exponent of the point after them
    let (mantissa, exp10) = match text.iter().position(|&b| b == b'e' || b == b'E') {
        Some(e) => (&text[..e], parse_exponent(&text[e + 1..])),
        None => (text, 0),
    };
    let mut digits = [0u8; 40];
    let mut n = 0;
    let mut point = None;
    for &b in mantissa {
        if b == b'.' {
            point = Some(n);
        } else {
            digits[n] = b;
            n += 1;
        }
    }
    // the point sits after `pos` of the digits (may be ≤ 0 or ≥ n)
    let mut pos = point.unwrap_or(n) as i32 + exp10;
    let mut d = &digits[..n];
    while let Some((b'0', rest)) = d.split_first() {
        d = rest;
        pos -= 1;
    }
    while let Some((b'0', rest)) = d.split_last() {
        d = rest;
    }
    if may_be_a_tie(v, d.len() as i32 - pos) {
        out.extend_from_slice(v.to_string().as_bytes());
        return;
    }
    if negative {
        out.push(b'-');
    }
    if d.is_empty() {
        out.push(b'0');
        return;
    }
    if pos <= 0 {
        out.extend_from_slice(b"0.");
        out.extend(std::iter::repeat_n(b'0', (-pos) as usize));
        out.extend_from_slice(d);
    } else if pos as usize >= d.len() {
        out.extend_from_slice(d);
        out.extend(std::iter::repeat_n(b'0', pos as usize - d.len()));
    } else {
        let (int, frac) = d.split_at(pos as usize);
        out.extend_from_slice(int);
        out.push(b'.');
        out.extend_from_slice(frac);
    }
}

/// Whether two shortest candidates could lie equally far from `v` (`Display` and `zmij` break
/// that tie differently), given the `frac` decimals of the shortest digits. A tie needs the
/// exact value to end in a 5 one decimal past them: `v·10^(frac+1)` an integer, which for a
/// binary fraction means `v·2^(frac+1)` is one (exact: scaling by a power of two). Integers
/// below 2^53 are printed exactly and never tie; larger ones are left to `Display`.
fn may_be_a_tie(v: f64, frac: i32) -> bool {
    if frac > 0 {
        // 2^(frac+1) built from its bits (frac ≤ 342 for any finite f64: a normal power)
        let two_to = f64::from_bits(((1023 + frac + 1) as u64) << 52);
        (v * two_to).fract() == 0.0
    } else {
        v.abs() >= 9_007_199_254_740_992.0
    }
}

fn parse_exponent(s: &[u8]) -> i32 {
    let (sign, digits) = match s.split_first() {
        Some((b'-', rest)) => (-1, rest),
        Some((b'+', rest)) => (1, rest),
        _ => (1, s),
    };
    sign * digits
        .iter()
        .fold(0i32, |a, &b| a * 10 + i32::from(b - b'0'))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn text(v: f64) -> String {
        let mut out = Vec::new();
        push_f64(&mut out, v);
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn the_forms_display_writes() {
        for v in [
            // ties between two shortest candidates (found by the bit-pattern test)
            f64::from_bits(4833369234614746485),
            123456789012345.0 + 0.625,
            0.5,
            2.5e20,
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            1e-7,
            1.5e-300,
            5e-324,
            1e20,
            1.7976931348623157e308,
            123456.789,
            0.30000000000000004,
            -2.5e-5,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ] {
            assert_eq!(text(v), format!("{v}"), "{v:e}");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(20_000))]
        #[test]
        fn any_bit_pattern_prints_as_display(bits in any::<u64>()) {
            let v = f64::from_bits(bits);
            prop_assert_eq!(text(v), format!("{}", v));
        }

        #[test]
        fn estimate_sized_values_print_as_display(v in -1e4f64..1e4, k in -12i32..6) {
            let v = v * 10f64.powi(k);
            prop_assert_eq!(text(v), format!("{}", v));
        }
    }
}
