//! Binding of the imaging kernels (`imaging-kernels`): C-contiguous NumPy arrays in, NumPy arrays out.

use imaging_kernels::contours::{particle_contour, Contour, Detection};
use imaging_kernels::filters::{correlate1d as correlate, Border};
use imaging_kernels::iso::{largest_iso_loop as iso_loop, Iso};
use imaging_kernels::{polygon, shape};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A box of a label image: row start, row stop, column start, column stop.
type PixelBox = (usize, usize, usize, usize);
/// One particle for Python: label, points (or None), skimage fallback `(field, level, row0, col0)` (or None).
type ParticleContour<'py> = (i64, Option<Bound<'py, PyAny>>, Option<Bound<'py, PyAny>>);
/// Angles (radians) and radii of a polar profile.
type PolarProfile<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

fn dims<T: numpy::Element>(a: &PyReadonlyArray2<T>) -> (usize, usize) {
    let s = a.shape();
    (s[0], s[1])
}

fn points<'py>(py: Python<'py>, p: Vec<[f64; 2]>) -> PyResult<Bound<'py, PyAny>> {
    let n = p.len();
    Ok(PyArray1::from_vec(py, p.into_iter().flatten().collect())
        .reshape([n, 2])?
        .into_any())
}

/// Rows `(label, row0, row1, col0, col1)` of `boxes` (n, 5), each a non-empty box inside `rows x cols`.
fn label_boxes(
    boxes: &PyReadonlyArray2<i64>,
    rows: usize,
    cols: usize,
) -> PyResult<Vec<(i32, PixelBox)>> {
    let bx = boxes.as_array();
    if bx.ncols() != 5 {
        return Err(PyValueError::new_err(
            "boxes must be (n, 5): label, row0, row1, col0, col1",
        ));
    }
    bx.rows()
        .into_iter()
        .map(|b| {
            let ok = b[1] >= 0
                && b[1] < b[2]
                && b[2] as usize <= rows
                && b[3] >= 0
                && b[3] < b[4]
                && b[4] as usize <= cols;
            if !ok {
                return Err(PyValueError::new_err(format!(
                    "box {b} outside the {rows} x {cols} labels"
                )));
            }
            Ok((
                b[0] as i32,
                (b[1] as usize, b[2] as usize, b[3] as usize, b[4] as usize),
            ))
        })
        .collect()
}

fn border(mode: &str) -> PyResult<Border> {
    match mode {
        "reflect" => Ok(Border::Reflect),
        "constant" => Ok(Border::Zero),
        _ => Err(PyValueError::new_err(format!(
            "mode must be 'reflect' or 'constant' (cval 0), got {mode:?}"
        ))),
    }
}

/// Add the imaging functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(correlate1d, m)?)?;
    m.add_function(wrap_pyfunction!(canny_masked, m)?)?;
    m.add_function(wrap_pyfunction!(largest_iso_loop, m)?)?;
    m.add_function(wrap_pyfunction!(particle_contours, m)?)?;
    m.add_function(wrap_pyfunction!(bin_mean, m)?)?;
    m.add_function(wrap_pyfunction!(histogram, m)?)?;
    m.add_function(wrap_pyfunction!(decode_png, m)?)?;
    m.add_function(wrap_pyfunction!(label_regions, m)?)?;
    m.add_function(wrap_pyfunction!(solidities, m)?)?;
    m.add_function(wrap_pyfunction!(resample_closed, m)?)?;
    m.add_function(wrap_pyfunction!(polar_radii, m)?)?;
    m.add_function(wrap_pyfunction!(radius_method, m)?)?;
    m.add_function(wrap_pyfunction!(gradient_angularity, m)?)?;
    m.add_function(wrap_pyfunction!(wadell_roundness, m)?)?;
    m.add_function(wrap_pyfunction!(efd_coefficients, m)?)?;
    m.add_function(wrap_pyfunction!(feret, m)?)?;
    m.add_function(wrap_pyfunction!(sieve_size, m)?)?;
    m.add_function(wrap_pyfunction!(shape_measures, m)?)?;
    m.add_function(wrap_pyfunction!(scale_to_f32, m)?)?;
    Ok(())
}

