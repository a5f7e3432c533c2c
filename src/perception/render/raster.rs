//! Rasterising a scene: near-plane clipping, projection and filling with
//! `tiny-skia` (or by exact area, [`super::area`]) and the painter's order.

use nalgebra::{Point2, Point3, Vector3};
use tiny_skia::{
    Color, FillRule, GradientStop, LinearGradient, Paint, Path, PathBuilder, Pixmap, Point, Rect,
    Shader, SpreadMode, Transform,
};

use super::area::AreaFill;
use super::encoding::{colour, encode, round_u8};
use super::{CameraPose, Fog, Lights, PinholeCamera, Polygon};

/// Polygons of up to this many vertices are clipped and projected in stack buffers.
const STACK: usize = 8;

/// Clip a polygon (camera frame) to z ≥ `near` (Sutherland–Hodgman) into
/// `out` (at least twice the polygon's length); returns how many it wrote.
fn clip_near(poly: &[Vector3<f64>], near: f64, out: &mut [Vector3<f64>]) -> usize {
    let mut k = 0;
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        let (ia, ib) = (a.z >= near, b.z >= near);
        if ia {
            out[k] = a;
            k += 1;
        }
        if ia != ib {
            let t = (near - a.z) / (b.z - a.z);
            out[k] = a + (b - a) * t;
            k += 1;
        }
    }
    k
}

/// Clip and project a polygon into a path in pixel coordinates (`None`
/// when it is out of view). `near` is the clipping plane (m in front of the
/// camera).
pub fn project_polygon(
    camera: &PinholeCamera,
    pose: &CameraPose,
    vertices: &[Point3<f64>],
    near: f64,
) -> Option<Path> {
    with_pixels(camera, pose, vertices, near, |pts| {
        let mut pb = PathBuilder::new();
        pb.move_to(pts[0].x as f32, pts[0].y as f32);
        for p in &pts[1..] {
            pb.line_to(p.x as f32, p.y as f32);
        }
        pb.close();
        pb.finish()
    })
    .flatten()
}

/// Clip and project a polygon, and give its pixels (at least three, their
/// bounding box meeting the image) to `then`; `None` when it is out of view.
fn with_pixels<R>(
    camera: &PinholeCamera,
    pose: &CameraPose,
    vertices: &[Point3<f64>],
    near: f64,
    then: impl FnOnce(&[Point2<f64>]) -> R,
) -> Option<R> {
    let n = vertices.len();
    // The camera-frame vertices (n), the clipped ones (at most 2n) and their
    // pixels (at most 2n): on the stack for small polygons.
    let (mut stack, mut heap);
    let (space, pixels): (&mut [Vector3<f64>], &mut [Point2<f64>]) = if n <= STACK {
        stack = ([Vector3::zeros(); 3 * STACK], [Point2::origin(); 2 * STACK]);
        (&mut stack.0[..3 * n], &mut stack.1[..2 * n])
    } else {
        heap = (vec![Vector3::zeros(); 3 * n], vec![Point2::origin(); 2 * n]);
        (&mut heap.0[..], &mut heap.1[..])
    };
    let (cam, clipped) = space.split_at_mut(n);
    for (c, v) in cam.iter_mut().zip(vertices) {
        *c = pose.to_camera(v);
    }
    if cam.iter().all(|c| c.z < near) {
        return None;
    }
    let k = clip_near(cam, near, clipped);
    let mut m = 0;
    for c in &clipped[..k] {
        if let Some(p) = camera.project_camera(c) {
            pixels[m] = p;
            m += 1;
        }
    }
    let pts = &pixels[..m];
    if pts.len() < 3 {
        return None;
    }
    let (w, h) = (camera.width as f64, camera.height as f64);
    let (x0, x1) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.x), b.max(p.x))
        });
    let (y0, y1) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.y), b.max(p.y))
        });
    if x1 < 0.0 || y1 < 0.0 || x0 > w || y0 > h {
        return None;
    }
    Some(then(pts))
}

