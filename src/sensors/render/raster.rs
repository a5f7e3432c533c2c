//! Rasterising a scene: near-plane clipping, projection and filling with
//! `tiny-skia`, the painter's order, and the 8-bit colour encoding.

use nalgebra::{Point3, Vector3};
use tiny_skia::{
    Color, FillRule, GradientStop, LinearGradient, Paint, Path, PathBuilder, Pixmap, Point, Rect,
    Shader, SpreadMode, Transform,
};

use super::{CameraPose, Fog, Lights, PinholeCamera, Polygon};

/// Linear [0, ∞) to an 8-bit sRGB-ish value (gamma 2.2, clipped: bright glare saturates).
pub fn encode(v: f64) -> u8 {
    (v.clamp(0.0, 1.0).powf(1.0 / 2.2) * 255.0).round() as u8
}

/// A linear RGB colour with opacity `alpha`, encoded.
pub fn colour(c: [f64; 3], alpha: f64) -> Color {
    Color::from_rgba8(
        encode(c[0]),
        encode(c[1]),
        encode(c[2]),
        (alpha.clamp(0.0, 1.0) * 255.0).round() as u8,
    )
}

/// Clip a polygon (camera frame) to z ≥ `near` (Sutherland–Hodgman).
fn clip_near(poly: &[Vector3<f64>], near: f64) -> Vec<Vector3<f64>> {
    let mut out = Vec::with_capacity(poly.len() + 2);
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        let (ia, ib) = (a.z >= near, b.z >= near);
        if ia {
            out.push(a);
        }
        if ia != ib {
            let t = (near - a.z) / (b.z - a.z);
            out.push(a + (b - a) * t);
        }
    }
    out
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
    let cam: Vec<Vector3<f64>> = vertices.iter().map(|v| pose.to_camera(v)).collect();
    if cam.iter().all(|c| c.z < near) {
        return None;
    }
    let pts: Vec<_> = clip_near(&cam, near)
        .iter()
        .filter_map(|c| camera.project_camera(c))
        .collect();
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
    let mut pb = PathBuilder::new();
    pb.move_to(pts[0].x as f32, pts[0].y as f32);
    for p in &pts[1..] {
        pb.line_to(p.x as f32, p.y as f32);
    }
    pb.close();
    pb.finish()
}

/// Fill a projected polygon in the flat colour `c`.
fn fill_path(pix: &mut Pixmap, path: &Path, c: [f64; 3], anti_alias: bool) {
    let mut paint = Paint::default();
    paint.set_color(colour(c, 1.0));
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
    let lit = lights.shade(&p.material, &c, &p.normal(), &pose.centre);
    fog.apply(lit, (pose.centre - c).norm())
}

/// Draw polygons in the order given (coplanar layers: fields, runway, paint),
/// each shaded at its centre and anti-aliased. Polygons facing away from the
/// camera are skipped.
#[allow(clippy::too_many_arguments)]
pub fn draw<'a>(
    pix: &mut Pixmap,
    camera: &PinholeCamera,
    pose: &CameraPose,
    polygons: impl IntoIterator<Item = &'a Polygon>,
    lights: &dyn Lights,
    fog: &Fog,
    near: f64,
) {
    for p in polygons {
        let Some(v0) = p.vertices.first() else {
            continue;
        };
        if p.normal().dot(&(pose.centre - v0)) < 0.0 {
            continue;
        }
        if let Some(path) = project_polygon(camera, pose, &p.vertices, near) {
            fill_path(pix, &path, shaded(p, pose, lights, fog), true);
        }
    }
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
    near: f64,
) {
    let mut order: Vec<(f64, &Polygon)> = polygons
        .into_iter()
        .map(|p| ((pose.centre - p.centre()).norm_squared(), p))
        .collect();
    order.sort_by(|a, b| b.0.total_cmp(&a.0));
    draw(
        pix,
        camera,
        pose,
        order.into_iter().map(|(_, p)| p),
        lights,
        fog,
        near,
    );
}

/// Fill the top `rows` rows with a vertical gradient from `top` to `bottom`
/// (reached at the image's last row).
pub fn fill_rows(pix: &mut Pixmap, rows: f32, top: [f64; 3], bottom: [f64; 3]) {
    let (w, h) = (pix.width() as f32, pix.height() as f32);
    let paint = Paint {
        shader: LinearGradient::new(
            Point::from_xy(0.0, 0.0),
            Point::from_xy(0.0, h),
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