/// `scipy.ndimage.correlate1d` of a float32 image (float32 out), modes "reflect" and "constant" (cval 0).
#[pyfunction]
pub fn correlate1d<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<f32>,
    weights: PyReadonlyArray1<f64>,
    axis: usize,
    mode: &str,
) -> PyResult<Bound<'py, PyAny>> {
    if axis > 1 || weights.len() == 0 {
        return Err(PyValueError::new_err(
            "axis must be 0 or 1 and the weights non-empty",
        ));
    }
    let (h, w) = dims(&a);
    let out = correlate(
        a.as_slice()?,
        h,
        w,
        weights.as_slice()?,
        axis,
        border(mode)?,
    );
    Ok(PyArray1::from_vec(py, out).reshape([h, w])?.into_any())
}

/// `skimage.feature.canny(image, sigma, mask=mask)` (default thresholds) of a float32 image that is 0
/// outside `mask`; `weights`: the Gaussian's 1-D correlation weights.
#[pyfunction]
pub fn canny_masked<'py>(
    py: Python<'py>,
    image: PyReadonlyArray2<f32>,
    mask: PyReadonlyArray2<bool>,
    weights: PyReadonlyArray1<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let (h, w) = dims(&image);
    if dims(&mask) != (h, w) {
        return Err(PyValueError::new_err("image and mask shapes differ"));
    }
    let e = imaging_kernels::canny::canny_masked(
        image.as_slice()?,
        mask.as_slice()?,
        h,
        w,
        weights.as_slice()?,
    );
    Ok(PyArray1::from_vec(py, e).reshape([h, w])?.into_any())
}

fn loop_result<'py>(py: Python<'py>, r: Iso) -> PyResult<(Option<Bound<'py, PyAny>>, bool)> {
    Ok(match r {
        Iso::Loop(p) => (Some(points(py, p)?), false),
        Iso::NoLoop => (None, false),
        Iso::Fallback => (None, true),
    })
}

/// Largest closed iso-line of a float32 or float64 field as (row, col) points, as skimage's
/// `find_contours`; returns `(points or None, fallback)`, `fallback` True when skimage must decide.
#[pyfunction]
pub fn largest_iso_loop<'py>(
    py: Python<'py>,
    f: &Bound<'py, PyAny>,
    level: f64,
) -> PyResult<(Option<Bound<'py, PyAny>>, bool)> {
    if let Ok(a) = f.extract::<PyReadonlyArray2<f32>>() {
        let (h, w) = dims(&a);
        let r = iso_loop(a.as_slice()?, h, w, level);
        return loop_result(py, r);
    }
    let a: PyReadonlyArray2<f64> = f.extract()?;
    let (h, w) = dims(&a);
    let r = iso_loop(a.as_slice()?, h, w, level);
    loop_result(py, r)
}

/// Contours of the particles of a threshold segmentation (see `pavedem.imaging.segment.particle_contours`).
///
/// `boxes` (n, 5): label, row start, row stop, column start, column stop at detection resolution.
/// Returns one `(label, points or None, fallback or None)` per box: points (K, 2) as (x, y) in the image
/// frame; fallback `(field, level, row0, col0)` where skimage must trace the field.
#[pyfunction]
#[pyo3(signature = (labels, field, image, boxes, factor, sign, otsu, canny_weights, field_weights))]
#[allow(clippy::too_many_arguments)]
pub fn particle_contours<'py>(
    py: Python<'py>,
    labels: PyReadonlyArray2<i32>,
    field: PyReadonlyArray2<f32>,
    image: PyReadonlyArray2<f32>,
    boxes: PyReadonlyArray2<i64>,
    factor: usize,
    sign: f32,
    otsu: f64,
    canny_weights: PyReadonlyArray1<f64>,
    field_weights: PyReadonlyArray1<f64>,
) -> PyResult<Vec<ParticleContour<'py>>> {
    let (rows, cols) = dims(&labels);
    let (full_rows, full_cols) = dims(&image);
    if dims(&field) != (rows, cols)
        || factor == 0
        || (factor > 1 && (full_rows < rows * factor || full_cols < cols * factor))
    {
        return Err(PyValueError::new_err(
            "labels and field must have one shape, the image that shape times factor (>= 1)",
        ));
    }
    let spec = label_boxes(&boxes, rows, cols)?;
    let d = Detection {
        labels: labels.as_slice()?,
        field: field.as_slice()?,
        rows,
        cols,
        image: image.as_slice()?,
        full_rows,
        full_cols,
        factor,
        sign,
        otsu,
        canny_w: canny_weights.as_slice()?,
        field_w: field_weights.as_slice()?,
    };
    let found: Vec<Contour> = py.allow_threads(|| {
        spec.iter()
            .map(|&(l, b)| particle_contour(&d, l, b))
            .collect()
    });
    let mut out = Vec::with_capacity(found.len());
    for ((label, _), c) in spec.iter().zip(found) {
        out.push(match c {
            Contour::Loop(p) => (*label as i64, Some(points(py, p)?), None),
            Contour::NoLoop => (*label as i64, None, None),
            Contour::Fallback {
                field,
                rows,
                cols,
                level,
                row0,
                col0,
            } => {
                let f = PyArray1::from_vec(py, field)
                    .reshape([rows, cols])?
                    .into_any();
                (
                    *label as i64,
                    None,
                    Some((f, level, row0, col0).into_pyobject(py)?.into_any()),
                )
            }
        });
    }
    Ok(out)
}

