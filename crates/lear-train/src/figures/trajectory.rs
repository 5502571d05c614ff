//! The trajectory figure (the paper's Fig. 6): ground-truth camera path, initial and refined
//! camera positions, seen from above and from the side.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::FigureError;
use super::canvas::{Area, FONT, render_png};
use super::error::draw_err;
use super::ranges::{equal_aspect, finite_bounds, finite_runs, format_metres, padded, plottable};

/// Width of the trajectory figure in px.
pub const TRAJECTORY_WIDTH: u32 = 1200;
/// Height of the trajectory figure in px.
pub const TRAJECTORY_HEIGHT: u32 = 600;

/// Ground truth: a green line.
pub(crate) const GT_COLOUR: RGBColor = RGBColor(0, 150, 40);
/// Initial poses: blue points.
pub(crate) const INITIAL_COLOUR: RGBColor = RGBColor(30, 80, 230);
/// Refined poses: red points.
pub(crate) const REFINED_COLOUR: RGBColor = RGBColor(220, 30, 30);

const MARGIN: u32 = 12;
const X_LABEL_AREA: u32 = 45;
const Y_LABEL_AREA: u32 = 65;
const LEGEND_HEIGHT: u32 = 40;

/// One panel: what its axes show.
struct View {
    caption: &'static str,
    x_desc: &'static str,
    y_desc: &'static str,
    /// Camera position (x right, y down, z forward) → (horizontal, vertical) plot coordinates.
    project: fn(&[f64; 3]) -> (f64, f64),
}

const VIEWS: [View; 2] = [
    View { caption: "Top view", x_desc: "x (m, right)", y_desc: "z (m, forward)", project: |p| (p[0], p[2]) },
    View { caption: "Side view", x_desc: "z (m, forward)", y_desc: "−y (m, up)", project: |p| (p[2], -p[1]) },
];

/// Writes the trajectory figure (the paper's Fig. 6) to `path` as a
/// [`TRAJECTORY_WIDTH`] × [`TRAJECTORY_HEIGHT`] px PNG.
///
/// The positions are camera centres in metres, all in one frame: that of the first ground-truth
/// camera (x right, y down, z forward), as the caller computes them (this function does not
/// transform them). `gt` is drawn as a green line, `initial` as blue points, `refined` as red
/// points; `refined` may be empty (then only ground truth and initial poses are drawn and the
/// legend omits it). The three slices need not have the same length.
///
/// Two panels side by side, each with equal scaling of its axes: the top view (x against z)
/// and the side view (z against −y, so that up is up). A legend is below the panels and
/// `title` (skipped if empty) above them.
///
/// A point with a non-finite coordinate is skipped in each panel that shows that coordinate
/// (and breaks the ground-truth line there). An error if no point at all is finite, or if
/// drawing or writing fails; the error names `path`.
pub fn trajectory_png(path: &Path, title: &str, gt: &[[f64; 3]], initial: &[[f64; 3]], refined: &[[f64; 3]]) -> Result<(), FigureError> {
    let plottable = |view: &View| [gt, initial, refined].iter().any(|set| set.iter().map(view.project).any(|(x, y)| x.is_finite() && y.is_finite()));
    if !VIEWS.iter().any(plottable) {
        return Err(FigureError::input_at(path, "no finite camera position to plot (ground truth, initial and refined all empty or NaN)"));
    }
    render_png(path, TRAJECTORY_WIDTH, TRAJECTORY_HEIGHT, |root| {
        let body = if title.is_empty() { root.clone() } else { root.titled(title, (FONT, 24)).map_err(draw_err(path))? };
        let (_, body_height) = body.dim_in_pixel();
        let (panels, legend) = body.split_vertically(body_height.saturating_sub(LEGEND_HEIGHT));
        for (area, view) in panels.split_evenly((1, 2)).iter().zip(&VIEWS) {
            draw_view(path, area, view, gt, initial, refined)?;
        }
        draw_legend(path, &legend, !refined.is_empty())
    })
}

/// The point marker radius in px: smaller when there are many points.
fn marker_radius(count: usize) -> i32 {
    if count > 1000 { 2 } else { 3 }
}

