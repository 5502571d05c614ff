//! The training-curves figure: loss, end-point error, learning rate and the validation pose
//! errors against the training step, in a 2 × 2 grid. [`read_training_curves`](super::read_training_curves)
//! reads the data from a run's CSV files.

use std::path::Path;

use plotters::coord::ranged1d::{AsRangedCoord, Ranged, ValueFormatter};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::FigureError;
use super::canvas::{Area, FONT, render_png};
use super::error::draw_err;
use super::ranges::{clamp_to_view, finite_bounds, finite_pairs, finite_runs, format_general, format_step, moving_mean, padded, padded_log, plottable, positive_bounds};
use super::text::TextBackend;

/// Width of the training-curves figure in px.
pub const CURVES_WIDTH: u32 = 1200;
/// Height of the training-curves figure in px.
pub const CURVES_HEIGHT: u32 = 900;

// matplotlib's tab10 colours.
const TAB_BLUE: RGBColor = RGBColor(31, 119, 180);
const TAB_ORANGE: RGBColor = RGBColor(255, 127, 14);
const TAB_RED: RGBColor = RGBColor(214, 39, 40);
const TAB_PURPLE: RGBColor = RGBColor(148, 103, 189);

/// A run's training and validation curves: parallel columns, one entry per logged step.
///
/// Each training column (`loss`, `epe`, `edge_loss`, `lr`) is either empty (not recorded) or
/// as long as `step`; each validation column either empty or as long as `val_step`. NaN
/// entries are gaps (not drawn).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrainingCurves {
    /// The training steps (optimizer steps from 0) at which the training columns were logged.
    pub step: Vec<u64>,
    /// The total training loss at each step (dimensionless, > 0 to appear on the log axis).
    pub loss: Vec<f64>,
    /// The training end-point error of the final flow at each step, px.
    pub epe: Vec<f64>,
    /// The edge loss at each step (LEAR); empty or NaN for EVLoc.
    pub edge_loss: Vec<f64>,
    /// The learning rate at each step.
    pub lr: Vec<f64>,
    /// The training steps after which a validation ran.
    pub val_step: Vec<u64>,
    /// The median translation error of the refined poses on the validation set, cm.
    pub val_median_trans_cm: Vec<f64>,
    /// The median rotation error of the refined poses on the validation set, degrees.
    pub val_median_rot_deg: Vec<f64>,
    /// The median end-point error of the final flow on the validation set, px.
    pub val_epe: Vec<f64>,
}

impl TrainingCurves {
    /// Checks that every column is empty or as long as its step column; the message names
    /// the first one that is not.
    pub fn check_lengths(&self) -> Result<(), String> {
        let train = [("loss", self.loss.len()), ("epe", self.epe.len()), ("edge_loss", self.edge_loss.len()), ("lr", self.lr.len())];
        let val = [("val_median_trans_cm", self.val_median_trans_cm.len()), ("val_median_rot_deg", self.val_median_rot_deg.len()), ("val_epe", self.val_epe.len())];
        for (columns, steps, step_name) in [(&train[..], self.step.len(), "step"), (&val[..], self.val_step.len(), "val_step")] {
            if let Some((name, len)) = columns.iter().find(|(_, len)| *len != 0 && *len != steps) {
                return Err(format!("{name} has {len} entries but {step_name} has {steps}"));
            }
        }
        Ok(())
    }
}

/// One line of a panel.
struct Series<'a> {
    label: &'a str,
    x: &'a [f64],
    y: &'a [f64],
    colour: RGBColor,
    /// Also mark each point (for the sparse validation curves).
    markers: bool,
    /// Draw the raw values faintly under their moving mean (for the noisy training curves).
    smooth: bool,
}

/// Below this many points a training curve is drawn as is, not smoothed.
const SMOOTH_FROM: usize = 50;

