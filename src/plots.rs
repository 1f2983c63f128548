//! PNG plots of a run: margins and normal forces over time with the perturbations marked,
//! and taxel heat maps of every pad at the moments that matter. Drawn as SVG with plotters,
//! rasterised with resvg using the bundled DejaVu Sans (no system fonts needed).

use crate::runner::TrialOutcome;
use plotters::prelude::*;
use std::path::Path;

mod text;

const FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
const PADS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
];

/// Why a plot could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Drawing or rendering the figure failed.
    #[error("cannot draw the plot: {0}")]
    Draw(String),
    /// The PNG could not be written.
    #[error("cannot write the plot: {0}")]
    Io(#[from] std::io::Error),
}

fn draw(e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw(e.to_string())
}

/// A figure's drawing area: plotters' SVG, with the labels kept apart.
type Area<'a> = DrawingArea<text::TextApart<'a>, plotters::coord::Shift>;

/// The figure of `size` pixels that `draw_on` draws: its SVG rasterised, then its labels
/// drawn from cached glyphs ([`text`]).
fn figure(
    size: (u32, u32),
    draw_on: impl FnOnce(&Area) -> Result<(), PlotError>,
) -> Result<resvg::tiny_skia::Pixmap, PlotError> {
    let mut svg = String::new();
    let labels = std::rc::Rc::new(std::cell::RefCell::new(Vec::new()));
    {
        let root = text::TextApart {
            inner: SVGBackend::with_string(&mut svg, size),
            labels: labels.clone(),
        }
        .into_drawing_area();
        draw_on(&root)?;
        root.present().map_err(draw)?;
    }
    let mut pixmap = rasterise(&crisp_grid(&without_element_opacity(&svg)))?;
    text::draw_labels(&mut pixmap, &labels.borrow());
    Ok(pixmap)
}

fn write_png(pixmap: &resvg::tiny_skia::Pixmap, path: &Path) -> Result<(), PlotError> {
    Ok(std::fs::write(path, encode_rgb_png(pixmap)?)?)
}

/// `svg` drawn on a white pixmap of its size.
fn rasterise(svg: &str) -> Result<resvg::tiny_skia::Pixmap, PlotError> {
    use resvg::{tiny_skia, usvg};
    // The font database is built once per process (parsing the font is most of a small
    // plot's set-up).
    static FONTS: std::sync::OnceLock<std::sync::Arc<usvg::fontdb::Database>> =
        std::sync::OnceLock::new();
    let mut opt = usvg::Options {
        fontdb: FONTS
            .get_or_init(|| {
                let mut db = usvg::fontdb::Database::new();
                db.load_font_data(FONT.to_vec());
                db.set_sans_serif_family("DejaVu Sans");
                std::sync::Arc::new(db)
            })
            .clone(),
        ..Default::default()
    };
    opt.font_family = "DejaVu Sans".into();
    let tree = usvg::Tree::from_str(svg, &opt).map_err(draw)?;
    let size = tree.size().to_int_size();
    let mut pixmap =
        tiny_skia::Pixmap::new(size.width(), size.height()).ok_or_else(|| draw("empty plot"))?;
    pixmap.fill(tiny_skia::Color::WHITE);
    resvg::render(&tree, tiny_skia::Transform::default(), &mut pixmap.as_mut());
    Ok(pixmap)
}

/// The pixmap as an 8-bit RGB PNG. Every plot is drawn on an opaque white background, so
/// its premultiplied RGBA pixels are plain RGB with alpha 255: dropping the alpha channel
/// loses nothing and saves tiny-skia's demultiplying copy and a quarter of the bytes to
/// filter and compress.
fn encode_rgb_png(pixmap: &resvg::tiny_skia::Pixmap) -> Result<Vec<u8>, PlotError> {
    // Pixel by pixel into a buffer of the final size (a `flat_map` over the pixels' arrays
    // cost 1.4 M instructions more on `slip.toml`'s three plots).
    let rgba = pixmap.data();
    let mut rgb = vec![0u8; rgba.len() / 4 * 3];
    for (out, p) in rgb.chunks_exact_mut(3).zip(rgba.chunks_exact(4)) {
        out.copy_from_slice(&p[..3]);
    }
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, pixmap.width(), pixmap.height());
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(draw)?;
    writer.write_image_data(&rgb).map_err(draw)?;
    writer.finish().map_err(draw)?;
    Ok(bytes)
}

