//! Several renders side by side, each shrunk by an integer factor (box filter).

use tiny_skia::Pixmap;

/// The images in rows of `cols`, each downscaled by `factor` (averaging
/// `factor` × `factor` blocks), separated by 4 white pixels. All images must
/// have the size of the first; `None` when there are none or sizes differ.
pub fn montage(images: &[Pixmap], cols: usize, factor: u32) -> Option<Pixmap> {
    let first = images.first()?;
    let (w, h) = (
        first.width() / factor.max(1),
        first.height() / factor.max(1),
    );
    if images
        .iter()
        .any(|p| p.width() != first.width() || p.height() != first.height())
        || w == 0
        || h == 0
    {
        return None;
    }
    let cols = cols.clamp(1, images.len());
    let rows = images.len().div_ceil(cols);
    let gap = 4;
    let (mw, mh) = (cols as u32 * (w + gap) - gap, rows as u32 * (h + gap) - gap);
    let mut out = Pixmap::new(mw, mh)?;
    out.fill(tiny_skia::Color::WHITE);
    let f = factor.max(1) as usize;
    let src_w = first.width() as usize;
    for (k, img) in images.iter().enumerate() {
        let (ox, oy) = ((k % cols) as u32 * (w + gap), (k / cols) as u32 * (h + gap));
        let src = img.data();
        let dst = out.data_mut();
        for y in 0..h as usize {
            for x in 0..w as usize {
                let mut acc = [0u32; 4];
                for dy in 0..f {
                    for dx in 0..f {
                        let i = ((y * f + dy) * src_w + x * f + dx) * 4;
                        for c in 0..4 {
                            acc[c] += src[i + c] as u32;
                        }
                    }
                }
                let j = ((oy as usize + y) * mw as usize + ox as usize + x) * 4;
                for c in 0..4 {
                    dst[j + c] = (acc[c] / (f * f) as u32) as u8;
                }
            }
        }
    }
    Some(out)
}
