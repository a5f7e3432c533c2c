//! The ARCH-COMP `QUAD` benchmark quadrotor (12 states), as in Verse's DryVR
//! demo: a rigid body stabilised at altitude `u1` by a built-in PD law.
//!
//! States `x1..x3` are the inertial position (`x3` the altitude), `x4..x6`
//! body-frame velocities, `x7..x9` roll, pitch and yaw, `x10..x12` body
//! rates. The thrust is `F = m g − 10 (x3 − u1) + 3 x6` and the torques
//! `τφ = −(x7 − u2) − x10`, `τθ = −(x8 − u3) − x11`, `τψ = 0` with `u2 = u3 = 0`.

use super::{Agent, Dynamics, Flow};

const G: f64 = 9.81;
const R: f64 = 0.1;
const L: f64 = 0.5;
const M_ROTOR: f64 = 0.1;
const M_BODY: f64 = 1.0;

/// The 12-state ARCH quadrotor, optionally with its altitude set point `u1`
/// as a 13th, constant state (so an initial set can make it uncertain).
#[derive(Clone, Debug)]
pub struct ArchQuadrotor {
    u1: f64,
    setpoint_state: bool,
    names: Vec<String>,
}

impl ArchQuadrotor {
    /// The benchmark with a fixed altitude set point `u1` (ARCH uses 1.0).
    pub fn new(u1: f64) -> ArchQuadrotor {
        ArchQuadrotor {
            u1,
            setpoint_state: false,
            names: (1..=12).map(|i| format!("x{i}")).collect(),
        }
    }

    /// The benchmark with `u1` as a 13th constant state, as in Verse's demo.
    pub fn with_setpoint_state() -> ArchQuadrotor {
        let mut q = ArchQuadrotor::new(1.0);
        q.setpoint_state = true;
        q.names.push("u1".into());
        q
    }
}

impl Agent for ArchQuadrotor {
    fn kind(&self) -> &str {
        "quadrotor-arch"
    }

    fn state_names(&self) -> &[String] {
        &self.names
    }

    fn dynamics(&self) -> Dynamics<'_> {
        Dynamics::Continuous(self)
    }
}

impl Flow for ArchQuadrotor {
    fn derivative(&self, _mode: usize, _t: f64, x: &[f64], _u: &[f64], dx: &mut [f64]) {
        let u1 = if self.setpoint_state { x[12] } else { self.u1 };
        let m = M_BODY + 4.0 * M_ROTOR;
        let jx = 2.0 / 5.0 * M_BODY * R * R + 2.0 * L * L * M_ROTOR;
        let jy = jx;
        let jz = 2.0 / 5.0 * M_BODY * R * R + 4.0 * L * L * M_ROTOR;
        let (x3, x4, x5, x6) = (x[2], x[3], x[4], x[5]);
        let (x7, x8, x9) = (x[6], x[7], x[8]);
        let (x10, x11, x12) = (x[9], x[10], x[11]);
        let f = m * G - 10.0 * (x3 - u1) + 3.0 * x6;
        let tau_phi = -x7 - x10;
        let tau_theta = -x8 - x11;
        let tau_psi = 0.0;
        let (s7, c7) = x7.sin_cos();
        let (s8, c8) = x8.sin_cos();
        let (s9, c9) = x9.sin_cos();
        let t8 = s8 / c8;
        dx[0] = c8 * c9 * x4 + (s7 * s8 * c9 - c7 * s9) * x5 + (c7 * s8 * c9 + s7 * s9) * x6;
        dx[1] = c8 * s9 * x4 + (s7 * s8 * s9 + c7 * c9) * x5 + (c7 * s8 * s9 - s7 * c9) * x6;
        dx[2] = s8 * x4 - s7 * c8 * x5 - c7 * c8 * x6;
        dx[3] = x12 * x5 - x11 * x6 - G * s8;
        dx[4] = x10 * x6 - x12 * x4 + G * c8 * s7;
        dx[5] = x11 * x4 - x10 * x5 + G * c8 * c7 - f / m;
        dx[6] = x10 + s7 * t8 * x11 + c7 * t8 * x12;
        dx[7] = c7 * x11 - s7 * x12;
        dx[8] = s7 / c8 * x11 + c7 / c8 * x12;
        dx[9] = (jy - jz) / jx * x11 * x12 + tau_phi / jx;
        dx[10] = (jz - jx) / jy * x10 * x12 + tau_theta / jy;
        dx[11] = (jx - jy) / jz * x10 * x11 + tau_psi / jz;
        if self.setpoint_state {
            dx[12] = 0.0;
        }
    }
}
