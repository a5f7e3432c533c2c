//! The runway scene in scene coordinates: origin at the touchdown (aiming)
//! point, x along the runway in the landing direction, y to the left, z up.
//!
//! A 45 m × 3000 m precision runway (ICAO code 4): threshold 400 m before the
//! aiming point, 12 threshold stripes (30 m × 1.8 m), a dashed centreline
//! (30 m stripes, 20 m gaps, 0.9 m wide), edge lines, aiming-point markings
//! (60 m × 10 m, inner edges 9 m from the centreline), touchdown-zone
//! markings at 150 m intervals; a grass strip and farm fields around it,
//! ground to the horizon and sky.

use nalgebra::Point3;

use crate::perception::render::{Material, Polygon};

/// Asphalt.
pub const ASPHALT: Material = Material {
    albedo: [0.16, 0.16, 0.17],
    specular: 0.9,
    shininess: 30.0,
    emission: 0.0,
};
/// White runway paint.
pub const PAINT: Material = Material {
    albedo: [0.85, 0.85, 0.82],
    specular: 0.9,
    shininess: 30.0,
    emission: 0.0,
};
/// Mown grass of the runway strip.
pub const GRASS: Material = Material {
    albedo: [0.22, 0.36, 0.15],
    specular: 0.02,
    shininess: 8.0,
    emission: 0.0,
};

/// A named runway keypoint.
#[derive(Clone, Debug, PartialEq)]
pub struct Keypoint {
    /// Name.
    pub name: &'static str,
    /// Scene position (on the ground).
    pub position: Point3<f64>,
}

/// Runway dimensions (m).
pub const HALF_WIDTH: f64 = 22.5;
/// Threshold position (m before the aiming point).
pub const THRESHOLD: f64 = -400.0;
/// Far end of the runway.
pub const RUNWAY_END: f64 = 2600.0;

/// The runway surface, in tiles (so lighting can vary along it), and its markings.
pub struct Runway {
    /// Asphalt tiles.
    pub surface: Vec<Polygon>,
    /// Painted markings, drawn over the surface.
    pub markings: Vec<Polygon>,
}

fn runway() -> Runway {
    let mut surface = Vec::new();
    let tile = 25.0;
    let mut x = THRESHOLD;
    while x < RUNWAY_END {
        let x1 = (x + tile).min(RUNWAY_END);
        for k in 0..3 {
            let y0 = -HALF_WIDTH + k as f64 * 15.0;
            surface.push(Polygon::ground_rect(x, x1, y0, y0 + 15.0, ASPHALT));
        }
        x = x1;
    }
    let mut m = Vec::new();
    // Threshold stripes: 12, 1.8 m wide, 1.8 m apart, centres at 3.15 + 3.6 k from the centreline.
    for k in 0..6 {
        let c = 3.15 + 3.6 * k as f64;
        for s in [-1.0, 1.0] {
            m.push(Polygon::ground_rect(
                THRESHOLD + 6.0,
                THRESHOLD + 36.0,
                s * c - 0.9,
                s * c + 0.9,
                PAINT,
            ));
        }
    }
    // Edge lines.
    for s in [-1.0f64, 1.0] {
        let (a, b) = (s * (HALF_WIDTH - 0.9), s * HALF_WIDTH);
        m.push(Polygon::ground_rect(
            THRESHOLD,
            RUNWAY_END,
            a.min(b),
            a.max(b),
            PAINT,
        ));
    }
    // Centreline: 30 m stripes, 20 m gaps.
    let mut x = THRESHOLD + 60.0;
    while x + 30.0 <= RUNWAY_END - 60.0 {
        m.push(Polygon::ground_rect(x, x + 30.0, -0.45, 0.45, PAINT));
        x += 50.0;
    }
    // Aiming-point markings.
    for s in [-1.0f64, 1.0] {
        let (a, b) = (s * 9.0, s * 19.0);
        m.push(Polygon::ground_rect(-30.0, 30.0, a.min(b), a.max(b), PAINT));
    }
    // Touchdown-zone markings: (stripes per side, distance from the threshold).
    for (n, d) in [(3, 150.0), (2, 250.0), (2, 550.0), (1, 700.0), (1, 850.0)] {
        for j in 0..n {
            let c = 5.5 + 3.0 * j as f64;
            for s in [-1.0f64, 1.0] {
                let (a, b) = (s * (c - 0.9), s * (c + 0.9));
                m.push(Polygon::ground_rect(
                    THRESHOLD + d,
                    THRESHOLD + d + 22.5,
                    a.min(b),
                    a.max(b),
                    PAINT,
                ));
            }
        }
    }
    Runway {
        surface,
        markings: m,
    }
}

