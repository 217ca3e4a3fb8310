//! COBS (Cheshire & Baker, 1999): removes every 0x00 from a frame at a cost of one byte
//! per 254, so that 0x00 can delimit frames and a receiver resynchronises at the next 0x00.
//!
//! Each block is a code byte `n` (1..=255) followed by `n − 1` non-zero data bytes; a code
//! below 255 stands for those bytes plus a zero, except at the very end of the frame.

/// Largest encoded size of `n` input bytes (without the delimiter).
pub const fn max_encoded_len(n: usize) -> usize {
    n + n / 254 + 1
}

/// Encodes `src` into `dst` (no delimiter). Returns the length, or `None` if `dst` is
/// shorter than [`max_encoded_len`]`(src.len())`.
pub fn encode(src: &[u8], dst: &mut [u8]) -> Option<usize> {
    if dst.len() < max_encoded_len(src.len()) {
        return None;
    }
    let mut code_at = 0; // where the current block's code byte goes
    let mut out = 1;
    let mut code: u8 = 1;
    for (i, &b) in src.iter().enumerate() {
        if b == 0 {
            dst[code_at] = code;
            code_at = out;
            out += 1;
            code = 1;
        } else {
            dst[out] = b;
            out += 1;
            code += 1;
            if code == 0xFF {
                // A full block: 254 data bytes and no implied zero. A new block starts only
                // if input remains (the standard encoding has no empty block at the end).
                dst[code_at] = code;
                if i + 1 == src.len() {
                    return Some(out);
                }
                code_at = out;
                out += 1;
                code = 1;
            }
        }
    }
    dst[code_at] = code;
    Some(out)
}

/// Decodes a frame (without its delimiter) in place. Returns the decoded length, or `None`
/// if the frame is not valid COBS (a zero byte, or a block running past the end).
pub fn decode_in_place(buf: &mut [u8]) -> Option<usize> {
    let n = buf.len();
    let mut i = 0;
    let mut out = 0;
    while i < n {
        let code = buf[i];
        if code == 0 {
            return None;
        }
        i += 1;
        let end = i + usize::from(code) - 1;
        if end > n {
            return None;
        }
        while i < end {
            let b = buf[i];
            if b == 0 {
                return None;
            }
            // out < i always holds (the code byte is never copied), so this never overtakes
            // the bytes still to be read.
            buf[out] = b;
            out += 1;
            i += 1;
        }
        if code < 0xFF && i < n {
            buf[out] = 0;
            out += 1;
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_vectors() {
        // From the COBS paper / Wikipedia's examples.
        let cases: [(&[u8], &[u8]); 5] = [
            (&[0x00], &[0x01, 0x01]),
            (&[0x00, 0x00], &[0x01, 0x01, 0x01]),
            (&[0x11, 0x22, 0x00, 0x33], &[0x03, 0x11, 0x22, 0x02, 0x33]),
            (&[0x11, 0x00, 0x00, 0x00], &[0x02, 0x11, 0x01, 0x01, 0x01]),
            (&[], &[0x01]),
        ];
        for (raw, enc) in cases {
            let mut buf = [0u8; 16];
            let n = encode(raw, &mut buf).unwrap();
            assert_eq!(&buf[..n], enc);
            let m = decode_in_place(&mut buf[..n]).unwrap();
            assert_eq!(&buf[..m], raw);
        }
    }

    #[test]
    fn long_runs_use_full_blocks() {
        let raw = [0x42u8; 600];
        let mut buf = [0u8; 700];
        let n = encode(&raw, &mut buf).unwrap();
        assert_eq!(n, max_encoded_len(600));
        assert!(buf[..n].iter().all(|&b| b != 0));
        let m = decode_in_place(&mut buf[..n]).unwrap();
        assert_eq!(&buf[..m], &raw[..]);
    }

    #[test]
    fn invalid_input_is_refused() {
        assert_eq!(decode_in_place(&mut [0x05, 0x11]), None); // block past the end
        assert_eq!(decode_in_place(&mut [0x02, 0x00]), None); // zero inside
        assert_eq!(encode(&[1, 2, 3], &mut [0u8; 3]), None);
    }
}
