//! Tracking an image sequence with a camera file (`handsynth-vision`), as a task.
//!
//! The conversion of per-frame observations into a task (branch order, only good
//! observations become poses unless `keep_flagged`, frame selection) follows `handsynth
//! track` (crates/cli/src/cmd/track.rs), which lives in the binary and cannot be shared.

use std::path::PathBuf;

use handsynth_kinematics::Task;
use handsynth_vision::marker::{DetectorOptions, MarkerMode};
use handsynth_vision::pnp::PoseMethod;
use handsynth_vision::select::{select_frames, SelectOptions};
use handsynth_vision::sequence::ImageSequence;
use handsynth_vision::track::{
    task_from_frames, FingerLabels, FrameObservation, Quality, TrackOptions, Tracker,
};
use handsynth_vision::Camera;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::arrays;
use crate::choice::Choices;
use crate::error::{Error, Result};
use crate::task::PyTask;

/// Observation quality (output only).
const QUALITY: Choices<Quality> = Choices {
    arg: "quality",
    table: &[
        ("good", Quality::Good),
        ("ambiguous", Quality::Ambiguous),
        ("high_error", Quality::HighError),
        ("identity_doubtful", Quality::IdentityDoubtful),
    ],
};

/// ``mode=``.
const MODE: Choices<MarkerMode> = Choices {
    arg: "mode",
    table: &[
        ("contour", MarkerMode::Contour),
        ("thesis", MarkerMode::Thesis),
    ],
};

/// ``method=``.
const METHOD: Choices<PoseMethod> = Choices {
    arg: "method",
    table: &[
        ("ippe", PoseMethod::Ippe),
        ("rpp", PoseMethod::Rpp),
        ("oi", PoseMethod::OrthogonalIteration),
    ],
};

/// The result of :func:`track`.
#[pyclass(name = "Tracking", module = "handsynth", frozen)]
pub struct PyTracking {
    task: Task,
    frames: Vec<FrameObservation>,
    names: Vec<String>,
}

#[pymethods]
impl PyTracking {
    /// The task: ``camera_from_nail`` poses (mm, ``pose_frame = "camera"``) of the kept frames,
    /// branches index, middle, third, fourth, thumb; unobserved or flagged poses are NaN.
    #[getter]
    fn task(&self) -> PyTask {
        PyTask(self.task.clone())
    }

    /// Number of frames read.
    #[getter]
    fn frames_read(&self) -> usize {
        self.frames.len()
    }

    /// File names of all frames read, in order.
    #[getter]
    fn frame_names(&self) -> Vec<String> {
        self.names.clone()
    }

    /// Every marker observation of every frame read: dicts with ``frame``, ``name``,
    /// ``finger``, ``quality`` (``"good"``, ``"ambiguous"``, ``"high_error"``, ``"identity_doubtful"``),
    /// ``corners_px`` ((4, 2) array), ``camera_from_nail`` ((4, 4) array),
    /// ``reprojection_px``, ``ambiguity``, ``chosen_by_prior``, ``redetected``.
    #[getter]
    fn observations<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for f in &self.frames {
            for m in &f.markers {
                let d = PyDict::new(py);
                d.set_item("frame", f.index)?;
                d.set_item("name", self.names.get(f.index).cloned().unwrap_or_default())?;
                d.set_item("finger", m.finger.name())?;
                d.set_item("quality", QUALITY.name(m.quality))?;
                let c: Vec<f64> = m.corners_px.iter().flat_map(|p| [p.x, p.y]).collect();
                d.set_item("corners_px", arrays::to_py(py, c, &[4, 2])?)?;
                d.set_item(
                    "camera_from_nail",
                    arrays::to_py(
                        py,
                        arrays::matrix_rows(&m.camera_from_marker).to_vec(),
                        &[4, 4],
                    )?,
                )?;
                d.set_item("reprojection_px", m.reprojection_px)?;
                d.set_item("ambiguity", m.ambiguity)?;
                d.set_item("chosen_by_prior", m.chosen_by_prior)?;
                d.set_item("redetected", m.redetected)?;
                out.append(d)?;
            }
        }
        Ok(out)
    }

    fn __repr__(&self) -> String {
        let observed: usize = self
            .task
            .poses
            .iter()
            .flatten()
            .filter(|p| p.is_some())
            .count();
        format!(
            "Tracking(frames_read={}, frames_kept={}, poses_observed={observed}/{})",
            self.frames.len(),
            self.task.n_frames(),
            5 * self.task.n_frames()
        )
    }
}

