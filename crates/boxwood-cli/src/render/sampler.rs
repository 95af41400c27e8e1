//! Well-spread sample points for the dimensions that matter most: where in the pixel, which point of
//! the sun, and which direction the first bounce takes.
//!
//! Independent random points clump; at 16 samples per pixel that clumping is most of the visible grain
//! in penumbrae and sky-lit shadows. Each of these dimensions instead takes the first `spp` points of
//! the R2 sequence (Roberts 2018), a 2D low-discrepancy sequence, rotated by a random offset per pixel
//! (Cranley-Patterson, which keeps the estimate unbiased) and visited in a random order per dimension,
//! so the dimensions do not correlate with one another.

use super::rng::Rng;

/// The plastic number, the basis of the R2 sequence's irrational steps.
const PLASTIC: f64 = 1.324_717_957_244_746;

/// The 2D dimensions that are stratified, in the order [`PixelSampler::point`] takes them.
pub const DIMS: usize = 3;
pub const PIXEL: usize = 0;
pub const SUN: usize = 1;
pub const BOUNCE: usize = 2;

/// The stratified points of one pixel: per dimension, a rotation and an order.
#[derive(Clone, Copy, Debug)]
pub struct PixelSampler {
    spp: u64,
    dims: [Dim; DIMS],
}

#[derive(Clone, Copy, Debug)]
struct Dim {
    rotation: [f64; 2],
    /// The order `(a * s + b) mod spp`, a permutation since `a` is coprime with `spp`.
    a: u64,
    b: u64,
}

impl PixelSampler {
    /// The sampler of pixel `pixel` for `spp` samples, drawing its rotations and orders from `rng`.
    pub fn new(spp: u32, rng: &mut Rng) -> Self {
        let spp = u64::from(spp.max(1));
        let dims = [(); DIMS].map(|_| {
            let rotation = [f64::from(rng.next_f32()), f64::from(rng.next_f32())];
            let mut a = 1 + rng.next_u64() % spp;
            while gcd(a, spp) != 1 {
                a += 1;
            }
            Dim {
                rotation,
                a,
                b: rng.next_u64() % spp,
            }
        });
        Self { spp, dims }
    }

    /// Sample `sample`'s point in `[0, 1)^2` for dimension `dim`.
    pub fn point(&self, dim: usize, sample: u32) -> [f32; 2] {
        let d = &self.dims[dim];
        let index = (d.a * u64::from(sample) + d.b) % self.spp;
        let r2 = r2(index);
        [0, 1].map(|k| {
            let x = (r2[k] + d.rotation[k]).fract();
            // Rounding to f32 may reach 1.0; keep the interval half-open.
            (x as f32).min(1.0 - f32::EPSILON / 2.0)
        })
    }
}

/// Point `i` of the R2 sequence.
fn r2(i: u64) -> [f64; 2] {
    let step = [1.0 / PLASTIC, 1.0 / (PLASTIC * PLASTIC)];
    step.map(|s| (0.5 + s * i as f64).fract())
}

fn gcd(mut a: u64, mut b: u64) -> u64 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orders_are_permutations() {
        for spp in [1, 2, 7, 12, 16, 100] {
            let mut rng = Rng::for_sample(5, spp as u64, 0);
            let sampler = PixelSampler::new(spp, &mut rng);
            for d in &sampler.dims {
                let mut seen: Vec<u64> = (0..u64::from(spp))
                    .map(|s| (d.a * s + d.b) % u64::from(spp))
                    .collect();
                seen.sort_unstable();
                assert_eq!(seen, (0..u64::from(spp)).collect::<Vec<_>>(), "spp {spp}");
            }
        }
    }

    #[test]
    fn points_are_stratified() {
        // 16 points over a 4x4 grid of cells: a low-discrepancy set leaves no cell with more than 3,
        // where independent points would often pile 4 or more into one.
        let mut rng = Rng::for_sample(1, 2, 3);
        let sampler = PixelSampler::new(16, &mut rng);
        for dim in 0..DIMS {
            let mut cells = [0; 16];
            for s in 0..16 {
                let [x, y] = sampler.point(dim, s);
                assert!((0.0..1.0).contains(&x) && (0.0..1.0).contains(&y));
                cells[(x * 4.0) as usize * 4 + (y * 4.0) as usize] += 1;
            }
            assert!(cells.iter().all(|&c| c <= 3), "dim {dim}: {cells:?}");
        }
    }
}
