//! The pinhole camera of both case studies: the OpenCV convention
//! (x right, y down, z along the optical axis), mounted along the body axis.

use nalgebra::{Matrix3, Point2, Point3, Vector3};

/// Pinhole intrinsics of an image `width` × `height` px with focal length `focal` px.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinholeCamera {
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Focal length (px).
    pub focal: f64,
    /// The principal point's offset from the image centre (px): zero for a
    /// whole image, the window's place for a window of a bigger one
    /// ([`PinholeCamera::window`]).
    pub shift: [f64; 2],
}

impl Default for PinholeCamera {
    /// The original pipeline's camera: 640 × 480 px, f = 1253 px.
    fn default() -> PinholeCamera {
        PinholeCamera::new(640, 480, 1253.0)
    }
}

/// Where the camera is and where it looks, in scene coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraPose {
    /// World-to-camera rotation (rows: right, down, forward).
    pub rotation: Matrix3<f64>,
    /// Camera centre.
    pub centre: Point3<f64>,
}

impl CameraPose {
    /// A camera at `centre` with heading `psi` (counter-clockwise from +x, z up)
    /// and pitch `theta` (positive nose up), no roll.
    pub fn from_attitude(centre: Point3<f64>, psi: f64, theta: f64) -> CameraPose {
        let (sp, cp) = psi.sin_cos();
        let (st, ct) = theta.sin_cos();
        let forward = Vector3::new(cp * ct, sp * ct, st);
        let right = Vector3::new(sp, -cp, 0.0);
        let down = forward.cross(&right);
        CameraPose {
            rotation: Matrix3::from_rows(&[
                right.transpose(),
                down.transpose(),
                forward.transpose(),
            ]),
            centre,
        }
    }

    /// A point in camera coordinates.
    pub fn to_camera(&self, p: &Point3<f64>) -> Vector3<f64> {
        self.rotation * (p - self.centre)
    }

    /// The unit viewing direction (world) of the camera's optical axis.
    pub fn forward(&self) -> Vector3<f64> {
        self.rotation.row(2).transpose()
    }
}

impl PinholeCamera {
    /// A camera of `width` × `height` px and focal length `focal` px, its
    /// principal point at the image centre.
    pub const fn new(width: u32, height: u32, focal: f64) -> PinholeCamera {
        PinholeCamera {
            width,
            height,
            focal,
            shift: [0.0; 2],
        }
    }

    /// The same view at 1/`k` of the resolution (each pixel covers k × k of
    /// this one's; `k` = 0 is taken as 1): the principal point stays where
    /// it was, in the new pixels.
    pub fn scaled(&self, k: u32) -> PinholeCamera {
        let k = k.max(1);
        let (width, height) = (self.width / k, self.height / k);
        let (cx, cy) = self.principal();
        PinholeCamera {
            width,
            height,
            focal: self.focal / k as f64,
            shift: [
                cx / k as f64 - width as f64 / 2.0,
                cy / k as f64 - height as f64 / 2.0,
            ],
        }
    }

    /// The `width` × `height` window of this camera's image whose top-left
    /// pixel is `origin`: a pixel (u, v) of the window is the pixel
    /// (u + origin.0, v + origin.1) of the whole image.
    pub fn window(&self, origin: (i64, i64), width: u32, height: u32) -> PinholeCamera {
        let (cx, cy) = self.principal();
        PinholeCamera {
            width,
            height,
            focal: self.focal,
            shift: [
                cx - origin.0 as f64 - width as f64 / 2.0,
                cy - origin.1 as f64 - height as f64 / 2.0,
            ],
        }
    }

    /// Principal point (the image centre, moved by `shift`).
    pub fn principal(&self) -> (f64, f64) {
        (
            self.width as f64 / 2.0 + self.shift[0],
            self.height as f64 / 2.0 + self.shift[1],
        )
    }

    /// Pixel of a camera-frame point in front of the camera (`z > 0`).
    pub fn project_camera(&self, c: &Vector3<f64>) -> Option<Point2<f64>> {
        if c.z <= 1e-9 {
            return None;
        }
        let (cx, cy) = self.principal();
        Some(Point2::new(
            cx + self.focal * c.x / c.z,
            cy + self.focal * c.y / c.z,
        ))
    }

    /// Pixel of a world point, if it is in front of the camera.
    pub fn project(&self, pose: &CameraPose, p: &Point3<f64>) -> Option<Point2<f64>> {
        self.project_camera(&pose.to_camera(p))
    }

    /// Whether a pixel lies inside the image.
    pub fn in_image(&self, q: &Point2<f64>) -> bool {
        q.x >= 0.0 && q.y >= 0.0 && q.x < self.width as f64 && q.y < self.height as f64
    }
}