/// Mean over `f x f` blocks of a float32 image (a last partial row or column of blocks dropped).
#[pyfunction]
pub fn bin_mean<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<f32>,
    f: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let (h, w) = dims(&a);
    if f == 0 || f > h || f > w {
        return Err(PyValueError::new_err(format!(
            "binning factor {f} must be between 1 and the image size {h} x {w}"
        )));
    }
    let (out, bh, bw) = imaging_kernels::detect::bin_mean(a.as_slice()?, h, w, f);
    Ok(PyArray1::from_vec(py, out).reshape([bh, bw])?.into_any())
}

/// Counts of `int((v - lo) * k)` (float32 arithmetic) over a float32 image, `bins` bins (the last one
/// also takes anything above).
#[pyfunction]
pub fn histogram<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<f32>,
    lo: f32,
    k: f32,
    bins: usize,
) -> PyResult<Bound<'py, PyArray1<u64>>> {
    if bins == 0 || !(lo.is_finite() && k.is_finite() && k > 0.0) {
        return Err(PyValueError::new_err(
            "histogram needs bins >= 1, a finite lo and a finite scale k > 0",
        ));
    }
    let counts = imaging_kernels::detect::histogram(a.as_slice()?, lo, k, bins)
        .ok_or_else(|| PyValueError::new_err("histogram: a value below lo (or NaN)"))?;
    Ok(PyArray1::from_vec(py, counts))
}

/// Decode PNG bytes into a uint8 / uint16 array (H, W) or (H, W, C); None for layouts left to Pillow
/// (palette, grey with alpha, 16-bit colour, under 8 bits, animation). Corrupt data raises ValueError;
/// a header over `max_pixels` (width x height, checked before allocating) raises ValueError whose
/// message starts with "pixel limit: ".
#[pyfunction]
#[pyo3(signature = (data, max_pixels=100_000_000))]
pub fn decode_png<'py>(
    py: Python<'py>,
    data: &[u8],
    max_pixels: u64,
) -> PyResult<Option<Bound<'py, PyAny>>> {
    use imaging_kernels::png_decode::Pixels;
    let Some((px, h, w, c)) = py
        .allow_threads(|| imaging_kernels::png_decode::decode_png(data, max_pixels))
        .map_err(PyValueError::new_err)?
    else {
        return Ok(None);
    };
    let shape: Vec<usize> = if c == 1 { vec![h, w] } else { vec![h, w, c] };
    Ok(Some(match px {
        Pixels::U8(v) => PyArray1::from_vec(py, v).reshape(shape)?.into_any(),
        Pixels::U16(v) => PyArray1::from_vec(py, v).reshape(shape)?.into_any(),
    }))
}

/// 4-connected components of a boolean image (after filling its holes when `fill_holes`), numbered
/// 1.. in raster order as `scipy.ndimage.label`: `(labels int32, boxes (n, 4) [row0, row1, col0, col1],
/// areas (n,))`.
#[pyfunction]
pub fn label_regions<'py>(
    py: Python<'py>,
    fg: PyReadonlyArray2<bool>,
    fill_holes: bool,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    use imaging_kernels::detect;
    let (h, w) = dims(&fg);
    let src = fg.as_slice()?;
    let (lab, boxes, areas) = py.allow_threads(|| {
        let filled;
        let m = if fill_holes && h > 0 && w > 0 {
            filled = detect::fill_holes(src, h, w);
            &filled[..]
        } else {
            src
        };
        detect::label4(m, h, w)
    });
    let n = boxes.len();
    let b: Vec<i64> = boxes.into_iter().flatten().map(|v| v as i64).collect();
    Ok((
        PyArray1::from_vec(py, lab).reshape([h, w])?.into_any(),
        PyArray1::from_vec(py, b).reshape([n, 4])?.into_any(),
        PyArray1::from_vec(
            py,
            areas.into_iter().map(|v| v as i64).collect::<Vec<i64>>(),
        )
        .into_any(),
    ))
}

