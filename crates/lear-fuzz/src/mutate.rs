//! Seeded mutations of a valid file (issue #21 §1): truncation, bit flips, integer fields set
//! to 0, −1 and huge, NaN and ±∞ floats, deleted, repeated and inserted bytes; for text files
//! also numbers replaced by hostile tokens and lines dropped, repeated or swapped (reordered
//! timestamps, counts that disagree with the rows). One input is a function of (seed, index).

use rand::{Rng, RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

/// What was done to the seed, for the report.
#[derive(Clone, Debug, PartialEq)]
pub struct Mutation {
    /// The operators applied, in order (`truncate@123`, `flip@40:3`, …).
    pub ops: Vec<String>,
}

/// Hostile replacements of a number in a text file.
const TOKENS: [&str; 17] = [
    "nan", "NaN", "inf", "-inf", "-1", "0", "1e308", "-1e308", "4294967296", "18446744073709551616", "99999999999999999999999", "", "abc",
    "1e-320", "0x10", "-0", "-9223372036854775808",
];

/// The mutated bytes of input `index` of a campaign seeded `seed`, from `original`; `text`
/// enables the line- and token-level operators.
pub fn mutate(original: &[u8], seed: u64, index: u64, text: bool) -> (Vec<u8>, Mutation) {
    let mut rng = Pcg64Mcg::seed_from_u64(seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let mut bytes = original.to_vec();
    let mut ops = Vec::new();
    let count = 1 + rng.random_range(0..3usize);
    for _ in 0..count {
        let kind = if text { rng.random_range(0..10u32) } else { rng.random_range(0..7u32) };
        let op = match kind {
            0 => truncate(&mut bytes, &mut rng),
            1 => flip(&mut bytes, &mut rng),
            2 => integer(&mut bytes, &mut rng),
            3 => float(&mut bytes, &mut rng),
            4 => delete(&mut bytes, &mut rng),
            5 => repeat(&mut bytes, &mut rng),
            6 => insert(&mut bytes, &mut rng),
            7 => token(&mut bytes, &mut rng),
            8 => line(&mut bytes, &mut rng),
            _ => truncate_at_line(&mut bytes, &mut rng),
        };
        ops.push(op);
    }
    (bytes, Mutation { ops })
}

fn at(len: usize, rng: &mut impl Rng) -> usize {
    if len == 0 { 0 } else { rng.random_range(0..len) }
}

fn truncate(b: &mut Vec<u8>, rng: &mut impl Rng) -> String {
    // Boundaries first: the empty file, one byte, the last byte gone; else anywhere.
    let n = match rng.random_range(0..6u32) {
        0 => 0,
        1 => 1.min(b.len()),
        2 => b.len().saturating_sub(1),
        _ => at(b.len() + 1, rng),
    };
    b.truncate(n);
    format!("truncate@{n}")
}

fn truncate_at_line(b: &mut Vec<u8>, rng: &mut impl Rng) -> String {
    let ends: Vec<usize> = b.iter().enumerate().filter(|(_, c)| **c == b'\n').map(|(i, _)| i + 1).collect();
    if ends.is_empty() {
        return truncate(b, rng);
    }
    let n = ends[at(ends.len(), rng)];
    b.truncate(n);
    format!("truncate-line@{n}")
}

fn flip(b: &mut [u8], rng: &mut impl Rng) -> String {
    if b.is_empty() {
        return "flip@none".into();
    }
    let (o, bit) = (at(b.len(), rng), rng.random_range(0..8u8));
    b[o] ^= 1 << bit;
    format!("flip@{o}:{bit}")
}

fn integer(b: &mut [u8], rng: &mut impl Rng) -> String {
    let width = [1usize, 2, 4, 8][rng.random_range(0..4usize)];
    if b.len() < width {
        return flip(b, rng);
    }
    // Aligned more often than not: count and length fields are.
    let mut o = at(b.len() - width + 1, rng);
    if rng.random_bool(0.7) {
        o -= o % width;
    }
    let value: u64 = match rng.random_range(0..6u32) {
        0 => 0,
        1 => u64::MAX,                        // −1
        2 => (1u64 << (8 * width as u32 - 1)) - 1, // the signed maximum
        3 => 1u64 << (8 * width as u32 - 1),  // the signed minimum
        4 => rng.random_range(1..1000),
        _ => rng.random(),
    };
    b[o..o + width].copy_from_slice(&value.to_le_bytes()[..width]);
    format!("int{}@{o}={value:#x}", 8 * width)
}

fn float(b: &mut [u8], rng: &mut impl Rng) -> String {
    let double = rng.random_bool(0.5);
    let width = if double { 8 } else { 4 };
    if b.len() < width {
        return flip(b, rng);
    }
    let mut o = at(b.len() - width + 1, rng);
    o -= o % width;
    let which = rng.random_range(0..4u32);
    let (bits32, bits64): (u32, u64) = match which {
        0 => (f32::NAN.to_bits(), f64::NAN.to_bits()),
        1 => (f32::INFINITY.to_bits(), f64::INFINITY.to_bits()),
        2 => (f32::NEG_INFINITY.to_bits(), f64::NEG_INFINITY.to_bits()),
        _ => (f32::MAX.to_bits(), f64::MAX.to_bits()),
    };
    if double {
        b[o..o + 8].copy_from_slice(&bits64.to_le_bytes());
    } else {
        b[o..o + 4].copy_from_slice(&bits32.to_le_bytes());
    }
    format!("f{}@{o}={}", 8 * width, ["nan", "inf", "-inf", "max"][which as usize])
}

fn delete(b: &mut Vec<u8>, rng: &mut impl Rng) -> String {
    if b.is_empty() {
        return "delete@none".into();
    }
    let o = at(b.len(), rng);
    let n = rng.random_range(1..=64usize.min(b.len() - o));
    b.drain(o..o + n);
    format!("delete@{o}+{n}")
}

fn repeat(b: &mut Vec<u8>, rng: &mut impl Rng) -> String {
    if b.is_empty() {
        return "repeat@none".into();
    }
    let o = at(b.len(), rng);
    let n = rng.random_range(1..=256usize.min(b.len() - o));
    let chunk: Vec<u8> = b[o..o + n].to_vec();
    let times = rng.random_range(1..4usize);
    for _ in 0..times {
        b.splice(o..o, chunk.iter().copied());
    }
    format!("repeat@{o}+{n}x{times}")
}

fn insert(b: &mut Vec<u8>, rng: &mut impl Rng) -> String {
    let o = at(b.len() + 1, rng);
    let n = rng.random_range(1..32usize);
    let junk: Vec<u8> = (0..n).map(|_| rng.random()).collect();
    b.splice(o..o, junk);
    format!("insert@{o}+{n}")
}

/// The byte ranges of the numbers in `b` (digits with a sign, a point and an exponent).
fn numbers(b: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() || (b[i] == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit)) {
            let start = i;
            i += 1;
            while i < b.len() && (b[i].is_ascii_digit() || matches!(b[i], b'.' | b'e' | b'E' | b'-' | b'+')) {
                i += 1;
            }
            out.push((start, i));
        } else {
            i += 1;
        }
    }
    out
}

