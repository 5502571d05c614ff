//! Inference convolution for the Flex backend: im2col tiles over NCHW data and one parallel
//! gemm per tile (lear-reference.md §2.1 "Conv2d"; the arithmetic is the same convolution, only
//! the summation order differs, as between any two BLAS libraries).
//!
//! Why it exists: burn-flex 0.22.1's convolution converts every input to NHWC and back in
//! single-threaded loops and zero-fills an im2col buffer per 512-pixel tile, so at LEAR's sizes it
//! spends as much time outside the gemm as inside and barely uses a second core (docs/benchmarks.md,
//! "Networks"). Here the im2col rows are built straight from the NCHW planes in parallel (a shifted
//! copy per kernel tap, zeros only where the padding is), the weights are used in place as the
//! gemm's left operand, the bias seeds the output, and the `gemm` crate (the same one burn-flex
//! uses, with its AVX-512 kernels switched on) parallelises each product over the rayon pool.
//!
//! Only plain f32 Flex tensors take this path: an autodiff tensor (training), another backend
//! (LibTorch), grouped or dilated convolutions fall back to burn's `Conv2d::forward`, so the
//! gradients always come from burn.

use burn::nn::PaddingConfig2d;
use burn::nn::conv::Conv2d;
use burn::tensor::{DType, Tensor, TensorData};
use burn_flex::{Flex, FlexTensor};
use rayon::prelude::*;

/// Upper bound on one im2col tile, in f32 elements (16 MiB): large enough that each tile's gemm
/// runs at full speed, small enough to stay cheap in memory next to the activations.
const TILE_ELEMENTS: usize = 4 << 20;

/// `conv` applied to `x` ([B, C, H, W]) through the Flex fast path, or `Err(x)` (untouched) when
/// the path does not apply and the caller must use burn's own convolution.
pub(crate) fn try_conv2d(conv: &Conv2d, x: Tensor<4>) -> Result<Tensor<4>, Tensor<4>> {
    try_conv2d_with(conv, conv.weight.val(), conv.bias.as_ref().map(|b| b.val()), x)
}

/// [`try_conv2d`] with `conv`'s geometry (kernel, stride, padding) but the given `weight`
/// [C_out, C_in, kh, kw] and `bias` [C_out].
pub(crate) fn try_conv2d_with(conv: &Conv2d, weight: Tensor<4>, bias: Option<Tensor<1>>, x: Tensor<4>) -> Result<Tensor<4>, Tensor<4>> {
    if conv.groups != 1 || conv.dilation != [1, 1] || x.dtype() != DType::F32 {
        return Err(x);
    }
    let out_channels = weight.dims()[0];
    let Ok(weight) = weight.try_into_primitive::<Flex>() else { return Err(x) };
    let bias = match bias {
        Some(bias) => match bias.try_into_primitive::<Flex>() {
            Ok(bias) => Some(bias),
            Err(_) => return Err(x),
        },
        None => None,
    };
    let [batch, channels, height, width] = x.dims();
    let (top, left, bottom, right) = match conv.padding {
        PaddingConfig2d::Explicit(top, left, bottom, right) => (top, left, bottom, right),
        PaddingConfig2d::Valid => (0, 0, 0, 0),
        PaddingConfig2d::Same => return Err(x),
    };
    if height + top + bottom < conv.kernel_size[0] || width + left + right < conv.kernel_size[1] {
        return Err(x); // burn reports the error
    }
    let input = match x.clone().try_into_primitive::<Flex>() {
        Ok(input) => input,
        Err(_) => return Err(x),
    };
    let geometry = ConvGeometry {
        batch,
        channels,
        height,
        width,
        out_channels,
        kernel: conv.kernel_size,
        stride: conv.stride,
        pad_top: top,
        pad_left: left,
        out_height: (height + top + bottom - conv.kernel_size[0]) / conv.stride[0] + 1,
        out_width: (width + left + right - conv.kernel_size[1]) / conv.stride[1] + 1,
    };
    let input = contiguous_f32(&input);
    let weight = contiguous_f32(&weight);
    let bias = bias.as_ref().map(contiguous_f32);
    let out = geometry.run(&input, &weight, bias.as_deref());
    let shape = [batch, geometry.out_channels, geometry.out_height, geometry.out_width];
    Ok(Tensor::from_primitive::<Flex>(FlexTensor::from_data(TensorData::new(out, shape))))
}

