//! PNG/SVG plots of step responses, joint trajectories and tip paths.
//!
//! Text is drawn with an embedded DejaVu Sans registered as plotters' "sans-serif" family,
//! so plots render on headless machines without system fonts.

use std::ops::Range;
use std::path::Path;
use std::sync::OnceLock;

use anyhow::{bail, ensure, Context, Result};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

const SIZE: (u32, u32) = (1200, 900);
const FONT: &str = "sans-serif";
const FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
const JOINT_COLORS: [RGBColor; 3] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
];
const MIN_SPAN_S: f64 = 0.01;
const MIN_SPAN_RAD: f64 = 0.1;
const MIN_SPAN_IN: f64 = 0.5;
const LEGEND_SAMPLE_PX: i32 = 30;
const XZ_DESIRED: RGBColor = RGBColor(255, 127, 14);
const XZ_ACTUAL: RGBColor = RGBColor(31, 119, 180);

/// Step response: one subplot per joint (3 rows), actual q (rad) and desired q_des (rad) vs time (s).
pub fn plot_step(
    path: &Path,
    title: &str,
    t_s: &[f64],
    q: &[[f64; 3]],
    q_des: &[[f64; 3]],
) -> Result<()> {
    let format = Format::of(path)?;
    check_joint_series(t_s, q, q_des)?;
    render(
        path,
        format,
        &StepFigure(JointData {
            title,
            t_s,
            q,
            q_des,
        }),
    )
}

/// Joint angles vs time, all three joints, actual solid and desired dashed-or-lighter, one chart.
pub fn plot_joints(
    path: &Path,
    title: &str,
    t_s: &[f64],
    q: &[[f64; 3]],
    q_des: &[[f64; 3]],
) -> Result<()> {
    let format = Format::of(path)?;
    check_joint_series(t_s, q, q_des)?;
    render(
        path,
        format,
        &JointsFigure(JointData {
            title,
            t_s,
            q,
            q_des,
        }),
    )
}

/// Measured and model-predicted torque per joint (one panel each), N·m against time.
pub fn plot_torque(
    path: &Path,
    title: &str,
    t_s: &[f64],
    measured: &[[f64; 3]],
    predicted: &[[f64; 3]],
) -> Result<()> {
    let panels = Panels {
        y_label: |j| format!("τ{j} (N·m)"),
        labels: ("predicted", "measured"),
    };
    plot_panels(path, title, (t_s, measured, predicted), panels)
}

/// Desired and estimated joint speed per joint (one panel each), rad/s against time: the
/// report's Fig. 3.1–3.3 (desired θ̇ of the cubic).
pub fn plot_velocity(
    path: &Path,
    title: &str,
    t_s: &[f64],
    estimated: &[[f64; 3]],
    desired: &[[f64; 3]],
) -> Result<()> {
    let panels = Panels {
        y_label: |j| format!("θ̇{j} (rad/s)"),
        labels: ("desired", "estimated"),
    };
    plot_panels(path, title, (t_s, estimated, desired), panels)
}

/// One panel per joint of a series (`a`, solid) against a reference (`b`, dashed).
fn plot_panels(
    path: &Path,
    title: &str,
    (t_s, a, b): (&[f64], &[[f64; 3]], &[[f64; 3]]),
    panels: Panels,
) -> Result<()> {
    let format = Format::of(path)?;
    check_joint_series(t_s, a, b)?;
    let data = JointData {
        title,
        t_s,
        q: a,
        q_des: b,
    };
    render(path, format, &PanelsFigure(data, panels))
}

/// Desired and actual tip path in the x–z plane, inches, equal axis scaling so a circle looks round.
///
/// The two paths are independent curves, so their lengths may differ.
pub fn plot_xz(
    path: &Path,
    title: &str,
    desired_xz_in: &[(f64, f64)],
    actual_xz_in: &[(f64, f64)],
) -> Result<()> {
    let format = Format::of(path)?;
    check_path("desired x-z path", desired_xz_in)?;
    check_path("actual x-z path", actual_xz_in)?;
    let fig = XzFigure {
        title,
        desired: desired_xz_in,
        actual: actual_xz_in,
    };
    render(path, format, &fig)
}

#[derive(Clone, Copy)]
enum Format {
    Png,
    Svg,
}

impl Format {
    fn of(path: &Path) -> Result<Self> {
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        if ext.eq_ignore_ascii_case("png") {
            Ok(Self::Png)
        } else if ext.eq_ignore_ascii_case("svg") {
            Ok(Self::Svg)
        } else {
            bail!("cannot plot to {}: expected .png or .svg", path.display())
        }
    }
}