fn token(b: &mut Vec<u8>, rng: &mut impl Rng) -> String {
    let nums = numbers(b);
    if nums.is_empty() {
        return insert(b, rng);
    }
    let (s, e) = nums[at(nums.len(), rng)];
    let t = TOKENS[at(TOKENS.len(), rng)];
    b.splice(s..e, t.bytes());
    format!("token@{s}={t:?}")
}

fn line(b: &mut Vec<u8>, rng: &mut impl Rng) -> String {
    let text = String::from_utf8_lossy(b).into_owned();
    let mut lines: Vec<&str> = text.split_inclusive('\n').collect();
    if lines.len() < 2 {
        return token(b, rng);
    }
    let (i, j) = (at(lines.len(), rng), at(lines.len(), rng));
    let op = match rng.random_range(0..3u32) {
        0 => {
            lines.remove(i);
            format!("drop-line{i}")
        }
        1 => {
            let l = lines[i];
            lines.insert(j, l);
            format!("repeat-line{i}@{j}")
        }
        _ => {
            lines.swap(i, j);
            format!("swap-lines{i},{j}")
        }
    };
    *b = lines.concat().into_bytes();
    op
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inputs_are_a_function_of_seed_and_index_and_differ() {
        let seed_file = b"id,tx,ty\n1,0.5,-2e-3\n2,0.25,7\n".to_vec();
        let a = mutate(&seed_file, 7, 3, true);
        assert_eq!(a, mutate(&seed_file, 7, 3, true));
        let distinct: std::collections::HashSet<Vec<u8>> = (0..200).map(|i| mutate(&seed_file, 7, i, true).0).collect();
        assert!(distinct.len() > 150, "{} distinct inputs of 200", distinct.len());
    }

    #[test]
    fn numbers_are_found_with_signs_and_exponents() {
        let b = b"x -12.5e-3 y 7,abc 3";
        let got: Vec<&[u8]> = numbers(b).into_iter().map(|(s, e)| &b[s..e]).collect();
        assert_eq!(got, vec![&b"-12.5e-3"[..], b"7", b"3"]);
    }

    #[test]
    fn operators_keep_to_the_buffer() {
        for i in 0..2000 {
            let (b, m) = mutate(&[1, 2, 3], 1, i, i % 2 == 0);
            assert!(b.len() < 2000, "{m:?}");
        }
        let (b, _) = mutate(&[], 1, 5, false);
        assert!(b.len() < 100);
    }
}