/// `svg` with every element's `opacity` attribute turned into fill and stroke opacities
/// (dropped where it is 1). Plotters writes `opacity` on every element, grid lines at 0.1
/// and 0.2 included, and an element's opacity makes resvg render it through a layer of its
/// own; for a plain line or rectangle the two read the same (they differ only where an
/// element's fill and stroke overlap).
fn without_element_opacity(svg: &str) -> String {
    const KEY: &str = " opacity=\"";
    let mut out = String::with_capacity(svg.len() + svg.len() / 8);
    let mut rest = svg;
    while let Some(i) = rest.find(KEY) {
        out.push_str(&rest[..i]);
        let after = &rest[i + KEY.len()..];
        let Some(end) = after.find('"') else {
            rest = &rest[i..];
            break;
        };
        let v = &after[..end];
        if v != "1" {
            out.push_str(&format!(" fill-opacity=\"{v}\" stroke-opacity=\"{v}\""));
        }
        rest = &after[end + 1..];
    }
    out.push_str(rest);
    out
}

/// `svg` with its `<line>` and `<rect>` elements drawn without anti-aliasing. Plotters
/// writes those only for axis-aligned shapes on whole pixels (the grid, the background,
/// the legend's box, the taxels), where anti-aliasing only blurs a one-pixel line over two
/// columns; tiny-skia's anti-aliased hairlines and rectangles cost several times its plain
/// ones. Series, axes and marks are `<polyline>`s and keep it.
fn crisp_grid(svg: &str) -> String {
    svg.replace("<line ", "<line shape-rendering=\"crispEdges\" ")
        .replace("<rect ", "<rect shape-rendering=\"crispEdges\" ")
}

/// A named line: label, colour, thin (a reference line), points.
type Series = (String, RGBColor, bool, Vec<(f64, f64)>);

/// The points of a line whose pixel path (`to_px` of each point) is the same as that of
/// all of `points`: a point is left out where its pixel repeats the last one kept, or where
/// the last one kept lies on the straight run from its predecessor to it (then that one is
/// left out). A series sampled at 1 kHz puts two or three samples on each pixel column and
/// holds flat for long stretches, so most points only add zero-length or straight-through
/// segments: a stroke with miter joins draws those the same, and each costs formatting,
/// parsing and stroking.
fn same_path_in_pixels<P: Copy>(
    points: impl IntoIterator<Item = P>,
    to_px: impl Fn(&P) -> (i32, i32),
) -> Vec<P> {
    let mut kept: Vec<(P, (i32, i32))> = Vec::new();
    for p in points {
        let q = to_px(&p);
        if kept.last().is_some_and(|&(_, last)| last == q) {
            continue;
        }
        if let [.., (_, a), (_, b)] = kept[..] {
            let (u, v) = (
                (i64::from(b.0 - a.0), i64::from(b.1 - a.1)),
                (i64::from(q.0 - b.0), i64::from(q.1 - b.1)),
            );
            if u.0 * v.1 == u.1 * v.0 && u.0 * v.0 + u.1 * v.1 > 0 {
                kept.pop();
            }
        }
        kept.push((p, q));
    }
    kept.into_iter().map(|(p, _)| p).collect()
}