/// A plot that can be drawn on any backend; a trait because closures cannot be generic over
/// the backend type and each output format has its own backend.
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static;
}

fn render(path: &Path, format: Format, fig: &impl Figure) -> Result<()> {
    register_embedded_font()?;
    match format {
        Format::Png => draw_and_present(&BitMapBackend::new(path, SIZE).into_drawing_area(), fig),
        Format::Svg => draw_and_present(&SVGBackend::new(path, SIZE).into_drawing_area(), fig),
    }
    .with_context(|| format!("writing plot {}", path.display()))
}

fn draw_and_present<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &impl Figure,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    fig.draw(root)?;
    // Dropping the backend would also write the file, but would swallow I/O errors.
    root.present()?;
    Ok(())
}

fn register_embedded_font() -> Result<()> {
    // The font table is process-global; registering once keeps concurrent plots from
    // racing on it and makes a bad font a reported error rather than a panic.
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            register_font(FONT, FontStyle::Normal, FONT_BYTES)
                .map_err(|_| "embedded DejaVuSans.ttf is not a valid font".to_string())
        })
        .clone()
        .map_err(anyhow::Error::msg)
}

fn check_joint_series(t_s: &[f64], q: &[[f64; 3]], q_des: &[[f64; 3]]) -> Result<()> {
    ensure!(!t_s.is_empty(), "nothing to plot: t_s is empty");
    ensure!(
        q.len() == t_s.len() && q_des.len() == t_s.len(),
        "mismatched lengths: t_s has {}, q has {}, q_des has {} samples",
        t_s.len(),
        q.len(),
        q_des.len()
    );
    check_finite("t_s", t_s.iter().copied())?;
    for j in 0..3 {
        check_finite(&format!("q (joint {})", j + 1), q.iter().map(|s| s[j]))?;
        check_finite(
            &format!("q_des (joint {})", j + 1),
            q_des.iter().map(|s| s[j]),
        )?;
    }
    Ok(())
}

fn check_path(name: &str, points: &[(f64, f64)]) -> Result<()> {
    ensure!(!points.is_empty(), "nothing to plot: {name} is empty");
    check_finite(&format!("{name} x"), points.iter().map(|p| p.0))?;
    check_finite(&format!("{name} z"), points.iter().map(|p| p.1))
}

fn check_finite(name: &str, mut values: impl Iterator<Item = f64>) -> Result<()> {
    match values.position(|v| !v.is_finite()) {
        Some(i) => bail!("non-finite value in {name} at sample {i}"),
        None => Ok(()),
    }
}

/// Data range with a 5 % margin, at least `min_span` wide: plotters cannot map a zero-width
/// range, and a held joint would otherwise blow numerical noise up to full height.
fn padded_range(values: impl Iterator<Item = f64>, min_span: f64) -> Range<f64> {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    let half = ((hi - lo) * 0.55).max(min_span / 2.0);
    let mid = (lo + hi) / 2.0;
    (mid - half)..(mid + half)
}

fn text(size: u32) -> TextStyle<'static> {
    (FONT, size).into_text_style(&(1, 1))
}

fn desired_style(color: RGBColor) -> ShapeStyle {
    color.mix(0.6).stroke_width(3)
}

fn actual_style(color: RGBColor) -> ShapeStyle {
    color.stroke_width(2)
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn new_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    x: Range<f64>,
    y: Range<f64>,
) -> Result<Chart<'a, DB>>
where
    DB::ErrorType: 'static,
{
    let chart = ChartBuilder::on(area)
        .margin(15)
        // Room for half of a tick label centred on the right end of the x axis.
        .margin_right(35)
        .x_label_area_size(55)
        .y_label_area_size(90)
        .build_cartesian_2d(x, y)?;
    Ok(chart)
}

fn draw_mesh<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    x_desc: &str,
    y_desc: &str,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(text(18))
        .axis_desc_style(text(22))
        .light_line_style(RGBColor(242, 242, 242))
        .draw()?;
    Ok(())
}