/// Writes the training-curves figure to `path` as a [`CURVES_WIDTH`] × [`CURVES_HEIGHT`] px PNG.
///
/// A 2 × 2 grid against the training step: the training loss and edge loss on a log axis
/// (values ≤ 0 are not drawn); the training EPE and the validation median EPE (px); the
/// learning rate; the validation median translation (cm, left axis) and rotation (degrees,
/// right axis) errors. All panels share the step range. A loss or EPE curve of 50 points or more
/// is drawn faintly as logged, under its centred moving mean over 1/40 of its points (at
/// least 5). A panel without data says so.
///
/// Errors naming `path` if a column's length does not match its step column (see
/// [`TrainingCurves::check_lengths`]), or if drawing or writing fails.
pub fn training_curves_png(path: &Path, curves: &TrainingCurves) -> Result<(), FigureError> {
    curves.check_lengths().map_err(|reason| FigureError::input_at(path, reason))?;
    let steps: Vec<f64> = curves.step.iter().map(|&s| s as f64).collect();
    let val_steps: Vec<f64> = curves.val_step.iter().map(|&s| s as f64).collect();
    let x = finite_bounds(steps.iter().chain(&val_steps).copied()).unwrap_or((0.0, 1.0));
    let x = padded(x, 0.02, 1.0);
    let x = usable(x.0, x.1, (0.0, 1.0));
    let x = (x.start, x.end);
    let series = |label, x, y, colour, markers| Series { label, x, y, colour, markers, smooth: !markers };

    render_png(path, CURVES_WIDTH, CURVES_HEIGHT, |root| {
        let panels = root.split_evenly((2, 2));
        let losses = [series("loss", &steps, &curves.loss, TAB_BLUE, false), series("edge loss", &steps, &curves.edge_loss, TAB_ORANGE, false)];
        let y = positive_bounds(losses.iter().flat_map(|s| finite_pairs(s.x, s.y, true)).map(|p| p.1)).map(padded_log).unwrap_or((0.1, 10.0));
        let y = usable(y.0, y.1, (0.1, 10.0));
        draw_panel(path, &panels[0], ("Training loss", "loss (log scale)"), x, y.log_scale(), true, &losses)?;

        let epe = [series("train EPE", &steps, &curves.epe, TAB_BLUE, false), series("val EPE (median)", &val_steps, &curves.val_epe, TAB_RED, true)];
        draw_panel(path, &panels[1], ("End-point error", "EPE (px)"), x, linear_range(&epe), false, &epe)?;

        // The learning rate is exact: drawn as logged, not smoothed.
        let lr = [Series { smooth: false, ..series("learning rate", &steps, &curves.lr, TAB_PURPLE, false) }];
        draw_panel(path, &panels[2], ("Learning rate", "learning rate"), x, linear_range(&lr), false, &lr)?;

        let trans = [series("translation (cm)", &val_steps, &curves.val_median_trans_cm, TAB_BLUE, true)];
        let rot = [series("rotation (deg)", &val_steps, &curves.val_median_rot_deg, TAB_ORANGE, true)];
        draw_pose_panel(path, &panels[3], x, &trans, &rot)
    })
}

/// The y range of linear series: from 0 if all values are ≥ 0 (errors, rates), padded.
fn linear_range(series: &[Series<'_>]) -> std::ops::Range<f64> {
    let (lo, hi) = match finite_bounds(series.iter().flat_map(|s| finite_pairs(s.x, s.y, false)).map(|p| p.1)) {
        None => (0.0, 1.0),
        Some((lo, hi)) if lo >= 0.0 => (0.0, padded((lo, hi), 0.06, if hi > 0.0 { 0.5 * hi } else { 1.0 }).1),
        Some(bounds) => padded(bounds, 0.06, 1.0),
    };
    usable(lo, hi, (0.0, 1.0))
}

/// `lo..hi` if plotters can draw it ([`plottable`]; absurd values such as 1e300 are not),
/// otherwise `fallback` (the data then falls off the panel rather than breaking the axes).
fn usable(lo: f64, hi: f64, fallback: (f64, f64)) -> std::ops::Range<f64> {
    if plottable((lo, hi)) { lo..hi } else { fallback.0..fallback.1 }
}

fn has_data(series: &[Series<'_>]) -> bool {
    series.iter().any(|s| !finite_pairs(s.x, s.y, false).is_empty())
}

/// Draws the series of one panel, titled `caption` with the y axis `y_desc`; on a log y axis
/// (`log`) values ≤ 0 are gaps. The legend only where two or more series have data.
fn draw_panel<Y>(path: &Path, area: &Area<'_>, (caption, y_desc): (&str, &str), x: (f64, f64), y: Y, log: bool, series: &[Series<'_>]) -> Result<(), FigureError>
where
    Y: AsRangedCoord<Value = f64>,
    Y::CoordDescType: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 20))
        .margin(14)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(x.0..x.1, y)
        .map_err(draw_err(path))?;
    chart
        .configure_mesh()
        .x_desc("step")
        .y_desc(y_desc)
        .axis_desc_style((FONT, 15))
        .label_style((FONT, 13))
        .max_light_lines(4)
        .x_label_formatter(&|v| format_step(*v))
        .y_label_formatter(&|v| format_general(*v))
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(draw_err(path))?;
    for s in series {
        let view = (chart.x_range(), chart.y_range());
        let view = ((view.0.start, view.0.end), (view.1.start, view.1.end));
        let mut points = finite_pairs_keeping_gaps(s.x, s.y, log);
        clamp_to_view(&mut points, view.0, view.1, log);
        if s.smooth && finite_pairs(s.x, s.y, log).len() >= SMOOTH_FROM {
            for run in finite_runs(&points) {
                chart.draw_series(LineSeries::new(run.iter().copied(), s.colour.mix(0.3).stroke_width(1))).map_err(draw_err(path))?;
            }
            let ys: Vec<f64> = points.iter().map(|p| p.1).collect();
            let window = (points.len() / 40).max(5);
            points = points.iter().zip(moving_mean(&ys, window)).map(|(p, y)| (p.0, y)).collect();
        }
        let style = s.colour.stroke_width(2);
        let mut runs = finite_runs(&points).into_iter();
        if let Some(first) = runs.next() {
            let legend_colour = s.colour;
            chart
                .draw_series(LineSeries::new(first.iter().copied(), style))
                .map_err(draw_err(path))?
                .label(s.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], legend_colour.stroke_width(2)));
        }
        for run in runs {
            chart.draw_series(LineSeries::new(run.iter().copied(), style)).map_err(draw_err(path))?;
        }
        if s.markers {
            let mut markers = finite_pairs(s.x, s.y, log);
            clamp_to_view(&mut markers, view.0, view.1, log);
            chart.draw_series(markers.into_iter().map(|p| Circle::new(p, 3, s.colour.filled()))).map_err(draw_err(path))?;
        }
    }
    if series.iter().filter(|s| !finite_pairs(s.x, s.y, log).is_empty()).count() >= 2 {
        legend(path, &mut chart)?;
    }
    if !has_data(series) {
        no_data(path, chart.plotting_area())?;
    }
    Ok(())
}