/// A time-series plot: one line per series, vertical markers at `marks`.
fn series_plot(
    title: &str,
    y_label: &str,
    series: &[Series],
    marks: &[f64],
    path: &Path,
) -> Result<(), PlotError> {
    let pixmap = figure((900, 420), |root| {
        root.fill(&WHITE).map_err(draw)?;
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for (_, _, _, pts) in series {
            for &(x, y) in pts {
                if x.is_finite() && y.is_finite() {
                    x0 = x0.min(x);
                    x1 = x1.max(x);
                    y0 = y0.min(y);
                    y1 = y1.max(y);
                }
            }
        }
        if !x0.is_finite() {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        let pad = ((y1 - y0) * 0.08).max(1e-3);
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1.max(x0 + 1e-3), (y0 - pad)..(y1 + pad))
            .map_err(draw)?;
        chart
            .configure_mesh()
            .max_light_lines(0)
            .x_desc("time (s)")
            .y_desc(y_label)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(draw)?;
        for &m in marks {
            chart
                .draw_series(LineSeries::new(
                    vec![(m, y0 - pad), (m, y1 + pad)],
                    RED.stroke_width(1),
                ))
                .map_err(draw)?;
        }
        for (name, color, thin, pts) in series {
            let style = if *thin {
                color.mix(0.55).stroke_width(1)
            } else {
                color.stroke_width(2)
            };
            let c = *color;
            let finite = pts.iter().copied().filter(|p| p.1.is_finite());
            let kept = same_path_in_pixels(finite, |p| chart.backend_coord(p));
            chart
                .draw_series(LineSeries::new(kept, style))
                .map_err(draw)?
                .label(name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .position(SeriesLabelPosition::LowerRight)
            .draw()
            .map_err(draw)?;
        Ok(())
    })?;
    write_png(&pixmap, path)
}

/// A taxel's colour at pressure `t` of the scale's top (clamped to [0, 1]): light grey (no
/// pressure, shows the pad) to dark red.
pub(crate) fn pressure_rgb(t: f64) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0);
    [
        (235.0 - 40.0 * t) as u8,
        (235.0 - 215.0 * t) as u8,
        (235.0 - 230.0 * t) as u8,
    ]
}

/// Writes `margins.png`, `forces.png` and (with recorded taxels) `taxels.png` into `dir`.
pub fn write_plots(
    dir: &Path,
    o: &TrialOutcome,
    pad_names: &[String],
    marks: &[f64],
) -> Result<(), PlotError> {
    let pads = pad_names.len();
    let mut margins = vec![(
        "min true margin (all pads)".to_string(),
        RGBColor(0, 0, 0),
        false,
        o.ticks
            .iter()
            .map(|t| (t.time, t.min_true_margin))
            .collect::<Vec<_>>(),
    )];
    for p in 0..pads {
        margins.push((
            format!("{}: estimated γ", pad_names[p]),
            PADS[p % PADS.len()],
            true,
            o.ticks
                .iter()
                .enumerate()
                .map(|(k, t)| (t.time, o.estimates(k)[p].gamma))
                .collect(),
        ));
    }
    series_plot(
        &format!("Friction margins, {} (red: perturbations)", o.controller),
        "margin γ = μ F_n − |f_t| (N)",
        &margins,
        marks,
        &dir.join("margins.png"),
    )?;
    let mut forces = Vec::new();
    for p in 0..pads {
        forces.push((
            format!("{}: estimated", pad_names[p]),
            PADS[p % PADS.len()],
            false,
            o.ticks
                .iter()
                .enumerate()
                .map(|(k, t)| (t.time, o.estimates(k)[p].f_n))
                .collect::<Vec<_>>(),
        ));
        forces.push((
            format!("{}: true", pad_names[p]),
            PADS[p % PADS.len()],
            true,
            o.ticks
                .iter()
                .enumerate()
                .map(|(k, t)| (t.time, o.errors(k)[p].true_f_n))
                .collect(),
        ));
    }
    series_plot(
        &format!(
            "Normal force per pad, {} (red: perturbations)",
            o.controller
        ),
        "F_n (N)",
        &forces,
        marks,
        &dir.join("forces.png"),
    )?;
    if !o.taxels.is_empty() {
        taxel_maps(dir, o, pad_names, marks)?;
    }
    Ok(())
}

/// Heat maps of every pad at the start, 50 ms after each perturbation (up to 3) and at the end.
fn taxel_maps(
    dir: &Path,
    o: &TrialOutcome,
    pad_names: &[String],
    marks: &[f64],
) -> Result<(), PlotError> {
    let Some(fig) = TaxelFigure::of(o, pad_names, marks) else {
        return Ok(());
    };
    write_png(&fig.render()?, &dir.join("taxels.png"))
}