/// The tensor's elements in row-major order (copied only when the layout is not plain).
fn contiguous_f32(tensor: &FlexTensor) -> std::borrow::Cow<'_, [f32]> {
    match tensor.layout().contiguous_offsets() {
        Some((start, end)) => std::borrow::Cow::Borrowed(&tensor.storage::<f32>()[start..end]),
        None => {
            let plain = tensor.to_contiguous();
            let (start, end) = plain.layout().contiguous_offsets().unwrap_or((0, 0));
            std::borrow::Cow::Owned(plain.storage::<f32>()[start..end].to_vec())
        }
    }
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

    fn is_pointwise(&self) -> bool {
        self.kernel == [1, 1] && self.stride == [1, 1] && self.pad_top == 0 && self.pad_left == 0
    }

    /// The convolution of `input` ([B, C, H, W]) with `weight` ([C_out, C, kh, kw]) plus `bias`,
    /// as a row-major [B, C_out, H_out, W_out] buffer.
    fn run(&self, input: &[f32], weight: &[f32], bias: Option<&[f32]>) -> Vec<f32> {
        let out_pixels = self.out_height * self.out_width;
        let in_pixels = self.height * self.width;
        let mut out = vec![0f32; self.batch * self.out_channels * out_pixels];
        let rows_per_tile = (TILE_ELEMENTS / (self.taps() * self.out_width).max(1)).clamp(1, self.out_height);
        let mut cols = Vec::new();
        for (b, out_image) in out.chunks_mut(self.out_channels * out_pixels).enumerate() {
            let image = &input[b * self.channels * in_pixels..(b + 1) * self.channels * in_pixels];
            match bias {
                Some(bias) => out_image.par_chunks_mut(out_pixels).zip(bias).for_each(|(plane, &v)| plane.fill(v)),
                None => {}
            }
            if self.uses_tap_products() {
                self.run_taps(image, weight, out_image);
                continue;
            }
            if self.is_pointwise() {
                // The input planes already are the [C, H·W] right operand.
                self.gemm(weight, image, out_pixels, out_image, 0, out_pixels);
                continue;
            }
            let mut y0 = 0;
            while y0 < self.out_height {
                let y1 = (y0 + rows_per_tile).min(self.out_height);
                let tile_pixels = (y1 - y0) * self.out_width;
                cols.resize(self.taps() * tile_pixels, 0.0);
                self.im2col(image, y0, y1, &mut cols[..self.taps() * tile_pixels]);
                self.gemm(weight, &cols, tile_pixels, out_image, y0 * self.out_width, tile_pixels);
                y0 = y1;
            }
        }
        out
    }

    /// Stride-1 convolutions with many input channels skip the im2col: each kernel tap is one
    /// gemm of K = C_in over the zero-padded input read at a shifted offset (the padded rows
    /// are contiguous, so a tap's operand is a plain strided matrix), accumulated into an output
    /// laid out on the padded width; the columns past W_out are computed and dropped. With
    /// C_in ≥ 64 each product is large enough for the gemm to run at full speed, and the
    /// k_h·k_w-fold copy of the input disappears.
    fn uses_tap_products(&self) -> bool {
        self.stride == [1, 1] && self.channels >= 64 && self.kernel != [1, 1]
    }

    /// [`Self::uses_tap_products`]'s path for one image; `out_image` holds the bias already.
    fn run_taps(&self, image: &[f32], weight: &[f32], out_image: &mut [f32]) {
        let [kh, kw] = self.kernel;
        let padded_h = self.out_height + kh - 1;
        let padded_w = self.out_width + kw - 1;
        let plane = padded_h * padded_w;
        let mut padded = vec![0f32; self.channels * plane];
        padded.par_chunks_mut(plane).enumerate().for_each(|(c, dst)| {
            let src = &image[c * self.height * self.width..(c + 1) * self.height * self.width];
            for y in 0..self.height.min(padded_h - self.pad_top) {
                let row = (y + self.pad_top) * padded_w + self.pad_left;
                let n = self.width.min(padded_w - self.pad_left);
                dst[row..row + n].copy_from_slice(&src[y * self.width..y * self.width + n]);
            }
        });
        // Output on the padded width: column x < W_out of row y is output (y, x).
        let grid = self.out_height * padded_w;
        let n = (self.out_height - 1) * padded_w + self.out_width;
        let out_pixels = self.out_height * self.out_width;
        let mut wide = vec![0f32; self.out_channels * grid];
        wide.par_chunks_mut(grid).zip(out_image.par_chunks(out_pixels)).for_each(|(dst, bias_plane)| {
            dst.fill(bias_plane.first().copied().unwrap_or(0.0));
        });
        let taps_per_channel = kh * kw;
        for ky in 0..kh {
            for kx in 0..kw {
                let tap = ky * kw + kx;
                let offset = ky * padded_w + kx;
                assert!(weight.len() >= (self.out_channels - 1) * self.taps() + (self.channels - 1) * taps_per_channel + tap + 1);
                assert!(padded.len() >= (self.channels - 1) * plane + offset + n && wide.len() >= (self.out_channels - 1) * grid + n);
                // SAFETY: the asserts bound every address: lhs (c_out, c) at
                // c_out·taps + c·kh·kw + tap, rhs (c, j) at c·plane + offset + j for j < n, dst
                // (c_out, j) at c_out·grid + j; `wide` is exclusively borrowed.
                unsafe {
                    gemm::gemm(
                        self.out_channels,
                        n,
                        self.channels,
                        wide.as_mut_ptr(),
                        1,
                        grid as isize,
                        true,
                        weight.as_ptr().add(tap),
                        taps_per_channel as isize,
                        self.taps() as isize,
                        padded.as_ptr().add(offset),
                        1,
                        plane as isize,
                        1.0f32,
                        1.0f32,
                        false,
                        false,
                        false,
                        gemm::Parallelism::Rayon(0),
                    );
                }
            }
        }
        out_image.par_chunks_mut(out_pixels).zip(wide.par_chunks(grid)).for_each(|(dst, src)| {
            for (d, s) in dst.chunks_exact_mut(self.out_width).zip(src.chunks(padded_w)) {
                d.copy_from_slice(&s[..self.out_width]);
            }
        });
    }

    /// `out[:, offset..offset + n] += weight · rhs` with `rhs` a row-major [taps, n] matrix of row
    /// stride `rhs_row`, and `out` row-major [C_out, H_out·W_out].
    fn gemm(&self, weight: &[f32], rhs: &[f32], rhs_row: usize, out: &mut [f32], offset: usize, n: usize) {
        let k = self.taps();
        let m = self.out_channels;
        let out_row = self.out_height * self.out_width;
        assert!(weight.len() >= m * k && rhs.len() >= (k - 1) * rhs_row + n && out.len() >= (m - 1) * out_row + offset + n);
        // SAFETY: the assert above bounds every element the strides address: `weight` is
        // [m, k] row-major, `rhs` [k, n] with row stride `rhs_row`, and `out` [m, n] starting at
        // `offset` with row stride `out_row`; `out` is borrowed mutably and aliases neither input.
        unsafe {
            gemm::gemm(
                m,
                n,
                k,
                out.as_mut_ptr().add(offset),
                1,
                out_row as isize,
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
                gemm::Parallelism::Rayon(0),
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
        cols.par_chunks_mut(tile_pixels).enumerate().for_each(|(tap, row)| {
            let c = tap / (kh * kw);
            let ky = (tap / kw) % kh;
            let kx = tap % kw;
            let plane = &image[c * self.height * w_in..(c + 1) * self.height * w_in];
            // Output columns whose input column x·s + kx − pad lies inside [0, W).
            let first = (self.pad_left.saturating_sub(kx)).div_ceil(sx).min(w_out);
            let last = if w_in + self.pad_left > kx { ((w_in - 1 + self.pad_left - kx) / sx + 1).min(w_out) } else { 0 };
            let last = last.max(first);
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
                    for (d, s) in dst[first..last].iter_mut().zip(src[x0..].iter().step_by(sx)) {
                        *d = *s;
                    }
                }
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conv::{conv2d, ConvInit};
    use burn::module::Module;
    use burn::tensor::{Device, Distribution};

    /// The fast path against burn's convolution on every kernel/stride/padding shape the
    /// networks use, with odd sizes so that every border case of the im2col is exercised.
    #[test]
    fn matches_burns_convolution() {
        let device = Device::flex();
        let cases: &[(usize, usize, [usize; 2], usize, [usize; 2])] = &[
            (3, 8, [7, 7], 2, [3, 3]),
            (5, 7, [3, 3], 1, [1, 1]),
            (5, 6, [3, 3], 2, [1, 1]),
            (6, 4, [1, 1], 1, [0, 0]),
            (6, 4, [1, 1], 2, [0, 0]),
            (9, 5, [1, 5], 1, [0, 2]),
            (9, 5, [5, 1], 1, [2, 0]),
            (4, 3, [3, 3], 1, [0, 0]),
            // C_in ≥ 64: the per-tap products.
            (130, 6, [3, 3], 1, [1, 1]),
            (128, 5, [1, 5], 1, [0, 2]),
            (128, 5, [5, 1], 1, [2, 0]),
            (129, 4, [3, 3], 1, [0, 0]),
            (128, 3, [7, 7], 1, [3, 3]),
        ];
        for &(cin, cout, kernel, stride, padding) in cases {
            let conv = conv2d(cin, cout, kernel, stride, padding, ConvInit::PytorchDefault, &device).no_grad();
            let x = Tensor::<4>::random([2, cin, 13, 11], Distribution::Normal(0.0, 1.0), &device);
            let expected: Vec<f32> = conv.forward(x.clone()).into_data().try_to_vec::<f32>().unwrap();
            let ours = try_conv2d(&conv, x).expect("flex path applies");
            let got: Vec<f32> = ours.into_data().try_to_vec::<f32>().unwrap();
            assert_eq!(got.len(), expected.len(), "{kernel:?} s{stride}");
            let err = got.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0f32, f32::max);
            assert!(err < 1e-5, "{kernel:?} stride {stride} pad {padding:?}: max error {err}");
        }
    }

    #[test]
    fn autodiff_tensors_fall_back_to_burn() {
        let device = Device::flex().autodiff();
        let conv = conv2d(2, 3, [3, 3], 1, [1, 1], ConvInit::PytorchDefault, &device);
        let x = Tensor::<4>::ones([1, 2, 8, 8], &device);
        assert!(try_conv2d(&conv, x).is_err());
    }
}