/// The validation panel: median translation error (left axis, cm) and rotation error (right
/// axis, degrees).
fn draw_pose_panel(path: &Path, area: &Area<'_>, x: (f64, f64), trans: &[Series<'_>], rot: &[Series<'_>]) -> Result<(), FigureError> {
    let (trans_range, rot_range) = (linear_range(trans), linear_range(rot));
    let mut chart = ChartBuilder::on(area)
        .caption("Validation: median pose error", (FONT, 20))
        .margin(14)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .right_y_label_area_size(70)
        .build_cartesian_2d(x.0..x.1, trans_range.clone())
        .map_err(draw_err(path))?
        .set_secondary_coord(x.0..x.1, rot_range.clone());
    chart
        .configure_mesh()
        .x_desc("step")
        .y_desc("median translation error (cm)")
        .axis_desc_style((FONT, 15))
        .label_style((FONT, 13))
        .max_light_lines(4)
        .x_label_formatter(&|v| format_step(*v))
        .y_label_formatter(&|v| format_general(*v))
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(draw_err(path))?;
    chart
        .configure_secondary_axes()
        .y_desc("median rotation error (deg)")
        .axis_desc_style((FONT, 15))
        .label_style((FONT, 13))
        .y_label_formatter(&|v| format_general(*v))
        .draw()
        .map_err(draw_err(path))?;
    for (s, secondary) in trans.iter().map(|s| (s, false)).chain(rot.iter().map(|s| (s, true))) {
        let mut points = finite_pairs_keeping_gaps(s.x, s.y, false);
        let y = if secondary { &rot_range } else { &trans_range };
        clamp_to_view(&mut points, x, (y.start, y.end), false);
        let colour = s.colour;
        let legend = move |(x, y): (i32, i32)| {
            EmptyElement::at((x, y)) + PathElement::new(vec![(0, 0), (20, 0)], colour.stroke_width(2)) + Circle::new((10, 0), 3, colour.filled())
        };
        for (k, run) in finite_runs(&points).into_iter().enumerate() {
            let line = LineSeries::new(run.iter().copied(), colour.stroke_width(2));
            let markers = run.iter().map(|&p| Circle::new(p, 3, colour.filled()));
            let annotation = if secondary {
                chart.draw_secondary_series(markers).map_err(draw_err(path))?;
                chart.draw_secondary_series(line).map_err(draw_err(path))?
            } else {
                chart.draw_series(markers).map_err(draw_err(path))?;
                chart.draw_series(line).map_err(draw_err(path))?
            };
            if k == 0 {
                annotation.label(s.label).legend(legend);
            }
        }
    }
    if has_data(trans) || has_data(rot) {
        legend(path, &mut chart)?;
    } else {
        no_data(path, chart.plotting_area())?;
    }
    Ok(())
}