/// Solidity (pixel count over pixel-corner convex-hull area) of each `(label, row0, row1, col0, col1)`
/// in `boxes` (n, 5) of an int32 label image.
#[pyfunction]
pub fn solidities<'py>(
    py: Python<'py>,
    labels: PyReadonlyArray2<i32>,
    boxes: PyReadonlyArray2<i64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (rows, cols) = dims(&labels);
    let lab = labels.as_slice()?;
    let out = label_boxes(&boxes, rows, cols)?
        .into_iter()
        .map(|(l, b)| imaging_kernels::detect::solidity(lab, cols, l, b))
        .collect();
    Ok(PyArray1::from_vec(py, out))
}

fn xy(a: &PyReadonlyArray2<f64>) -> PyResult<Vec<[f64; 2]>> {
    if a.shape()[1] != 2 || a.shape()[0] == 0 {
        return Err(PyValueError::new_err(format!(
            "expected (K, 2) points with K >= 1, got shape {:?}",
            a.shape()
        )));
    }
    Ok(a.as_slice()?
        .chunks_exact(2)
        .map(|p| [p[0], p[1]])
        .collect())
}

/// A closed outline (K, 2), K >= 3, of finite coordinates.
fn outline(a: &PyReadonlyArray2<f64>) -> PyResult<Vec<[f64; 2]>> {
    let c = xy(a)?;
    if c.len() < 3 || c.iter().flatten().any(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "an outline needs >= 3 finite (x, y) points, got shape {:?}",
            a.shape()
        )));
    }
    Ok(c)
}

fn step_deg(step: f64) -> PyResult<f64> {
    if step > 0.0 && step <= 90.0 {
        Ok(step)
    } else {
        Err(PyValueError::new_err(format!(
            "step_deg must be in (0, 90], got {step}"
        )))
    }
}

/// `n` points at equal arc length along the closed polygon `c` (K, 2), from its first vertex.
#[pyfunction]
pub fn resample_closed<'py>(
    py: Python<'py>,
    c: PyReadonlyArray2<f64>,
    n: usize,
) -> PyResult<Bound<'py, PyAny>> {
    if n < 3 {
        return Err(PyValueError::new_err(format!("n must be >= 3, got {n}")));
    }
    points(py, polygon::resample(&outline(&c)?, n))
}

/// Polar radii of the closed polygon `c` (K, 2) from `centre` at `0, step_deg, ..., 360 - step_deg`
/// degrees: (angles in radians, radii), the farthest edge crossing of each ray.
#[pyfunction]
pub fn polar_radii<'py>(
    py: Python<'py>,
    c: PyReadonlyArray2<f64>,
    centre: (f64, f64),
    step_deg: f64,
) -> PyResult<PolarProfile<'py>> {
    let (ang, r) = shape::polar_radii_at(
        &outline(&c)?,
        [centre.0, centre.1],
        self::step_deg(step_deg)?,
    );
    Ok((PyArray1::from_vec(py, ang), PyArray1::from_vec(py, r)))
}

/// Masad's radius method on a counter-clockwise polygon: (Form 2D, radius angularity).
#[pyfunction]
pub fn radius_method(c: PyReadonlyArray2<f64>, step_deg: f64) -> PyResult<(f64, f64)> {
    Ok(shape::radius_method(
        &outline(&c)?,
        self::step_deg(step_deg)?,
    ))
}

/// Gradient angularity (degrees) of a resampled counter-clockwise outline, normals smoothed by `sigma` points.
#[pyfunction]
pub fn gradient_angularity(c: PyReadonlyArray2<f64>, sigma: f64) -> PyResult<f64> {
    Ok(shape::gradient_angularity(&outline(&c)?, sigma))
}

/// Wadell roundness of a resampled counter-clockwise outline with inscribed radius `r_inscribed`.
#[pyfunction]
pub fn wadell_roundness(
    c: PyReadonlyArray2<f64>,
    r_inscribed: f64,
    sigma_frac: f64,
) -> PyResult<f64> {
    if !(r_inscribed > 0.0 && r_inscribed.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "r_inscribed must be > 0, got {r_inscribed}"
        )));
    }
    Ok(shape::wadell_roundness(
        &outline(&c)?,
        r_inscribed,
        sigma_frac,
    ))
}

