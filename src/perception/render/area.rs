//! Anti-aliased filling by exact area: a polygon's coverage of each pixel
//! is the area of the polygon inside that pixel's square, found by
//! accumulating each edge's signed area per row and summing along the row
//! (the method of signed-area font rasterisers). For the small views of the
//! particle filter this is several times cheaper than `tiny-skia`'s
//! supersampled fill, whose set-up per polygon dominates there, and it
//! does not lose slivers between sub-scanlines.

use nalgebra::Point2;
use tiny_skia::Pixmap;

/// `encoding::round_u8` for `v` in [0, 255] (a blend of two bytes): from
/// ½ on, `v + ½` is exact or rounds within its integer part (where it
/// crosses a power of two, it does so at that integer), so its truncation
/// rounds `v` half away from zero; below ½ the answer is 0 (`v + ½` would
/// round 0.49999999999999994 up to 1).
#[inline]
fn round_byte(v: f64) -> u8 {
    debug_assert!((0.0..=255.0).contains(&v), "{v}");
    if v < 0.5 {
        0
    } else {
        (v + 0.5) as i32 as u8
    }
}

/// An accumulation buffer for one image size; reused polygon after polygon.
pub(crate) struct AreaFill {
    width: usize,
    height: usize,
    /// Row-major, `width + 1` values per row (the last collects what lies
    /// right of the image); all zero between fills.
    acc: Vec<f64>,
}

impl AreaFill {
    /// A buffer for images of `width` × `height` pixels.
    pub fn new(width: u32, height: u32) -> AreaFill {
        let (width, height) = (width as usize, height as usize);
        AreaFill {
            width,
            height,
            acc: vec![0.0; (width + 1) * height],
        }
    }

    /// Run `f` with this thread's buffer for `width` × `height` images
    /// (made on first use and again when the size changes), so that a view
    /// drawn in several calls allocates it once per thread.
    pub fn reused<R>(width: u32, height: u32, f: impl FnOnce(&mut AreaFill) -> R) -> R {
        thread_local! {
            static BUFFER: std::cell::RefCell<Option<AreaFill>> = const { std::cell::RefCell::new(None) };
        }
        BUFFER.with(|b| {
            let mut b = b.borrow_mut();
            let (w, h) = (width as usize, height as usize);
            if !b.as_ref().is_some_and(|a| a.width == w && a.height == h) {
                *b = Some(AreaFill::new(width, height));
            }
            f(b.as_mut().expect("just made"))
        })
    }

    /// Each pixel's coverage by the polygon `pts` (pixel coordinates, any
    /// orientation; a pixel is the unit square from its corner), passed
    /// to `each(column, row, coverage)` row by row for the pixels of the
    /// polygon's bounding box whose coverage is positive. Coverage is the
    /// absolute winding-weighted area, at most 1. (The tests' reference:
    /// [`fill`](Self::fill) sweeps the same sums over the image's rows.)
    #[cfg(test)]
    pub fn cover(&mut self, pts: &[Point2<f64>], mut each: impl FnMut(usize, usize, f64)) {
        let Some([r0, r1, c0, c1]) = self.accumulate(pts) else {
            return;
        };
        let stride = self.width + 1;
        for r in r0..r1 {
            let row = &mut self.acc[r * stride..(r + 1) * stride];
            let mut s = 0.0;
            for (c, a) in row.iter_mut().enumerate().take(c1).skip(c0) {
                s += *a;
                *a = 0.0;
                let cov = s.abs().min(1.0);
                if cov > 0.0 {
                    each(c, r, cov);
                }
            }
            clear_outside(row, c0, c1);
        }
    }