/// Draws desired (dashed, lighter, underneath) then actual (solid, on top) so both stay
/// visible where tracking is perfect and the curves coincide.
fn draw_pair<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    desired: (&str, RGBColor, &[(f64, f64)]),
    actual: (&str, RGBColor, &[(f64, f64)]),
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (label, color, points) = desired;
    let style = desired_style(color);
    chart
        .draw_series(DashedLineSeries::new(points.iter().copied(), 12, 6, style))?
        .label(label)
        .legend(move |(x, y)| {
            DashedPathElement::new(vec![(x, y), (x + LEGEND_SAMPLE_PX, y)], 8, 4, style)
        });
    let (label, color, points) = actual;
    let style = actual_style(color);
    chart
        .draw_series(LineSeries::new(points.iter().copied(), style))?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + LEGEND_SAMPLE_PX, y)], style));
    Ok(())
}

fn draw_legend<'a, DB: DrawingBackend + 'a, C: AsRef<[(f64, f64)]>>(
    chart: &mut Chart<'a, DB>,
    curves: &[C],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let corner = legend_corner(chart, curves);
    chart
        .configure_series_labels()
        .position(corner)
        .legend_area_size(LEGEND_SAMPLE_PX + 15)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(text(18))
        .draw()?;
    Ok(())
}

/// The corner whose legend-sized box covers the fewest samples, so the legend hides as
/// little data as possible whichever way a response moves.
fn legend_corner<DB: DrawingBackend, C: AsRef<[(f64, f64)]>>(
    chart: &Chart<'_, DB>,
    curves: &[C],
) -> SeriesLabelPosition {
    use SeriesLabelPosition::{LowerLeft, LowerRight, UpperLeft, UpperRight};
    let (w, h) = chart.plotting_area().dim_in_pixel();
    // Rough legend size: the longest label is "θ1 desired", each entry a text line.
    let fw = 220.0 / f64::from(w.max(1));
    let fh = (26.0 * curves.len() as f64 + 30.0) / f64::from(h.max(1));
    let (xr, yr) = (chart.x_range(), chart.y_range());
    let frac = |&(x, y): &(f64, f64)| {
        let fx = (x - xr.start) / (xr.end - xr.start);
        (fx, (y - yr.start) / (yr.end - yr.start))
    };
    let covered = |right: bool, upper: bool| {
        let inside = |(fx, fy): (f64, f64)| {
            (if right { fx > 1.0 - fw } else { fx < fw })
                && (if upper { fy > 1.0 - fh } else { fy < fh })
        };
        let points = curves.iter().flat_map(|c| c.as_ref().iter());
        points.map(frac).filter(|&p| inside(p)).count()
    };
    [
        (UpperRight, true, true),
        (LowerRight, true, false),
        (UpperLeft, false, true),
        (LowerLeft, false, false),
    ]
    .into_iter()
    .min_by_key(|&(_, right, upper)| covered(right, upper))
    .map_or(UpperRight, |(corner, _, _)| corner)
}

fn titled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
) -> Result<DrawingArea<DB, Shift>>
where
    DB::ErrorType: 'static,
{
    // The margin keeps tall glyphs of the title off the image's top edge.
    Ok(root.margin(10, 0, 0, 0).titled(title, text(30))?)
}

struct JointData<'a> {
    title: &'a str,
    t_s: &'a [f64],
    q: &'a [[f64; 3]],
    q_des: &'a [[f64; 3]],
}

impl JointData<'_> {
    fn points(&self, series: &[[f64; 3]], joint: usize) -> Vec<(f64, f64)> {
        self.t_s
            .iter()
            .zip(series)
            .map(|(&t, s)| (t, s[joint]))
            .collect()
    }

    fn time_range(&self) -> Range<f64> {
        padded_range(self.t_s.iter().copied(), MIN_SPAN_S)
    }

    fn angle_range(&self, joints: Range<usize>) -> Range<f64> {
        let all = self.q.iter().chain(self.q_des);
        padded_range(all.flat_map(|s| s[joints.clone()].to_vec()), MIN_SPAN_RAD)
    }
}

impl JointData<'_> {
    /// One panel per joint: `q_des` dashed and `q` solid, labelled `labels` (in that
    /// order), the y axis named by `y_label` of the joint's number (1-based).
    fn draw_per_joint<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        y_label: impl Fn(usize) -> String,
        labels: (&str, &str),
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let body = titled(root, self.title)?;
        for (j, panel) in body.split_evenly((3, 1)).iter().enumerate() {
            let mut chart = new_chart(panel, self.time_range(), self.angle_range(j..j + 1))?;
            draw_mesh(&mut chart, "t (s)", &y_label(j + 1))?;
            let color = JOINT_COLORS[j];
            let (des, act) = (self.points(self.q_des, j), self.points(self.q, j));
            draw_pair(&mut chart, (labels.0, color, &des), (labels.1, color, &act))?;
            draw_legend(&mut chart, &[des, act])?;
        }
        Ok(())
    }
}

