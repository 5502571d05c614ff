//! `sparse_to_dense` (lear-reference.md §4.6) on a 640×360 sparse depth image, the M3ED
//! half-resolution event-frame size at which LEAR densifies the GT-view depth.
//!
//! Run: `cargo bench -p lear-depth --bench densify`.

use criterion::{Criterion, criterion_group, criterion_main};
use lear_depth::{DepthImage, SPARSE_TO_DENSE_MAX_DEPTH, sparse_to_dense};
use std::hint::black_box;

/// A LiDAR-like sparse depth image: about a quarter of the pixels hold a point, on a slanted
/// far plane with a near box in front of it (depths 4–60 m).
fn sparse_depth(width: usize, height: usize) -> DepthImage {
    let mut depth = DepthImage::new(width, height, 0.0);
    for row in 0..height {
        for col in 0..width {
            if (7 * row + 13 * col + row * col) % 4 != 0 {
                continue;
            }
            let near_box = (120..240).contains(&row) && (200..420).contains(&col);
            depth.data[row * width + col] =
                if near_box { 4.0 + 0.01 * row as f32 } else { 20.0 + 0.06 * col as f32 + 0.02 * row as f32 };
        }
    }
    depth
}

fn bench_densify(c: &mut Criterion) {
    let depth = sparse_depth(640, 360);
    c.bench_function("sparse_to_dense 640x360", |b| {
        b.iter(|| sparse_to_dense(black_box(&depth), SPARSE_TO_DENSE_MAX_DEPTH).expect("valid depth"))
    });
}

criterion_group!(benches, bench_densify);
criterion_main!(benches);