/// Fill a projected polygon in the flat linear colour `c`.
fn fill_path(pix: &mut Pixmap, path: &Path, c: [f64; 3], anti_alias: bool) {
    fill_path_bytes(pix, path, c.map(encode), anti_alias);
}

/// Fill a projected polygon in the flat encoded colour `bytes`.
fn fill_path_bytes(pix: &mut Pixmap, path: &Path, bytes: [u8; 3], anti_alias: bool) {
    let mut paint = Paint::default();
    paint.set_color(Color::from_rgba8(bytes[0], bytes[1], bytes[2], 255));
    paint.anti_alias = anti_alias;
    pix.fill_path(path, &paint, FillRule::Winding, Transform::identity(), None);
}

/// Clip, project and fill a polygon in a flat colour `c` (skipped when out of
/// view). `near` is the clipping plane (m); the runway scene uses 0.5 m.
#[allow(clippy::too_many_arguments)]
pub fn fill_polygon(
    pix: &mut Pixmap,
    camera: &PinholeCamera,
    pose: &CameraPose,
    vertices: &[Point3<f64>],
    c: [f64; 3],
    anti_alias: bool,
    near: f64,
) {
    if let Some(path) = project_polygon(camera, pose, vertices, near) {
        fill_path(pix, &path, c, anti_alias);
    }
}

/// The colour of a polygon: shaded at its centre, then fogged by its distance.
fn shaded(p: &Polygon, pose: &CameraPose, lights: &dyn Lights, fog: &Fog) -> [f64; 3] {
    let c = p.centre();
    let lit = lights.shade(p.material(), &c, &p.normal(), &pose.centre);
    fog.apply(lit, (pose.centre - c).norm())
}

/// How [`draw`] rasterises: the near clipping plane, and which polygons are
/// splatted instead of filled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Raster {
    /// The clipping plane (m in front of the camera).
    pub near: f64,
    /// Splat a polygon whose projection is at most this many pixels across in
    /// one direction (0: fill every polygon). Its colour is blended into the
    /// pixels its bounding box spans along the other direction (one pixel
    /// for a speck, a row for a horizontal sliver, a column for a vertical
    /// one), each with the polygon's area over that span as the opacity:
    /// the coverage it has, up to which of the (at most two) rows or columns
    /// across it the coverage lands, for a fraction of the cost of filling
    /// (far fields near the horizon, distant markings). Filling would lose
    /// thin horizontal slivers: tiny-skia's anti-aliasing samples 4
    /// sub-scanlines per pixel row, and a sliver between them gets nothing.
    pub splat_within: f64,
    /// Fill by each pixel's exact covered area (the signed-area fill of `render::area`)
    /// instead of `tiny-skia`'s supersampled anti-aliasing (then nothing is
    /// splatted). The image must be opaque.
    pub exact_area: bool,
}

impl Raster {
    /// Clip at `near` and fill every polygon with `tiny-skia`.
    pub const fn clipped(near: f64) -> Raster {
        Raster {
            near,
            splat_within: 0.0,
            exact_area: false,
        }
    }

    /// Clip at `near` and fill every polygon by its exact covered area.
    pub const fn exact(near: f64) -> Raster {
        Raster {
            near,
            splat_within: 0.0,
            exact_area: true,
        }
    }
}

/// Draw polygons in the order given (coplanar layers: fields, runway, paint),
/// each shaded at its centre and anti-aliased (or splatted, see [`Raster`]).
/// Polygons facing away from the camera are skipped.
#[allow(clippy::too_many_arguments)]
pub fn draw<'a>(
    pix: &mut Pixmap,
    camera: &PinholeCamera,
    pose: &CameraPose,
    polygons: impl IntoIterator<Item = &'a Polygon>,
    lights: &dyn Lights,
    fog: &Fog,
    raster: Raster,
) {
    let front = (polygons.into_iter())
        .filter(|p| faces(p, pose))
        .map(|p| (p, None));
    draw_front(pix, camera, pose, front, lights, fog, raster);
}