/// Unnormalised elliptic Fourier coefficients (order, 4): a_n, b_n, c_n, d_n.
#[pyfunction]
pub fn efd_coefficients<'py>(
    py: Python<'py>,
    c: PyReadonlyArray2<f64>,
    order: usize,
) -> PyResult<Bound<'py, PyAny>> {
    if order == 0 {
        return Err(PyValueError::new_err("order must be >= 1"));
    }
    let e = shape::efd_coefficients(&outline(&c)?, order);
    Ok(PyArray1::from_vec(py, e.into_iter().flatten().collect())
        .reshape([order, 4])?
        .into_any())
}

/// Caliper dimensions of the convex hull of the points (H, 2): (feret_max, feret_min, length).
#[pyfunction]
pub fn feret(points: PyReadonlyArray2<f64>) -> PyResult<(f64, f64, f64)> {
    Ok(imaging_kernels::outline::feret(&polygon::convex_hull(
        &outline(&points)?,
    )))
}

/// Side of the smallest square holding the points (H, 2) in some orientation, scanning `n_angles`
/// orientations over 90 degrees and refining the best.
#[pyfunction]
pub fn sieve_size(points: PyReadonlyArray2<f64>, n_angles: usize) -> PyResult<f64> {
    if n_angles == 0 {
        return Err(PyValueError::new_err("n_angles must be >= 1"));
    }
    Ok(imaging_kernels::outline::sieve_size(
        &polygon::convex_hull(&outline(&points)?),
        n_angles,
    ))
}

/// Every measured quantity of a resampled counter-clockwise outline (see `imaging_kernels::shape::Measures`),
/// as a dict; `efd` holds the normalised amplitudes of harmonics 1..=efd_order.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
pub fn shape_measures<'py>(
    py: Python<'py>,
    c: PyReadonlyArray2<f64>,
    ga_sigma: f64,
    form_step_deg: f64,
    efd_order: usize,
    roundness_sigma: f64,
    inscribed_tol: f64,
    sieve_angles: usize,
) -> PyResult<Bound<'py, PyDict>> {
    if efd_order == 0 || sieve_angles == 0 || inscribed_tol.is_nan() || inscribed_tol <= 0.0 {
        return Err(PyValueError::new_err(
            "efd_order and sieve_angles must be >= 1 and inscribed_tol > 0",
        ));
    }
    let cfg = shape::Config {
        ga_sigma,
        form_step_deg: step_deg(form_step_deg)?,
        efd_order,
        roundness_sigma,
        inscribed_tol,
        sieve_angles,
    };
    let c = outline(&c)?;
    let m = py.allow_threads(|| shape::measures(&c, &cfg));
    let d = PyDict::new(py);
    for (k, v) in [
        ("area", m.area),
        ("perimeter", m.perimeter),
        ("hull_area", m.hull_area),
        ("hull_perimeter", m.hull_perimeter),
        ("feret_max", m.feret_max),
        ("feret_min", m.feret_min),
        ("length", m.length),
        ("sieve_size", m.sieve_size),
        ("r_inscribed", m.r_inscribed),
        ("r_circumscribed", m.r_circumscribed),
        ("ga", m.ga),
        ("form2d", m.form2d),
        ("radius_angularity", m.radius_angularity),
        ("roundness", m.roundness),
    ] {
        d.set_item(k, v)?;
    }
    d.set_item("efd", PyArray1::from_vec(py, m.efd))?;
    Ok(d)
}

/// `np.multiply(a, scale, dtype=np.float32)` of a uint8 or uint16 image (each value cast to float32, then
/// multiplied by `scale` in float32).
#[pyfunction]
pub fn scale_to_f32<'py>(
    py: Python<'py>,
    a: &Bound<'py, PyAny>,
    scale: f32,
) -> PyResult<Bound<'py, PyAny>> {
    fn go<'py, T: numpy::Element + Copy + Into<f32>>(
        py: Python<'py>,
        a: PyReadonlyArray2<T>,
        scale: f32,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (h, w) = dims(&a);
        let out: Vec<f32> = a.as_slice()?.iter().map(|&v| v.into() * scale).collect();
        Ok(PyArray1::from_vec(py, out).reshape([h, w])?.into_any())
    }
    if let Ok(x) = a.extract::<PyReadonlyArray2<u8>>() {
        return go(py, x, scale);
    }
    go(py, a.extract::<PyReadonlyArray2<u16>>()?, scale)
}
