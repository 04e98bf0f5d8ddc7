//! Per-particle image kernels of pavedem's imaging chain (`pavedem.imaging.segment`).
//!
//! The Python chain calls scipy.ndimage and scikit-image once per particle crop; on crops of a few hundred
//! pixels the per-call overhead is most of the time. These kernels do the same arithmetic in one pass per
//! particle, so the results are bit-identical to the library functions they replace (tests in
//! `tests/imaging/test_kernels.py` compare them):
//!
//! * [`filters`]: `scipy.ndimage.correlate1d` (float32 in and out, float64 accumulation), Gaussian, Sobel;
//! * [`canny`]: `skimage.feature.canny(image, sigma, mask=mask)` with its default thresholds;
//! * [`iso`]: the largest closed iso-line of `skimage.measure.find_contours`, from the same start point;
//! * [`detect`]: the block mean and the threshold histogram of the whole-image detection step;
//! * [`contours`]: the particle contour of `pavedem.imaging.segment.particle_contours` (Canny level, then
//!   the iso-line of the particle's own neighbourhood).
//!
//! [`shape`] computes the shape indices of `pavedem.shape.indices` on one outline, with the polygon
//! geometry of [`polygon`] and the angle-by-point loops of [`outline`]; [`png_decode`] reads PNG files (the
//! `png` crate) for the chain's first step.
//!
//! Images are row-major slices with explicit `(rows, cols)`.

pub mod canny;
pub mod contours;
pub mod detect;
pub mod filters;
pub mod iso;
pub mod outline;
pub mod png_decode;
pub mod polygon;
pub mod shape;