/// The 14 keypoints the network is trained to find.
pub fn keypoints() -> Vec<Keypoint> {
    let k = |name, x, y| Keypoint {
        name,
        position: Point3::new(x, y, 0.0),
    };
    vec![
        k("threshold-left", THRESHOLD, HALF_WIDTH),
        k("threshold-right", THRESHOLD, -HALF_WIDTH),
        k("end-left", RUNWAY_END, HALF_WIDTH),
        k("end-right", RUNWAY_END, -HALF_WIDTH),
        k("bars-left-far", THRESHOLD + 36.0, 21.15 + 0.9),
        k("bars-right-far", THRESHOLD + 36.0, -21.15 - 0.9),
        k("tdz-left-near", THRESHOLD + 150.0, 11.5 + 0.9),
        k("tdz-right-near", THRESHOLD + 150.0, -11.5 - 0.9),
        k("aim-left-near", -30.0, 19.0),
        k("aim-right-near", -30.0, -19.0),
        k("aim-left-far", 30.0, 9.0),
        k("aim-right-far", 30.0, -9.0),
        k("centreline-start", THRESHOLD + 60.0, 0.0),
        k("tdz-centre-far", THRESHOLD + 872.5, 0.0),
    ]
}

/// The whole scene.
pub struct Scene {
    /// The runway.
    pub runway: Runway,
    /// The grass strip and fields around the runway, drawn first.
    pub ground: Vec<Polygon>,
    /// Ground colour far away (to the horizon).
    pub far_ground: Material,
}

/// Deterministic hash of two integers to [0, 1).
fn hash01(a: i64, b: i64) -> f64 {
    let h = crate::geom::mix(a as u64 ^ 0x5851_f42d_4c95_7f2d, b as u64);
    (h >> 11) as f64 / (1u64 << 53) as f64
}

impl Default for Scene {
    fn default() -> Scene {
        let mut ground = Vec::new();
        // Farm fields, 250 m squares with varied crops, around the airfield.
        let f = 250.0;
        for i in -24..=40 {
            for j in -16..=16 {
                let (x0, y0) = (i as f64 * f, j as f64 * f);
                let u = hash01(i, j);
                let v = hash01(j, i + 101);
                let albedo = if u < 0.3 {
                    [0.30 + 0.1 * v, 0.26 + 0.06 * v, 0.16]
                } else if u < 0.75 {
                    [0.18 + 0.08 * v, 0.32 + 0.1 * v, 0.12]
                } else {
                    [0.42 + 0.1 * v, 0.38 + 0.08 * v, 0.22]
                };
                ground.push(Polygon::ground_rect(
                    x0,
                    x0 + f,
                    y0,
                    y0 + f,
                    Material {
                        albedo,
                        specular: 0.02,
                        shininess: 8.0,
                        emission: 0.0,
                    },
                ));
            }
        }
        ground.push(Polygon::ground_rect(
            THRESHOLD - 300.0,
            RUNWAY_END + 300.0,
            -150.0,
            150.0,
            GRASS,
        ));
        Scene {
            runway: runway(),
            ground,
            far_ground: Material::matte([0.25, 0.30, 0.18]),
        }
    }
}
