//! Python values in and out: numpy arrays of any numeric dtype (or nested
//! lists) to checked `f64` vectors, 4x4 poses to arrays, dicts to JSON.

use crate::errors::{FormatError, InputError};
use lumped::filter::KeypointDetection;
use lumped_formats::format::Rows;
use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};

/// `json.dumps`'s `default` hook: numpy arrays and scalars as Python lists
/// and numbers (`tolist()` covers both).
#[pyfunction]
pub fn jsonable<'py>(o: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    if o.hasattr("tolist")? {
        return o.call_method0("tolist");
    }
    Err(PyTypeError::new_err(format!("{} is not JSON serialisable", o.get_type().name()?)))
}

/// A JSON value from a `str` of JSON text or from a Python object (dicts,
/// lists, numbers, numpy arrays). NaN and infinities are refused: FORMATS.md
/// files have none.
pub fn json(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<serde_json::Value> {
    let py = obj.py();
    let text: String = if let Ok(s) = obj.cast::<PyString>() {
        s.to_cow()?.into_owned()
    } else {
        let kwargs = PyDict::new(py);
        kwargs.set_item("default", wrap_pyfunction!(jsonable, py)?)?;
        kwargs.set_item("allow_nan", false)?;
        let dumped = py.import("json")?.call_method("dumps", (obj,), Some(&kwargs));
        dumped.map_err(|e| InputError::new_err(format!("{what}: not expressible as JSON: {}", e.value(py))))?.extract()?
    };
    serde_json::from_str(&text).map_err(|e| FormatError::new_err(format!("{what}: not JSON: {e}")))
}

/// `numpy.ascontiguousarray`, looked up once.
static AS_CONTIGUOUS: PyOnceLock<Py<PyAny>> = PyOnceLock::new();

/// `obj` as a C-contiguous float64 array: its values and shape. Anything
/// numpy cannot read as numbers is an `InputError` naming `what`. A float64
/// array is read as it is; anything else goes through
/// `numpy.ascontiguousarray` (lists, other dtypes, strided views).
pub fn array(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let py = obj.py();
    if obj.is_none() {
        // numpy reads None as NaN: say what is missing instead.
        return Err(InputError::new_err(format!("{what}: an array is needed, not None")));
    }
    let read = |a: &Bound<'_, PyArrayDyn<f64>>| a.to_vec().ok().map(|v| (v, a.shape().to_vec()));
    if let Some(got) = obj.cast::<PyArrayDyn<f64>>().ok().and_then(read) {
        return Ok(got);
    }
    let f = AS_CONTIGUOUS.get_or_try_init(py, || py.import("numpy")?.getattr("ascontiguousarray").map(Bound::unbind))?;
    let a = f
        .bind(py)
        .call1((obj, "float64"))
        .map_err(|e| InputError::new_err(format!("{what}: not an array of numbers ({})", e.value(py))))?;
    let a = a.cast::<PyArrayDyn<f64>>()?;
    read(a).ok_or_else(|| InputError::new_err(format!("{what}: not contiguous after conversion")))
}

/// A thread count for a step: 1 to the core's `MAX_THREADS`.
pub fn threads(threads: usize) -> PyResult<()> {
    if (1..=lumped::filter::MAX_THREADS).contains(&threads) {
        Ok(())
    } else {
        Err(InputError::new_err(format!("threads: {threads}; 1 to {}", lumped::filter::MAX_THREADS)))
    }
}

/// A 1-D array of numbers.
pub fn vector(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    let (v, shape) = array(obj, what)?;
    match shape.len() {
        1 => Ok(v),
        _ => Err(InputError::new_err(format!("{what}: a 1-D array is needed, not shape {shape:?}"))),
    }
}

/// An (n, 2) array of pairs; an empty list or array is no pairs.
pub fn pairs(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<[f64; 2]>> {
    let (v, shape) = array(obj, what)?;
    match shape.as_slice() {
        [0] => Ok(Vec::new()),
        [_, 2] => Ok(v.chunks_exact(2).map(|p| [p[0], p[1]]).collect()),
        _ => Err(InputError::new_err(format!("{what}: an (n, 2) array is needed, not shape {shape:?}"))),
    }
}

/// A row-major 4x4 transform.
pub fn rows(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Rows> {
    let (v, shape) = array(obj, what)?;
    if shape != [4, 4] {
        return Err(InputError::new_err(format!("{what}: a 4x4 array is needed, not shape {shape:?}")));
    }
    let mut m = [[0.0; 4]; 4];
    for (row, src) in m.iter_mut().zip(v.chunks_exact(4)) {
        row.copy_from_slice(src);
    }
    Ok(m)
}

/// A 4x4 numpy array (float64) of a row-major transform.
pub fn mat4<'py>(py: Python<'py>, m: &Rows) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<f64> = m.iter().flatten().copied().collect();
    Ok(PyArray1::from_vec(py, flat).reshape([4, 4])?.into_any())
}

/// A 1-D float64 numpy array.
pub fn vec1<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyAny> {
    PyArray1::from_vec(py, v).into_any()
}

/// An (n, m) float64 numpy array from rows of equal length `m`.
pub fn mat<'py>(py: Python<'py>, flat: Vec<f64>, n: usize, m: usize) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray1::from_vec(py, flat).reshape([n, m])?.into_any())
}

