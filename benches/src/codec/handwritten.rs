//! The hand-written COBS the codec used before it switched to the `cobs` crate, kept in the
//! bench only, so that the bench can time both on the same frames in the same run.
//!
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
