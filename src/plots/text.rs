//! The plots' labels, drawn from cached glyph masks instead of through the SVG.
//!
//! usvg turns each `<text>` into paths: it shapes the text with a font face built for it,
//! looks every glyph up four times (outline, colour, bitmap, SVG glyph; each parses the
//! font's table directory again), and resvg fills each glyph as an anti-aliased path.
//! That was half of a plot's cost for labels of a few characters. Here the labels are
//! taken out of plotters' drawing ([`TextApart`]) and drawn after the rest is rasterised:
//! each glyph is filled once per size, colour and half-pixel offset, then copied.
//! Placement follows plotters' SVG: the font size is plotters' size / 1.24, the anchor's
//! vertical offsets are 0.76 em, 0.5 ex and −0.5 ex (ex = em / 2, as usvg resolves it), and
//! the horizontal anchor is the advance width with the font's pair kerning.

use plotters::prelude::SVGBackend;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind,
    FontTransform,
};
use resvg::tiny_skia;
use std::cell::RefCell;
use std::collections::HashMap;
use std::rc::Rc;

/// A label taken out of a figure: its text and how plotters placed it.
pub(crate) struct Label {
    /// The text.
    pub text: String,
    /// Anchor point, pixels.
    pub at: (i32, i32),
    /// Plotters' font size (the SVG's font size is this / 1.24), pixels.
    pub size: f64,
    /// Colour, 8-bit RGB, and opacity in [0, 1].
    pub color: ([u8; 3], f64),
    /// Horizontal anchor.
    pub h: HPos,
    /// Vertical anchor.
    pub v: VPos,
    /// Turned a quarter-turn anticlockwise (plotters' `Rotate270`, read bottom to top).
    pub turned: bool,
}

/// A plotters backend that draws everything with `inner` but keeps the labels apart (the
/// ones turned by a half or a clockwise quarter-turn, which our plots do not use, stay in
/// the SVG).
pub(crate) struct TextApart<'a> {
    /// Everything but the labels.
    pub inner: SVGBackend<'a>,
    /// The labels, in drawing order (shared: the drawing area owns the backend).
    pub labels: Rc<RefCell<Vec<Label>>>,
}

impl DrawingBackend for TextApart<'_> {
    type ErrorType = <SVGBackend<'static> as DrawingBackend>::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }
    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.ensure_prepared()
    }
    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.present()
    }
    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_pixel(point, color)
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_line(from, to, style)
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_path(path, style)
    }
    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_circle(center, radius, style, fill)
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.fill_polygon(vert, style)
    }
    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let turned = match style.transform() {
            FontTransform::None => false,
            FontTransform::Rotate270 => true,
            _ => return self.inner.draw_text(text, style, pos),
        };
        let c = style.color();
        if c.alpha == 0.0 {
            return Ok(());
        }
        let anchor = style.anchor();
        self.labels.borrow_mut().push(Label {
            text: text.to_string(),
            at: pos,
            size: style.size(),
            color: ([c.rgb.0, c.rgb.1, c.rgb.2], c.alpha),
            h: anchor.h_pos,
            v: anchor.v_pos,
            turned,
        });
        Ok(())
    }
    fn estimate_text_size<S: BackendTextStyle>(
        &self,
        text: &str,
        style: &S,
    ) -> Result<(u32, u32), DrawingErrorKind<Self::ErrorType>> {
        self.inner.estimate_text_size(text, style)
    }
}

fn face() -> &'static ttf_parser::Face<'static> {
    static FACE: std::sync::OnceLock<ttf_parser::Face<'static>> = std::sync::OnceLock::new();
    FACE.get_or_init(|| {
        ttf_parser::Face::parse(super::FONT, 0).expect("the bundled DejaVu Sans parses")
    })
}

/// Glyph positions along a label per pixel: a glyph is filled once for each of these
/// offsets (and each size and colour) and copied everywhere else.
const STEPS: u8 = 2;

/// A glyph's mask key: glyph, font size's bits, colour, offset in `1 / STEPS` pixels.
type Key = (u16, u64, [u8; 4], u8);

/// A filled glyph: its pixels and where its top-left pixel sits from the pen's whole pixel.
type Mask = Option<(tiny_skia::Pixmap, i32, i32)>;

