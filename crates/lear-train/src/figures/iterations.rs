//! The iterations figure (the paper's Fig. 5): the flow, and for LEAR the edge map, after each
//! refinement iteration, tiled left to right; at most [`MAX_COLUMNS`] iterations of a run, from
//! the first to the last.

use std::path::Path;

use image::{GenericImage, Rgb, RgbImage};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::FigureError;
use super::canvas::{FONT, draw_on_image, save_png};
use super::edge_map::edge_to_gray;
use super::error::draw_err;
use super::flow_colour::{check_max_magnitude, check_shape, flow_to_rgb, max_flow_magnitude};

/// The most iterations one figure shows: the 24 test iterations of a 512-px crop side by side
/// would make a strip 12 000 px wide.
pub const MAX_COLUMNS: usize = 8;

/// The iterations (1-based) a figure of `n` iterations shows: all of them up to `max`, else
/// `max` of them evenly spaced from the first to the last.
pub fn shown_iterations(n: usize, max: usize) -> Vec<usize> {
    let max = max.max(2); // the first and the last at least
    if n <= max {
        return (1..=n).collect();
    }
    // Steps of (n − 1)/(max − 1) > 1: the rounded positions are distinct.
    (0..max).map(|k| 1 + ((k * (n - 1)) as f64 / (max - 1) as f64).round() as usize).collect()
}

/// The figures of one frame's refinement: the iterations strip of the [`shown_iterations`]
/// (all flows on the colour scale of the GT flow's largest vector, when `gt_flow` is given),
/// and the GT flow at that scale (`None` without it). `edges` holds one map per iteration, or a
/// single map every iteration shares (CFF-only, Direct Mask), or none (EVLoc). Flows are
/// channel-first 2 × `height` × `width` px. Errors as [`iterations_png`], naming `path`.
pub fn iteration_figures(
    path: &Path,
    flows: &[Vec<f32>],
    edges: &[Vec<f32>],
    gt_flow: &[f32],
    height: usize,
    width: usize,
) -> Result<(RgbImage, Option<RgbImage>), FigureError> {
    let gt_max = max_flow_magnitude(gt_flow);
    let scale = (gt_max > 0.0).then_some(gt_max);
    let shown = shown_iterations(flows.len(), MAX_COLUMNS);
    let pick = |all: &[Vec<f32>]| shown.iter().map(|&k| all[k - 1].clone()).collect::<Vec<_>>();
    let edges = match edges {
        [one] if flows.len() > 1 => vec![one.clone(); shown.len()],
        [] => Vec::new(),
        all if all.len() == flows.len() => pick(all),
        other => return Err(FigureError::input_at(path, format!("{} edge maps for {} flows: give one per iteration, one, or none", other.len(), flows.len()))),
    };
    let strip = iterations_image(path, &shown, &pick(flows), &edges, height, width, scale)?;
    let gt = if gt_flow.is_empty() { None } else { Some(flow_to_rgb(gt_flow, height, width, scale).map_err(|e| e.at(path))?) };
    Ok((strip, gt))
}

/// White space between tiles, px.
const GAP: u32 = 4;
/// Height of the strip above the tiles holding the "iter k" labels, px.
const TOP: u32 = 26;
/// Width of the column left of the tiles holding the row names, px.
const LEFT: u32 = 60;

/// Writes the iterations figure (the paper's Fig. 5) to `path` as PNG.
///
/// One row of flow images, the flow after each of `iterations` (1-based, the column labels;
/// empty: 1, 2, …) from left to right, in the
/// Middlebury colour coding of [`flow_to_rgb`]; under it, if `edges` is not empty (LEAR; EVLoc
/// has none), one row of edge maps as in [`edge_to_gray`], one per iteration. Each flow is
/// channel-first 2 × `height` × `width` (px), each edge map `height` × `width`. All flows share
/// one normalisation: `max_magnitude` (px) if given, otherwise the largest finite vector length
/// over all iterations, so that the colours show the flow growing. Tiles keep their size in px
/// (no resampling), 4 px apart, with "iter k" above each column and the row names on the left.
///
/// Errors naming `path` if there is no flow, a flow or edge map has the wrong length, `edges` is
/// neither empty nor one per flow, `max_magnitude` is not positive and finite, or the figure
/// would be too large; also if writing fails.
pub fn iterations_png(path: &Path, iterations: &[usize], flows: &[Vec<f32>], edges: &[Vec<f32>], height: usize, width: usize, max_magnitude: Option<f32>) -> Result<(), FigureError> {
    let image = iterations_image(path, iterations, flows, edges, height, width, max_magnitude)?;
    save_png(path, &image)
}

