//! The DroneRace lab in the quadrotor's world frame (x, y on the floor plan,
//! z up, the course's origin): a 5 m × 9 m × 3 m room with a tiled floor,
//! panelled walls in varied colours, posters, ceiling lamps, and the four
//! gates of [`Course::lab`] on their legs, each frame in its own colour.

use nalgebra::{Point3, Vector3};

use crate::agents::Course;
use crate::geom::{mix, Obstacle};
use crate::perception::render::{Material, Polygon};

/// The floor's height (m).
pub const FLOOR: f64 = -1.6;
/// The ceiling's height (m).
pub const CEILING: f64 = 1.4;
/// The room's extent in x (m).
pub const ROOM_X: [f64; 2] = [-2.5, 2.5];
/// The room's extent in y (m).
pub const ROOM_Y: [f64; 2] = [-1.5, 7.5];
/// Half the gates' opening (m).
pub const GATE_INNER: f64 = 0.5;
/// The gates' bar thickness (m).
pub const GATE_BAR: f64 = 0.05;

/// The gate frames' colours, in course order (red, green, blue, orange), then repeating.
const GATE_COLOURS: [[f64; 3]; 4] = [
    [0.75, 0.08, 0.06],
    [0.08, 0.60, 0.12],
    [0.07, 0.15, 0.75],
    [0.85, 0.45, 0.05],
];

/// Wall panel colours: muted paints, picked per panel by a hash.
const PAINTS: [[f64; 3]; 6] = [
    [0.62, 0.60, 0.55],
    [0.45, 0.52, 0.60],
    [0.60, 0.48, 0.40],
    [0.38, 0.45, 0.38],
    [0.70, 0.68, 0.62],
    [0.50, 0.42, 0.52],
];

/// The lab: the room's surfaces (drawn first, in order) and the objects
/// standing in it (drawn far to near), with the lamps that light it.
pub struct LabScene {
    /// Floor, walls, ceiling, posters and lamp panels.
    pub room: Vec<Polygon>,
    /// The gates' frames and legs.
    pub objects: Vec<Polygon>,
    /// Positions of the ceiling lamps (point lights).
    pub lamps: Vec<Point3<f64>>,
}

/// Deterministic hash of two integers to [0, 1).
fn hash01(a: i64, b: i64) -> f64 {
    (mix(a as u64 ^ 0x1ab_5eed, b as u64) >> 11) as f64 / (1u64 << 53) as f64
}

/// The six outward faces of a box (its own axes yawed about z).
pub fn box_faces(b: &Obstacle, material: Material) -> Vec<Polygon> {
    let (s, c) = b.yaw.sin_cos();
    let a1 = Vector3::new(c, s, 0.0) * b.half[0];
    let a2 = Vector3::new(-s, c, 0.0) * b.half[1];
    let a3 = Vector3::z() * b.half[2];
    let o = Point3::from(b.centre);
    let f = |corner: Point3<f64>, u: Vector3<f64>, v: Vector3<f64>| {
        Polygon::parallelogram(corner, u * 2.0, v * 2.0, material)
    };
    vec![
        f(o + a1 - a2 - a3, a2, a3),
        f(o - a1 - a2 - a3, a3, a2),
        f(o - a1 + a2 - a3, a3, a1),
        f(o - a1 - a2 - a3, a1, a3),
        f(o - a1 - a2 + a3, a1, a2),
        f(o - a1 - a2 - a3, a2, a1),
    ]
}

/// A wall or floor tiled in 1 m panels: `corner + i·u + j·v`, coloured by `paint(i, j)`.
fn tiled(
    corner: Point3<f64>,
    u: Vector3<f64>,
    v: Vector3<f64>,
    (nu, nv): (usize, usize),
    paint: impl Fn(i64, i64) -> Material,
) -> Vec<Polygon> {
    let (du, dv) = (u / nu as f64, v / nv as f64);
    let mut out = Vec::with_capacity(nu * nv);
    for i in 0..nu {
        for j in 0..nv {
            let p = corner + du * i as f64 + dv * j as f64;
            out.push(Polygon::parallelogram(p, du, dv, paint(i as i64, j as i64)));
        }
    }
    out
}

impl LabScene {
    /// The lab around a gate course.
    pub fn new(course: &Course) -> LabScene {
        let mut room = room_shell();
        room.extend(posters());
        let lamps = lamps();
        room.extend(lamps.iter().map(lamp_panel));
        LabScene {
            room,
            objects: gates(course),
            lamps,
        }
    }
}

/// The paint of wall `seed`'s panel `(i, j)`: one of [`PAINTS`], shaded, by a hash.
fn wall_paint(seed: i64) -> impl Fn(i64, i64) -> Material {
    move |i: i64, j: i64| {
        let k = (hash01(seed * 97 + i, j) * PAINTS.len() as f64) as usize;
        let shade = 0.9 + 0.2 * hash01(i, seed * 31 + j);
        Material::matte(PAINTS[k].map(|c| c * shade))
    }
}

