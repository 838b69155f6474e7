//! Drawing a [`FaceGeometry`]: smooth anti-aliased curves through the feature
//! points, in pixels. Nothing here moves a point; it only decides how the
//! points read as a face (skin, hair, lids, iris, lips, an open mouth that
//! shows darkness, teeth and tongue, and light shading cues for wrinkles).

use super::geometry::{FaceGeometry, FeaturePoint, Point, fp};
use super::scene::{Colour, Item, Path, Px};

/// Colours of the drawn face.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Palette {
    pub background: Colour,
    pub skin: Colour,
    pub skin_line: Colour,
    pub neck: Colour,
    pub shirt: Colour,
    pub hair: Colour,
    pub brow: Colour,
    pub eye_white: Colour,
    pub iris: Colour,
    pub pupil: Colour,
    pub lid_line: Colour,
    pub lips: Colour,
    pub lip_line: Colour,
    pub mouth: Colour,
    pub teeth: Colour,
    pub tongue: Colour,
    pub blush: Colour,
}

impl Default for Palette {
    fn default() -> Self {
        Palette {
            background: Colour::rgb(234, 238, 243),
            skin: Colour::rgb(241, 205, 178),
            skin_line: Colour::rgb(168, 112, 88),
            neck: Colour::rgb(226, 186, 158),
            shirt: Colour::rgb(84, 110, 140),
            hair: Colour::rgb(88, 60, 44),
            brow: Colour::rgb(70, 48, 36),
            eye_white: Colour::rgb(252, 252, 250),
            iris: Colour::rgb(78, 118, 148),
            pupil: Colour::rgb(18, 18, 22),
            lid_line: Colour::rgb(58, 38, 32),
            lips: Colour::rgb(192, 96, 98),
            lip_line: Colour::rgb(112, 46, 50),
            mouth: Colour::rgb(62, 18, 26),
            teeth: Colour::rgb(246, 243, 234),
            tongue: Colour::rgb(200, 92, 102),
            blush: Colour::rgb(232, 120, 118),
        }
    }
}

/// Where the face frame lands in the picture: the pixel of the origin
/// (midway between the pupils) and pixels per millimetre.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    pub origin: Px,
    pub scale: f32,
}

impl Placement {
    /// Fit a face's neutral bounds into a rectangle, centred, with a margin.
    pub fn fit(neutral: &FaceGeometry, x: f32, y: f32, w: f32, h: f32) -> Placement {
        let (x0, y0, x1, y1) = neutral.bounds();
        // The neck runs to the bottom edge; frame the head, not the shoulders.
        let margin = 0.04;
        let bw = (x1 - x0) as f32;
        let bh = (y1 - y0) as f32;
        let scale = (w * (1.0 - 2.0 * margin) / bw).min(h * (1.0 - margin) / bh);
        let cx = x + w / 2.0 - ((x0 + x1) as f32 / 2.0) * scale;
        // Top of the hair sits a margin below the top edge.
        let oy = y + h * margin + y1 as f32 * scale;
        Placement {
            origin: Px::new(cx, oy),
            scale,
        }
    }

    pub fn px(&self, p: Point) -> Px {
        Px::new(
            self.origin.x + p.x as f32 * self.scale,
            self.origin.y - p.y as f32 * self.scale,
        )
    }

    /// A length in millimetres as pixels.
    pub fn len(&self, mm: f64) -> f32 {
        mm as f32 * self.scale
    }
}

/// Catmull-Rom through the points as cubic Béziers (open or closed).
pub(crate) fn smooth(points: &[Px], closed: bool) -> Path {
    let mut path = Path::new();
    let n = points.len();
    if n == 0 {
        return path;
    }
    path.move_to(points[0]);
    if n == 1 {
        return path;
    }
    let at = |i: isize| -> Px {
        if closed {
            points[i.rem_euclid(n as isize) as usize]
        } else {
            points[i.clamp(0, n as isize - 1) as usize]
        }
    };
    let segments = if closed { n } else { n - 1 };
    for i in 0..segments as isize {
        let (p0, p1, p2, p3) = (at(i - 1), at(i), at(i + 1), at(i + 2));
        let c1 = Px::new(p1.x + (p2.x - p0.x) / 6.0, p1.y + (p2.y - p0.y) / 6.0);
        let c2 = Px::new(p2.x - (p3.x - p1.x) / 6.0, p2.y - (p3.y - p1.y) / 6.0);
        path.cubic_to(c1, c2, p2);
    }
    if closed {
        path.close();
    }
    path
}