fn iterations_image(path: &Path, iterations: &[usize], flows: &[Vec<f32>], edges: &[Vec<f32>], height: usize, width: usize, max_magnitude: Option<f32>) -> Result<RgbImage, FigureError> {
    if flows.is_empty() {
        return Err(FigureError::input_at(path, "no flow: at least one iteration is needed"));
    }
    if !iterations.is_empty() && iterations.len() != flows.len() {
        return Err(FigureError::input_at(path, format!("{} iteration labels for {} flows", iterations.len(), flows.len())));
    }
    if !edges.is_empty() && edges.len() != flows.len() {
        return Err(FigureError::input_at(path, format!("{} edge maps for {} flows: give one per iteration, or none", edges.len(), flows.len())));
    }
    for (k, flow) in flows.iter().enumerate() {
        check_shape(&format!("flow of iteration {}", k + 1), flow.len(), 2, height, width).map_err(|e| e.at(path))?;
    }
    for (k, edge) in edges.iter().enumerate() {
        check_shape(&format!("edge map of iteration {}", k + 1), edge.len(), 1, height, width).map_err(|e| e.at(path))?;
    }
    check_max_magnitude(max_magnitude).map_err(|e| e.at(path))?;

    let (tile_w, tile_h) = (width as u32, height as u32);
    let columns = u32::try_from(flows.len()).ok();
    let rows = if edges.is_empty() { 1 } else { 2 };
    let total_w = columns.and_then(|n| n.checked_mul(tile_w)?.checked_add((n - 1) * GAP)?.checked_add(LEFT));
    let total_h = tile_h.checked_mul(rows).and_then(|h| h.checked_add((rows - 1) * GAP + TOP));
    let (Some(total_w), Some(total_h)) = (total_w, total_h) else {
        return Err(FigureError::input_at(path, format!("{} tiles of {width} × {height} px make too large an image", flows.len())));
    };
    if u64::from(total_w) * u64::from(total_h) > 1 << 28 {
        return Err(FigureError::input_at(path, format!("{total_w} × {total_h} px is too large a figure")));
    }

    let norm = max_magnitude.unwrap_or_else(|| flows.iter().map(|f| max_flow_magnitude(f)).fold(0.0, f32::max));
    let norm = if norm > 0.0 { Some(norm) } else { None };
    let mut image = RgbImage::from_pixel(total_w, total_h, Rgb([255, 255, 255]));
    let column_x = |k: usize| LEFT + k as u32 * (tile_w + GAP);
    let place = |image: &mut RgbImage, tile: &RgbImage, x: u32, y: u32| {
        image.copy_from(tile, x, y).map_err(|e| FigureError::input_at(path, format!("tiling failed: {e}")))
    };
    for (k, flow) in flows.iter().enumerate() {
        let tile = flow_to_rgb(flow, height, width, norm).map_err(|e| e.at(path))?;
        place(&mut image, &tile, column_x(k), TOP)?;
    }
    for (k, edge) in edges.iter().enumerate() {
        let tile = image::DynamicImage::ImageLuma8(edge_to_gray(edge, height, width).map_err(|e| e.at(path))?).to_rgb8();
        place(&mut image, &tile, column_x(k), TOP + tile_h + GAP)?;
    }

    draw_on_image(path, &mut image, |root| {
        let style = TextStyle::from((FONT, 16).into_font()).color(&BLACK).pos(Pos::new(HPos::Center, VPos::Center));
        for k in 0..flows.len() {
            let number = iterations.get(k).copied().unwrap_or(k + 1);
            let label = if tile_w >= 60 { format!("iter {number}") } else { format!("{number}") };
            let x = (column_x(k) + tile_w / 2) as i32;
            root.draw(&Text::new(label, (x, (TOP / 2) as i32), style.clone())).map_err(draw_err(path))?;
        }
        let mut names = vec![("flow", TOP)];
        if !edges.is_empty() {
            names.push(("edges", TOP + tile_h + GAP));
        }
        for (name, y) in names {
            root.draw(&Text::new(name, ((LEFT / 2) as i32, (y + tile_h / 2) as i32), style.clone())).map_err(draw_err(path))?;
        }
        Ok(())
    })?;
    Ok(image)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A rotating flow growing with the iteration, and an edge map sharpening.
    fn sample(iterations: usize, height: usize, width: usize) -> (Vec<Vec<f32>>, Vec<Vec<f32>>) {
        let mut flows = Vec::new();
        let mut edges = Vec::new();
        for k in 1..=iterations {
            let scale = k as f32 / iterations as f32;
            let mut flow = vec![0.0; 2 * height * width];
            let mut edge = vec![0.0; height * width];
            for r in 0..height {
                for c in 0..width {
                    let (x, y) = (c as f32 - width as f32 / 2.0, r as f32 - height as f32 / 2.0);
                    flow[r * width + c] = -y * 0.2 * scale;
                    flow[height * width + r * width + c] = x * 0.2 * scale;
                    let ring = ((x * x + y * y).sqrt() / 6.0).fract();
                    edge[r * width + c] = (1.0 - (ring - 0.5).abs() * 2.0).powf(1.0 + 8.0 * scale);
                }
            }
            flows.push(flow);
            edges.push(edge);
        }
        (flows, edges)
    }

    #[test]
    fn lear_layout_two_rows() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("iterations.png");
        let (flows, edges) = sample(3, 32, 48);
        iterations_png(&path, &[], &flows, &edges, 32, 48, None).unwrap();
        let image = image::open(&path).unwrap().to_rgb8();
        assert_eq!(image.dimensions(), (LEFT + 3 * 48 + 2 * GAP, TOP + 2 * 32 + GAP));
    }

    #[test]
    fn evloc_layout_one_row_and_shared_normalisation() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("evloc.png");
        // Iteration 1 has half the flow of iteration 2: with one normalisation its colour is paler.
        let flows = vec![vec![1.0, 0.0], vec![2.0, 0.0]];
        iterations_png(&path, &[], &flows, &[], 1, 1, None).unwrap();
        let image = image::open(&path).unwrap().to_rgb8();
        assert_eq!(image.dimensions(), (LEFT + 2 + GAP, TOP + 1));
        assert_eq!(image.get_pixel(LEFT, TOP).0, [255, 127, 127]);
        assert_eq!(image.get_pixel(LEFT + 1 + GAP, TOP).0, [255, 0, 0]);
    }

    #[test]
    fn shown_iterations_span_the_first_to_the_last() {
        assert_eq!(shown_iterations(3, 8), vec![1, 2, 3]);
        assert_eq!(shown_iterations(24, 8), vec![1, 4, 8, 11, 14, 17, 21, 24]);
        assert_eq!(shown_iterations(12, 8), vec![1, 3, 4, 6, 7, 9, 10, 12]);
        assert_eq!(shown_iterations(9, 8).len(), 8);
    }

    #[test]
    fn a_long_run_shows_at_most_max_columns_and_a_shared_edge_map_repeats() {
        let (flows, edges) = sample(24, 16, 24);
        let path = Path::new("strip.png");
        let gt = flows[23].clone();
        let (strip, gt_image) = iteration_figures(path, &flows, &edges, &gt, 16, 24).unwrap();
        assert_eq!(strip.dimensions(), (LEFT + 8 * 24 + 7 * GAP, TOP + 2 * 16 + GAP));
        // The last column is iteration 24, on the GT's scale: its colours equal the GT image's.
        let x = LEFT + 7 * (24 + GAP);
        let gt_image = gt_image.unwrap();
        assert_eq!(strip.get_pixel(x + 3, TOP + 5), gt_image.get_pixel(3, 5));
        let (one_edge, _) = iteration_figures(path, &flows[..3], &edges[..1], &[], 16, 24).unwrap();
        assert_eq!(one_edge.dimensions(), (LEFT + 3 * 24 + 2 * GAP, TOP + 2 * 16 + GAP));
        let err = iteration_figures(path, &flows[..3], &edges[..2], &[], 16, 24).unwrap_err().to_string();
        assert!(err.contains("strip.png") && err.contains("2 edge maps"), "{err}");
    }

    #[test]
    fn bad_input_is_an_error_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.png");
        let (flows, edges) = sample(2, 4, 4);
        for err in [
            iterations_png(&path, &[], &[], &[], 4, 4, None).unwrap_err(),
            iterations_png(&path, &[], &flows, &edges[..1], 4, 4, None).unwrap_err(),
            iterations_png(&path, &[], &flows, &edges, 4, 5, None).unwrap_err(),
            iterations_png(&path, &[], &flows, &[vec![0.0; 3], vec![0.0; 16]], 4, 4, None).unwrap_err(),
            iterations_png(&path, &[], &flows, &edges, 4, 4, Some(-1.0)).unwrap_err(),
            iterations_png(&path, &[1], &flows, &edges, 4, 4, None).unwrap_err(),
        ] {
            assert!(err.to_string().contains("bad.png"), "{err}");
        }
        assert!(!path.exists());
    }
}