thread_local! {
    static GLYPHS: std::cell::RefCell<HashMap<Key, Mask>> = std::cell::RefCell::new(HashMap::new());
}

struct Outline(tiny_skia::PathBuilder, f32, f32, f32);

impl ttf_parser::OutlineBuilder for Outline {
    fn move_to(&mut self, x: f32, y: f32) {
        self.0.move_to(self.1 + x * self.3, self.2 - y * self.3);
    }
    fn line_to(&mut self, x: f32, y: f32) {
        self.0.line_to(self.1 + x * self.3, self.2 - y * self.3);
    }
    fn quad_to(&mut self, x1: f32, y1: f32, x: f32, y: f32) {
        let s = self.3;
        self.0.quad_to(
            self.1 + x1 * s,
            self.2 - y1 * s,
            self.1 + x * s,
            self.2 - y * s,
        );
    }
    fn curve_to(&mut self, x1: f32, y1: f32, x2: f32, y2: f32, x: f32, y: f32) {
        let s = self.3;
        self.0.cubic_to(
            self.1 + x1 * s,
            self.2 - y1 * s,
            self.1 + x2 * s,
            self.2 - y2 * s,
            self.1 + x * s,
            self.2 - y * s,
        );
    }
    fn close(&mut self) {
        self.0.close();
    }
}

/// Glyph `g` at `scale` pixels per font unit, its origin `fx / STEPS` pixels right of a
/// whole pixel (its baseline on one), filled with `rgba` (anti-aliased, non-zero rule).
fn fill_glyph(g: ttf_parser::GlyphId, scale: f32, rgba: [u8; 4], fx: u8) -> Mask {
    let face = face();
    let bb = face.glyph_bounding_box(g)?;
    // The mask's top-left pixel, from the pen's whole pixel; one pixel of margin.
    let ox = f32::from(fx) / f32::from(STEPS);
    let left = (ox + f32::from(bb.x_min) * scale).floor() as i32 - 1;
    let top = (-f32::from(bb.y_max) * scale).floor() as i32 - 1;
    let right = (ox + f32::from(bb.x_max) * scale).ceil() as i32 + 1;
    let bottom = (-f32::from(bb.y_min) * scale).ceil() as i32 + 1;
    let mut out = Outline(
        tiny_skia::PathBuilder::new(),
        ox - left as f32,
        -top as f32,
        scale,
    );
    face.outline_glyph(g, &mut out)?;
    let path = out.0.finish()?;
    let mut pixmap = tiny_skia::Pixmap::new((right - left) as u32, (bottom - top) as u32)?;
    let mut paint = tiny_skia::Paint::default();
    paint.set_color_rgba8(rgba[0], rgba[1], rgba[2], rgba[3]);
    paint.anti_alias = true;
    pixmap.fill_path(
        &path,
        &paint,
        tiny_skia::FillRule::Winding,
        tiny_skia::Transform::identity(),
        None,
    );
    Some((pixmap, left, top))
}

/// The glyphs of `text` with their pen positions (font units from the start), and the
/// advance width (font units).
fn layout(text: &str) -> (Vec<(ttf_parser::GlyphId, f32)>, f32) {
    let face = face();
    let kern = face.tables().kern;
    let mut glyphs = Vec::with_capacity(text.len());
    let mut pen = 0.0f32;
    let mut prev: Option<ttf_parser::GlyphId> = None;
    for ch in text.chars() {
        let g = face.glyph_index(ch).unwrap_or(ttf_parser::GlyphId(0));
        if let (Some(p), Some(k)) = (prev, kern) {
            let pair = k
                .subtables
                .into_iter()
                .filter(|s| s.horizontal && !s.variable && !s.has_cross_stream)
                .find_map(|s| s.glyphs_kerning(p, g));
            pen += f32::from(pair.unwrap_or(0));
        }
        glyphs.push((g, pen));
        pen += f32::from(face.glyph_hor_advance(g).unwrap_or(0));
        prev = Some(g);
    }
    (glyphs, pen)
}

/// Draws `labels` onto `pixmap`.
pub(crate) fn draw_labels(pixmap: &mut tiny_skia::Pixmap, labels: &[Label]) {
    for label in labels {
        draw_label(pixmap, label);
    }
}