    /// Add the edges of the polygon `pts` to the buffer; the rows and
    /// columns `[r0, r1, c0, c1]` of its bounding box in the image, `None`
    /// when nothing was added (too few vertices, one not finite, or the box
    /// off the image).
    fn accumulate(&mut self, pts: &[Point2<f64>]) -> Option<[usize; 4]> {
        let n = pts.len();
        if n < 3 || pts.iter().any(|p| !(p.x.is_finite() && p.y.is_finite())) {
            return None;
        }
        let (w, h) = (self.width as f64, self.height as f64);
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for p in pts {
            (x0, x1) = (x0.min(p.x), x1.max(p.x));
            (y0, y1) = (y0.min(p.y), y1.max(p.y));
        }
        if x1 <= 0.0 || y1 <= 0.0 || x0 >= w || y0 >= h {
            return None;
        }
        for i in 0..n {
            self.edge(pts[i], pts[(i + 1) % n]);
        }
        // (Truncation is the floor of these non-negative values.)
        Some([
            y0.max(0.0) as usize,
            (y1.min(h).ceil() as usize).min(self.height),
            x0.max(0.0) as usize,
            (x1.min(w).ceil() as usize).min(self.width),
        ])
    }

    /// Blend the polygon `pts` in the encoded colour `bytes` (of a linear
    /// colour, by `encoding::encode`) into the opaque image `pix` (of this
    /// buffer's size): each pixel moves towards the colour by its coverage,
    /// as [`super::Raster::splat_within`]'s specks do.
    pub fn fill(&mut self, pix: &mut Pixmap, pts: &[Point2<f64>], bytes: [u8; 3]) {
        debug_assert_eq!(
            (pix.width() as usize, pix.height() as usize),
            (self.width, self.height)
        );
        let Some([r0, r1, c0, c1]) = self.accumulate(pts) else {
            return;
        };
        let enc = bytes.map(f64::from);
        let (width, stride) = (self.width, self.width + 1);
        let data = pix.data_mut();
        for r in r0..r1 {
            let row = &mut self.acc[r * stride..(r + 1) * stride];
            let pixels = &mut data[4 * (r * width + c0)..4 * (r * width + c1)];
            let mut s = 0.0;
            for (a, px) in row[c0..c1].iter_mut().zip(pixels.chunks_exact_mut(4)) {
                s += *a;
                *a = 0.0;
                let cov = s.abs().min(1.0);
                if cov >= 1.0 - 1e-9 {
                    // old + (e − old)·cov rounds to e: |e − old| <= 255, so it
                    // is within 3·10⁻⁷ of the integer e (the sums of a fully
                    // covered pixel's pieces can miss 1 by an ulp).
                    px[..3].copy_from_slice(&bytes);
                } else if cov > 0.0 {
                    for (b, e) in px.iter_mut().zip(enc) {
                        let old = *b as f64;
                        *b = round_byte(old + (e - old) * cov);
                    }
                }
            }
            clear_outside(row, c0, c1);
        }
    }

    /// Accumulate the edge `p → q`: for each row it crosses, the signed
    /// height it spans there, split between the columns its x runs over.
    fn edge(&mut self, p: Point2<f64>, q: Point2<f64>) {
        if p.y == q.y {
            return;
        }
        let (sign, a, b) = if p.y < q.y { (1.0, p, q) } else { (-1.0, q, p) };
        let h = self.height as f64;
        let (ys, ye) = (a.y.max(0.0), b.y.min(h));
        if ys >= ye {
            return;
        }
        let slope = (b.x - a.x) / (b.y - a.y);
        let x_at = |y: f64| {
            if y == b.y {
                b.x
            } else {
                a.x + (y - a.y) * slope
            }
        };
        let mut y = ys;
        let mut x = x_at(ys);
        while y < ye {
            // y >= 0: truncation is its floor.
            let r = y as usize;
            let y_next = (r as f64 + 1.0).min(ye);
            let x_next = x_at(y_next);
            self.row_piece(r, x, x_next, sign * (y_next - y));
            (y, x) = (y_next, x_next);
        }
    }

