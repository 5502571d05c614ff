//! Inference convolution for the Flex backend: im2col row tiles over NCHW data, each with its
//! own gemm, the tiles spread over the rayon pool (lear-reference.md §2.1 "Conv2d"; the arithmetic is the same convolution, only
//! the summation order differs, as between any two BLAS libraries).
//!
//! Why it exists: burn-flex 0.22.1's convolution converts every input to NHWC and back in
//! single-threaded loops and zero-fills an im2col buffer per 512-pixel tile, so at LEAR's sizes it
//! spends as much time outside the gemm as inside and barely uses a second core (docs/benchmarks.md,
//! "Networks"). Here each worker builds the im2col of a few output rows straight from the NCHW
//! planes (a shifted copy per kernel tap, zeros only where the padding is) into a buffer that
//! stays in L2, and multiplies it at once with the weights, used in place as the gemm's left
//! operand, into the bias-seeded output (the `gemm` crate, the one burn-flex uses, with its
//! AVX-512 kernels switched on). 1×1 convolutions need no im2col: one product per image, which
//! the gemm itself spreads over the pool.
//!
//! Only plain f32 Flex tensors take this path: an autodiff tensor (training), another backend
//! (LibTorch), grouped or dilated convolutions fall back to burn's `Conv2d::forward`, so the
//! gradients always come from burn.

use burn::nn::PaddingConfig2d;
use burn::nn::conv::Conv2d;
use burn::tensor::Tensor;
use rayon::prelude::*;

use crate::kernels::flex::tensor::{contiguous_f32, fill_planes, from_vec, plain};
use crate::gru_input::Offset;

/// Upper bound on one im2col tile, in f32 elements (1 MiB): one tile per worker stays in L2
/// between its im2col and its gemm; a tile is at least one output row.
const TILE_ELEMENTS: usize = 1 << 18;

/// A raw output pointer shared by parallel workers that write disjoint ranges.
#[derive(Clone, Copy)]
struct SendPtr(*mut f32);
// SAFETY: only used for writes to ranges that the callers prove disjoint.
unsafe impl Send for SendPtr {}
unsafe impl Sync for SendPtr {}
impl SendPtr {
    fn get(self) -> *mut f32 {
        self.0
    }
}

/// `conv` applied to `x` ([B, C, H, W]) through the Flex fast path, or `Err(x)` (untouched) when
/// the path does not apply and the caller must use burn's own convolution.
pub(crate) fn try_conv2d(conv: &Conv2d, x: Tensor<4>) -> Result<Tensor<4>, Tensor<4>> {
    try_conv2d_full(
        conv,
        conv.weight.val(),
        conv.bias.as_ref().map(|b| b.val()),
        x,
        false,
    )
}

/// `ReLU(conv(x))` through the Flex fast path, the ReLU applied to each output tile right after
/// its product (while it is in cache), or `Err(x)` as [`try_conv2d`].
pub(crate) fn try_conv2d_relu(conv: &Conv2d, x: Tensor<4>) -> Result<Tensor<4>, Tensor<4>> {
    try_conv2d_full(
        conv,
        conv.weight.val(),
        conv.bias.as_ref().map(|b| b.val()),
        x,
        true,
    )
}

/// [`try_conv2d`] with `conv`'s stride and padding but the given `weight` [C_out, C_in, kh, kw]
/// and `bias` [C_out], followed by a ReLU when `relu`.
fn try_conv2d_full(
    conv: &Conv2d,
    weight: Tensor<4>,
    bias: Option<Tensor<1>>,
    x: Tensor<4>,
    relu: bool,
) -> Result<Tensor<4>, Tensor<4>> {
    if conv.groups != 1 || conv.dilation != [1, 1] {
        return Err(x);
    }
    let padding = match conv.padding {
        PaddingConfig2d::Explicit(top, left, bottom, right) => (top, left, bottom, right),
        PaddingConfig2d::Valid => (0, 0, 0, 0),
        PaddingConfig2d::Same => return Err(x),
    };
    conv_with_bias(conv.stride, padding, weight, bias.as_ref(), x, relu)
}

