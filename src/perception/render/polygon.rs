//! What a scene is made of: flat polygons with materials, the lights that
//! shade them and the fog they are seen through.

use nalgebra::{Point3, Vector3};

/// What a surface is made of (albedo RGB, specular weight, shininess, emission).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Diffuse albedo, linear RGB in [0, 1].
    pub albedo: [f64; 3],
    /// Specular (glossy) weight.
    pub specular: f64,
    /// Blinn–Phong exponent.
    pub shininess: f64,
    /// Light the surface gives off itself (a lamp), as a multiple of its albedo.
    pub emission: f64,
}

impl Material {
    /// A matte (purely diffuse) material.
    pub const fn matte(albedo: [f64; 3]) -> Material {
        Material {
            albedo,
            specular: 0.0,
            shininess: 1.0,
            emission: 0.0,
        }
    }
}

/// A flat, convex polygon in scene coordinates, one material, drawn in one
/// colour shaded at its centre (tile large surfaces so light and fog vary).
/// Its normal and centre are computed once, when it is made: a renderer asks
/// for them for every polygon of every view.
#[derive(Clone, Debug, PartialEq)]
pub struct Polygon {
    vertices: Vec<Point3<f64>>,
    material: Material,
    normal: Vector3<f64>,
    centre: Point3<f64>,
    radius: f64,
}

impl Polygon {
    /// A polygon from its vertices (counter-clockwise seen from the side
    /// the normal points to).
    pub fn new(vertices: Vec<Point3<f64>>, material: Material) -> Polygon {
        let centre = mean(&vertices);
        let radius = (vertices.iter())
            .map(|v| (v - centre).norm())
            .fold(0.0, f64::max);
        Polygon {
            normal: newell_normal(&vertices),
            centre,
            radius,
            vertices,
            material,
        }
    }

    /// An axis-aligned rectangle `[x0, x1] × [y0, y1]` on the ground (z = 0), facing up.
    pub fn ground_rect(x0: f64, x1: f64, y0: f64, y1: f64, material: Material) -> Polygon {
        Polygon::new(
            vec![
                Point3::new(x0, y0, 0.0),
                Point3::new(x1, y0, 0.0),
                Point3::new(x1, y1, 0.0),
                Point3::new(x0, y1, 0.0),
            ],
            material,
        )
    }

    /// The parallelogram `corner + s·u + t·v`, s, t ∈ [0, 1], facing along u × v.
    pub fn parallelogram(
        corner: Point3<f64>,
        u: Vector3<f64>,
        v: Vector3<f64>,
        material: Material,
    ) -> Polygon {
        Polygon::new(
            vec![corner, corner + u, corner + u + v, corner + v],
            material,
        )
    }

    /// Its vertices.
    pub fn vertices(&self) -> &[Point3<f64>] {
        &self.vertices
    }

    /// Its material.
    pub fn material(&self) -> &Material {
        &self.material
    }

    /// The mean of its vertices.
    pub fn centre(&self) -> Point3<f64> {
        self.centre
    }

    /// Its unit normal (Newell's method; zero for a degenerate polygon).
    pub fn normal(&self) -> Vector3<f64> {
        self.normal
    }

    /// The greatest distance of a vertex from the centre (not-a-number
    /// distances left out: such a polygon projects to nothing).
    pub fn radius(&self) -> f64 {
        self.radius
    }
}

/// The mean of `vertices`.
fn mean(vertices: &[Point3<f64>]) -> Point3<f64> {
    let n = vertices.len() as f64;
    let mut c = Vector3::zeros();
    for v in vertices {
        c += v.coords / n;
    }
    Point3::from(c)
}

/// The unit normal of a polygon by Newell's method (zero when degenerate).
fn newell_normal(vertices: &[Point3<f64>]) -> Vector3<f64> {
    let mut n = Vector3::zeros();
    let k = vertices.len();
    for i in 0..k {
        let (a, b) = (vertices[i], vertices[(i + 1) % k]);
        n.x += (a.y - b.y) * (a.z + b.z);
        n.y += (a.z - b.z) * (a.x + b.x);
        n.z += (a.x - b.x) * (a.y + b.y);
    }
    let len = n.norm();
    if len > 0.0 {
        n / len
    } else {
        n
    }
}

/// A lighting model: the linear RGB a surface point sends towards the eye.
pub trait Lights: Sync {
    /// The colour of the point `p` (normal `n`) of a surface of material `m`
    /// seen from `eye`, before fog.
    fn shade(&self, m: &Material, p: &Point3<f64>, n: &Vector3<f64>, eye: &Point3<f64>)
        -> [f64; 3];

    /// Whether [`shade`](Lights::shade) gives the same colour for material
    /// `m` from every `eye` (then a renderer may shade such surfaces once
    /// for all views). No, unless the lights say so.
    fn eye_independent(&self, m: &Material) -> bool {
        let _ = m;
        false
    }
}

/// Exponential fog: a point at distance d keeps `exp(−d / distance)` of its
/// colour and takes the rest from the fog's colour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fog {
    /// The colour far things fade to (linear RGB).
    pub colour: [f64; 3],
    /// The distance (m) over which colour falls to 1/e (infinite: no fog).
    pub distance: f64,
}

impl Fog {
    /// No fog.
    pub const NONE: Fog = Fog {
        colour: [0.0; 3],
        distance: f64::INFINITY,
    };

    /// The fraction of fog colour at distance `d`.
    pub fn amount(&self, d: f64) -> f64 {
        1.0 - (-d / self.distance).exp()
    }

    /// A colour `c` seen at distance `d`.
    pub fn apply(&self, c: [f64; 3], d: f64) -> [f64; 3] {
        let f = self.amount(d);
        let mut out = [0.0; 3];
        for i in 0..3 {
            out[i] = c[i] * (1.0 - f) + self.colour[i] * f;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ground_rectangle_faces_up_and_a_wall_faces_its_normal() {
        let g = Polygon::ground_rect(0.0, 2.0, 0.0, 1.0, Material::matte([0.5; 3]));
        assert_eq!(g.normal(), Vector3::z());
        assert_eq!(g.centre(), Point3::new(1.0, 0.5, 0.0));
        let w = Polygon::parallelogram(
            Point3::origin(),
            Vector3::y(),
            Vector3::z(),
            Material::matte([0.5; 3]),
        );
        assert!((w.normal() - Vector3::x()).norm() < 1e-12);
    }

    #[test]
    fn fog_fades_with_distance_to_its_colour() {
        let f = Fog {
            colour: [1.0, 1.0, 1.0],
            distance: 2.0,
        };
        assert_eq!(f.apply([0.0; 3], 0.0), [0.0; 3]);
        let c = f.apply([0.0; 3], 2.0);
        assert!((c[0] - (1.0 - (-1.0f64).exp())).abs() < 1e-12);
        assert!(f.apply([0.0; 3], 1e6)[1] > 0.999);
        assert_eq!(Fog::NONE.apply([0.3; 3], 1e9), [0.3; 3]);
    }
}
