//! LZF decompression, for PCD's `DATA binary_compressed` (PCL writes LZF, as liblzf defines
//! it). Written here because the one Rust crate for it is deprecated; every read is bounds
//! checked, so a corrupt stream is an error, never a panic or an out-of-range access.

/// Decompresses `input` into exactly `expected` bytes. Errors say what is wrong with the
/// stream (the caller names the file).
pub(crate) fn decompress(input: &[u8], expected: usize) -> Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(expected);
    let mut i = 0;
    while i < input.len() {
        let ctrl = input[i] as usize;
        i += 1;
        if ctrl < 32 {
            // A literal run of ctrl + 1 bytes.
            let n = ctrl + 1;
            let run = input.get(i..i + n).ok_or_else(|| format!("a literal run of {n} bytes at input byte {} passes the end ({} bytes)", i - 1, input.len()))?;
            if out.len() + n > expected {
                return Err(format!("the stream decompresses to more than the {expected} bytes stated"));
            }
            out.extend_from_slice(run);
            i += n;
        } else {
            // A back reference: length in the top 3 bits (7 = one more length byte follows),
            // distance in the low 5 bits and the next byte.
            let mut n = ctrl >> 5;
            if n == 7 {
                n += *input.get(i).ok_or("a back reference's length byte is missing")? as usize;
                i += 1;
            }
            n += 2;
            let low = *input.get(i).ok_or("a back reference's distance byte is missing")? as usize;
            i += 1;
            let distance = ((ctrl & 0x1f) << 8) + low + 1;
            if distance > out.len() {
                return Err(format!("a back reference {distance} bytes back, at output byte {} (before the start)", out.len()));
            }
            if out.len() + n > expected {
                return Err(format!("the stream decompresses to more than the {expected} bytes stated"));
            }
            let start = out.len() - distance;
            // Byte by byte: a reference may overlap what it writes (a run).
            for k in 0..n {
                let b = out[start + k];
                out.push(b);
            }
        }
    }
    if out.len() != expected {
        return Err(format!("the stream decompresses to {} bytes, {expected} stated", out.len()));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::decompress;

    #[test]
    fn literal_runs_and_overlapping_references_decode() {
        // "a", then 9 more from 1 byte back (length 7 + 0 + 2, the extended form).
        assert_eq!(decompress(&[0x00, b'a', 0xE0, 0x00, 0x00], 10).unwrap(), b"aaaaaaaaaa");
        // "abc", then "abcab" from 3 back (length 3 + 2, short form: ctrl = 3 << 5 | 0, low 2).
        assert_eq!(decompress(&[0x02, b'a', b'b', b'c', 0x60, 0x02], 8).unwrap(), b"abcabcab");
    }

    #[test]
    fn corrupt_streams_are_errors() {
        assert!(decompress(&[0x05, 1, 2], 6).unwrap_err().contains("passes the end"));
        assert!(decompress(&[0x00, 1, 0x20, 0x05], 10).unwrap_err().contains("before the start"));
        assert!(decompress(&[0x00, 1, 0xE0], 10).unwrap_err().contains("length byte"));
        assert!(decompress(&[0x00, 1, 0x20], 10).unwrap_err().contains("distance byte"));
        assert!(decompress(&[0x00, b'a', 0xE0, 0x00, 0x00], 5).unwrap_err().contains("more than"));
        assert!(decompress(&[0x00, b'a'], 2).unwrap_err().contains("1 bytes, 2 stated"));
        assert_eq!(decompress(&[], 0).unwrap(), b"");
    }
}
