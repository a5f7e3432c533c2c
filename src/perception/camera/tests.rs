//! Camera geometry and rendering properties.

use nalgebra::Point3;

use super::*;

fn approach_state(x: f64) -> Vec<f64> {
    let g = crate::agents::GlidePath::default();
    let d = touchdown_x() - x;
    vec![x, 0.0, d * g.slope.tan(), 0.0, -g.slope, 10.0]
}

#[test]
fn the_glide_path_aims_at_the_touchdown_point() {
    // Along the reference the aiming point is at the image centre.
    let cam = PinholeCamera::default();
    for x in [-3000.0, -2000.0, -1000.0] {
        let pose = camera_pose(&approach_state(x));
        let p = cam.project(&pose, &Point3::origin()).unwrap();
        assert!(
            (p.x - 320.0).abs() < 1e-6 && (p.y - 240.0).abs() < 1e-6,
            "{p:?}"
        );
    }
    assert!((touchdown_x() - (-3000.0 + 120.0 / 3f64.to_radians().tan())).abs() < 1e-9);
}

#[test]
fn the_runway_is_wide_enough_at_the_start_of_the_approach() {
    let cam = PinholeCamera::default();
    let pose = camera_pose(&approach_state(-3020.0));
    let l = cam
        .project(&pose, &Point3::new(THRESHOLD, HALF_WIDTH, 0.0))
        .unwrap();
    let r = cam
        .project(&pose, &Point3::new(THRESHOLD, -HALF_WIDTH, 0.0))
        .unwrap();
    let w = (l.x - r.x).abs();
    assert!(w >= 15.0, "threshold {w} px wide");
    // Left of the runway is left in the image (x right, y down).
    assert!(l.x < r.x);
    // Every keypoint is in view from the reference approach.
    for k in keypoints() {
        let p = cam.project(&pose, &k.position).unwrap();
        assert!(cam.in_image(&p), "{} at {p:?}", k.name);
    }
}

fn mean_luma(p: &tiny_skia::Pixmap) -> f64 {
    let d = p.data();
    d.chunks_exact(4)
        .map(|c| 0.299 * c[0] as f64 + 0.587 * c[1] as f64 + 0.114 * c[2] as f64)
        .sum::<f64>()
        / (d.len() / 4) as f64
}

/// Mean luma over a small window around the aiming-point region of the runway.
fn runway_luma(p: &tiny_skia::Pixmap, cam: &PinholeCamera, pose: &CameraPose) -> f64 {
    let c = cam.project(pose, &Point3::new(-150.0, 0.0, 0.0)).unwrap();
    let (mut s, mut n) = (0.0, 0.0);
    for dy in -1..=1 {
        for dx in -6..=6 {
            let (x, y) = (c.x as i64 + dx, c.y as i64 + dy);
            let px = p.pixel(x as u32, y as u32).unwrap();
            s += 0.299 * px.red() as f64 + 0.587 * px.green() as f64 + 0.114 * px.blue() as f64;
            n += 1.0;
        }
    }
    s / n
}

#[test]
fn light_changes_what_the_camera_sees() {
    let scene = Scene::default();
    let cam = PinholeCamera::default();
    let r = Renderer {
        scene: &scene,
        camera: cam,
    };
    let x = approach_state(-1700.0);
    let pose = camera_pose(&x);
    let shot = |a: f64, s: f64| {
        r.render(
            &pose,
            &Lighting { ambient: a, sun: s },
            noise_seed(&x, &[a, s]),
        )
    };
    let (dark, nominal, bright) = (shot(0.2, 0.0), shot(1.0, 0.0), shot(1.2, 0.0));
    assert!(mean_luma(&dark) + 20.0 < mean_luma(&nominal));
    assert!(mean_luma(&nominal) < mean_luma(&bright));
    // A lower sun ahead puts a glint on the runway: it gets brighter.
    let glint = shot(1.0, 0.35);
    assert!(runway_luma(&glint, &cam, &pose) > runway_luma(&nominal, &cam, &pose) + 10.0);
    // Deterministic in (x, e); the noise differs between states.
    assert_eq!(shot(1.0, 0.0).data(), nominal.data());
    let y = approach_state(-1699.0);
    let other = r.render(&pose, &Lighting::default(), noise_seed(&y, &[1.0, 0.0]));
    assert_ne!(other.data(), nominal.data());
}

#[test]
fn pnp_on_the_projected_keypoints_recovers_the_state() {
    use nalgebra::Point2;
    let cam = PinholeCamera::default();
    let k = intrinsics(&cam);
    let world: Vec<Point3<f64>> = keypoints().iter().map(|k| k.position).collect();
    for x0 in [-3000.0, -2000.0, -1200.0] {
        let mut s = approach_state(x0);
        s[1] = 4.0;
        s[3] = 0.01;
        s[4] -= 0.004;
        let pose = camera_pose(&s);
        let image: Vec<Point2<f64>> = world
            .iter()
            .map(|p| cam.project(&pose, p).unwrap())
            .collect();
        let sol = pnp::solve_pnp_ransac(&world, &image, &k, &pnp::PnpOptions::default()).unwrap();
        let est = pose_to_state(&sol.pose);
        let d = touchdown_x() - x0;
        assert!((est[0] - s[0]).abs() < 1e-6 * d, "x {} vs {}", est[0], s[0]);
        assert!((est[1] - s[1]).abs() < 1e-6 * d && (est[2] - s[2]).abs() < 1e-6 * d);
        assert!(
            (est[3] - s[3]).abs() < 1e-8 && (est[4] - s[4]).abs() < 1e-8,
            "{est:?} vs {s:?}"
        );
        assert_eq!(sol.inliers.len(), world.len());
    }
}