fn draw_view(path: &Path, area: &Area<'_>, view: &View, gt: &[[f64; 3]], initial: &[[f64; 3]], refined: &[[f64; 3]]) -> Result<(), FigureError> {
    let project = |set: &[[f64; 3]]| set.iter().map(view.project).collect::<Vec<_>>();
    let (gt, initial, refined) = (project(gt), project(initial), project(refined));
    let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let all: Vec<(f64, f64)> = gt.iter().chain(&initial).chain(&refined).filter(finite).copied().collect();
    let x = finite_bounds(all.iter().map(|p| p.0)).unwrap_or((-1.0, 1.0));
    let y = finite_bounds(all.iter().map(|p| p.1)).unwrap_or((-1.0, 1.0));
    let (x, y) = (padded(x, 0.06, 0.5), padded(y, 0.06, 0.5));

    let area = area.titled(view.caption, (FONT, 18)).map_err(draw_err(path))?;
    let (w, h) = area.dim_in_pixel();
    let plot_w = w.saturating_sub(2 * MARGIN + Y_LABEL_AREA);
    let plot_h = h.saturating_sub(2 * MARGIN + X_LABEL_AREA);
    let (x, y) = equal_aspect(x, y, plot_w, plot_h);
    if !(plottable(x) && plottable(y)) {
        return Err(FigureError::input_at(path, "the camera positions span too large a range to plot"));
    }

    let mut chart = ChartBuilder::on(&area)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(draw_err(path))?;
    chart
        .configure_mesh()
        .x_desc(view.x_desc)
        .y_desc(view.y_desc)
        .axis_desc_style((FONT, 16))
        .label_style((FONT, 14))
        .max_light_lines(4)
        .x_label_formatter(&|v| format_metres(*v))
        .y_label_formatter(&|v| format_metres(*v))
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(draw_err(path))?;

    // Ground truth last, so that it stays visible where the refined poses lie on it.
    let radius = marker_radius(initial.len());
    chart.draw_series(initial.iter().filter(finite).map(|&p| Circle::new(p, radius, INITIAL_COLOUR.filled()))).map_err(draw_err(path))?;
    let radius = marker_radius(refined.len());
    chart.draw_series(refined.iter().filter(finite).map(|&p| Circle::new(p, radius, REFINED_COLOUR.filled()))).map_err(draw_err(path))?;
    for run in finite_runs(&gt) {
        if run.len() == 1 {
            chart.draw_series(std::iter::once(Circle::new(run[0], 2, GT_COLOUR.filled()))).map_err(draw_err(path))?;
        } else {
            chart.draw_series(LineSeries::new(run.iter().copied(), GT_COLOUR.stroke_width(2))).map_err(draw_err(path))?;
        }
    }
    Ok(())
}