    /// A piece of an edge within row `r`, from `x0` to `x1` (either order),
    /// of signed height `d`: its area right of it, column by column. What
    /// lies left of the image counts as a vertical edge on its left border
    /// (the same winding for every pixel), what lies right of it only
    /// beyond the last column.
    fn row_piece(&mut self, r: usize, x0: f64, x1: f64, d: f64) {
        let w = self.width as f64;
        let stride = self.width + 1;
        let row = &mut self.acc[r * stride..(r + 1) * stride];
        let (xl, xr) = if x0 <= x1 { (x0, x1) } else { (x1, x0) };
        let len = xr - xl;
        if len == 0.0 {
            let x = xl.clamp(0.0, w);
            let c = (x as usize).min(self.width);
            let inside = if c < self.width {
                c as f64 + 1.0 - x
            } else {
                0.0
            };
            row[c] += d * inside;
            if c < self.width {
                row[c + 1] += d * (1.0 - inside);
            }
            return;
        }
        // The height per unit of x (the piece is straight).
        let per = d / len;
        if xl < 0.0 {
            row[0] += per * (xr.min(0.0) - xl);
        }
        let (lo, hi) = (xl.max(0.0), xr.min(w));
        if lo >= hi {
            if xl >= w {
                row[self.width] += d;
            }
            return;
        }
        if xr > w {
            row[self.width] += per * (xr - w);
        }
        let mut c = lo as usize;
        let mut s = lo;
        while s < hi {
            let e = ((c + 1) as f64).min(hi);
            let dc = per * (e - s);
            let inside = dc * (c as f64 + 1.0 - 0.5 * (s + e));
            row[c] += inside;
            row[c + 1] += dc - inside;
            s = e;
            c += 1;
        }
    }
}

