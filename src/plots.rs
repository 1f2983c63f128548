//! PNG plots of a run: margins and normal forces over time with the perturbations marked,
//! and taxel heat maps of every pad at the moments that matter. Drawn as SVG with plotters,
//! rasterised with resvg using the bundled DejaVu Sans (no system fonts needed).

use crate::runner::TrialOutcome;
use plotters::prelude::*;
use std::path::Path;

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

fn png(svg: &str, path: &Path) -> Result<(), PlotError> {
    let pixmap = rasterise(&crisp_grid(&without_element_opacity(svg)))?;
    Ok(std::fs::write(path, encode_rgb_png(&pixmap)?)?)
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
    let rgb: Vec<u8> = pixmap
        .data()
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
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

/// A time-series plot: one line per series, vertical markers at `marks`.
fn series_plot(
    title: &str,
    y_label: &str,
    series: &[Series],
    marks: &[f64],
    path: &Path,
) -> Result<(), PlotError> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 420)).into_drawing_area();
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
        let mut chart = ChartBuilder::on(&root)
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
            chart
                .draw_series(LineSeries::new(
                    pts.iter().copied().filter(|p| p.1.is_finite()),
                    style,
                ))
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
        root.present().map_err(draw)?;
    }
    png(&svg, path)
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
    let (pads, per) = o.taxel_shape;
    let ticks = o.ticks.len();
    if ticks == 0 || pads == 0 {
        return Ok(());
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
    let (w, h) = (
        110 + cell * pads as u32 + 20,
        60 + cell * moments.len() as u32 + 40,
    );
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw)?;
        let title = format!(
            "Taxel pressure, {} (scale 0 – {:.0} kPa)",
            o.controller,
            vmax / 1000.0
        );
        root.draw(&Text::new(title, (10, 10), ("sans-serif", 18)))
            .map_err(draw)?;
        for (pi, name) in pad_names.iter().enumerate() {
            let x = 110 + cell as i32 * pi as i32;
            root.draw(&Text::new(name.clone(), (x + 10, 38), ("sans-serif", 15)))
                .map_err(draw)?;
        }
        for (mi, (label, k)) in moments.iter().enumerate() {
            let y = 60 + cell as i32 * mi as i32;
            root.draw(&Text::new(
                label.clone(),
                (8, y + cell as i32 / 2),
                ("sans-serif", 14),
            ))
            .map_err(draw)?;
            for p in 0..pads {
                let (rows, cols) = o.taxel_grids.get(p).copied().unwrap_or((1, per));
                let x = 110 + cell as i32 * p as i32;
                let side = (cell as i32 - 12) / rows.max(cols) as i32;
                let f = frame(*k, p);
                for i in 0..rows {
                    for j in 0..cols {
                        let v = f.get(i * cols + j).copied().unwrap_or(f32::NAN);
                        let c = if v.is_finite() {
                            let [r, g, b] = pressure_rgb((v / vmax) as f64);
                            RGBColor(r, g, b)
                        } else {
                            RGBColor(150, 150, 150)
                        };
                        let (x0, y0) = (x + j as i32 * side, y + i as i32 * side);
                        root.draw(&Rectangle::new(
                            [(x0, y0), (x0 + side - 1, y0 + side - 1)],
                            c.filled(),
                        ))
                        .map_err(draw)?;
                    }
                }
            }
        }
        root.present().map_err(draw)?;
    }
    png(&svg, &dir.join("taxels.png"))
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
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 480)).into_drawing_area();
        root.fill(&WHITE).map_err(draw)?;
        let xs = series.iter().flat_map(|s| s.1.iter().map(|p| p.0));
        let (mut x0, mut x1) = xs.fold(x_range, |(a, b), x| (a.min(x), b.max(x)));
        if !x0.is_finite() {
            (x0, x1) = (0.0, 1.0);
        }
        let pad = ((x1 - x0) * 0.05).max(1e-9 + x0.abs() * 0.05);
        let mut chart = ChartBuilder::on(&root)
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
        root.present().map_err(draw)?;
    }
    png(&svg, path)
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