/// Points along the Catmull-Rom curve through `points` (open), `per` per segment.
fn sample(points: &[Point], per: usize) -> Vec<Point> {
    let n = points.len();
    if n < 2 {
        return points.to_vec();
    }
    let at = |i: isize| points[i.clamp(0, n as isize - 1) as usize];
    let mut out = Vec::new();
    for i in 0..(n - 1) as isize {
        let (p0, p1, p2, p3) = (at(i - 1), at(i), at(i + 1), at(i + 2));
        for k in 0..per {
            let t = k as f64 / per as f64;
            let (t2, t3) = (t * t, t * t * t);
            let f = |a: f64, b: f64, c: f64, d: f64| {
                0.5 * (2.0 * b
                    + (-a + c) * t
                    + (2.0 * a - 5.0 * b + 4.0 * c - d) * t2
                    + (-a + 3.0 * b - 3.0 * c + d) * t3)
            };
            out.push(Point::new(
                f(p0.x, p1.x, p2.x, p3.x),
                f(p0.y, p1.y, p2.y, p3.y),
            ));
        }
    }
    out.push(points[n - 1]);
    out
}

fn polygon(points: &[Px]) -> Path {
    let mut p = Path::new();
    if let Some((first, rest)) = points.split_first() {
        p.move_to(*first);
        for q in rest {
            p.line_to(*q);
        }
        p.close();
    }
    p
}

struct Painter<'a> {
    g: &'a FaceGeometry,
    at: Placement,
    items: Vec<Item>,
}

impl Painter<'_> {
    fn p(&self, f: FeaturePoint) -> Point {
        self.g.point(f)
    }
    fn px(&self, p: Point) -> Px {
        self.at.px(p)
    }
    fn pxs(&self, ps: &[Point]) -> Vec<Px> {
        ps.iter().map(|&p| self.at.px(p)).collect()
    }
    /// `base` moved by (dx, dy) mm in the head's own (rolled) frame.
    fn local(&self, base: Point, dx: f64, dy: f64) -> Point {
        let (s, c) = self.g.roll.sin_cos();
        Point::new(base.x + dx * c - dy * s, base.y + dx * s + dy * c)
    }
    fn fill(&mut self, path: Path, colour: Colour) {
        self.items.push(Item::fill(path, colour));
    }
    fn stroke(&mut self, path: Path, colour: Colour, width_mm: f64) {
        let w = self.at.len(width_mm).max(0.6);
        self.items.push(Item::stroke(path, colour, w));
    }
}