#[test]
fn a_montage_averages_blocks_and_lays_out_rows() {
    let mut a = tiny_skia::Pixmap::new(6, 4).unwrap();
    a.fill(tiny_skia::Color::from_rgba8(100, 0, 0, 255));
    let mut b = tiny_skia::Pixmap::new(6, 4).unwrap();
    b.fill(tiny_skia::Color::from_rgba8(0, 200, 0, 255));
    // One pixel of b made white: its 2 × 2 block averages to a quarter of the way.
    b.pixels_mut()[0] = tiny_skia::PremultipliedColorU8::from_rgba(255, 255, 255, 255).unwrap();
    let m = montage(&[a.clone(), b, a.clone()], 2, 2).unwrap();
    assert_eq!((m.width(), m.height()), (3 + 4 + 3, 2 + 4 + 2));
    let px = |x: u32, y: u32| m.pixel(x, y).unwrap();
    assert_eq!(px(0, 0).red(), 100);
    assert_eq!(px(7, 0).red(), 255 / 4);
    assert_eq!(px(7, 0).green() as u32, (255 + 3 * 200) / 4);
    assert_eq!(px(0, 6).red(), 100);
    // Different sizes are refused.
    assert!(montage(&[a, tiny_skia::Pixmap::new(4, 4).unwrap()], 2, 2).is_none());
}

/// Absolute differences of two planar images, channel by channel.
fn differences(a: &keypoint::Planar, b: &keypoint::Planar) -> Vec<u8> {
    assert_eq!((a.width, a.height), (b.width, b.height));
    a.data
        .iter()
        .zip(&b.data)
        .map(|(p, q)| p.abs_diff(*q))
        .collect()
}

/// Views off the reference, in four environments (nominal, dusk, glare, between).
fn views() -> Vec<(CameraPose, Lighting, u64)> {
    [
        (-2800.0, [1.0, 0.0]),
        (-2000.0, [0.3, 0.5]),
        (-1500.0, [1.1, 0.6]),
        (-2400.0, [0.7, 0.3]),
    ]
    .into_iter()
    .map(|(x, env)| {
        let mut s = approach_state(x);
        s[1] = 3.0;
        s[3] = 0.02;
        let light = Lighting {
            ambient: env[0],
            sun: env[1],
        };
        (camera_pose(&s), light, noise_seed(&s, &env))
    })
    .collect()
}

#[test]
fn a_window_rendered_alone_is_the_whole_images_crop() {
    use keypoint::{crop, planar, CROP};
    let scene = Scene::default();
    let r = Renderer {
        scene: &scene,
        camera: PinholeCamera::default(),
    };
    let size = (CROP as u32, CROP as u32);
    for (pose, light, seed) in views() {
        let whole = r.render(&pose, &light, seed);
        // Inside, straddling the bottom-left corner, and past the right edge.
        for origin in [(272, 192), (-20, 400), (600, 10)] {
            let a = crop(&whole, origin);
            let b = planar(&r.render_window(&pose, &light, seed, origin, size));
            let d = differences(&a, &b);
            let off = d.iter().filter(|&&v| v > 1).count();
            // The same scene, light and noise: only the rasteriser's rounding differs.
            assert!(
                *d.iter().max().unwrap() <= 10 && off * 200 < d.len(),
                "window at {origin:?}: max difference {}, {off} of {} channels off by more than 1",
                d.iter().max().unwrap(),
                d.len()
            );
        }
    }
}

#[test]
fn the_locators_view_rendered_small_is_close_to_the_shrunk_whole_image() {
    use keypoint::{locator_input, planar, LOCATOR_SCALE};
    let scene = Scene::default();
    let r = Renderer {
        scene: &scene,
        camera: PinholeCamera::default(),
    };
    for (pose, light, seed) in views() {
        let a = locator_input(&r.render(&pose, &light, seed));
        let b = planar(&r.render_scaled(&pose, &light, seed, LOCATOR_SCALE as u32));
        let d = differences(&a, &b);
        let mean = d.iter().map(|&v| v as f64).sum::<f64>() / d.len() as f64;
        let far = d.iter().filter(|&&v| v > 8).count();
        // Edges differ (anti-aliasing at 1/4 of the resolution, splatted far
        // fields, the small view's own noise); the picture does not.
        assert!(
            mean < 2.0 && far * 50 < d.len(),
            "mean difference {mean:.2}, {far} channels off by more than 8"
        );
    }
}