/// Tracks the five nail markers through an image sequence (thesis §3.5) and returns every
/// finger's nail pose in every frame as a task for :func:`solve` (``pose_frame = "camera"``).
///
/// Parameters
/// ----------
/// images : path
///     A folder, a glob pattern or one image; frames in natural order (frame2 before frame10).
/// camera : path
///     Calibration file: OpenCV FileStorage YAML/XML or JSON.
/// marker_size : float
///     Side of the marker's black square, mm.
/// labels : path, optional
///     Finger labelling file, JSON ``{"thumb": [u, v], "index": [u, v], ...}`` with approximate
///     pixel positions in the first frame; default: labelled from the hand's layout in the
///     first frame with five markers.
/// mode : {"contour", "thesis"}
///     Marker detector: contours (default) or the thesis heuristic over Harris points.
/// thesis_area : (float, float), optional
///     Thesis mode: the accepted marker area ``(min, max)`` in px²; default Alg. 1's
///     ``(50**2, 150**2)``, which suit the thesis's camera (a marker of side s px has area
///     about ``s**2 * cos(tilt)``).
/// method : {"ippe", "rpp", "oi"}
///     P4P solver.
/// max_reprojection : float
///     Largest RMS reprojection error (px) of a good observation.
/// keep_flagged : bool
///     Also keep ambiguous and high-error observations as poses.
/// select : int, optional
///     Keep at most this many well-conditioned, mutually distinct frames (thesis §3.7).
/// progress : callable, optional
///     Called as ``progress(frame_index, n_frames)`` after each frame.
///
/// Raises OSError for unreadable files and HandsynthError for bad calibrations, images or
/// labels, naming the file or frame; KeyboardInterrupt (Ctrl-C) aborts. The GIL is released
/// while each frame is processed.
#[pyfunction]
#[pyo3(signature = (
    images, camera, *, marker_size, labels = None, mode = "contour", thesis_area = None,
    method = "ippe", max_reprojection = 1.0, keep_flagged = false, select = None, progress = None
))]
#[allow(clippy::too_many_arguments)]
pub fn track(
    py: Python<'_>,
    images: PathBuf,
    camera: PathBuf,
    marker_size: f64,
    labels: Option<PathBuf>,
    mode: &str,
    thesis_area: Option<(f64, f64)>,
    method: &str,
    max_reprojection: f64,
    keep_flagged: bool,
    select: Option<usize>,
    progress: Option<Py<PyAny>>,
) -> Result<PyTracking> {
    if !(marker_size.is_finite() && marker_size > 0.0) {
        return Err(Error::value(format!(
            "marker_size: must be a positive number of millimetres, got {marker_size}"
        )));
    }
    let mode = MODE.parse(mode)?;
    let method = METHOD.parse(method)?;
    let thesis_area_px2 = match thesis_area {
        None => DetectorOptions::default().thesis_area_px2,
        Some((lo, hi)) if lo.is_finite() && hi.is_finite() && lo >= 0.0 && lo < hi => [lo, hi],
        Some((lo, hi)) => {
            return Err(Error::value(format!(
                "thesis_area: needs 0 <= min < max (px²), got ({lo}, {hi})"
            )))
        }
    };
    let cam = py.detach(|| Camera::from_file(&camera))?;
    let seq = py.detach(|| ImageSequence::open(&images))?;
    let opts = TrackOptions {
        detector: DetectorOptions {
            mode,
            thesis_area_px2,
            ..DetectorOptions::default()
        },
        method,
        max_reprojection_px: max_reprojection,
        use_descriptors: true,
        guard_identities: true,
    };
    let mut tracker = Tracker::new(cam, marker_size, opts)?;
    if let Some(l) = &labels {
        tracker = tracker.with_labels(py.detach(|| FingerLabels::from_file(l))?);
    }
    let n = seq.len();
    let mut frames: Vec<FrameObservation> = Vec::with_capacity(n);
    for i in 0..n {
        let obs = py.detach(|| -> std::result::Result<_, handsynth_vision::Error> {
            let img = seq.load(i)?;
            tracker.process(&img)
        })?;
        frames.push(obs);
        py.check_signals()?;
        if let Some(cb) = &progress {
            cb.call1(py, (i, n))?;
        }
    }
    if !tracker.is_initialised() {
        return Err(Error::value(format!(
            "{}: no frame shows all five markers (or those of the labels file): fingers could not be labelled",
            images.display()
        )));
    }
    let names = seq.file_names();
    let keep: Vec<usize> = match select {
        Some(max_frames) => select_frames(
            &frames,
            &SelectOptions {
                max_frames,
                max_reprojection_px: max_reprojection,
                ..SelectOptions::default()
            },
        ),
        None => (0..frames.len()).collect(),
    };
    let task = task_from_frames(&frames, &names, &keep, keep_flagged, &cam, marker_size);
    Ok(PyTracking {
        task,
        frames,
        names,
    })
}