/// The colour [`draw`] fills each of `polygons` with wherever the camera
/// is (encoded), when it does not depend on the camera: `lights` shade its material
/// alike from every eye and `fog` is none (at an infinite distance, a
/// colour keeps all of itself at any depth: `c · 1 + f · 0`, which encodes
/// to the same bytes). `None` for the others.
pub fn fixed_colours(polygons: &[Polygon], lights: &dyn Lights, fog: &Fog) -> Vec<Option<[u8; 3]>> {
    let no_fog = fog.distance == f64::INFINITY && fog.colour.iter().all(|c| c.is_finite());
    (polygons.iter())
        .map(|p| {
            let fixed = no_fog && !p.vertices().is_empty() && lights.eye_independent(p.material());
            fixed.then(|| {
                // Any eye will do; one off the surface, so nothing degenerates.
                let c = p.centre();
                let eye = c + p.normal();
                let lit = lights.shade(p.material(), &c, &p.normal(), &eye);
                fog.apply(lit, (eye - c).norm()).map(encode)
            })
        })
        .collect()
}

/// [`draw`] with some polygons' colours given (from [`fixed_colours`], for
/// the same lights and fog): the same image, those polygons not shaded again.
#[allow(clippy::too_many_arguments)]
pub fn draw_with_colours<'a>(
    pix: &mut Pixmap,
    camera: &PinholeCamera,
    pose: &CameraPose,
    polygons: impl IntoIterator<Item = (&'a Polygon, Option<[u8; 3]>)>,
    lights: &dyn Lights,
    fog: &Fog,
    raster: Raster,
) {
    let front = (polygons.into_iter()).filter(|(p, _)| faces(p, pose));
    draw_front(pix, camera, pose, front, lights, fog, raster);
}

/// Whether `p` may face the camera at `pose`: not turned away (a polygon
/// without vertices does not; a not-a-number normal does, and projects to nothing).
fn faces(p: &Polygon, pose: &CameraPose) -> bool {
    p.vertices().first().is_some_and(|v0| {
        let d = p.normal().dot(&(pose.centre - v0));
        d >= 0.0 || d.is_nan()
    })
}

/// [`draw`] for polygons that all face the camera, each with its encoded
/// colour when it is known ([`draw_with_colours`]).
#[allow(clippy::too_many_arguments)]
fn draw_front<'a>(
    pix: &mut Pixmap,
    camera: &PinholeCamera,
    pose: &CameraPose,
    polygons: impl IntoIterator<Item = (&'a Polygon, Option<[u8; 3]>)>,
    lights: &dyn Lights,
    fog: &Fog,
    raster: Raster,
) {
    if raster.exact_area {
        let sides = Sides::of(camera);
        AreaFill::reused(pix.width(), pix.height(), |area| {
            for (p, known) in polygons {
                if out_of_view(&sides, pose, p, raster.near) {
                    continue;
                }
                with_pixels(camera, pose, p.vertices(), raster.near, |pts| {
                    let c = known.unwrap_or_else(|| shaded(p, pose, lights, fog).map(encode));
                    area.fill(pix, pts, c);
                });
            }
        });
        return;
    }
    let sides = Sides::of(camera);
    for (p, known) in polygons {
        if out_of_view(&sides, pose, p, raster.near) {
            continue;
        }
        if let Some(path) = project_polygon(camera, pose, p.vertices(), raster.near) {
            let c = known.unwrap_or_else(|| shaded(p, pose, lights, fog).map(encode));
            if !splat(pix, &path, c, raster.splat_within) {
                fill_path_bytes(pix, &path, c, true);
            }
        }
    }
}

/// The planes through the eye and the image's four sides, in camera
/// coordinates: side `i` is `f·a + k_i·z = 0` (a = x for the left and
/// right, y for the top and bottom), outside where `OUTER_i · (f·a + k_i·z)`
/// is positive; `norm_i` is the length of its normal `(f, k_i)`.
struct Sides {
    focal: f64,
    k: [f64; 4],
    norm: [f64; 4],
}