fn draw_label(pixmap: &mut tiny_skia::Pixmap, label: &Label) {
    let face = face();
    let em = (label.size / 1.24) as f32;
    let scale = em / f32::from(face.units_per_em());
    let (glyphs, width) = layout(&label.text);
    let width = width * scale;
    // Along the text (x) and down from it (y), from the anchor.
    let x0 = match label.h {
        HPos::Left => 0.0,
        HPos::Center => -width / 2.0,
        HPos::Right => -width,
    };
    let baseline = match label.v {
        VPos::Top => 0.76 * em,
        VPos::Center => 0.25 * em,
        VPos::Bottom => -0.25 * em,
    };
    let alpha = (label.color.1.clamp(0.0, 1.0) * 255.0).round() as u8;
    let [r, g, b] = label.color.0;
    let rgba = [r, g, b, alpha];
    if label.turned {
        // Drawn level on a strip of its own with the anchor on whole pixels (sx, sy),
        // then turned a quarter-turn onto the figure: SVG's rotate(270) about the anchor
        // takes an offset (dx, dy) from it to (dy, −dx), so the strip pixel (u, v) lands
        // on (ax + v − sy, ay + sx − u − 1).
        let sx = (2.0 - x0).ceil();
        let sy = (1.2 * em - baseline).ceil() + 2.0;
        let w = (sx + x0 + width).ceil() as i32 + 2;
        let h = (sy + baseline + 0.3 * em).ceil() as i32 + 2;
        let Some(mut strip) = tiny_skia::Pixmap::new(w as u32, h as u32) else {
            return;
        };
        stamp(&mut strip, &glyphs, scale, rgba, sx + x0, sy + baseline);
        let (ax, ay) = label.at;
        let (sx, sy) = (sx as i32, sy as i32);
        over(pixmap, &strip, |u, v| (ax + v - sy, ay + sx - u - 1));
        return;
    }
    let (ax, ay) = (label.at.0 as f32, label.at.1 as f32);
    stamp(pixmap, &glyphs, scale, rgba, ax + x0, ay + baseline);
}

/// Composites `src` onto `dst` (source over, premultiplied), its pixel `(u, v)` at
/// `to(u, v)`; pixels that fall outside `dst` are dropped.
fn over(dst: &mut tiny_skia::Pixmap, src: &tiny_skia::Pixmap, to: impl Fn(i32, i32) -> (i32, i32)) {
    let (w, h) = (src.width() as i32, src.height() as i32);
    let (dw, dh) = (dst.width() as i32, dst.height() as i32);
    let src = src.data();
    let dst = dst.data_mut();
    for v in 0..h {
        for u in 0..w {
            let s = &src[((v * w + u) * 4) as usize..][..4];
            let (x, y) = to(u, v);
            if s[3] == 0 || x < 0 || y < 0 || x >= dw || y >= dh {
                continue;
            }
            let d = &mut dst[((y * dw + x) * 4) as usize..][..4];
            let keep = 255 - u16::from(s[3]);
            for k in 0..4 {
                d[k] = (u16::from(s[k]) + (u16::from(d[k]) * keep + 127) / 255) as u8;
            }
        }
    }
}