/// Zero what the edges left in `row` outside the bounding box's columns
/// `[c0, c1)`, which the sweep has zeroed: an edge's x between rows is
/// interpolated, and may round an ulp past the box, into the column before
/// `c0` or the two from `c1` on; what lies right of the image goes to the
/// last value. Nothing else is written.
fn clear_outside(row: &mut [f64], c0: usize, c1: usize) {
    if c0 > 0 {
        row[c0 - 1] = 0.0;
    }
    let last = row.len() - 1;
    row[c1..(c1 + 2).min(last)]
        .iter_mut()
        .for_each(|a| *a = 0.0);
    row[last] = 0.0;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::rng_for;
    use crate::perception::render::encoding::round_u8;
    use rand::Rng as _;

    /// The area of `poly` (any orientation) clipped to the box [x0, x1] × [y0, y1].
    fn clipped_area(poly: &[Point2<f64>], x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
        // Sutherland–Hodgman against the four half-planes, then the shoelace.
        let planes: [(usize, f64, bool); 4] =
            [(0, x0, true), (0, x1, false), (1, y0, true), (1, y1, false)];
        let mut pts = poly.to_vec();
        for (axis, v, keep_above) in planes {
            let inside = |p: &Point2<f64>| {
                if keep_above {
                    p[axis] >= v
                } else {
                    p[axis] <= v
                }
            };
            let mut out = Vec::new();
            for i in 0..pts.len() {
                let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
                if inside(&a) {
                    out.push(a);
                }
                if inside(&a) != inside(&b) {
                    let t = (v - a[axis]) / (b[axis] - a[axis]);
                    out.push(a + (b - a) * t);
                }
            }
            pts = out;
            if pts.is_empty() {
                return 0.0;
            }
        }
        let twice: f64 = (0..pts.len())
            .map(|i| {
                let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
                a.x * b.y - b.x * a.y
            })
            .sum();
        twice.abs() / 2.0
    }

    fn coverage(f: &mut AreaFill, pts: &[Point2<f64>]) -> Vec<f64> {
        let mut cov = vec![0.0; f.width * f.height];
        let w = f.width;
        f.cover(pts, |x, y, c| cov[y * w + x] = c);
        cov
    }

    /// A random convex polygon: points on an ellipse at sorted random angles.
    fn convex(rng: &mut crate::geom::Rng, spread: f64) -> Vec<Point2<f64>> {
        let (cx, cy) = (rng.random_range(-8.0..48.0), rng.random_range(-8.0..38.0));
        let (ax, ay) = (
            rng.random_range(0.01..spread),
            rng.random_range(0.01..spread),
        );
        let n = rng.random_range(3..9);
        let mut t: Vec<f64> = (0..n)
            .map(|_| rng.random_range(0.0..std::f64::consts::TAU))
            .collect();
        t.sort_by(f64::total_cmp);
        if rng.random_bool(0.5) {
            t.reverse();
        }
        t.iter()
            .map(|a| Point2::new(cx + ax * a.cos(), cy + ay * a.sin()))
            .collect()
    }

    #[test]
    fn each_pixel_is_covered_by_the_area_of_the_polygon_inside_it() {
        let (w, h) = (40, 30);
        let mut f = AreaFill::new(w, h);
        let mut rng = rng_for(3, 0);
        let mut checked = 0;
        for k in 0..600 {
            // Specks, slivers, pixel-sized and larger than the image; inside, across the borders and outside.
            let spread = [0.3, 2.0, 8.0, 60.0][k % 4];
            let poly = convex(&mut rng, spread);
            let cov = coverage(&mut f, &poly);
            for y in 0..h as usize {
                for x in 0..w as usize {
                    let want =
                        clipped_area(&poly, x as f64, x as f64 + 1.0, y as f64, y as f64 + 1.0);
                    let got = cov[y * w as usize + x];
                    assert!(
                        (got - want).abs() < 1e-9,
                        "polygon {k} {poly:?}: pixel ({x}, {y}) {got} vs {want}"
                    );
                    checked += (want > 0.0) as usize;
                }
            }
            assert!(f.acc.iter().all(|&a| a == 0.0), "the buffer is left clear");
        }
        assert!(checked > 20_000, "{checked} covered pixels checked");
    }

    #[test]
    fn edges_on_pixel_borders_and_vertical_or_horizontal_edges_cover_exactly() {
        let mut f = AreaFill::new(8, 6);
        // An axis-aligned rectangle on integer borders, one with fractional ones, and one past the left edge.
        for (x0, y0, x1, y1) in [
            (2.0, 1.0, 5.0, 4.0),
            (1.25, 0.5, 6.75, 2.2),
            (-3.0, 2.5, 0.4, 5.5),
            (7.5, -1.0, 9.0, 7.0),
        ] {
            let poly = [
                Point2::new(x0, y0),
                Point2::new(x1, y0),
                Point2::new(x1, y1),
                Point2::new(x0, y1),
            ];
            let cov = coverage(&mut f, &poly);
            for y in 0..6 {
                for x in 0..8 {
                    let ox = (x1.min(x as f64 + 1.0) - x0.max(x as f64)).max(0.0);
                    let oy = (y1.min(y as f64 + 1.0) - y0.max(y as f64)).max(0.0);
                    assert!((cov[y * 8 + x] - ox * oy).abs() < 1e-12, "({x}, {y})");
                }
            }
        }
        // Degenerate and non-finite polygons cover nothing.
        let line = [
            Point2::new(1.0, 1.0),
            Point2::new(3.0, 3.0),
            Point2::new(2.0, 2.0),
        ];
        assert!(coverage(&mut f, &line).iter().all(|&c| c.abs() < 1e-12));
        let bad = [
            Point2::new(1.0, 1.0),
            Point2::new(f64::NAN, 3.0),
            Point2::new(2.0, 5.0),
        ];
        assert!(coverage(&mut f, &bad).iter().all(|&c| c == 0.0));
    }

    #[test]
    fn the_reused_buffer_follows_the_image_size_and_is_left_clear() {
        let tri = [
            Point2::new(0.5, 0.5),
            Point2::new(3.5, 0.5),
            Point2::new(0.5, 3.5),
        ];
        for (w, h) in [(8, 6), (8, 6), (4, 4), (40, 30)] {
            let (cov, clear) = AreaFill::reused(w, h, |f| {
                assert_eq!((f.width, f.height), (w as usize, h as usize));
                let cov = coverage(f, &tri);
                (cov, f.acc.iter().all(|&a| a == 0.0))
            });
            assert!(clear);
            assert!((cov.iter().sum::<f64>() - 4.5).abs() < 1e-12, "{w} x {h}");
        }
    }

    #[test]
    fn rounding_a_blend_is_round_u8() {
        let mut rng = rng_for(5, 0);
        let mut vals: Vec<f64> = (0..=2550).map(|k| k as f64 / 10.0).collect();
        vals.extend([0.49999999999999994, 254.49999999999997, 255.0, 0.0]);
        // Every half and power of two, and their neighbours a few ulps away.
        let marks = (0..=510)
            .map(|k| k as f64 / 2.0)
            .chain((-60..8).map(|j| 2f64.powi(j)));
        for m in marks.collect::<Vec<f64>>() {
            let mut up = m;
            let mut down = m;
            for _ in 0..4 {
                up = f64::from_bits(up.to_bits() + 1);
                down = if down > 0.0 {
                    f64::from_bits(down.to_bits() - 1)
                } else {
                    0.0
                };
                vals.extend([m, up, down]);
            }
        }
        vals.retain(|v| (0.0..=255.0).contains(v));
        vals.extend((0..200_000).map(|_| rng.random_range(0.0..=255.0)));
        for v in vals {
            assert_eq!(round_byte(v), round_u8(v), "{v:e}");
        }
    }

    #[test]
    fn filling_moves_each_pixel_towards_the_colour_by_its_coverage() {
        let mut pix = Pixmap::new(8, 6).expect("an image");
        pix.fill(tiny_skia::Color::BLACK);
        let mut f = AreaFill::new(8, 6);
        let quad = [
            Point2::new(1.0, 1.0),
            Point2::new(3.5, 1.0),
            Point2::new(3.5, 3.0),
            Point2::new(1.0, 3.0),
        ];
        f.fill(&mut pix, &quad, [255, 0, 255]);
        let px = |x: usize, y: usize| &pix.data()[4 * (y * 8 + x)..4 * (y * 8 + x) + 4];
        assert_eq!(px(1, 1), [255, 0, 255, 255]);
        assert_eq!(px(3, 2), [128, 0, 128, 255], "half covered: half way");
        assert_eq!(px(4, 2), [0, 0, 0, 255]);
        assert_eq!(px(0, 0), [0, 0, 0, 255]);
    }

    #[test]
    fn filling_blends_each_pixel_by_the_coverage_and_leaves_the_buffer_clear() {
        use crate::perception::render::encoding::round_u8;
        let (w, h) = (40usize, 30usize);
        let (mut f, mut reference) = (AreaFill::new(40, 30), AreaFill::new(40, 30));
        let mut rng = rng_for(9, 0);
        let mut pix = Pixmap::new(40, 30).expect("an image");
        for px in pix.data_mut().chunks_exact_mut(4) {
            px.copy_from_slice(&[rng.random(), rng.random(), rng.random(), 255]);
        }
        let (mut partial, mut full) = (0, 0);
        for k in 0..400 {
            let poly = convex(&mut rng, [0.3, 2.0, 8.0, 60.0][k % 4]);
            let bytes: [u8; 3] = [rng.random(), rng.random(), rng.random()];
            let before = pix.data().to_vec();
            let cov = coverage(&mut reference, &poly);
            f.fill(&mut pix, &poly, bytes);
            for i in 0..w * h {
                let (old, new) = (&before[4 * i..4 * i + 4], &pix.data()[4 * i..4 * i + 4]);
                let c = cov[i];
                let want: Vec<u8> = if c >= 1.0 - 1e-9 {
                    full += 1;
                    bytes.to_vec()
                } else if c > 0.0 {
                    partial += 1;
                    (0..3)
                        .map(|j| {
                            let o = old[j] as f64;
                            round_u8(o + (bytes[j] as f64 - o) * c)
                        })
                        .collect()
                } else {
                    old[..3].to_vec()
                };
                assert_eq!(&new[..3], &want[..], "polygon {k}, pixel {i}, coverage {c}");
                assert_eq!(new[3], 255);
            }
        }
        assert!(
            partial > 1000 && full > 1000,
            "{partial} partial, {full} full"
        );
        assert!(f.acc.iter().all(|&a| a == 0.0), "the buffer is left clear");
        // Vertices on pixel borders, where an interpolated x may round past
        // the bounding box: still nothing left behind.
        for k in 0..2000 {
            let poly: Vec<Point2<f64>> = convex(&mut rng, [2.0, 8.0, 60.0][k % 3])
                .iter()
                .map(|p| Point2::new((p.x * 2.0).round() / 2.0, p.y.round()))
                .collect();
            f.fill(&mut pix, &poly, [9, 99, 199]);
            let left = f.acc.iter().filter(|&&a| a != 0.0).count();
            assert_eq!(left, 0, "polygon {k}: {poly:?}");
        }
    }
}