/// The outer side of each of [`Sides`]' planes: left, right, top, bottom.
const OUTER: [f64; 4] = [-1.0, 1.0, -1.0, 1.0];

impl Sides {
    /// The sides of `camera`'s image (u = cx + f·x/z < 0 ⇔ f·x + cx·z < 0 for z > 0).
    fn of(camera: &PinholeCamera) -> Sides {
        let f = camera.focal;
        let (cx, cy) = camera.principal();
        let (w, h) = (camera.width as f64, camera.height as f64);
        let k = [cx, cx - w, cy, cy - h];
        Sides {
            focal: f,
            k,
            norm: k.map(|k| f.hypot(k)),
        }
    }
}

/// Whether `p` lies wholly outside the view of a camera at `pose` (of
/// image `sides`), by a margin: the ball around its centre through its
/// vertices is behind the clipping plane at `near`, or beyond the plane
/// through the eye and one of the image's sides. Then [`with_pixels`] gives
/// `None` for it (every vertex in front of the clipping plane or clipped to
/// it projects beyond that side), so leaving it out draws the same image,
/// for the cost of one point's transform instead of every vertex's. A
/// not-a-number anywhere leaves it in.
fn out_of_view(sides: &Sides, pose: &CameraPose, p: &Polygon, near: f64) -> bool {
    let c = pose.to_camera(&p.centre());
    // Far above the rounding of the transforms and the clipping (metres).
    let r = p.radius() * (1.0 + 1e-9) + 1e-6;
    if c.z + r < near {
        return true;
    }
    let a = [c.x, c.x, c.y, c.y];
    (0..4).any(|i| OUTER[i] * (sides.focal * a[i] + sides.k[i] * c.z) > r * sides.norm[i])
}

/// The area (px²) of a closed polygonal path (shoelace).
fn path_area(path: &Path) -> f64 {
    let pts = path.points();
    let n = pts.len();
    let twice: f64 = (0..n)
        .map(|i| {
            let (a, b) = (pts[i], pts[(i + 1) % n]);
            a.x as f64 * b.y as f64 - b.x as f64 * a.y as f64
        })
        .sum();
    twice.abs() / 2.0
}

/// Splat `path` in the encoded colour `c` when it is at most `within` px across in one
/// direction (see [`Raster::splat_within`]); `false` when it must be filled.
/// Splats only into opaque pixels (an image that has been filled first).
fn splat(pix: &mut Pixmap, path: &Path, c: [u8; 3], within: f64) -> bool {
    let b = path.bounds();
    let (l, t, r, btm) = (
        b.left() as f64,
        b.top() as f64,
        b.right() as f64,
        b.bottom() as f64,
    );
    let (w, h) = (r - l, btm - t);
    if w.min(h) > within {
        return false;
    }
    let area = path_area(path);
    let enc = c.map(f64::from);
    let (iw, ih) = (pix.width() as i64, pix.height() as i64);
    // The span along the long side, and the fixed row or column across it.
    let (lo, hi, across, horizontal) = if w >= h {
        (l, r, ((t + btm) / 2.0).floor() as i64, true)
    } else {
        (t, btm, ((l + r) / 2.0).floor() as i64, false)
    };
    if across < 0 || across >= if horizontal { ih } else { iw } {
        return true;
    }
    let len = (hi - lo).max(1e-9);
    let stride = pix.width() as usize;
    let data = pix.data_mut();
    let first = lo.floor().max(0.0) as i64;
    let last = (hi.ceil() as i64).min(if horizontal { iw } else { ih });
    for k in first..last {
        // The span's length inside pixel k, times the polygon's area per unit of span.
        let overlap = (hi.min(k as f64 + 1.0) - lo.max(k as f64)).max(0.0);
        let a = if hi - lo < 1e-9 {
            area
        } else {
            area * overlap / len
        }
        .clamp(0.0, 1.0);
        let (u, v) = if horizontal { (k, across) } else { (across, k) };
        let i = 4 * (v as usize * stride + u as usize);
        let px = &mut data[i..i + 4];
        if px[3] != 255 {
            continue;
        }
        for (b, e) in px.iter_mut().zip(enc) {
            let old = *b as f64;
            *b = round_u8(old + (e - old) * a);
        }
    }
    true
}