/// The legend strip under the panels: a green line for ground truth, blue and red dots.
fn draw_legend(path: &Path, area: &Area<'_>, with_refined: bool) -> Result<(), FigureError> {
    let mut entries = vec![("ground truth", GT_COLOUR, true), ("initial poses", INITIAL_COLOUR, false)];
    if with_refined {
        entries.push(("refined poses", REFINED_COLOUR, false));
    }
    let style = TextStyle::from((FONT, 17).into_font()).color(&BLACK).pos(Pos::new(HPos::Left, VPos::Center));
    const SYMBOL: i32 = 30;
    const GAP: i32 = 8;
    const SPACING: i32 = 45;
    let mut widths = Vec::with_capacity(entries.len());
    for (label, ..) in &entries {
        widths.push(area.estimate_text_size(label, &style).map_err(draw_err(path))?.0 as i32);
    }
    let total: i32 = widths.iter().map(|w| SYMBOL + GAP + w).sum::<i32>() + SPACING * (entries.len() as i32 - 1);
    let (w, h) = area.dim_in_pixel();
    let (mut x, y) = (((w as i32) - total).max(0) / 2, (h as i32) / 2);
    for ((label, colour, line), text_w) in entries.iter().zip(widths) {
        if *line {
            area.draw(&PathElement::new(vec![(x, y), (x + SYMBOL, y)], colour.stroke_width(3))).map_err(draw_err(path))?;
        } else {
            for dx in [SYMBOL / 4, 3 * SYMBOL / 4] {
                area.draw(&Circle::new((x + dx, y), 4, colour.filled())).map_err(draw_err(path))?;
            }
        }
        area.draw(&Text::new(*label, (x + SYMBOL + GAP, y), style.clone())).map_err(draw_err(path))?;
        x += SYMBOL + GAP + text_w + SPACING;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A curved path with initial poses off by a metre and refined ones off by a few cm.
    fn sample() -> (Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let gt: Vec<[f64; 3]> = (0..60).map(|i| f64::from(i) * 0.5).map(|s| [3.0 * (s / 8.0).sin(), -0.02 * s, s]).collect();
        let initial = gt.iter().enumerate().map(|(i, p)| [p[0] + (i as f64 * 1.7).sin(), p[1] + 0.3 * (i as f64).cos(), p[2] + (i as f64 * 0.9).cos()]).collect();
        let refined = gt.iter().enumerate().map(|(i, p)| [p[0] + 0.05 * (i as f64).sin(), p[1], p[2] + 0.05 * (i as f64).cos()]).collect();
        (gt, initial, refined)
    }

    fn decoded_size(path: &Path) -> (u32, u32) {
        image::open(path).unwrap().to_rgb8().dimensions()
    }

    #[test]
    fn writes_a_png_of_the_stated_size() {
        let dir = tempfile::tempdir().unwrap();
        let (gt, initial, refined) = sample();
        let path = dir.path().join("trajectory.png");
        trajectory_png(&path, "sequence 1", &gt, &initial, &refined).unwrap();
        assert_eq!(decoded_size(&path), (TRAJECTORY_WIDTH, TRAJECTORY_HEIGHT));
        // The three colours are all present.
        let image = image::open(&path).unwrap().to_rgb8();
        for colour in [GT_COLOUR, INITIAL_COLOUR, REFINED_COLOUR] {
            assert!(image.pixels().any(|p| p.0 == [colour.0, colour.1, colour.2]), "{colour:?} missing");
        }
    }

    #[test]
    fn refined_may_be_empty_and_nan_points_are_skipped() {
        let dir = tempfile::tempdir().unwrap();
        let (mut gt, mut initial, _) = sample();
        gt[10] = [f64::NAN; 3];
        initial[3][1] = f64::NAN;
        let path = dir.path().join("no_refined.png");
        trajectory_png(&path, "", &gt, &initial, &[]).unwrap();
        assert_eq!(decoded_size(&path), (TRAJECTORY_WIDTH, TRAJECTORY_HEIGHT));
        let image = image::open(&path).unwrap().to_rgb8();
        assert!(!image.pixels().any(|p| p.0 == [REFINED_COLOUR.0, REFINED_COLOUR.1, REFINED_COLOUR.2]));
    }

    #[test]
    fn a_single_point_gets_a_sensible_range() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("one.png");
        trajectory_png(&path, "one", &[[0.0, 0.0, 0.0]], &[], &[]).unwrap();
        assert_eq!(decoded_size(&path), (TRAJECTORY_WIDTH, TRAJECTORY_HEIGHT));
    }

    #[test]
    fn huge_coordinates_do_not_panic() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("huge.png");
        let result = trajectory_png(&path, "huge", &[[1e300, 0.0, 0.0], [-1e300, 0.0, 1.0]], &[[f64::MAX, f64::MIN, 0.0]], &[]);
        assert!(result.is_err_and(|e| e.to_string().contains("huge.png")));
    }

    #[test]
    fn nothing_finite_is_an_error_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("nothing.png");
        let err = trajectory_png(&path, "t", &[], &[[f64::NAN; 3]], &[]).unwrap_err();
        assert!(matches!(err, FigureError::Input { .. }));
        assert!(err.to_string().contains("nothing.png"), "{err}");
        assert!(!path.exists());
    }
}