struct StepFigure<'a>(JointData<'a>);

impl Figure for StepFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let y_label = |j| format!("θ{j} (rad)");
        self.0.draw_per_joint(root, y_label, ("desired", "actual"))
    }
}

/// How [`PanelsFigure`] names its panels: the y axis of joint j (1-based), and the
/// reference's and the series' legend labels.
struct Panels {
    y_label: fn(usize) -> String,
    labels: (&'static str, &'static str),
}

/// [`JointData`] drawn one panel per joint, named by [`Panels`].
struct PanelsFigure<'a>(JointData<'a>, Panels);

impl Figure for PanelsFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        self.0.draw_per_joint(root, self.1.y_label, self.1.labels)
    }
}

struct JointsFigure<'a>(JointData<'a>);

impl Figure for JointsFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let d = &self.0;
        let body = titled(root, d.title)?;
        let mut chart = new_chart(&body, d.time_range(), d.angle_range(0..3))?;
        draw_mesh(&mut chart, "t (s)", "θ (rad)")?;
        let curves: Vec<_> = (0..3)
            .flat_map(|j| [d.points(d.q_des, j), d.points(d.q, j)])
            .collect();
        for (j, pair) in curves.chunks(2).enumerate() {
            let color = JOINT_COLORS[j];
            let labels = (format!("θ{} desired", j + 1), format!("θ{} actual", j + 1));
            draw_pair(
                &mut chart,
                (&labels.0, color, &pair[0]),
                (&labels.1, color, &pair[1]),
            )?;
        }
        draw_legend(&mut chart, &curves)
    }
}

struct XzFigure<'a> {
    title: &'a str,
    desired: &'a [(f64, f64)],
    actual: &'a [(f64, f64)],
}

impl Figure for XzFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let body = titled(root, self.title)?;
        let all = || self.desired.iter().chain(self.actual);
        let x = padded_range(all().map(|p| p.0), MIN_SPAN_IN);
        let z = padded_range(all().map(|p| p.1), MIN_SPAN_IN);
        // Building a chart draws nothing, so a throwaway one measures the plotting area.
        let px = new_chart(&body, x.clone(), z.clone())?
            .plotting_area()
            .dim_in_pixel();
        let (x, z) = equal_scale(x, z, px);
        let mut chart = new_chart(&body, x, z)?;
        draw_mesh(&mut chart, "x (in)", "z (in)")?;
        let des = ("desired", XZ_DESIRED, self.desired);
        draw_pair(&mut chart, des, ("actual", XZ_ACTUAL, self.actual))?;
        draw_legend(&mut chart, &[self.desired, self.actual])
    }
}