/// The taxel figure's layout, in pixels: its size, its labels (text, left and baseline
/// anchor, font size) and one square per taxel (left, top, side, colour).
struct TaxelFigure {
    size: (u32, u32),
    labels: Vec<(String, (i32, i32), u32)>,
    squares: Vec<(i32, i32, i32, [u8; 3])>,
}

impl TaxelFigure {
    fn of(o: &TrialOutcome, pad_names: &[String], marks: &[f64]) -> Option<Self> {
        let (pads, per) = o.taxel_shape;
        let ticks = o.ticks.len();
        if ticks == 0 || pads == 0 {
            return None;
        }
        let tick_at = |t: f64| {
            o.ticks
                .iter()
                .position(|r| r.time >= t)
                .unwrap_or(ticks - 1)
        };
        let mut moments: Vec<(String, usize)> = vec![("start".into(), 0)];
        for &m in marks.iter().take(3) {
            moments.push((format!("t = {:.2} s", m + 0.05), tick_at(m + 0.05)));
        }
        moments.push(("end".into(), ticks - 1));
        let frame = |k: usize, p: usize| &o.taxels[(k * pads + p) * per..(k * pads + p + 1) * per];
        let vmax = moments
            .iter()
            .flat_map(|(_, k)| (0..pads).flat_map(move |p| frame(*k, p).iter().copied()))
            .filter(|v| v.is_finite())
            .fold(1.0f32, f32::max);
        let cell = 150u32;
        let size = (
            110 + cell * pads as u32 + 20,
            60 + cell * moments.len() as u32 + 40,
        );
        let title = format!(
            "Taxel pressure, {} (scale 0 – {:.0} kPa)",
            o.controller,
            vmax / 1000.0
        );
        let mut labels = vec![(title, (10, 10), 18)];
        for (pi, name) in pad_names.iter().enumerate() {
            let x = 110 + cell as i32 * pi as i32;
            labels.push((name.clone(), (x + 10, 38), 15));
        }
        let mut squares = Vec::new();
        for (mi, (label, k)) in moments.iter().enumerate() {
            let y = 60 + cell as i32 * mi as i32;
            labels.push((label.clone(), (8, y + cell as i32 / 2), 14));
            for p in 0..pads {
                let (rows, cols) = o.taxel_grids.get(p).copied().unwrap_or((1, per));
                let x = 110 + cell as i32 * p as i32;
                let side = (cell as i32 - 12) / rows.max(cols) as i32;
                let f = frame(*k, p);
                for i in 0..rows {
                    for j in 0..cols {
                        let v = f.get(i * cols + j).copied().unwrap_or(f32::NAN);
                        let c = if v.is_finite() {
                            pressure_rgb((v / vmax) as f64)
                        } else {
                            [150, 150, 150]
                        };
                        squares.push((x + j as i32 * side, y + i as i32 * side, side, c));
                    }
                }
            }
        }
        Some(Self {
            size,
            labels,
            squares,
        })
    }

    /// The figure: its labels through plotters, then its squares painted
    /// ([`TaxelFigure::paint_squares`]).
    fn render(&self) -> Result<resvg::tiny_skia::Pixmap, PlotError> {
        let mut pixmap = figure(self.size, |root| self.draw_labels(root))?;
        self.paint_squares(&mut pixmap);
        Ok(pixmap)
    }

    fn draw_labels(&self, root: &Area) -> Result<(), PlotError> {
        root.fill(&WHITE).map_err(draw)?;
        for (text, at, size) in &self.labels {
            root.draw(&Text::new(text.clone(), *at, ("sans-serif", *size)))
                .map_err(draw)?;
        }
        Ok(())
    }