/// [`conv_plain`] onto `bias` (per output channel; none: zeros), or `Err(x)` when the bias is
/// not a plain f32 Flex tensor.
fn conv_with_bias(
    stride: [usize; 2],
    padding: (usize, usize, usize, usize),
    weight: Tensor<4>,
    bias: Option<&Tensor<1>>,
    x: Tensor<4>,
    relu: bool,
) -> Result<Tensor<4>, Tensor<4>> {
    let bias_prim = match bias {
        Some(bias) => match plain(bias) {
            Some(bias) => Some(bias),
            None => return Err(x),
        },
        None => None,
    };
    let bias = bias_prim.as_ref().map(contiguous_f32);
    let seed = match &bias {
        Some(bias) => Seed::Bias(bias),
        None => Seed::Zero,
    };
    conv_plain(stride, padding, weight, seed, x, relu)
}

/// `weight` ∗ `x` + `offset` (stride 1, symmetric zero `padding` (rows, cols)) through the Flex
/// fast path, or `Err(x)`: the GRU convolutions of `gru_input`, whose offset may be a full
/// map (the output starts as a copy of it).
pub(crate) fn try_conv2d_offset(
    padding: [usize; 2],
    weight: Tensor<4>,
    offset: &Offset,
    x: Tensor<4>,
) -> Result<Tensor<4>, Tensor<4>> {
    let padding = (padding[0], padding[1], padding[0], padding[1]);
    match offset {
        Offset::Bias(bias) => conv_with_bias([1, 1], padding, weight, bias.as_ref(), x, false),
        Offset::Map(map) => {
            let Some(map_prim) = plain(map) else {
                return Err(x);
            };
            let seed = Seed::Map(&contiguous_f32(&map_prim), map.dims());
            conv_plain([1, 1], padding, weight, seed, x, false)
        }
    }
}

