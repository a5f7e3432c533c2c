//! The AutoLand perception pipeline end to end: rendered views → locator and
//! keypoint networks (built-in engine) → PnP, along the reference approach and across
//! the environment box.

use versa::contracts::Observer;
use versa::perception::camera::network::{Engine, KeypointNets};
use versa::perception::camera::{RunwayCamera, RunwayCameraOptions};

fn camera() -> RunwayCamera {
    let nets = KeypointNets::load(Engine::Builtin, None).expect("the committed networks load");
    nets.check().expect("output shapes");
    RunwayCamera::with_defaults(nets)
}

/// The reference approach state at world x (3° glide path from (−3000, 0, 120)).
fn reference(x: f64) -> [f64; 6] {
    let slope = 3f64.to_radians();
    [
        x,
        0.0,
        120.0 - (x + 3000.0) * slope.tan(),
        0.0,
        -slope,
        10.0,
    ]
}

/// Errors |x̂ − x|/range, |ŷ − y|, |ẑ − z| (m), |ψ̂ − ψ|, |θ̂ − θ| (rad) of one observation, and
/// whether the fallback was returned.
fn errors(cam: &RunwayCamera, x: &[f64; 6], e: &[f64; 2]) -> ([f64; 5], bool) {
    let det = cam.observe(x, e).expect("the pipeline runs");
    let range = -710.2 - x[0];
    let s = det.estimate;
    (
        [
            (s[0] - x[0]).abs() / range,
            (s[1] - x[1]).abs(),
            (s[2] - x[2]).abs(),
            (s[3] - x[3]).abs(),
            (s[4] - x[4]).abs(),
        ],
        det.fallback.is_some(),
    )
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

#[test]
fn at_the_nominal_environment_the_pose_is_accurate_along_the_approach() {
    let cam = camera();
    let xs: Vec<f64> = (0..25).map(|i| -3000.0 + 50.0 * i as f64).collect();
    let runs: Vec<_> = xs
        .iter()
        .map(|&x| errors(&cam, &reference(x), &[1.0, 0.0]))
        .collect();
    let fallbacks = runs.iter().filter(|r| r.1).count();
    assert_eq!(fallbacks, 0, "every nominal view gives a pose");
    let col = |k: usize| median(runs.iter().map(|r| r.0[k]).collect());
    let (ex, ey, ez, epsi, etheta) = (col(0), col(1), col(2), col(3), col(4));
    eprintln!(
        "nominal, 25 states x = -3000..-1800: median |x err|/range {ex:.4}, |y err| {ey:.2} m, \
         |z err| {ez:.2} m, |psi err| {epsi:.4} rad, |theta err| {etheta:.4} rad"
    );
    assert!(ex < 0.01, "along-track error {ex} of the range");
    assert!(ey < 1.5 && ez < 2.0, "cross-track {ey} m, height {ez} m");
    assert!(
        epsi < 0.002 && etheta < 0.002,
        "angles {epsi}, {etheta} rad"
    );
}

#[test]
fn the_observer_is_a_deterministic_function_of_state_and_environment() {
    let cam = camera();
    let x = reference(-2400.0);
    let (mut a, mut b, mut c) = ([0.0; 5], [0.0; 5], [0.0; 5]);
    cam.estimate(&x, &[0.9, 0.1], &mut a).unwrap();
    cam.estimate(&x, &[0.9, 0.1], &mut b).unwrap();
    cam.estimate(&x, &[0.9, 0.1000001], &mut c).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c, "a different environment renders a different image");
}

#[test]
fn darkness_and_glare_make_the_pipeline_worse_than_the_nominal() {
    let cam = camera();
    let xs: Vec<f64> = (0..12).map(|i| -3000.0 + 100.0 * i as f64).collect();
    let score = |e: [f64; 2]| {
        let runs: Vec<_> = xs
            .iter()
            .map(|&x| errors(&cam, &reference(x), &e))
            .collect();
        let fall = runs.iter().filter(|r| r.1).count();
        (median(runs.iter().map(|r| r.0[0]).collect()), fall)
    };
    let nominal = score([1.0, 0.0]);
    let dark = score([0.2, 0.0]);
    let glare = score([1.0, 0.55]);
    eprintln!("median |x err|/range, fallbacks of 12: nominal {nominal:?}, dark {dark:?}, glare {glare:?}");
    for (name, s) in [("dark", dark), ("glare", glare)] {
        assert!(
            s.1 > nominal.1 || s.0 > 2.0 * nominal.0,
            "{name} is no worse than nominal: {s:?} vs {nominal:?}"
        );
    }
}

#[test]
fn too_few_keypoints_return_the_documented_fallback() {
    // Looking 90° away from the runway: nothing to detect.
    let cam = camera();
    let mut x = reference(-2500.0);
    x[3] = 1.5;
    let det = cam.detect(&cam.view(&x, &[1.0, 0.0])).unwrap();
    assert!(det.fallback.is_some(), "{det:?}");
    assert_eq!(det.estimate, RunwayCameraOptions::default().fallback);
}