/// The face's drawing items at a placement.
pub fn draw(g: &FaceGeometry, at: Placement, pal: &Palette) -> Vec<Item> {
    let mut p = Painter {
        g,
        at,
        items: Vec::new(),
    };
    let d = g.distances;
    let (es, ens, mns, mw, ir) = (d.es0, d.ens0, d.mns0, d.mw0, d.irisd0);

    // Shoulders and neck, behind the head, not rolled.
    let [nl_top, nl_bot, nr_bot, nr_top] = g.neck;
    let shoulder_y = nl_bot.y;
    let sw = nl_top.x * 3.6;
    let shirt = vec![
        Point::new(nr_bot.x * 0.9, shoulder_y + 0.02 * ens),
        Point::new(-sw * 0.75, shoulder_y - 0.05 * ens),
        Point::new(-sw, shoulder_y - 0.5 * ens),
        Point::new(-sw, shoulder_y - 3.0 * ens),
        Point::new(sw, shoulder_y - 3.0 * ens),
        Point::new(sw, shoulder_y - 0.5 * ens),
        Point::new(sw * 0.75, shoulder_y - 0.05 * ens),
        Point::new(nl_bot.x * 0.9, shoulder_y + 0.02 * ens),
    ];
    let neck = p.pxs(&[nl_top, nl_bot, nr_bot, nr_top]);
    p.fill(polygon(&neck), pal.neck);
    let shirt_px = p.pxs(&shirt);
    p.fill(smooth(&shirt_px, true), pal.shirt);
    let collar = p.pxs(&[
        Point::new(nl_bot.x * 0.95, shoulder_y + 0.02 * ens),
        Point::new(0.0, shoulder_y - 0.25 * ens),
        Point::new(nr_bot.x * 0.95, shoulder_y + 0.02 * ens),
    ]);
    p.fill(smooth(&collar, false), pal.neck);

    // Ears, then the head over their attachment.
    for ear in &g.ears {
        let mut pts = ear.clone();
        // Close the contour inside the head, where the head hides it.
        let inner = Point::new(ear[0].x * 0.88, (ear[0].y + ear[ear.len() - 1].y) / 2.0);
        pts.push(inner);
        let path = smooth(&p.pxs(&pts), true);
        p.fill(path.clone(), pal.skin);
        p.stroke(path, pal.skin_line, 0.5);
        // The inner rim of the ear.
        let s = ear[2].x.signum();
        let fold: Vec<Point> = ear[1..5]
            .iter()
            .map(|q| Point::new(q.x - s * 0.05 * es, q.y + 0.0))
            .collect();
        let path = smooth(&p.pxs(&fold), false);
        p.stroke(path, pal.skin_line.faded(0.6), 0.4);
    }
    let head = smooth(&p.pxs(&g.outline), true);
    p.fill(head.clone(), pal.skin);
    p.stroke(head, pal.skin_line, 0.6);

    // Hair.
    let hair = smooth(&p.pxs(&g.hair), true);
    p.fill(hair, pal.hair);

    let c = &g.cues;
    // Forehead wrinkles with raised brows (frontalis).
    let raise = (c.brow_raise[0] + c.brow_raise[1]) / 2.0;
    if raise > 0.04 * ens {
        let alpha = ((raise - 0.04 * ens) / (0.2 * ens)).clamp(0.0, 1.0) as f32 * 0.55;
        let (bl, br) = (p.p(fp(4, 3)), p.p(fp(4, 4)));
        for k in 0..3 {
            let lift = 0.22 * ens + k as f64 * 0.1 * ens;
            let span = 0.85 - 0.12 * k as f64;
            let pts = [
                p.local(br, 0.15 * es * (1.0 - span), lift - 0.03 * ens),
                p.local(
                    Point::new((bl.x + br.x) / 2.0, (bl.y + br.y) / 2.0),
                    0.0,
                    lift + 0.02 * ens,
                ),
                p.local(bl, -0.15 * es * (1.0 - span), lift - 0.03 * ens),
            ];
            let path = smooth(&p.pxs(&pts), false);
            p.stroke(path, pal.skin_line.faded(alpha), 0.35);
        }
    }
    // Vertical frown lines between squeezed brows (corrugator).
    let squeeze = (c.squeeze[0] + c.squeeze[1]) / 2.0;
    if squeeze > 0.02 * es {
        let alpha = ((squeeze - 0.02 * es) / (0.08 * es)).clamp(0.0, 1.0) as f32 * 0.7;
        let (il, irr) = (p.p(fp(4, 1)), p.p(fp(4, 2)));
        for (q, s) in [(il, 1.0), (irr, -1.0)] {
            let a = p.local(q, -s * 0.035 * es, 0.04 * ens);
            let b = p.local(q, -s * 0.05 * es, -0.12 * ens);
            let m = p.local(q, -s * 0.03 * es, -0.04 * ens);
            let path = smooth(&p.pxs(&[a, m, b]), false);
            p.stroke(path, pal.skin_line.faded(alpha), 0.4);
        }
    }

    // Cheeks: a blush on the cheekbone that grows with the lift.
    for (k, cp) in [(0, fp(5, 3)), (1, fp(5, 4))] {
        let lift = c.cheek_lift[k].max(0.0);
        let alpha = 0.16 + (lift / (0.2 * ens)).min(1.0) as f32 * 0.22;
        let e = Path::ellipse(
            p.px(p.p(cp)),
            p.at.len(0.2 * es),
            p.at.len(0.13 * ens),
            -g.roll as f32,
        );
        p.fill(e, pal.blush.faded(alpha));
    }

    // Nasolabial folds, deeper with lifted cheeks and raised lip corners.
    for (k, wing, corner, s) in [(0, fp(9, 1), fp(8, 3), 1.0), (1, fp(9, 2), fp(8, 4), -1.0)] {
        let depth = (c.cheek_lift[k].max(0.0) / (0.2 * ens)
            + c.corner_raise[k].max(0.0) / (0.25 * mns))
            .min(1.5);
        let alpha = (0.22 + 0.35 * depth) as f32;
        let a = p.local(p.p(wing), s * 0.06 * es, 0.05 * ens);
        let b = p.local(p.p(corner), s * 0.1 * mw, -0.06 * mns);
        let mid = Point::new(
            (a.x + b.x) / 2.0 + s * (0.05 + 0.04 * depth) * es,
            (a.y + b.y) / 2.0,
        );
        let path = smooth(&p.pxs(&[a, mid, b]), false);
        p.stroke(path, pal.skin_line.faded(alpha), 0.45);
    }

    // Eyes.
    for eye in &g.eyes {
        let mut shape_pts = p.pxs(&eye.upper);
        let upper = smooth(&shape_pts, false);
        let mut lower_rev = p.pxs(&eye.lower);
        lower_rev.reverse();
        let lower = smooth(&p.pxs(&eye.lower), false);
        // The opening: along the upper lid, back along the lower lid.
        let mut shape = upper.clone();
        let back = smooth(&lower_rev, false);
        for s in back.segments.iter().skip(1) {
            shape.segments.push(*s);
        }
        shape.close();
        let centre = p.px(eye.pupil);
        let (rx, ry) = (p.at.len(eye.iris_rx), p.at.len(eye.iris_ry));
        let roll = -g.roll as f32;
        let pupil_r = p.at.len(eye.pupil_r);
        let hl = p.px(p.local(eye.pupil, 0.16 * ir, 0.16 * ir));
        let inside = vec![
            Item::fill(shape.clone(), pal.eye_white),
            Item::fill(Path::ellipse(centre, rx, ry, roll), pal.iris),
            Item::stroke(
                Path::ellipse(centre, rx, ry, roll),
                pal.iris.mix(pal.pupil, 0.5),
                p.at.len(0.06 * ir).max(0.6),
            ),
            Item::fill(
                Path::ellipse(
                    centre,
                    pupil_r * rx / (0.5 * p.at.len(ir)),
                    pupil_r * ry / (0.5 * p.at.len(ir)),
                    roll,
                ),
                pal.pupil,
            ),
            Item::fill(
                Path::ellipse(hl, p.at.len(0.07 * ir), p.at.len(0.07 * ir), 0.0),
                Colour::rgba(255, 255, 255, 220),
            ),
            // The upper lid's shadow on the eyeball.
            Item::stroke(upper.clone(), pal.lid_line.faded(0.25), p.at.len(0.16 * ir)),
        ];
        if eye.opening > 0.02 * ir {
            p.items.push(Item::Clipped {
                clip: shape,
                items: inside,
            });
        }
        // Crease above the upper lid, following it.
        let crease: Vec<Point> = eye.upper[1..4]
            .iter()
            .map(|q| p.local(*q, 0.0, 0.32 * ir))
            .collect();
        let crease_path = smooth(&p.pxs(&crease), false);
        p.stroke(crease_path, pal.skin_line.faded(0.5), 0.35);
        shape_pts.clear();
        p.stroke(lower, pal.lid_line.faded(0.55), 0.3);
        p.stroke(upper, pal.lid_line, 0.75);
    }

    // Brows: a tapered band along 4.5 → 4.3 → 4.1 (outer to inner).
    for (outer, middle, inner) in [
        (fp(4, 5), fp(4, 3), fp(4, 1)),
        (fp(4, 6), fp(4, 4), fp(4, 2)),
    ] {
        let centre = sample(&[p.p(outer), p.p(middle), p.p(inner)], 10);
        let n = centre.len();
        let mut top = Vec::with_capacity(n);
        let mut bottom = Vec::with_capacity(n);
        for i in 0..n {
            let a = centre[i.saturating_sub(1)];
            let b = centre[(i + 1).min(n - 1)];
            let (tx, ty) = (b.x - a.x, b.y - a.y);
            let len = (tx * tx + ty * ty).sqrt().max(1e-9);
            // Normal pointing up (left of the outer→inner direction flips
            // between sides, so pick the one with +y).
            let (mut nx, mut ny) = (-ty / len, tx / len);
            if ny < 0.0 {
                nx = -nx;
                ny = -ny;
            }
            let t = i as f64 / (n - 1) as f64;
            // Thin at the outer tail, full at the inner head.
            let half = (0.018 + 0.05 * t.powf(0.7)) * ens;
            let q = centre[i];
            top.push(Point::new(q.x + nx * half * 0.8, q.y + ny * half * 0.8));
            bottom.push(Point::new(q.x - nx * half, q.y - ny * half));
        }
        bottom.reverse();
        top.extend(bottom);
        let path = polygon(&p.pxs(&top));
        p.fill(path, pal.brow);
    }

    // Nose.
    let tip = p.p(fp(9, 3));
    let (wl, wr) = (p.p(fp(9, 1)), p.p(fp(9, 2)));
    for (wing, s) in [(wl, 1.0), (wr, -1.0)] {
        // The side of the bridge, faint: from beside the inner eye corner
        // down to above the wing.
        let top = Point::new(s * 0.12 * es + 0.2 * tip.x, -0.05 * ens);
        let a = p.local(wing, -s * 0.06 * es, 0.16 * ens);
        let mid = Point::new((top.x + a.x) / 2.0 - s * 0.015 * es, (top.y + a.y) / 2.0);
        let path = smooth(&p.pxs(&[top, mid, a]), false);
        p.stroke(path, pal.skin_line.faded(0.16), 0.4);
        // The wing around the nostril.
        let pts = [
            p.local(wing, -s * 0.05 * es, 0.13 * ens),
            wing,
            p.local(wing, -s * 0.04 * es, -0.07 * ens),
            p.local(wing, -s * 0.12 * es, -0.085 * ens),
        ];
        let path = smooth(&p.pxs(&pts), false);
        p.stroke(path, pal.skin_line.faded(0.85), 0.5);
        // Nostril.
        let n = p.local(
            Point::new(
                (wing.x + tip.x) / 2.0 + s * 0.01 * es,
                (wing.y + tip.y) / 2.0,
            ),
            0.0,
            -0.03 * ens,
        );
        let e = Path::ellipse(
            p.px(n),
            p.at.len(0.085 * es),
            p.at.len(0.04 * ens),
            -(g.roll as f32) - (s as f32) * 0.25,
        );
        p.fill(e, pal.skin_line.mix(pal.mouth, 0.4).faded(0.85));
    }
    // The tip and columella.
    let tip_pts = [
        p.local(tip, -0.1 * es, 0.03 * ens),
        p.local(tip, 0.0, -0.035 * ens),
        p.local(tip, 0.1 * es, 0.03 * ens),
    ];
    let path = smooth(&p.pxs(&tip_pts), false);
    p.stroke(path, pal.skin_line.faded(0.6), 0.45);
    let wrinkle = c.nose_wrinkle;
    if wrinkle > 0.02 * ens {
        let alpha = ((wrinkle - 0.02 * ens) / (0.06 * ens)).clamp(0.0, 1.0) as f32 * 0.6;
        for s in [1.0, -1.0] {
            let a = Point::new(s * 0.1 * es, -0.12 * ens);
            let b = Point::new(s * 0.15 * es, -0.3 * ens);
            let path = Path::line(p.px(a), p.px(b));
            p.stroke(path, pal.skin_line.faded(alpha), 0.35);
        }
    }

    // Mouth.
    let inner_upper: Vec<Point> = [fp(2, 5), fp(2, 7), fp(2, 2), fp(2, 6), fp(2, 4)]
        .iter()
        .map(|&f| p.p(f))
        .collect();
    let inner_lower: Vec<Point> = [fp(2, 4), fp(2, 8), fp(2, 3), fp(2, 9), fp(2, 5)]
        .iter()
        .map(|&f| p.p(f))
        .collect();
    let outer_upper: Vec<Point> = [fp(8, 4), fp(8, 6), fp(8, 1), fp(8, 5), fp(8, 3)]
        .iter()
        .map(|&f| p.p(f))
        .collect();
    let outer_lower: Vec<Point> = [fp(8, 3), fp(8, 7), fp(8, 2), fp(8, 8), fp(8, 4)]
        .iter()
        .map(|&f| p.p(f))
        .collect();
    let iu = sample(&inner_upper, 8);
    let il = sample(&inner_lower, 8);
    let ou = sample(&outer_upper, 8);
    let ol = sample(&outer_lower, 8);

    // The opening: dark, with teeth and tongue inside.
    let mut cavity = iu.clone();
    cavity.extend(il.iter().skip(1));
    let cavity_path = polygon(&p.pxs(&cavity));
    let opening = g.mouth_opening();
    if opening > 0.01 * mns {
        let [upper_edge, lower_edge] = g.teeth;
        let half_w = 0.33 * mw;
        let tooth_band = |edge: Point, dir: f64, h: f64| -> Path {
            let pts = [
                p.local(edge, -half_w, dir * h),
                p.local(edge, -half_w * 0.95, 0.12 * h * -dir),
                p.local(edge, 0.0, 0.0),
                p.local(edge, half_w * 0.95, 0.12 * h * -dir),
                p.local(edge, half_w, dir * h),
            ];
            let px: Vec<Px> = pts.iter().map(|&q| p.at.px(q)).collect();
            let mut path = smooth(&px[1..4], false);
            path.line_to(px[4]);
            path.line_to(px[0]);
            path.close();
            path
        };
        let tongue_c = p.p(fp(6, 2));
        let tongue_tip = p.p(fp(6, 1));
        let tongue = Path::ellipse(
            p.px(Point::new(
                (tongue_c.x + tongue_tip.x) / 2.0,
                (tongue_c.y + tongue_tip.y) / 2.0 - 0.1 * mns,
            )),
            p.at.len(0.28 * mw),
            p.at.len(0.3 * mns),
            -g.roll as f32,
        );
        let mut inside = vec![
            Item::fill(cavity_path.clone(), pal.mouth),
            Item::fill(tongue, pal.tongue),
            Item::fill(tooth_band(upper_edge, 1.0, 0.42 * mns), pal.teeth),
            Item::fill(
                tooth_band(lower_edge, -1.0, 0.28 * mns),
                pal.teeth.mix(pal.mouth, 0.2),
            ),
        ];
        // Gaps between the upper incisors.
        for k in [-1.0, 0.0, 1.0] {
            let a = p.local(upper_edge, k * 0.12 * mw, 0.02 * mns);
            let b = p.local(upper_edge, k * 0.12 * mw, 0.4 * mns);
            inside.push(Item::stroke(
                Path::line(p.px(a), p.px(b)),
                pal.teeth.mix(pal.mouth, 0.35),
                p.at.len(0.15).max(0.5),
            ));
        }
        // Shadow under the upper lip.
        inside.push(Item::stroke(
            smooth(&p.pxs(&inner_upper), false),
            pal.mouth.faded(0.6),
            p.at.len(0.12 * mns),
        ));
        p.items.push(Item::Clipped {
            clip: cavity_path,
            items: inside,
        });
    }
    // Upper lip: outer contour, then the inner one back.
    let mut upper_lip = ou.clone();
    upper_lip.extend(iu.iter().rev());
    let upper_path = polygon(&p.pxs(&upper_lip));
    p.fill(upper_path.clone(), pal.lips);
    let mut lower_lip = ol.clone();
    lower_lip.extend(il.iter().rev());
    let lower_path = polygon(&p.pxs(&lower_lip));
    p.fill(
        lower_path.clone(),
        pal.lips.mix(Colour::rgb(255, 255, 255), 0.06),
    );
    p.stroke(upper_path, pal.lip_line.faded(0.5), 0.3);
    p.stroke(lower_path, pal.lip_line.faded(0.5), 0.3);
    // The line where the lips meet (or the edges of the opening).
    p.stroke(smooth(&p.pxs(&iu), false), pal.lip_line, 0.45);
    if opening > 0.01 * mns {
        p.stroke(smooth(&p.pxs(&il), false), pal.lip_line.faded(0.8), 0.35);
    }
    // The hollow below the lower lip and the chin boss (2.10).
    let chin = p.p(fp(2, 10));
    let pts = [
        p.local(chin, -0.18 * mw, 0.02 * mns),
        p.local(chin, 0.0, -0.06 * mns),
        p.local(chin, 0.18 * mw, 0.02 * mns),
    ];
    let path = smooth(&p.pxs(&pts), false);
    p.stroke(path, pal.skin_line.faded(0.3), 0.4);
    // Philtrum: two faint lines from the nose to the cupid's bow peaks.
    for peak in [fp(8, 5), fp(8, 6)] {
        let a = p.p(peak);
        let b = p.local(tip, a.x.signum() * 0.06 * es, -0.1 * ens);
        let path = Path::line(p.px(p.local(a, 0.0, 0.05 * mns)), p.px(b));
        p.stroke(path, pal.skin_line.faded(0.18), 0.35);
    }

    p.items
}
