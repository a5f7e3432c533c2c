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
}

impl Default for PinholeCamera {
    /// The original pipeline's camera: 640 × 480 px, f = 1253 px.
    fn default() -> PinholeCamera {
        PinholeCamera {
            width: 640,
            height: 480,
            focal: 1253.0,
        }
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
    /// Principal point (the image centre).
    pub fn principal(&self) -> (f64, f64) {
        (self.width as f64 / 2.0, self.height as f64 / 2.0)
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