/// Copies each glyph's cached mask onto `pixmap` with its origin at `(x, y)` plus its pen
/// position, rounded to `1 / STEPS` pixel along the text and to a whole pixel across it (the
/// baseline: every glyph of a label shares it, and labels at the same height share masks).
fn stamp(
    pixmap: &mut tiny_skia::Pixmap,
    glyphs: &[(ttf_parser::GlyphId, f32)],
    scale: f32,
    rgba: [u8; 4],
    x: f32,
    y: f32,
) {
    let py = y.round() as i32;
    GLYPHS.with(|cache| {
        let mut cache = cache.borrow_mut();
        for &(g, pen) in glyphs {
            let qx = ((x + pen * scale) * f32::from(STEPS)).round() as i64;
            let steps = i64::from(STEPS);
            let (px, fx) = (qx.div_euclid(steps) as i32, qx.rem_euclid(steps) as u8);
            let key = (g.0, f64::from(scale).to_bits(), rgba, fx);
            let mask = cache
                .entry(key)
                .or_insert_with(|| fill_glyph(g, scale, rgba, fx));
            if let Some((m, left, top)) = mask {
                over(pixmap, m, |u, v| (px + *left + u, py + *top + v));
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::super::{figure, rasterise};
    use plotters::prelude::*;
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    use resvg::tiny_skia::Pixmap;

    /// A label: text, anchor point, plotters' size, colour, anchor, turn.
    type Case = (&'static str, (i32, i32), f64, RGBColor, Pos, FontTransform);

    /// Labels as the plots place them: every anchor, three sizes, a colour, a turned one.
    fn labels() -> Vec<Case> {
        let p = |h, v| Pos::new(h, v);
        vec![
            (
                "time (s)",
                (60, 30),
                14.0,
                BLACK,
                p(HPos::Left, VPos::Top),
                FontTransform::None,
            ),
            (
                "Friction margins, qp",
                (200, 80),
                20.0,
                BLACK,
                p(HPos::Center, VPos::Center),
                FontTransform::None,
            ),
            (
                "0.25",
                (330, 130),
                14.0,
                BLACK,
                p(HPos::Right, VPos::Center),
                FontTransform::None,
            ),
            (
                "thumb: estimated γ",
                (250, 170),
                13.0,
                RGBColor(31, 119, 180),
                p(HPos::Left, VPos::Bottom),
                FontTransform::None,
            ),
            (
                "margin γ = μ F_n − |f_t| (N)",
                (30, 200),
                14.0,
                BLACK,
                p(HPos::Center, VPos::Top),
                FontTransform::Rotate270,
            ),
        ]
    }

    /// The pixmap of one label: by usvg and resvg from plotters' SVG `<text>` when
    /// `by_usvg`, else by [`super::TextApart`] and the glyph cache.
    fn draw_one(i: usize, by_usvg: bool) -> Pixmap {
        let (text, at, size, color, pos, turn) = labels()[i].clone();
        let style = ("sans-serif", size)
            .into_font()
            .transform(turn)
            .color(&color)
            .pos(pos);
        if by_usvg {
            let mut svg = String::new();
            {
                let root = SVGBackend::with_string(&mut svg, (400, 400)).into_drawing_area();
                root.fill(&WHITE).unwrap();
                root.draw(&Text::new(text, at, style)).unwrap();
                root.present().unwrap();
            }
            rasterise(&svg).unwrap()
        } else {
            figure((400, 400), |root| {
                root.fill(&WHITE).unwrap();
                root.draw(&Text::new(text, at, style)).unwrap();
                Ok(())
            })
            .unwrap()
        }
    }

    /// The ink's bounding box (pixels darker than 250 in any channel) and its total
    /// (the sum of 255 − channel over the image).
    fn ink(p: &Pixmap) -> ((i32, i32, i32, i32), u64) {
        let (w, mut bb, mut total) = (
            p.width() as i32,
            (i32::MAX, i32::MAX, i32::MIN, i32::MIN),
            0u64,
        );
        for (k, px) in p.data().chunks_exact(4).enumerate() {
            let (x, y) = (k as i32 % w, k as i32 / w);
            total += px[..3].iter().map(|&c| u64::from(255 - c)).sum::<u64>();
            if px[..3].iter().any(|&c| c < 250) {
                bb = (bb.0.min(x), bb.1.min(y), bb.2.max(x), bb.3.max(y));
            }
        }
        (bb, total)
    }

    #[test]
    fn labels_from_cached_glyphs_land_where_usvg_draws_them_with_the_same_ink() {
        for i in 0..labels().len() {
            // Twice: the second time every glyph comes from the cache.
            for round in 0..2 {
                let (want, want_ink) = ink(&draw_one(i, true));
                let (got, got_ink) = ink(&draw_one(i, false));
                let off = [
                    got.0 - want.0,
                    got.1 - want.1,
                    got.2 - want.2,
                    got.3 - want.3,
                ];
                assert!(
                    off.iter().all(|d| d.abs() <= 1),
                    "label {i} round {round}: ink box {got:?} against usvg's {want:?}"
                );
                let ratio = got_ink as f64 / want_ink as f64;
                assert!(
                    (ratio - 1.0).abs() < 0.04,
                    "label {i} round {round}: ink {got_ink} against usvg's {want_ink}"
                );
            }
        }
    }
}