/// What a convolution's output starts as (the gemm accumulates onto it).
enum Seed<'a> {
    /// Zeros.
    Zero,
    /// One value per output channel.
    Bias(&'a [f32]),
    /// The whole output: values and shape [B, C_out, H_out, W_out].
    Map(&'a [f32], [usize; 4]),
}

/// The convolution of plain f32 Flex tensors with `stride` and zero `padding` (top, left,
/// bottom, right), the kernel size from `weight` [C_out, C_in, kh, kw], onto `seed`; with
/// `relu`, ReLU of it. `Err(x)` when a tensor is not plain f32 Flex or the sizes do not fit
/// (a map seed must have the output's shape).
fn conv_plain(
    stride: [usize; 2],
    (top, left, bottom, right): (usize, usize, usize, usize),
    weight: Tensor<4>,
    seed: Seed<'_>,
    x: Tensor<4>,
    relu: bool,
) -> Result<Tensor<4>, Tensor<4>> {
    let [out_channels, weight_channels, kh, kw] = weight.dims();
    let Some(weight) = plain(&weight) else {
        return Err(x);
    };
    let [batch, channels, height, width] = x.dims();
    if weight_channels != channels || height + top + bottom < kh || width + left + right < kw {
        return Err(x); // burn reports the error
    }
    let Some(input) = plain(&x) else {
        return Err(x);
    };
    let geometry = ConvGeometry {
        batch,
        channels,
        height,
        width,
        out_channels,
        kernel: [kh, kw],
        stride,
        pad_top: top,
        pad_left: left,
        out_height: (height + top + bottom - kh) / stride[0] + 1,
        out_width: (width + left + right - kw) / stride[1] + 1,
    };
    let shape = [
        batch,
        geometry.out_channels,
        geometry.out_height,
        geometry.out_width,
    ];
    if matches!(seed, Seed::Map(_, dims) if dims != shape) {
        return Err(x);
    }
    let input = contiguous_f32(&input);
    let weight = contiguous_f32(&weight);
    let out = geometry.run(&input, &weight, seed, relu);
    Ok(from_vec(out, shape))
}

/// `x ← max(x, 0)`.
fn relu_in_place(xs: &mut [f32]) {
    xs.iter_mut().for_each(|v| *v = v.max(0.0));
}

/// Sizes of one convolution (pixels; padding as applied before the first row / column).
#[derive(Debug, Clone, Copy)]
struct ConvGeometry {
    batch: usize,
    channels: usize,
    height: usize,
    width: usize,
    out_channels: usize,
    kernel: [usize; 2],
    stride: [usize; 2],
    pad_top: usize,
    pad_left: usize,
    out_height: usize,
    out_width: usize,
}

impl ConvGeometry {
    /// Rows of the im2col matrix: one per (input channel, kernel row, kernel column), in the
    /// order of the weight's `[C_out, C_in, kh, kw]` layout, so the weight is the gemm's left
    /// operand as it is stored.
    fn taps(&self) -> usize {
        self.channels * self.kernel[0] * self.kernel[1]
    }

    /// A 1×1 convolution whose output pixels are exactly the input pixels (stride 1, no padding
    /// on any side).
    fn is_pointwise(&self) -> bool {
        self.kernel == [1, 1]
            && self.out_height == self.height
            && self.out_width == self.width
            && self.pad_top == 0
            && self.pad_left == 0
    }

    /// The convolution of `input` ([B, C, H, W]) with `weight` ([C_out, C, kh, kw]) plus `seed`,
    /// as a row-major [B, C_out, H_out, W_out] buffer; with `relu`, ReLU of it.
    fn run(&self, input: &[f32], weight: &[f32], seed: Seed<'_>, relu: bool) -> Vec<f32> {
        let out_pixels = self.out_height * self.out_width;
        let in_pixels = self.height * self.width;
        let out_len = self.batch * self.out_channels * out_pixels;
        // The output starts as the seed (the gemm accumulates onto it), written in one pass.
        let mut out = match seed {
            Seed::Bias(bias) => fill_planes(out_len, out_pixels, |p, plane| {
                let v = bias[p % self.out_channels];
                plane.iter_mut().for_each(|d| _ = d.write(v));
            }),
            Seed::Map(map, _) => {
                debug_assert_eq!(map.len(), out_len);
                fill_planes(out_len, out_pixels, |p, plane| {
                    let src = &map[p * out_pixels..][..out_pixels];
                    plane.iter_mut().zip(src).for_each(|(d, &v)| _ = d.write(v));
                })
            }
            Seed::Zero => vec![0f32; out_len],
        };
        let rows_per_tile =
            (TILE_ELEMENTS / (self.taps() * self.out_width).max(1)).clamp(1, self.out_height);
        for (b, out_image) in out.chunks_mut(self.out_channels * out_pixels).enumerate() {
            let image = &input[b * self.channels * in_pixels..(b + 1) * self.channels * in_pixels];
            if self.is_pointwise() {
                self.gemm_pointwise(weight, image, out_image);
                if relu {
                    out_image.par_chunks_mut(out_pixels).for_each(relu_in_place);
                }
                continue;
            }
            // Row tiles run in parallel, each with its own im2col buffer and a single-threaded
            // gemm, so a tile's columns are still in cache when the gemm reads them.
            let out_ptr = SendPtr(out_image.as_mut_ptr());
            let tiles = self.out_height.div_ceil(rows_per_tile);
            // One im2col buffer per rayon job, reused across its tiles: the im2col writes every
            // element (zeros included), so the buffer is never cleared (zero-filling a fresh
            // buffer per tile was 7 % of EVLoc's forward).
            let tile_len = self.taps() * rows_per_tile * self.out_width;
            (0..tiles)
                .into_par_iter()
                .for_each_init(Vec::new, |cols: &mut Vec<f32>, t| {
                    let y0 = t * rows_per_tile;
                    let y1 = (y0 + rows_per_tile).min(self.out_height);
                    let tile_pixels = (y1 - y0) * self.out_width;
                    cols.resize(tile_len, 0.0);
                    let cols = &mut cols[..self.taps() * tile_pixels];
                    self.im2col(image, y0, y1, cols);
                    // SAFETY: tile t writes only columns y0·W_out..y1·W_out of each output row, a
                    // range no other tile touches; `out_image` outlives the parallel loop.
                    unsafe {
                        self.gemm_raw(
                            weight,
                            cols,
                            tile_pixels,
                            out_ptr.get().add(y0 * self.out_width),
                            out_pixels,
                            tile_pixels,
                            gemm::Parallelism::None,
                        )
                    };
                    if relu {
                        for c in 0..self.out_channels {
                            let start = c * out_pixels + y0 * self.out_width;
                            // SAFETY: the same range of channel c that this tile's gemm just
                            // wrote, which no other tile touches.
                            let tile = unsafe {
                                std::slice::from_raw_parts_mut(
                                    out_ptr.get().add(start),
                                    tile_pixels,
                                )
                            };
                            relu_in_place(tile);
                        }
                    }
                });
        }
        out
    }

    /// `out_image += weight · image` for a 1×1, stride-1, unpadded convolution: the input planes
    /// already are the [C, H·W] right operand, so there is no im2col, and the single product
    /// spreads over the rayon pool inside the gemm.
    fn gemm_pointwise(&self, weight: &[f32], image: &[f32], out_image: &mut [f32]) {
        let pixels = self.out_height * self.out_width;
        assert!(
            weight.len() >= self.out_channels * self.taps() && image.len() >= self.taps() * pixels
        );
        assert!(out_image.len() >= self.out_channels * pixels);
        // SAFETY: the asserts bound every address of the three row-major matrices; `out_image`
        // is borrowed mutably and aliases neither input.
        unsafe {
            self.gemm_raw(
                weight,
                image,
                pixels,
                out_image.as_mut_ptr(),
                pixels,
                pixels,
                gemm::Parallelism::Rayon(0),
            )
        }
    }

    /// `dst += weight · rhs`: weight [C_out, taps] row-major, rhs (r, j) = `rhs[r·rhs_row + j]`,
    /// dst (c_out, j) = `*dst.add(c_out·dst_row + j)`, for j < n.
    ///
    /// # Safety
    /// `weight` must hold C_out·taps elements, `rhs` (taps − 1)·rhs_row + n, every addressed dst
    /// element must be in bounds, and no other thread may access those dst elements meanwhile.
    #[allow(clippy::too_many_arguments)]
    unsafe fn gemm_raw(
        &self,
        weight: &[f32],
        rhs: &[f32],
        rhs_row: usize,
        dst: *mut f32,
        dst_row: usize,
        n: usize,
        parallelism: gemm::Parallelism,
    ) {
        let k = self.taps();
        debug_assert!(weight.len() >= self.out_channels * k && rhs.len() >= (k - 1) * rhs_row + n);
        // SAFETY: forwarded from the caller.
        unsafe {
            gemm::gemm(
                self.out_channels,
                n,
                k,
                dst,
                1,
                dst_row as isize,
                true,
                weight.as_ptr(),
                1,
                k as isize,
                rhs.as_ptr(),
                1,
                rhs_row as isize,
                1.0f32,
                1.0f32,
                false,
                false,
                false,
                parallelism,
            );
        }
    }

    /// Fills `cols` (row-major [taps, (y1 − y0)·W_out]) with the input samples of output rows
    /// `y0..y1`: row (c, ky, kx), column (y, x) holds input (c, y·s + ky − pad, x·s + kx − pad),
    /// zero outside the image.
    fn im2col(&self, image: &[f32], y0: usize, y1: usize, cols: &mut [f32]) {
        let [kh, kw] = self.kernel;
        let [sy, sx] = self.stride;
        let (w_in, w_out) = (self.width, self.out_width);
        let tile_pixels = (y1 - y0) * w_out;
        cols.chunks_mut(tile_pixels)
            .enumerate()
            .for_each(|(tap, row)| {
                let c = tap / (kh * kw);
                let ky = (tap / kw) % kh;
                let kx = tap % kw;
                let plane = &image[c * self.height * w_in..(c + 1) * self.height * w_in];
                // Output columns whose input column x·s + kx − pad lies inside [0, W).
                let first = (self.pad_left.saturating_sub(kx)).div_ceil(sx).min(w_out);
                let last = if w_in + self.pad_left > kx {
                    ((w_in - 1 + self.pad_left - kx) / sx + 1).min(w_out)
                } else {
                    0
                };
                let last = last.max(first);
                if sx == 1 && sy == 1 && w_in == w_out {
                    self.im2col_tap_rows(plane, ky, kx, y0, y1, first, last, row);
                    return;
                }
                for (y, dst) in (y0..y1).zip(row.chunks_exact_mut(w_out)) {
                    let iy = (y * sy + ky) as isize - self.pad_top as isize;
                    if iy < 0 || iy >= self.height as isize {
                        dst.fill(0.0);
                        continue;
                    }
                    let src = &plane[iy as usize * w_in..(iy as usize + 1) * w_in];
                    dst[..first].fill(0.0);
                    dst[last..].fill(0.0);
                    if last == first {
                        continue;
                    }
                    let x0 = first * sx + kx - self.pad_left;
                    if sx == 1 {
                        dst[first..last].copy_from_slice(&src[x0..x0 + (last - first)]);
                    } else {
                        for (d, s) in dst[first..last]
                            .iter_mut()
                            .zip(src[x0..].iter().step_by(sx))
                        {
                            *d = *s;
                        }
                    }
                }
            });
    }

    /// One im2col row (tap (·, ky, kx)) of output rows `y0..y1` for a stride-1 convolution whose
    /// output is as wide as its input: the input rows the tap reads are one contiguous span of
    /// the plane shifted by kx − pad, so the valid rows are copied at once (one large copy
    /// instead of one 64-float copy per row, whose call overhead dominated at 1/8 resolution)
    /// and the columns `..first` and `last..`, which the shift filled from the neighbouring
    /// rows, are zeroed afterwards.
    #[allow(clippy::too_many_arguments)] // one tap of one tile
    fn im2col_tap_rows(
        &self,
        plane: &[f32],
        ky: usize,
        kx: usize,
        y0: usize,
        y1: usize,
        first: usize,
        last: usize,
        dst: &mut [f32],
    ) {
        let w = self.width;
        // Output rows y whose input row y + ky − pad_top lies inside [0, H).
        let ya = (self.pad_top.saturating_sub(ky)).clamp(y0, y1);
        let yb = (self.height + self.pad_top)
            .saturating_sub(ky)
            .clamp(ya, y1);
        dst[..(ya - y0) * w].fill(0.0);
        dst[(yb - y0) * w..].fill(0.0);
        if yb == ya {
            return;
        }
        let span = &mut dst[(ya - y0) * w..(yb - y0) * w];
        // span[i] = plane[start + i], start = (ya + ky − pad_top)·W + kx − pad_left; indices
        // outside the plane can only fall on the border columns zeroed below.
        let start = ((ya + ky - self.pad_top) * w) as isize + kx as isize - self.pad_left as isize;
        let lo = (-start).max(0) as usize;
        let hi = (plane.len() as isize - start).clamp(0, span.len() as isize) as usize;
        if lo < hi {
            let from = (start + lo as isize) as usize;
            span[lo..hi].copy_from_slice(&plane[from..from + (hi - lo)]);
        }
        span[..lo].fill(0.0);
        span[hi.max(lo)..].fill(0.0);
        if first > 0 || last < w {
            for row in span.chunks_exact_mut(w) {
                row[..first].fill(0.0);
                row[last..].fill(0.0);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conv::{ConvInit, conv2d};
    use burn::module::Module;
    use burn::tensor::{Device, Distribution};

    /// The fast path against burn's convolution on every kernel/stride/padding shape the
    /// networks use, with odd sizes so that every border case of the im2col is exercised.
    /// (C_in, C_out, kernel, stride, padding).
    type Case = (usize, usize, [usize; 2], usize, [usize; 2]);

    #[test]
    fn matches_burns_convolution() {
        let cases: &[Case] = &[
            (3, 8, [7, 7], 2, [3, 3]),
            (5, 7, [3, 3], 1, [1, 1]),
            (5, 6, [3, 3], 2, [1, 1]),
            (6, 4, [1, 1], 1, [0, 0]),
            (6, 4, [1, 1], 2, [0, 0]),
            (6, 4, [1, 1], 1, [1, 1]),
            (9, 5, [1, 5], 1, [0, 2]),
            (9, 5, [5, 1], 1, [2, 0]),
            (4, 3, [3, 3], 1, [0, 0]),
            // Many input channels (several rows of taps per tile).
            (130, 6, [3, 3], 1, [1, 1]),
            (128, 5, [1, 5], 1, [0, 2]),
            (128, 5, [5, 1], 1, [2, 0]),
            (129, 4, [3, 3], 1, [0, 0]),
            (128, 3, [7, 7], 1, [3, 3]),
        ];
        for &(cin, cout, kernel, stride, padding) in cases {
            check_against_burn(cin, cout, kernel, stride, padding, [13, 11]);
        }
    }

    /// Large enough that the im2col splits into several row tiles, run in parallel.
    #[test]
    fn tiled_and_blocked_products_match_burns_convolution() {
        check_against_burn(32, 8, [3, 3], 1, [1, 1], [45, 40]);
        check_against_burn(32, 8, [3, 3], 2, [1, 1], [45, 40]);
        check_against_burn(64, 64, [3, 3], 1, [1, 1], [41, 40]);
        check_against_burn(64, 16, [1, 5], 1, [0, 2], [41, 70]);
    }

    fn check_against_burn(
        cin: usize,
        cout: usize,
        kernel: [usize; 2],
        stride: usize,
        padding: [usize; 2],
        size: [usize; 2],
    ) {
        let device = Device::flex();
        let conv = conv2d(
            cin,
            cout,
            kernel,
            stride,
            padding,
            ConvInit::PytorchDefault,
            &device,
        )
        .no_grad();
        let x = Tensor::<4>::random(
            [2, cin, size[0], size[1]],
            Distribution::Normal(0.0, 1.0),
            &device,
        );
        let expected: Vec<f32> = conv
            .forward(x.clone())
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        let ours = try_conv2d(&conv, x).expect("flex path applies");
        let got: Vec<f32> = ours.into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(got.len(), expected.len(), "{kernel:?} s{stride}");
        let err = got
            .iter()
            .zip(&expected)
            .map(|(a, b)| (a - b).abs())
            .fold(0f32, f32::max);
        assert!(
            err < 1e-4,
            "{cin}→{cout} {kernel:?} stride {stride} pad {padding:?} {size:?}: max error {err}"
        );
    }

    #[test]
    fn autodiff_tensors_fall_back_to_burn() {
        let device = Device::flex().autodiff();
        let conv = conv2d(2, 3, [3, 3], 1, [1, 1], ConvInit::PytorchDefault, &device);
        let x = Tensor::<4>::ones([1, 2, 8, 8], &device);
        assert!(try_conv2d(&conv, x).is_err());
    }
}
