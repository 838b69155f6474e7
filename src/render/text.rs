//! Labels in the embedded font: text becomes glyph outlines (paths), so the
//! raster and the SVG show the same letters and no font is looked up on the
//! machine at run time.
//!
//! The font is DejaVu Sans 2.37 (Bitstream Vera licence with public-domain
//! DejaVu changes; see `assets/fonts/DejaVuSans-LICENSE.txt`), unmodified.

use std::sync::OnceLock;

use ttf_parser::{Face, GlyphId, OutlineBuilder};

use super::scene::{Colour, Item, Path, Px};

static FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

fn face() -> Option<&'static Face<'static>> {
    static FACE: OnceLock<Option<Face<'static>>> = OnceLock::new();
    FACE.get_or_init(|| Face::parse(FONT_BYTES, 0).ok())
        .as_ref()
}

/// Horizontal placement of a line of text relative to its anchor x.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Align {
    Left,
    Centre,
    Right,
}

struct Builder<'a> {
    path: &'a mut Path,
    x: f32,
    y: f32,
    scale: f32,
}

impl Builder<'_> {
    // Font units are y-up from the baseline; pixels are y-down.
    fn p(&self, x: f32, y: f32) -> Px {
        Px::new(self.x + x * self.scale, self.y - y * self.scale)
    }
}

impl OutlineBuilder for Builder<'_> {
    fn move_to(&mut self, x: f32, y: f32) {
        let p = self.p(x, y);
        self.path.move_to(p);
    }
    fn line_to(&mut self, x: f32, y: f32) {
        let p = self.p(x, y);
        self.path.line_to(p);
    }
    fn quad_to(&mut self, x1: f32, y1: f32, x: f32, y: f32) {
        let (c, p) = (self.p(x1, y1), self.p(x, y));
        self.path.quad_to(c, p);
    }
    fn curve_to(&mut self, x1: f32, y1: f32, x2: f32, y2: f32, x: f32, y: f32) {
        let (a, b, p) = (self.p(x1, y1), self.p(x2, y2), self.p(x, y));
        self.path.cubic_to(a, b, p);
    }
    fn close(&mut self) {
        self.path.close();
    }
}

fn kerning(face: &Face, left: GlyphId, right: GlyphId) -> i16 {
    let Some(kern) = face.tables().kern else {
        return 0;
    };
    kern.subtables
        .into_iter()
        .filter(|s| s.horizontal && !s.variable)
        .find_map(|s| s.glyphs_kerning(left, right))
        .unwrap_or(0)
}

fn glyphs(face: &Face, text: &str) -> Vec<(GlyphId, f32)> {
    // Characters the font lacks are drawn as '?', so a label never vanishes.
    let fallback = face.glyph_index('?').unwrap_or(GlyphId(0));
    let ids: Vec<GlyphId> = text
        .chars()
        .map(|c| face.glyph_index(c).unwrap_or(fallback))
        .collect();
    let mut out = Vec::with_capacity(ids.len());
    for (i, &g) in ids.iter().enumerate() {
        let mut advance = face.glyph_hor_advance(g).unwrap_or(0) as f32;
        if let Some(&next) = ids.get(i + 1) {
            advance += kerning(face, g, next) as f32;
        }
        out.push((g, advance));
    }
    out
}

/// Width in pixels of `text` at `size` pixels per em.
pub fn width(text: &str, size: f32) -> f32 {
    let Some(face) = face() else { return 0.0 };
    let scale = size / face.units_per_em() as f32;
    glyphs(face, text).iter().map(|(_, a)| a).sum::<f32>() * scale
}

/// Distance from the baseline to the top of capitals, in pixels.
pub fn cap_height(size: f32) -> f32 {
    let Some(face) = face() else {
        return size * 0.73;
    };
    let upem = face.units_per_em() as f32;
    face.capital_height()
        .map(|h| h as f32 / upem * size)
        .unwrap_or(size * 0.73)
}

/// The outline of one line of text with its baseline at `y` and aligned at `x`.
pub fn outline(text: &str, x: f32, y: f32, size: f32, align: Align) -> Path {
    let mut path = Path::new();
    let Some(face) = face() else { return path };
    let scale = size / face.units_per_em() as f32;
    let w = width(text, size);
    let mut pen = match align {
        Align::Left => x,
        Align::Centre => x - w / 2.0,
        Align::Right => x - w,
    };
    for (g, advance) in glyphs(face, text) {
        let mut b = Builder {
            path: &mut path,
            x: pen,
            y,
            scale,
        };
        face.outline_glyph(g, &mut b);
        pen += advance * scale;
    }
    path
}

/// A filled label.
pub fn label(text: &str, x: f32, y: f32, size: f32, align: Align, colour: Colour) -> Item {
    Item::fill(outline(text, x, y, size, align), colour)
}

/// Shorten `text` with an ellipsis until it fits in `max_width` pixels.
pub fn fit(text: &str, size: f32, max_width: f32) -> String {
    if width(text, size) <= max_width {
        return text.to_string();
    }
    let mut chars: Vec<char> = text.chars().collect();
    while !chars.is_empty() {
        chars.pop();
        let s: String = chars.iter().collect::<String>() + "…";
        if width(&s, size) <= max_width {
            return s;
        }
    }
    String::new()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_font_parses_and_has_latin() {
        let f = face().expect("the embedded font parses");
        assert!(f.glyph_index('A').is_some());
        assert!(f.glyph_index('é').is_some());
        assert!(f.glyph_index('µ').is_some());
    }

    #[test]
    fn width_grows_with_text_and_size() {
        let w1 = width("anger", 10.0);
        assert!(w1 > 10.0 && w1 < 40.0, "{w1}");
        assert!((width("anger", 20.0) - 2.0 * w1).abs() < 1e-3);
        assert!(width("anger profile", 10.0) > w1);
    }

    #[test]
    fn centred_text_is_centred() {
        let p = outline("Hi", 50.0, 20.0, 12.0, Align::Centre);
        let xs: Vec<f32> =
            p.segments
                .iter()
                .filter_map(|s| match s {
                    crate::render::scene::Segment::Move(p)
                    | crate::render::scene::Segment::Line(p) => Some(p.x),
                    _ => None,
                })
                .collect();
        let (lo, hi) = xs
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        assert!(((lo + hi) / 2.0 - 50.0).abs() < 1.5, "{lo} {hi}");
    }

    #[test]
    fn fit_adds_an_ellipsis() {
        let s = fit("a very long label indeed", 10.0, 40.0);
        assert!(s.ends_with('…'));
        assert!(width(&s, 10.0) <= 40.0);
    }
}
