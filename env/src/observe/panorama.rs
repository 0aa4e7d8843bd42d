//! Each viewpoint's panorama, rendered once and turned to any heading.
//!
//! In the discrete env a view depends only on the viewpoint and the heading. The eight level
//! views of a viewpoint at headings 0°, 45°, …, 315° (90° field of view each, so they overlap)
//! are rendered once and cached; the views at any other heading are derived from them exactly:
//! two pinhole images from the same centre differ by a rotation, so each output pixel's ray is
//! turned into the source view whose axis is nearest (at most 22.5° away, well inside its
//! ±45°) and read there (nearest pixel). Depth is converted from the source's view axis to the
//! output's.

use std::collections::{HashMap, VecDeque};
use std::f64::consts::FRAC_PI_4;
use std::sync::{Arc, Mutex};

use crate::error::{EnvError, Result};
use crate::render::raster::{Frame, Rasteriser};

use super::compass::{view_options, VIEW_COUNT};

/// The eight cached views of one viewpoint, view `k` at heading `k · 45°`.
pub type Ring = Arc<Vec<Frame>>;

/// Viewpoints' rings by (scene, viewpoint), evicted oldest first beyond one memory budget,
/// whatever made them: rendered from a mesh ([`PanoramaCache::ring`]) or sampled from
/// skyboxes ([`PanoramaCache::cached`]).
#[derive(Debug)]
pub struct PanoramaCache {
    budget_bytes: usize,
    side: u32,
    state: Mutex<CacheState>,
}

#[derive(Debug, Default)]
struct CacheState {
    rings: HashMap<(String, usize), Ring>,
    /// The keys, oldest first, with the bytes each ring takes.
    order: VecDeque<((String, usize), usize)>,
    bytes: usize,
    made: usize,
}

/// The bytes a ring of `side`-pixel views takes (colour, depth, semantics, instances).
pub fn ring_bytes(side: u32) -> usize {
    VIEW_COUNT * (side as usize).pow(2) * (3 + 4 + 2 + 4)
}

impl PanoramaCache {
    /// A cache of `side`-pixel views holding at most `budget_bytes` (at least one ring is
    /// always kept).
    pub fn new(side: u32, budget_bytes: usize) -> Self {
        Self {
            budget_bytes,
            side,
            state: Mutex::new(CacheState::default()),
        }
    }

    /// The view side in pixels.
    pub fn side(&self) -> u32 {
        self.side
    }

    /// How many rings were made so far (cache misses).
    pub fn renders(&self) -> usize {
        self.state.lock().map_or(0, |s| s.made)
    }

    /// The ring at `position`: of a fixed place (a viewpoint), rendered on first use and
    /// cached; of any other position (`place` is `None`), rendered every time.
    pub fn ring(
        &self,
        scene: &str,
        place: Option<usize>,
        position: [f64; 3],
        rasteriser: &Rasteriser,
    ) -> Result<Ring> {
        let render = || -> Result<Ring> {
            Ok(Arc::new(rasteriser.render_views(
                position,
                0.0,
                0.0,
                VIEW_COUNT,
                self.side,
                &view_options(),
            )?))
        };
        match place {
            Some(viewpoint) => self.cached(scene, viewpoint, ring_bytes(self.side), render),
            None => render(),
        }
    }

    /// Viewpoint `viewpoint`'s ring in `scene`, made by `make` on first use and cached as
    /// taking `bytes`.
    pub fn cached(
        &self,
        scene: &str,
        viewpoint: usize,
        bytes: usize,
        make: impl FnOnce() -> Result<Ring>,
    ) -> Result<Ring> {
        let key = (scene.to_string(), viewpoint);
        if let Some(r) = self.lock()?.rings.get(&key) {
            return Ok(r.clone());
        }
        // Made outside the lock, so other viewpoints are not held up.
        let ring = make()?;
        let mut s = self.lock()?;
        if let Some(r) = s.rings.get(&key) {
            return Ok(r.clone());
        }
        s.made += 1;
        while s.bytes + bytes > self.budget_bytes {
            let Some((old, size)) = s.order.pop_front() else {
                break;
            };
            s.rings.remove(&old);
            s.bytes -= size;
        }
        s.rings.insert(key.clone(), ring.clone());
        s.order.push_back((key, bytes));
        s.bytes += bytes;
        Ok(ring)
    }

