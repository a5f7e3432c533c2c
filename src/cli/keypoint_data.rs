//! `versa keypoint-data`: rendered, labelled views for training the keypoint
//! networks (`models/train_keypoints.py` reads them).

use std::io::Write;
use std::path::Path;

use anyhow::{bail, Context, Result};
use serde_json::json;

use crate::perception::camera::dataset::{generate, Distribution};
use crate::perception::camera::keypoint::{CROP, KEYPOINTS, LOCATOR_H, LOCATOR_W};
use crate::perception::camera::keypoints;

use super::progress;

/// Floats per sample in `labels.f32`: runway centre (2), then per keypoint x, y, visible.
const LABEL_FLOATS: usize = 2 + 3 * KEYPOINTS;

/// Write `n` views drawn with `seed` into `out`.
pub fn run(out: &Path, n: usize, seed: u64) -> Result<()> {
    if n == 0 {
        bail!("--n must be at least 1");
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let dist = Distribution::default();
    let samples = progress::spin("rendering training views", || generate(&dist, n, seed));
    let mut locator = Vec::with_capacity(n * 3 * LOCATOR_W * LOCATOR_H);
    let mut crops = Vec::with_capacity(n * 3 * CROP * CROP);
    let mut labels = Vec::with_capacity(n * LABEL_FLOATS * 4);
    let mut states = Vec::with_capacity(n * 7 * 4);
    for s in &samples {
        locator.extend_from_slice(&s.locator.data);
        crops.extend_from_slice(&s.crop.data);
        let mut l = vec![s.centre.x as f32, s.centre.y as f32];
        for (p, vis) in &s.keypoints {
            l.extend([p.x as f32, p.y as f32, if *vis { 1.0 } else { 0.0 }]);
        }
        labels.extend(l.iter().flat_map(|v| v.to_le_bytes()));
        let st = s.state.iter().chain(&s.env).map(|&v| v as f32);
        states.extend(st.flat_map(|v| v.to_le_bytes()));
    }
    let meta = json!({
        "format": "versa keypoint data v1",
        "n": n,
        "seed": seed,
        "files": {
            "locator.u8": [n, 3, LOCATOR_H, LOCATOR_W],
            "crops.u8": [n, 3, CROP, CROP],
            "labels.f32": [n, LABEL_FLOATS],
            "states.f32": [n, 7],
        },
        "labels": "runway centre u, v (full image px); then per keypoint u, v (crop px), visible (0/1)",
        "states": "x, y, z, psi, theta, ambient, sun",
        "keypoints": keypoints().iter().map(|k| k.name).collect::<Vec<_>>(),
        "distribution": {
            "state": dist.state,
            "env": dist.env,
            "jitter": dist.jitter,
        },
    });
    let write = |name: &str, bytes: &[u8]| -> Result<()> {
        let path = out.join(name);
        let mut f = std::fs::File::create(&path)
            .with_context(|| format!("cannot write {}", path.display()))?;
        f.write_all(bytes)
            .with_context(|| format!("cannot write {}", path.display()))
    };
    write("locator.u8", &locator)?;
    write("crops.u8", &crops)?;
    write("labels.f32", &labels)?;
    write("states.f32", &states)?;
    write("meta.json", serde_json::to_string_pretty(&meta)?.as_bytes())?;
    println!("wrote {n} views to {}", out.display());
    Ok(())
}