    /// Paints the squares onto `pixmap` as the SVG's crisp rectangles rasterise: a
    /// `Rectangle` from `(x0, y0)` to `(x0 + side − 1, y0 + side − 1)` is an SVG rectangle
    /// `side − 1` wide, whose pixels are the `side − 1` columns and rows from its corner.
    /// Drawing 1,280 opaque squares this way costs a fraction of parsing and filling them
    /// as paths; none overlaps a label.
    fn paint_squares(&self, pixmap: &mut resvg::tiny_skia::Pixmap) {
        let (w, h) = (pixmap.width() as i32, pixmap.height() as i32);
        let data = pixmap.data_mut();
        for &(x0, y0, side, [r, g, b]) in &self.squares {
            let (xa, xb) = (x0.max(0), (x0 + side - 1).min(w));
            for y in y0.max(0)..(y0 + side - 1).min(h) {
                let row =
                    &mut data[((y * w + xa) * 4) as usize..((y * w + xb.max(xa)) * 4) as usize];
                for px in row.chunks_exact_mut(4) {
                    px.copy_from_slice(&[r, g, b, 255]);
                }
            }
        }
    }
}

/// A robustness curve: per controller `(name, points)`, each point `(x, rate, ci_lo,
/// ci_hi)`; drawn as lines with 95% interval bars, success rate from 0 to 1.
pub type CurveSeries = (String, Vec<(f64, f64, f64, f64)>);