    fn lock(&self) -> Result<std::sync::MutexGuard<'_, CacheState>> {
        self.state
            .lock()
            .map_err(|_| EnvError::Config("panorama cache: a renderer thread panicked".into()))
    }
}

/// The eight views at `heading` (view `k` looks `k · 45°` right of it), derived from a ring
/// rendered at headings `0, 45°, …` (see the module documentation), with every channel the
/// ring has.
pub fn turn_ring(ring: &[Frame], heading: f64) -> Result<Vec<Frame>> {
    turn_ring_channels(ring, heading, true)
}

/// [`turn_ring`], with the depth, semantic and instance channels only when `labels` (colour
/// alone is what an image observation needs, and a third of the work).
pub fn turn_ring_channels(ring: &[Frame], heading: f64, labels: bool) -> Result<Vec<Frame>> {
    if ring.len() != VIEW_COUNT || !heading.is_finite() {
        return Err(EnvError::Config(format!(
            "panorama: {} views and heading {heading} (expected {VIEW_COUNT} views and a finite heading)",
            ring.len()
        )));
    }
    let (w, h) = (ring[0].width as usize, ring[0].height as usize);
    // 90° field of view: the focal length is half the width.
    let f = w as f64 / 2.0;
    let n = w * h;
    Ok((0..VIEW_COUNT)
        .map(|j| {
            let yaw = heading + j as f64 * FRAC_PI_4;
            // Per output column: the source view, its column, and 1/rz, the factor that turns
            // the source's depth and row offset into this view's.
            let columns: Vec<(usize, usize, f64)> = (0..w)
                .map(|x| {
                    let u = (x as f64 + 0.5 - w as f64 / 2.0) / f;
                    let k = ((yaw + u.atan()) / FRAC_PI_4)
                        .round()
                        .rem_euclid(VIEW_COUNT as f64) as usize;
                    let (s, c) = (yaw - k as f64 * FRAC_PI_4).sin_cos();
                    // The ray (u, v, 1) of the output view, in the source view's frame.
                    let (rx, rz) = (u * c + s, -u * s + c);
                    let xs = ((rx / rz * f + w as f64 / 2.0).floor() as i64).clamp(0, w as i64 - 1);
                    (k, xs as usize, 1.0 / rz)
                })
                .collect();
            // Per output pixel, the source pixel (view, index): the source row is linear in
            // the output row, `h/2 − (h/2 − y − ½) / rz`.
            let mut sources: Vec<(u8, u32)> = Vec::with_capacity(n);
            let top = h as f64 / 2.0;
            for y in 0..h {
                let v = top - y as f64 - 0.5;
                sources.extend(columns.iter().map(|&(k, xs, inv)| {
                    let ys = ((top - v * inv) as usize).min(h - 1);
                    (k as u8, (ys * w + xs) as u32)
                }));
            }
            let mut rgb = vec![0u8; n * 3];
            for (dst, &(k, i)) in rgb.chunks_exact_mut(3).zip(&sources) {
                let i = i as usize * 3;
                dst.copy_from_slice(&ring[k as usize].rgb[i..i + 3]);
            }
            let channel = |get: &dyn Fn(&Frame) -> Option<&Vec<u32>>| -> Option<Vec<u32>> {
                get(&ring[0])?;
                Some(
                    sources
                        .iter()
                        .map(|&(k, i)| get(&ring[k as usize]).map_or(0, |c| c[i as usize]))
                        .collect(),
                )
            };
            let (depth, semantic, instance) = if labels {
                let depth = ring[0].depth.as_ref().map(|_| {
                    sources
                        .iter()
                        .enumerate()
                        .map(|(o, &(k, i))| {
                            let d = ring[k as usize]
                                .depth
                                .as_ref()
                                .map_or(f32::INFINITY, |d| d[i as usize]);
                            (d as f64 * columns[o % w].2) as f32
                        })
                        .collect()
                });
                let semantic = ring[0].semantic.as_ref().map(|_| {
                    sources
                        .iter()
                        .map(|&(k, i)| {
                            ring[k as usize]
                                .semantic
                                .as_ref()
                                .map_or(0, |s| s[i as usize])
                        })
                        .collect()
                });
                (depth, semantic, channel(&|f: &Frame| f.instance.as_ref()))
            } else {
                (None, None, None)
            };
            Frame {
                width: w as u32,
                height: h as u32,
                rgb,
                depth,
                semantic,
                instance,
            }
        })
        .collect())
}