/// The room's floor, ceiling and four walls in 1 m panels, normals inwards.
fn room_shell() -> Vec<Polygon> {
    let [x0, x1] = ROOM_X;
    let [y0, y1] = ROOM_Y;
    let (w, d, h) = (x1 - x0, y1 - y0, CEILING - FLOOR);
    let (nw, nd, nh) = (w.round() as usize, d.round() as usize, h.round() as usize);
    let mut room = Vec::new();
    // Floor: a checker of two greys with some variation per tile.
    room.extend(tiled(
        Point3::new(x0, y0, FLOOR),
        Vector3::x() * w,
        Vector3::y() * d,
        (nw, nd),
        |i, j| {
            let base = if (i + j) % 2 == 0 { 0.30 } else { 0.18 };
            let g = base * (0.9 + 0.2 * hash01(i + 500, j));
            Material::matte([g, g * 0.97, g * 0.92])
        },
    ));
    // Ceiling: light panels.
    room.extend(tiled(
        Point3::new(x0, y0, CEILING),
        Vector3::y() * d,
        Vector3::x() * w,
        (nd, nw),
        |i, j| Material::matte([0.75 + 0.05 * hash01(i, j + 900); 3]),
    ));
    // Walls, normals inwards.
    room.extend(tiled(
        Point3::new(x0, y0, FLOOR),
        Vector3::y() * d,
        Vector3::z() * h,
        (nd, nh),
        wall_paint(1),
    ));
    room.extend(tiled(
        Point3::new(x1, y0, FLOOR),
        Vector3::z() * h,
        Vector3::y() * d,
        (nh, nd),
        wall_paint(2),
    ));
    room.extend(tiled(
        Point3::new(x0, y0, FLOOR),
        Vector3::z() * h,
        Vector3::x() * w,
        (nh, nw),
        wall_paint(3),
    ));
    room.extend(tiled(
        Point3::new(x0, y1, FLOOR),
        Vector3::x() * w,
        Vector3::z() * h,
        (nw, nh),
        wall_paint(4),
    ));
    room
}

/// Posters: bold rectangles a centimetre off the walls.
fn posters() -> [Polygon; 6] {
    let [x0, x1] = ROOM_X;
    let [y0, y1] = ROOM_Y;
    let poster = |p: [f64; 3], u: Vector3<f64>, v: Vector3<f64>, c: [f64; 3]| {
        Polygon::parallelogram(Point3::from(p), u, v, Material::matte(c))
    };
    [
        poster(
            [x0 + 0.01, 1.2, -0.4],
            Vector3::y() * 0.8,
            Vector3::z() * 1.0,
            [0.85, 0.80, 0.20],
        ),
        poster(
            [x0 + 0.01, 4.6, -0.2],
            Vector3::y() * 1.2,
            Vector3::z() * 0.7,
            [0.15, 0.55, 0.65],
        ),
        poster(
            [x1 - 0.01, 2.0, -0.5],
            Vector3::z() * 0.9,
            Vector3::y() * 1.0,
            [0.80, 0.25, 0.45],
        ),
        poster(
            [x1 - 0.01, 5.5, -0.1],
            Vector3::z() * 0.6,
            Vector3::y() * 0.9,
            [0.90, 0.90, 0.88],
        ),
        poster(
            [-0.8, y1 - 0.01, -0.6],
            Vector3::x() * 1.4,
            Vector3::z() * 0.9,
            [0.20, 0.20, 0.22],
        ),
        poster(
            [0.6, y0 + 0.01, -0.5],
            Vector3::z() * 0.8,
            Vector3::x() * 1.0,
            [0.70, 0.35, 0.10],
        ),
    ]
}

/// The ceiling lamps' positions, just below the ceiling.
fn lamps() -> Vec<Point3<f64>> {
    [
        [-1.0, 0.5],
        [1.0, 0.5],
        [-1.0, 3.5],
        [1.0, 3.5],
        [-1.0, 6.5],
        [1.0, 6.5],
    ]
    .iter()
    .map(|&[x, y]| Point3::new(x, y, CEILING - 0.02))
    .collect()
}

/// The bright panel of the lamp at `l`, facing down.
fn lamp_panel(l: &Point3<f64>) -> Polygon {
    Polygon::parallelogram(
        l + Vector3::new(-0.3, -0.3, 0.0),
        Vector3::y() * 0.6,
        Vector3::x() * 0.6,
        Material {
            emission: 1.6,
            ..Material::matte([0.95, 0.93, 0.85])
        },
    )
}

/// The gates: each frame's four bars in its colour, and two legs down to the floor.
fn gates(course: &Course) -> Vec<Polygon> {
    let mut objects = Vec::new();
    let bars = course.frames(GATE_INNER, GATE_BAR);
    for (k, frame) in bars.chunks(4).enumerate() {
        let colour = GATE_COLOURS[k % GATE_COLOURS.len()];
        let m = Material {
            specular: 0.2,
            shininess: 20.0,
            ..Material::matte(colour)
        };
        for b in frame {
            objects.extend(box_faces(b, m));
        }
        let g = &course.gates[k];
        let bottom = g.centre[2] - GATE_INNER - GATE_BAR;
        for side in frame.iter().filter(|b| b.half[2] > b.half[1]) {
            let leg = Obstacle {
                centre: [side.centre[0], side.centre[1], (bottom + FLOOR) / 2.0],
                half: [0.02, 0.02, (bottom - FLOOR) / 2.0],
                yaw: side.yaw,
            };
            objects.extend(box_faces(&leg, Material::matte([0.25, 0.25, 0.27])));
        }
    }
    objects
}