/// Writes a robustness-curve PNG (900 × 480).
pub fn robustness_plot(
    title: &str,
    x_label: &str,
    x_range: (f64, f64),
    series: &[CurveSeries],
    path: &Path,
) -> Result<(), PlotError> {
    let pixmap = figure((900, 480), |root| {
        root.fill(&WHITE).map_err(draw)?;
        let xs = series.iter().flat_map(|s| s.1.iter().map(|p| p.0));
        let (mut x0, mut x1) = xs.fold(x_range, |(a, b), x| (a.min(x), b.max(x)));
        if !x0.is_finite() {
            (x0, x1) = (0.0, 1.0);
        }
        let pad = ((x1 - x0) * 0.05).max(1e-9 + x0.abs() * 0.05);
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d((x0 - pad)..(x1 + pad), -0.02f64..1.02f64)
            .map_err(draw)?;
        chart
            .configure_mesh()
            .max_light_lines(0)
            .x_desc(x_label)
            .y_desc("success rate")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(draw)?;
        // Offset the controllers a little so their interval bars do not hide each other.
        let nser = series.len().max(1) as f64;
        let bin_w = if series.iter().map(|s| s.1.len()).max().unwrap_or(0) > 1 {
            (x1 - x0) / series.iter().map(|s| s.1.len()).max().unwrap_or(1) as f64
        } else {
            pad
        };
        for (k, (name, pts)) in series.iter().enumerate() {
            let c = PADS[k % PADS.len()];
            let off = (k as f64 - (nser - 1.0) / 2.0) * bin_w * 0.06;
            chart
                .draw_series(LineSeries::new(
                    pts.iter().map(|p| (p.0 + off, p.1)),
                    c.stroke_width(2),
                ))
                .map_err(draw)?
                .label(name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
            chart
                .draw_series(
                    pts.iter()
                        .map(|p| ErrorBar::new_vertical(p.0 + off, p.2, p.1, p.3, c.filled(), 6)),
                )
                .map_err(draw)?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .position(SeriesLabelPosition::LowerLeft)
            .draw()
            .map_err(draw)?;
        Ok(())
    })?;
    write_png(&pixmap, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHAPES: &str = r##"<svg width="40" height="30" viewBox="0 0 40 30" xmlns="http://www.w3.org/2000/svg">
<rect x="0" y="0" width="40" height="30" fill="#FFFFFF" stroke="none"/>
<rect x="3" y="4" width="16" height="16" fill="#C81E05" stroke="none"/>
<rect x="20" y="4" width="16" height="16" fill="#EBEBEB" stroke="none"/>
<line stroke="#000000" stroke-width="1" stroke-opacity="0.2" x1="2.5" y1="25" x2="37.5" y2="25"/>
<polyline fill="none" stroke="#1F77B4" stroke-width="2" points="1,28 20,2 39,27 "/>
</svg>"##;

    #[test]
    fn the_rgb_png_decodes_to_the_rendered_pixels() {
        let pixmap = rasterise(SHAPES).unwrap();
        let bytes = encode_rgb_png(&pixmap).unwrap();
        let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
            .read_info()
            .unwrap();
        let mut out = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut out).unwrap();
        assert_eq!((info.width, info.height), (40, 30));
        assert_eq!(info.color_type, png::ColorType::Rgb);
        // The pixmap is opaque, so each premultiplied pixel is its colour.
        let rgba = pixmap.data();
        assert!(rgba.chunks_exact(4).all(|p| p[3] == 255));
        let rgb: Vec<u8> = rgba
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect();
        assert_eq!(out[..info.buffer_size()], rgb[..]);
        // The anti-aliased diagonal line put intermediate shades in, so the comparison
        // covers more than flat fills.
        assert!(
            rgb.chunks_exact(3)
                .any(|p| p[0] > 31 && p[0] < 200 && p[2] > 180)
        );
    }

    /// A 1 kHz-like series on a 900-pixel plot: 2000 samples of a slow wave with flat
    /// stretches, a step and a little noise, in pixels as plotters maps them.
    fn sampled_pixels() -> Vec<(i32, i32)> {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        (0..2000)
            .map(|i| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let t = i as f64 / 2000.0;
                let noise = (state % 1000) as f64 / 1000.0 - 0.5;
                let y = if t < 0.3 {
                    200.0
                } else if t < 0.31 {
                    200.0 - 9000.0 * (t - 0.3)
                } else {
                    110.0 + 60.0 * (9.0 * t).sin() + if t > 0.7 { 2.0 * noise } else { 0.0 }
                };
                (60 + (t * 816.0).round() as i32, y.round() as i32)
            })
            .collect()
    }

    fn polyline_svg(points: &[(i32, i32)], width: u32, opacity: f64) -> String {
        let pts: String = points.iter().map(|(x, y)| format!("{x},{y} ")).collect();
        format!(
            r##"<svg width="900" height="300" viewBox="0 0 900 300" xmlns="http://www.w3.org/2000/svg">
<polyline fill="none" stroke-opacity="{opacity}" stroke="#1F77B4" stroke-width="{width}" points="{pts}"/>
</svg>"##
        )
    }

    #[test]
    fn the_reduced_line_keeps_the_pixel_path_and_its_corners() {
        let full = sampled_pixels();
        let kept = same_path_in_pixels(full.iter().copied(), |p| *p);
        assert!(
            kept.len() * 2 < full.len(),
            "{} of {}",
            kept.len(),
            full.len()
        );
        assert_eq!(
            (kept[0], kept[kept.len() - 1]),
            (full[0], full[full.len() - 1])
        );
        // The kept points are a subsequence of the samples, and every sample lies on the
        // kept segment that spans its place in the sequence (exact integer collinearity).
        let on = |a: (i32, i32), b: (i32, i32), p: (i32, i32)| {
            let cross =
                (b.0 - a.0) as i64 * (p.1 - a.1) as i64 - (b.1 - a.1) as i64 * (p.0 - a.0) as i64;
            let dot =
                (p.0 - a.0) as i64 * (b.0 - p.0) as i64 + (p.1 - a.1) as i64 * (b.1 - p.1) as i64;
            cross == 0 && dot >= 0
        };
        let mut seg = 0;
        for &p in &full {
            while !on(kept[seg], kept[(seg + 1).min(kept.len() - 1)], p) {
                seg += 1;
                assert!(seg < kept.len(), "sample {p:?} is off the kept path");
            }
        }
        // A corner is never dropped: an L-shaped path keeps its three ends.
        let l = [(0, 0), (1, 0), (2, 0), (2, 0), (2, 1), (2, 2)];
        assert_eq!(same_path_in_pixels(l, |p| *p), vec![(0, 0), (2, 0), (2, 2)]);
        // Nor is a reversal: going back along the same line is a different path.
        let back = [(0, 0), (3, 0), (1, 0)];
        assert_eq!(same_path_in_pixels(back, |p| *p), back.to_vec());
    }

    #[test]
    fn the_reduced_line_draws_the_same_pixels() {
        let full = sampled_pixels();
        let kept = same_path_in_pixels(full.iter().copied(), |p| *p);
        for (width, opacity) in [(2, 1.0), (1, 0.55)] {
            let a = rasterise(&polyline_svg(&full, width, opacity)).unwrap();
            let b = rasterise(&polyline_svg(&kept, width, opacity)).unwrap();
            let inked = a.data().chunks_exact(4).filter(|p| p[0] < 250).count();
            let (mut differ, mut worst) = (0, 0);
            for (p, q) in a.data().iter().zip(b.data()) {
                let d = p.abs_diff(*q);
                differ += usize::from(d > 0);
                worst = worst.max(d);
            }
            assert!(inked > 1000, "width {width}: {inked} pixels inked");
            assert!(
                worst <= 2 && differ * 200 < inked,
                "width {width}: {differ} channel values differ (worst by {worst}) of {inked} inked pixels"
            );
        }
    }

    #[test]
    fn painted_taxel_squares_equal_the_rasterised_svg_rectangles() {
        // Squares of several sides and colours, with every label of the real figure.
        let mut squares = Vec::new();
        for (k, side) in [1, 2, 17, 34, 69, 138].into_iter().enumerate() {
            let v = k as f64 / 5.0;
            squares.push((
                110 + 150 * (k as i32 % 3),
                60 + 150 * (k as i32 / 3),
                side,
                pressure_rgb(v),
            ));
            squares.push((
                112 + 150 * (k as i32 % 3) + side,
                62 + 150 * (k as i32 / 3),
                side,
                [150, 150, 150],
            ));
        }
        let labels = vec![
            (
                "Taxel pressure, qp (scale 0 – 37 kPa)".to_string(),
                (10, 10),
                18,
            ),
            ("index".to_string(), (120, 38), 15),
            ("thumb".to_string(), (270, 38), 15),
            ("t = 0.25 s".to_string(), (8, 135), 14),
            ("end".to_string(), (8, 285), 14),
        ];
        let fig = TaxelFigure {
            size: (580, 400),
            labels,
            squares,
        };
        // The reference: the squares as plotters' rectangles in the SVG.
        let reference = figure(fig.size, |root| {
            fig.draw_labels(root)?;
            for &(x0, y0, side, [r, g, b]) in &fig.squares {
                root.draw(&Rectangle::new(
                    [(x0, y0), (x0 + side - 1, y0 + side - 1)],
                    RGBColor(r, g, b).filled(),
                ))
                .map_err(draw)?;
            }
            Ok(())
        })
        .unwrap();
        let painted = fig.render().unwrap();
        assert_eq!(painted.data(), reference.data());
        // The squares are there: the figure is not the labels alone.
        let labels = TaxelFigure {
            squares: Vec::new(),
            ..fig
        };
        assert_ne!(labels.render().unwrap().data(), painted.data());
    }

    #[test]
    fn crisp_rectangles_on_whole_pixels_match_anti_aliased_ones() {
        let rects = SHAPES
            .lines()
            .filter(|l| !l.starts_with("<line") && !l.starts_with("<polyline"))
            .collect::<Vec<_>>()
            .join("\n");
        let (smooth, crisp) = (
            rasterise(&rects).unwrap(),
            rasterise(&crisp_grid(&rects)).unwrap(),
        );
        assert_eq!(smooth.data(), crisp.data());
        // The polyline keeps its anti-aliasing, and the grid line is one pixel row instead
        // of two half-covered ones.
        let (smooth, crisp) = (
            rasterise(SHAPES).unwrap(),
            rasterise(&crisp_grid(SHAPES)).unwrap(),
        );
        let row = |p: &resvg::tiny_skia::Pixmap, y: usize, x: usize| p.data()[(y * 40 + x) * 4];
        assert_eq!(
            (0..40).map(|x| row(&crisp, 28, x)).collect::<Vec<_>>(),
            (0..40).map(|x| row(&smooth, 28, x)).collect::<Vec<_>>()
        );
        let shaded =
            |p: &resvg::tiny_skia::Pixmap| (23..27).filter(|&y| row(p, y, 30) < 255).count();
        assert_eq!((shaded(&smooth), shaded(&crisp)), (2, 1));
    }
}