/// The legend of the labelled series, in the upper right corner.
fn legend<'a, 'b: 'a, CT: plotters::coord::CoordTranslate>(path: &Path, chart: &mut ChartContext<'a, TextBackend<'b>, CT>) -> Result<(), FigureError> {
    chart
        .configure_series_labels()
        .label_font((FONT, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(draw_err(path))
}

/// The (x, y) pairs in order with non-drawable ones (non-finite, or ≤ 0 on a log axis) made
/// NaN, so that [`finite_runs`] breaks the line there.
fn finite_pairs_keeping_gaps(x: &[f64], y: &[f64], positive: bool) -> Vec<(f64, f64)> {
    x.iter().zip(y).map(|(&x, &y)| if positive && y <= 0.0 { (x, f64::NAN) } else { (x, y) }).collect()
}

/// "no data" in the middle of an empty panel.
fn no_data<DB: DrawingBackend, C: plotters::coord::CoordTranslate>(path: &Path, area: &DrawingArea<DB, C>) -> Result<(), FigureError> {
    let (w, h) = area.dim_in_pixel();
    let style = TextStyle::from((FONT, 18).into_font()).color(&RGBColor(120, 120, 120)).pos(Pos::new(HPos::Center, VPos::Center));
    let pixels = area.strip_coord_spec();
    pixels.draw(&Text::new("no data", ((w / 2) as i32, (h / 2) as i32), style)).map_err(draw_err(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A decaying loss with noise, a one-cycle learning rate, validation every 500 steps.
    fn sample(with_edge: bool) -> TrainingCurves {
        let n = 2000u64;
        let step: Vec<u64> = (0..n).step_by(10).collect();
        let t = |s: u64| s as f64 / n as f64;
        let noise = |s: u64| 1.0 + 0.3 * ((s as f64) * 0.37).sin();
        let val_step: Vec<u64> = (1..=4).map(|k| k * 500).collect();
        TrainingCurves {
            loss: step.iter().map(|&s| 50.0 * (-4.0 * t(s)).exp() * noise(s)).collect(),
            epe: step.iter().map(|&s| 12.0 * (-3.0 * t(s)).exp() * noise(s)).collect(),
            edge_loss: if with_edge { step.iter().map(|&s| 0.5 * (-2.0 * t(s)).exp() * noise(s)).collect() } else { vec![f64::NAN; step.len()] },
            lr: step.iter().map(|&s| if t(s) < 0.1 { 4e-4 * t(s) / 0.1 } else { 4e-4 * (1.0 - t(s)) / 0.9 }).collect(),
            val_median_trans_cm: val_step.iter().map(|&s| 40.0 * (-2.0 * t(s)).exp()).collect(),
            val_median_rot_deg: val_step.iter().map(|&s| 3.0 * (-2.5 * t(s)).exp()).collect(),
            val_epe: val_step.iter().map(|&s| 8.0 * (-3.0 * t(s)).exp()).collect(),
            step,
            val_step,
        }
    }

    fn decoded_size(path: &Path) -> (u32, u32) {
        image::open(path).unwrap().to_rgb8().dimensions()
    }

    #[test]
    fn writes_a_png_of_the_stated_size() {
        let dir = tempfile::tempdir().unwrap();
        for (name, curves) in [("lear.png", sample(true)), ("evloc.png", sample(false))] {
            let path = dir.path().join(name);
            training_curves_png(&path, &curves).unwrap();
            assert_eq!(decoded_size(&path), (CURVES_WIDTH, CURVES_HEIGHT));
        }
    }

    #[test]
    fn empty_and_gappy_curves_still_draw() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("empty.png");
        training_curves_png(&path, &TrainingCurves::default()).unwrap();
        assert_eq!(decoded_size(&path), (CURVES_WIDTH, CURVES_HEIGHT));
        let mut curves = sample(true);
        curves.loss[5] = f64::NAN;
        curves.loss[6] = 0.0;
        curves.val_median_rot_deg[1] = f64::NAN;
        curves.val_epe.clear();
        let path = dir.path().join("gaps.png");
        training_curves_png(&path, &curves).unwrap();
        assert_eq!(decoded_size(&path), (CURVES_WIDTH, CURVES_HEIGHT));
    }

    #[test]
    fn extreme_values_do_not_panic() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("extreme.png");
        let curves = TrainingCurves {
            step: vec![0, u64::MAX],
            loss: vec![1e300, 1e-300],
            epe: vec![f64::MAX, 0.0],
            edge_loss: vec![],
            lr: vec![f64::MIN, f64::MAX],
            val_step: vec![5],
            val_median_trans_cm: vec![f64::INFINITY],
            val_median_rot_deg: vec![-0.0],
            val_epe: vec![f64::NAN],
        };
        training_curves_png(&path, &curves).unwrap();
        assert_eq!(decoded_size(&path), (CURVES_WIDTH, CURVES_HEIGHT));
    }

    #[test]
    fn mismatched_lengths_are_an_error_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.png");
        let mut curves = sample(true);
        curves.lr.pop();
        let err = training_curves_png(&path, &curves).unwrap_err();
        assert!(err.to_string().contains("bad.png") && err.to_string().contains("lr has"), "{err}");
        let mut curves = sample(true);
        curves.val_epe.push(1.0);
        assert!(training_curves_png(&path, &curves).unwrap_err().to_string().contains("val_epe"));
        assert!(!path.exists());
    }
}
