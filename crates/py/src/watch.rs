//! The Python side of a long call's observer, shared by `solve` and `noise_experiment`: with
//! the GIL attached, check for Ctrl-C, call the progress callback with a dict, and turn what
//! happened into the library's [`Control`].

use handsynth_synth::Control;
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// What the observer saw: an exception to re-raise, a KeyboardInterrupt (the call returns the
/// best so far), a stop asked by the callback.
#[derive(Default)]
pub(crate) struct Watch {
    pub raised: Option<PyErr>,
    pub interrupted: bool,
    pub stopped: bool,
}

impl Watch {
    /// One observation: Ctrl-C first, then `progress(make(py))` when a callback is set; a
    /// truthy return value stops the call.
    pub(crate) fn poll<'py>(
        &mut self,
        py: Python<'py>,
        progress: Option<&Py<PyAny>>,
        make: impl FnOnce(Python<'py>) -> PyResult<Bound<'py, PyDict>>,
    ) -> Control {
        if let Err(e) = py.check_signals() {
            return self.fail(py, e);
        }
        let Some(cb) = progress else {
            return Control::Continue;
        };
        match make(py)
            .and_then(|d| cb.call1(py, (d,)))
            .and_then(|r| r.is_truthy(py))
        {
            Ok(false) => Control::Continue,
            Ok(true) => {
                self.stopped = true;
                Control::Stop
            }
            Err(e) => self.fail(py, e),
        }
    }

    fn fail(&mut self, py: Python<'_>, e: PyErr) -> Control {
        if e.is_instance_of::<PyKeyboardInterrupt>(py) {
            self.interrupted = true;
        } else {
            self.raised = Some(e);
        }
        self.stopped = true;
        Control::Stop
    }
}