/// One list per camera. `None`: nothing seen; a list: one entry per camera
/// (`None` entries are empty); anything else is camera 0's (`one_camera`
/// tells the two apart: an ndarray of points, a tuple of keypoint arrays).
pub fn per_camera<T>(
    obj: Option<&Bound<'_, PyAny>>,
    cameras: usize,
    what: &str,
    one_camera: impl Fn(&Bound<'_, PyAny>) -> bool,
    each: impl Fn(&Bound<'_, PyAny>, &str) -> PyResult<Vec<T>>,
) -> PyResult<Vec<Vec<T>>> {
    let mut out: Vec<Vec<T>> = (0..cameras).map(|_| Vec::new()).collect();
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(out);
    };
    if one_camera(obj) {
        if let Some(first) = out.first_mut() {
            *first = each(obj, &format!("{what}[0]"))?;
        }
        return Ok(out);
    }
    let items: Vec<Bound<'_, PyAny>> = if let Ok(l) = obj.cast::<PyList>() {
        l.iter().collect()
    } else if let Ok(t) = obj.cast::<PyTuple>() {
        t.iter().collect()
    } else {
        return Err(InputError::new_err(format!(
            "{what}: a list with one entry per camera is needed (or one array for camera 0), not {}",
            obj.get_type().name()?
        )));
    };
    if items.len() > cameras {
        return Err(InputError::new_err(format!("{what}: {} lists for {cameras} cameras", items.len())));
    }
    for (c, item) in items.iter().enumerate() {
        if !item.is_none() {
            out[c] = each(item, &format!("{what}[{c}]"))?;
        }
    }
    Ok(out)
}

/// Whether `obj` is a numpy array (one camera's points or edges).
pub fn is_ndarray(obj: &Bound<'_, PyAny>) -> bool {
    obj.cast::<numpy::PyUntypedArray>().is_ok()
}

/// One camera's keypoints: `(ids, uv)` or `(ids, uv, confidences)`, with
/// `ids` whole numbers in 0..2^32, `uv` (n, 2) pixels, confidences in [0, 1]
/// (the core checks the range; 1 when not given).
pub fn keypoints(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<KeypointDetection<f64>>> {
    let parts: Vec<Bound<'_, PyAny>> = match obj.cast::<PyTuple>() {
        Ok(t) => t.iter().collect(),
        Err(_) => match obj.cast::<PyList>() {
            Ok(l) => l.iter().collect(),
            Err(_) => return Err(InputError::new_err(format!("{what}: a tuple (ids, uv[, confidences]) is needed"))),
        },
    };
    if !(2..=3).contains(&parts.len()) {
        return Err(InputError::new_err(format!("{what}: a tuple (ids, uv[, confidences]) is needed, not {} items", parts.len())));
    }
    let ids = vector(&parts[0], &format!("{what}.ids"))?;
    let uv = pairs(&parts[1], &format!("{what}.uv"))?;
    let conf = match parts.get(2) {
        Some(c) => vector(c, &format!("{what}.confidences"))?,
        None => vec![1.0; ids.len()],
    };
    if uv.len() != ids.len() || conf.len() != ids.len() {
        return Err(InputError::new_err(format!(
            "{what}: {} ids, {} pixels and {} confidences: one of each per keypoint",
            ids.len(),
            uv.len(),
            conf.len()
        )));
    }
    let id = |x: f64| -> PyResult<u32> {
        if x.fract() == 0.0 && (0.0..=f64::from(u32::MAX)).contains(&x) {
            Ok(x as u32)
        } else {
            Err(InputError::new_err(format!("{what}.ids: {x} is not a whole number in 0..2^32")))
        }
    };
    ids.iter().zip(uv).zip(conf).map(|((&i, uv), confidence)| Ok(KeypointDetection { id: id(i)?, uv, confidence })).collect()
}