/// Draw polygons far to near (the painter's algorithm, by centre distance),
/// for objects standing in the scene.
#[allow(clippy::too_many_arguments)]
pub fn draw_sorted<'a>(
    pix: &mut Pixmap,
    camera: &PinholeCamera,
    pose: &CameraPose,
    polygons: impl IntoIterator<Item = &'a Polygon>,
    lights: &dyn Lights,
    fog: &Fog,
    raster: Raster,
) {
    // Back faces are left out before the (stable) sort: the same order
    // for the others, and half the polygons of a closed object to sort.
    let mut order: Vec<(f64, &Polygon)> = polygons
        .into_iter()
        .filter(|p| faces(p, pose))
        .map(|p| ((pose.centre - p.centre()).norm_squared(), p))
        .collect();
    order.sort_by(|a, b| b.0.total_cmp(&a.0));
    draw_front(
        pix,
        camera,
        pose,
        order.into_iter().map(|(_, p)| (p, None)),
        lights,
        fog,
        raster,
    );
}

/// Fill the top `rows` rows with a vertical gradient from `top` at row
/// `span.0` to `bottom` at row `span.1` (a whole image: 0 and its height; a
/// window: the whole image's rows in the window's coordinates).
pub fn fill_rows(pix: &mut Pixmap, rows: f32, top: [f64; 3], bottom: [f64; 3], span: (f32, f32)) {
    let w = pix.width() as f32;
    let paint = Paint {
        shader: LinearGradient::new(
            Point::from_xy(0.0, span.0),
            Point::from_xy(0.0, span.1),
            vec![
                GradientStop::new(0.0, colour(top, 1.0)),
                GradientStop::new(1.0, colour(bottom, 1.0)),
            ],
            SpreadMode::Pad,
            Transform::identity(),
        )
        .unwrap_or(Shader::SolidColor(colour(bottom, 1.0))),
        ..Paint::default()
    };
    if let Some(r) = Rect::from_xywh(0.0, 0.0, w, rows) {
        pix.fill_rect(r, &paint, Transform::identity(), None);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(x: f32, y: f32, w: f32, h: f32) -> Path {
        let mut pb = PathBuilder::new();
        pb.move_to(x, y);
        pb.line_to(x + w, y);
        pb.line_to(x + w, y + h);
        pb.line_to(x, y + h);
        pb.close();
        pb.finish().expect("a valid path")
    }

    fn black() -> Pixmap {
        let mut p = Pixmap::new(32, 16).expect("an image");
        p.fill(Color::BLACK);
        p
    }

    fn red_sum(p: &Pixmap) -> i64 {
        p.data().chunks_exact(4).map(|c| c[0] as i64).sum()
    }

    #[test]
    fn the_area_of_a_path_is_its_shoelace_area() {
        assert!((path_area(&rect(1.0, 2.0, 3.0, 2.0)) - 6.0).abs() < 1e-9);
        assert!((path_area(&rect(5.0, 5.0, 0.6, 0.5)) - 0.3).abs() < 1e-6);
    }

    #[test]
    fn a_splatted_speck_adds_about_what_filling_it_adds() {
        for (x, y) in [(10.2, 7.3), (3.6, 3.1), (20.0, 5.5)] {
            let path = rect(x, y, 0.6, 0.5);
            let (mut filled, mut splatted) = (black(), black());
            fill_path(&mut filled, &path, [1.0; 3], true);
            assert!(splat(&mut splatted, &path, [255; 3], 1.0));
            // 0.3 px² of white: 0.3 · 255 ≈ 77 in total, anti-aliased or splatted.
            let (f, s) = (red_sum(&filled), red_sum(&splatted));
            assert!(
                (s - 77).abs() <= 1 && (f - s).abs() <= 30,
                "filled {f}, splatted {s}"
            );
            // It lands in the row under the polygon's centre, in the pixels it spans.
            let v = (y + 0.25) as usize;
            let lit: Vec<usize> = (0..32 * 16)
                .filter(|&i| splatted.data()[4 * i] > 0)
                .collect();
            assert!(lit
                .iter()
                .all(|&i| i / 32 == v && (x as usize..=(x + 0.6) as usize).contains(&(i % 32))));
        }
        // Off the image: nothing happens.
        let mut p = black();
        assert!(splat(&mut p, &rect(40.0, 3.0, 0.5, 0.5), [255; 3], 1.0));
        assert_eq!(red_sum(&p), 0);
    }

    #[test]
    fn a_splatted_sliver_spreads_over_the_pixels_it_spans() {
        // 6.5 × 0.1 px, horizontal and vertical: 0.65 px² over the 7 pixels it spans.
        for (w, h) in [(6.5, 0.1), (0.1, 6.5)] {
            let path = rect(4.25, 4.45, w, h);
            let (mut filled, mut splatted) = (black(), black());
            fill_path(&mut filled, &path, [1.0; 3], true);
            assert!(splat(&mut splatted, &path, [255; 3], 1.0));
            let lit = |p: &Pixmap| p.data().chunks_exact(4).filter(|c| c[0] > 0).count();
            let (f, s) = (red_sum(&filled), red_sum(&splatted));
            assert!((s - 166).abs() <= 4, "splatted {s}");
            assert_eq!(lit(&splatted), 7, "{w} × {h}");
            // tiny-skia's anti-aliasing samples 4 sub-scanlines per pixel
            // row: a 0.1 px horizontal sliver falls between them and is lost.
            assert!(f < s, "filled {f}");
        }
        // Wider than the limit both ways: filled, not splatted.
        assert!(!splat(
            &mut black(),
            &rect(1.0, 1.0, 2.0, 2.0),
            [255; 3],
            1.0
        ));
        assert!(!splat(
            &mut black(),
            &rect(1.0, 1.0, 0.5, 0.5),
            [255; 3],
            0.0
        ));
    }

    #[test]
    fn a_polygon_left_out_of_view_projects_to_nothing() {
        use rand::Rng;
        let mut rng = crate::geom::rng_for(13, 0);
        let cameras = [PinholeCamera::new(40, 30, 31.25), PinholeCamera::default()];
        let (mut left_out, mut drawn) = (0, 0);
        for k in 0..20_000 {
            let camera =
                cameras[k % 2].window((rng.random_range(-5..5), rng.random_range(-5..5)), 40, 30);
            let pose = CameraPose::from_attitude(
                Point3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    0.0,
                ),
                rng.random_range(-3.2..3.2),
                rng.random_range(-0.5..0.5),
            );
            let corner = Point3::new(
                rng.random_range(-6.0..6.0),
                rng.random_range(-6.0..6.0),
                rng.random_range(-3.0..3.0),
            );
            let side = |rng: &mut crate::geom::Rng| {
                Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                ) * [0.05, 1.0, 4.0][k % 3]
            };
            let (u, v) = (side(&mut rng), side(&mut rng));
            let p = Polygon::parallelogram(corner, u, v, super::super::Material::matte([0.5; 3]));
            let near = [0.05, 0.5][k % 2];
            if out_of_view(&Sides::of(&camera), &pose, &p, near) {
                left_out += 1;
                assert!(
                    with_pixels(&camera, &pose, p.vertices(), near, |_| ()).is_none(),
                    "{k}"
                );
            } else if with_pixels(&camera, &pose, p.vertices(), near, |_| ()).is_some() {
                drawn += 1;
            }
        }
        // Most of a room around a camera lies outside a narrow view.
        assert!(
            left_out > 10_000 && drawn > 1_000,
            "{left_out} left out, {drawn} drawn"
        );
    }
}