/// Widens one range about its centre so an inch spans the same pixels on both axes.
fn equal_scale(x: Range<f64>, z: Range<f64>, (w_px, h_px): (u32, u32)) -> (Range<f64>, Range<f64>) {
    let (w_px, h_px) = (f64::from(w_px.max(1)), f64::from(h_px.max(1)));
    let in_per_px = ((x.end - x.start) / w_px).max((z.end - z.start) / h_px);
    let around = |r: Range<f64>, px: f64| {
        let (mid, half) = ((r.start + r.end) / 2.0, in_per_px * px / 2.0);
        (mid - half)..(mid + half)
    };
    (around(x, w_px), around(z, h_px))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};
    use std::path::PathBuf;

    /// A fresh directory, removed on drop unless ARMCTL_KEEP_PLOTS is set so the images
    /// can be inspected by eye.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(tag: &str) -> Self {
            let nanos = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos());
            let name = format!("armctl-plot-{tag}-{}-{nanos}", std::process::id());
            let dir = std::env::temp_dir().join(name);
            std::fs::create_dir_all(&dir).unwrap();
            Self(dir)
        }

        fn join(&self, name: impl AsRef<Path>) -> PathBuf {
            self.0.join(name)
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            if std::env::var_os("ARMCTL_KEEP_PLOTS").is_none() {
                let _ = std::fs::remove_dir_all(&self.0);
            }
        }
    }

    /// Underdamped second-order response from the hanging pose to a step target.
    fn step_response() -> (Vec<f64>, Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let start = [0.0, PI, FRAC_PI_2];
        let target = [0.5, 2.6, 1.2];
        let (wn, zeta) = (12.0_f64, 0.3_f64);
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        let t: Vec<f64> = (0..=1000).map(|i| f64::from(i) * 1e-3).collect();
        let q = t
            .iter()
            .map(|&t| {
                let e = (-zeta * wn * t).exp() * ((wd * t).cos() + zeta * wn / wd * (wd * t).sin());
                std::array::from_fn(|j| target[j] + (start[j] - target[j]) * e)
            })
            .collect();
        (t, q, vec![target; 1001])
    }

    fn circle(radius: f64, wobble: f64) -> Vec<(f64, f64)> {
        (0..=360)
            .map(|i| {
                let a = f64::from(i).to_radians();
                let r = radius + wobble * (5.0 * a).sin();
                (13.5 + r * a.cos(), 8.0 + r * a.sin())
            })
            .collect()
    }

    fn assert_png(path: &Path) {
        let bytes = std::fs::read(path).unwrap();
        assert!(bytes.len() > 10_000, "{path:?}: {} bytes", bytes.len());
        assert!(
            bytes.starts_with(b"\x89PNG\r\n\x1a\n"),
            "{path:?} is no PNG"
        );
    }

    fn assert_svg(path: &Path) {
        let svg = std::fs::read_to_string(path).unwrap();
        assert!(svg.len() > 1_000, "{path:?}: {} bytes", svg.len());
        assert!(svg.contains("<svg") && svg.contains("desired") && svg.contains("actual"));
    }

    #[test]
    fn renders_every_plot_as_png_and_svg() {
        let dir = TempDir::new("render");
        let (t, q, q_des) = step_response();
        let (des, act) = (circle(3.0, 0.0), circle(3.0, 0.08));
        for (ext, check) in [("png", assert_png as fn(&Path)), ("svg", assert_svg)] {
            let step = dir.join(format!("step.{ext}"));
            let joints = dir.join(format!("joints.{ext}"));
            let xz = dir.join(format!("xz.{ext}"));
            plot_step(&step, "Step response, PD", &t, &q, &q_des).unwrap();
            plot_joints(&joints, "Joint angles", &t, &q, &q_des).unwrap();
            plot_xz(&xz, "Tip path, circle r = 3 in", &des, &act).unwrap();
            [&step, &joints, &xz].into_iter().for_each(|p| check(p));
        }
    }

    #[test]
    fn rejects_unknown_extension() {
        let dir = TempDir::new("ext");
        let path = dir.join("plot.jpg");
        let err = plot_xz(&path, "t", &[(0.0, 0.0)], &[(1.0, 1.0)])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("expected .png or .svg") && err.contains("plot.jpg"),
            "{err}"
        );
        let err = plot_step(Path::new("noext"), "t", &[0.0], &[[0.0; 3]], &[[0.0; 3]]);
        assert!(err
            .unwrap_err()
            .to_string()
            .contains("expected .png or .svg"));
    }

    #[test]
    fn rejects_bad_data_without_panicking() {
        let dir = TempDir::new("bad");
        let path = dir.join("bad.svg");
        let one = [[0.0; 3]];
        let empty: [[f64; 3]; 0] = [];
        assert!(plot_step(&path, "t", &[], &empty, &empty).is_err());
        assert!(plot_joints(&path, "t", &[0.0, 1.0], &one, &one).is_err());
        assert!(plot_xz(&path, "t", &[], &[(0.0, 0.0)]).is_err());
        let err = plot_joints(&path, "t", &[0.0], &one, &[[0.0, f64::NAN, 0.0]]).unwrap_err();
        assert!(err.to_string().contains("q_des (joint 2)"), "{err}");
        let err = plot_xz(&path, "t", &[(0.0, 0.0)], &[(f64::INFINITY, 0.0)]).unwrap_err();
        assert!(err.to_string().contains("actual x-z path x"), "{err}");
        assert!(!path.exists());
    }

    #[test]
    fn flat_single_sample_series_still_renders() {
        let dir = TempDir::new("flat");
        let path = dir.join("flat.png");
        plot_step(&path, "one sample", &[0.0], &[[1.0; 3]], &[[1.0; 3]]).unwrap();
        assert_png(&path);
    }

    #[test]
    fn equal_scale_gives_same_inches_per_pixel() {
        let (x, z) = equal_scale(0.0..10.0, 0.0..2.0, (1000, 500));
        let sx = (x.end - x.start) / 1000.0;
        let sz = (z.end - z.start) / 500.0;
        assert!((sx - sz).abs() < 1e-12 && x.start.abs() < 1e-12);
        assert!(z.start < 0.0 && z.end > 2.0);
    }
}
