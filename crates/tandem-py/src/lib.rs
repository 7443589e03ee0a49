//! `tandem._tandem`: the native half of the `tandem` Python package (distribution
//! `tandem-robotics`).
//!
//! A thin layer over the library calls the CLI makes: every function validates its options
//! exactly as the matching subcommand does (the CLI's own `plant_args.rs`, compiled in here),
//! calls the same pipeline, and returns the same report as Python dicts and lists, so that
//! `to_dict()` in Python equals what `tandem ... --json` prints.
//! Arrays cross as bytes of native-endian `f64` (NumPy reads them with `frombuffer`, without
//! a copy).
//!
//! Calls run on the calling thread with the GIL released. A Ctrl-C meanwhile sets the work's
//! stop flag through a SIGINT handler of this module's that chains to Python's (see
//! `sigint`), and the signal's exception is raised when the work returns: tune, step,
//! region, simulate and Monte Carlo studies stop within milliseconds; identify at the end of
//! its current stage (a fraction of a second).
//! Units: SI and radians.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyKeyboardInterrupt, PyRuntimeError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use tandem_ident::IdentError;
use tandem_tuning::analysis::PlantContext;
use tandem_tuning::TuningError;

// The CLI's flag validation, byte for byte: the same checks and the same one-line messages,
// without depending on the binary crate.
#[allow(dead_code, unused_imports)]
#[path = "../../tandem-cli/src/plant_args.rs"]
mod plant_args;
#[allow(dead_code)]
#[path = "../../tandem-cli/src/table.rs"]
mod table;

mod options;
mod shards;
mod to_python;

use options::Kw;

create_exception!(
    _tandem,
    TandemError,
    PyException,
    "Base class of tandem's errors."
);
create_exception!(
    _tandem,
    InvalidInput,
    TandemError,
    "The input was refused: a bad plant, option, array or scenario (the CLI's message)."
);
create_exception!(
    _tandem,
    NotConverged,
    TandemError,
    "No answer was found: an infeasible design constraint, or a record the model cannot fit."
);

/// The CLI's one-line form of an error chain: contexts joined by ": ", whitespace folded.
fn one_line(e: &anyhow::Error) -> String {
    format!("{e:#}")
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

/// Whether an error means "no answer exists or was found" rather than "bad input".
fn is_not_converged(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        let tuning = c
            .downcast_ref::<TuningError>()
            .or_else(|| c.downcast_ref::<Explained>().map(|x| &x.inner));
        if let Some(t) = tuning {
            return matches!(
                t,
                TuningError::Infeasible { .. } | TuningError::NoSigmaDesign(_)
            );
        }
        if let Some(i) = c.downcast_ref::<IdentError>() {
            return matches!(
                i,
                IdentError::NoFit { .. }
                    | IdentError::NoResponse { .. }
                    | IdentError::NonFiniteFit { .. }
            );
        }
        false
    })
}

fn is_cancelled(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        matches!(
            c.downcast_ref::<TuningError>(),
            Some(TuningError::Cancelled { .. })
        ) || matches!(
            c.downcast_ref::<tandem_robot::RobotError>(),
            Some(tandem_robot::RobotError::Cancelled { .. })
        ) || matches!(
            c.downcast_ref::<IdentError>(),
            Some(IdentError::Cancelled { .. })
        )
    })
}

/// A library error as a Python exception with the CLI's message.
fn py_err(e: anyhow::Error) -> PyErr {
    let msg = one_line(&e);
    if is_cancelled(&e) {
        PyKeyboardInterrupt::new_err(msg)
    } else if is_not_converged(&e) {
        NotConverged::new_err(msg)
    } else {
        InvalidInput::new_err(msg)
    }
}

/// The CLI's `explain` (commands/mod.rs): a tuning error with the constraints named by
/// their flags; the typed error stays in the chain (for [`is_not_converged`]).
fn explain(e: TuningError) -> anyhow::Error {
    fn flag(c: &'static str) -> &'static str {
        match c {
            "max_overshoot_pct" => "--max-overshoot",
            "max_ms" => "--max-ms",
            "uncertainty" => "--uncertainty",
            "gain_tolerance" => "--gain-tolerance",
            "settling_band" => "--settling-band",
            other => other,
        }
    }
    let text = match &e {
        TuningError::Method { method, source } => match source.as_ref() {
            TuningError::Infeasible { constraint, detail } => format!(
                "method '{method}': no stable PI meets the constraint {}: {detail}",
                flag(constraint)
            ),
            other => format!("method '{method}': {other}"),
        },
        TuningError::Infeasible { constraint, detail } => format!(
            "no stable PI meets the constraint {}: {detail}",
            flag(constraint)
        ),
        _ => return e.into(),
    };
    let inner = match e {
        TuningError::Method { source, .. } => *source,
        e => e,
    };
    Explained { text, inner }.into()
}

/// A tuning error re-worded for the CLI, with the library's error as its typed payload.
#[derive(Debug, thiserror::Error)]
#[error("{text}")]
struct Explained {
    text: String,
    inner: TuningError,
}

/// Ctrl-C during a call: a SIGINT handler of this module's, installed for the duration of
/// the calls in flight, sets [`STOP`] (which the library's loops read) and then runs the
/// handler it replaced (Python's, which records the signal for `KeyboardInterrupt`). The work
/// runs on the calling thread with the GIL released: no thread hand-off, whose wake-up cost
/// tens of microseconds, more than a short call itself.
mod sigint {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Mutex;

    /// Set by a SIGINT during a call; read by the work as its stop flag.
    pub static STOP: AtomicBool = AtomicBool::new(false);

    /// Calls in flight, and the handler to put back when the last one ends.
    #[cfg(unix)]
    static ACTIVE: Mutex<(usize, Option<Previous>)> = Mutex::new((0, None));

    /// The SIGINT action in place before ours.
    #[cfg(unix)]
    #[derive(Clone, Copy)]
    struct Previous(libc::sigaction);

    // SAFETY of Send: a sigaction holds a function address, flags and a signal mask.
    #[cfg(unix)]
    unsafe impl Send for Previous {}

    /// The action ours chains to, for the signal handler (which cannot lock a mutex).
    #[cfg(unix)]
    static CHAINED: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    #[cfg(unix)]
    static CHAINED_SIGINFO: AtomicBool = AtomicBool::new(false);

    #[cfg(unix)]
    extern "C" fn on_sigint(sig: libc::c_int, info: *mut libc::siginfo_t, ctx: *mut libc::c_void) {
        STOP.store(true, Ordering::SeqCst);
        let f = CHAINED.load(Ordering::SeqCst);
        if f == 0 {
            return;
        }
        // SAFETY: `f` is the address of the handler that was installed before ours (a real
        // function: install() only chains to one), of the kind its flags say.
        unsafe {
            if CHAINED_SIGINFO.load(Ordering::SeqCst) {
                let h: extern "C" fn(libc::c_int, *mut libc::siginfo_t, *mut libc::c_void) =
                    std::mem::transmute(f);
                h(sig, info, ctx);
            } else {
                let h: extern "C" fn(libc::c_int) = std::mem::transmute(f);
                h(sig);
            }
        }
    }

    /// Our handler is in place while this lives (for the first of concurrent calls it is
    /// installed, for the last it is removed). Only when the handler in place is a function
    /// (Python's, normally): with SIG_DFL or SIG_IGN, Ctrl-C keeps its usual effect.
    pub struct Guard {
        #[cfg(unix)]
        installed: bool,
    }

    impl Guard {
        /// Install the handler (if this is the first call in flight).
        pub fn new() -> Self {
            #[cfg(unix)]
            {
                let Ok(mut active) = ACTIVE.lock() else {
                    return Self { installed: false };
                };
                if active.0 == 0 {
                    // SAFETY: a zeroed sigaction is a valid out-parameter; a null new
                    // action only reads the current one.
                    let mut old: libc::sigaction = unsafe { std::mem::zeroed() };
                    if unsafe { libc::sigaction(libc::SIGINT, std::ptr::null(), &mut old) } != 0
                        || old.sa_sigaction == libc::SIG_DFL
                        || old.sa_sigaction == libc::SIG_IGN
                    {
                        return Self { installed: false };
                    }
                    CHAINED.store(old.sa_sigaction, Ordering::SeqCst);
                    CHAINED_SIGINFO.store(old.sa_flags & libc::SA_SIGINFO != 0, Ordering::SeqCst);
                    STOP.store(false, Ordering::SeqCst);
                    // SAFETY: a zeroed sigaction with our handler, SA_SIGINFO and the old
                    // mask is a valid action.
                    let mut new: libc::sigaction = unsafe { std::mem::zeroed() };
                    new.sa_sigaction = on_sigint as *const () as usize;
                    new.sa_flags = libc::SA_SIGINFO | (old.sa_flags & libc::SA_RESTART);
                    new.sa_mask = old.sa_mask;
                    if unsafe { libc::sigaction(libc::SIGINT, &new, std::ptr::null_mut()) } != 0 {
                        return Self { installed: false };
                    }
                    active.1 = Some(Previous(old));
                }
                active.0 += 1;
                Self { installed: true }
            }
            #[cfg(not(unix))]
            {
                Self {}
            }
        }
    }

    impl Drop for Guard {
        fn drop(&mut self) {
            #[cfg(unix)]
            if self.installed {
                let Ok(mut active) = ACTIVE.lock() else {
                    return;
                };
                active.0 -= 1;
                if active.0 == 0 {
                    if let Some(Previous(old)) = active.1.take() {
                        // SAFETY: `old` is the action read by Guard::new.
                        unsafe {
                            libc::sigaction(libc::SIGINT, &old, std::ptr::null_mut());
                        }
                    }
                }
            }
        }
    }
}

/// Run `work` on this thread with the GIL released; a Ctrl-C meanwhile sets its stop flag
/// (see [`sigint`]), and the signal's exception (KeyboardInterrupt) is raised when it ends.
fn interruptible<T, F>(py: Python<'_>, work: F) -> PyResult<T>
where
    T: Send,
    F: FnOnce(&AtomicBool) -> anyhow::Result<T> + Send,
{
    let guard = sigint::Guard::new();
    // A Ctrl-C that came before the guard (while the options were read) is pending in
    // Python, not in the stop flag: raise it now rather than after the work.
    if let Err(e) = py.check_signals() {
        drop(guard);
        return Err(e);
    }
    let out = py
        .detach(|| std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| work(&sigint::STOP))));
    let interrupted = sigint::STOP.load(Ordering::SeqCst);
    drop(guard);
    if interrupted {
        // Python's handler ran too: raise what it says (KeyboardInterrupt by default).
        py.check_signals()?;
    }
    match out {
        Ok(r) => r.map_err(py_err),
        Err(_) => Err(PyRuntimeError::new_err(
            "internal error: the computation panicked (please report it)",
        )),
    }
}

/// A report as Python objects, built by its `Serialize` straight into dicts, lists, str,
/// int, float and None, as `json.loads` of the CLI's text gives them (see [`to_python`]).
fn report_to_py<'py, T: serde::Serialize>(py: Python<'py>, r: &T) -> PyResult<Bound<'py, PyAny>> {
    to_python::to_python(py, r)
        .map_err(|e| PyRuntimeError::new_err(format!("cannot convert the report: {e}")))
}

/// `f64` samples as bytes (native endian) for `numpy.frombuffer`.
fn f64_bytes<'py>(py: Python<'py>, v: &[f64]) -> PyResult<Bound<'py, PyBytes>> {
    f64_bytes_of(py, &[v])
}

/// Several `f64` series one after the other in one bytes object: one allocation, one
/// `memcpy` per series, no zero-filling first (`PyBytes::new_with` memsets the buffer);
/// NumPy views each part of one `frombuffer`. The per-sample loop this replaces cost 47
/// instructions a sample (callgrind), 140 k of a 500-sample step's 200 k-instruction
/// overhead. Raises MemoryError when Python cannot allocate.
fn f64_bytes_of<'py>(py: Python<'py>, parts: &[&[f64]]) -> PyResult<Bound<'py, PyBytes>> {
    let n: usize = parts.iter().map(|p| p.len()).sum();
    let len = n
        .checked_mul(8)
        .and_then(|b| pyo3::ffi::Py_ssize_t::try_from(b).ok())
        .ok_or_else(|| pyo3::exceptions::PyMemoryError::new_err("series too long for bytes"))?;
    // SAFETY: a null source asks CPython for an uninitialised bytes object of `len` bytes
    // (or NULL with MemoryError set), which from_owned_ptr_or_err takes ownership of.
    let bytes = unsafe {
        Bound::from_owned_ptr_or_err(
            py,
            pyo3::ffi::PyBytes_FromStringAndSize(std::ptr::null(), len),
        )?
        .cast_into_unchecked::<PyBytes>()
    };
    // Raw pointer writes, not a `&mut [u8]` over bytes that are not initialised yet.
    // SAFETY: `bytes` is a live, exact bytes object.
    let dst = unsafe { pyo3::ffi::PyBytes_AsString(bytes.as_ptr()) }.cast::<u8>();
    if dst.is_null() {
        return Err(PyRuntimeError::new_err(
            "internal error: a new bytes object has no buffer (please report it)",
        ));
    }
    let mut off = 0;
    for p in parts {
        let src: &[u8] = bytemuck::cast_slice(p);
        // SAFETY: the object was created just above with room for every part (`len` =
        // the parts' total), is not shared yet, and `src` is Rust memory, so the ranges do
        // not overlap; after the loop all `len` bytes are written.
        unsafe { std::ptr::copy_nonoverlapping(src.as_ptr(), dst.add(off), src.len()) };
        off += src.len();
    }
    Ok(bytes)
}

/// Bytes of native-endian `f64` back to numbers (`numpy.ndarray.tobytes()` of float64).
fn bytes_f64(what: &str, b: &[u8]) -> PyResult<Vec<f64>> {
    if !b.len().is_multiple_of(8) {
        return Err(InvalidInput::new_err(format!(
            "{what}: {} bytes is not a whole number of float64 samples",
            b.len()
        )));
    }
    Ok(b.chunks_exact(8)
        .map(|c| {
            let mut a = [0u8; 8];
            a.copy_from_slice(c);
            f64::from_ne_bytes(a)
        })
        .collect())
}

/// Validated plant (k, h, T) from a built-in name or from the three numbers.
#[pyfunction]
#[pyo3(signature = (options))]
fn plant(options: &Bound<'_, PyDict>) -> PyResult<(String, f64, f64, f64)> {
    let mut kw = Kw::new(options)?;
    let p = kw.plant_args()?;
    kw.finish()?;
    let (name, q) = p.resolve().map_err(py_err)?;
    Ok((name, q.k(), q.h(), q.t()))
}

/// `tandem tune --json` with the flags of `options` (`plant`/`k`/`h`/`T`/`from`, `method`,
/// the rule and simulation flags, with `_` for `-`).
#[pyfunction]
fn tune<'py>(py: Python<'py>, options: &Bound<'py, PyDict>) -> PyResult<Bound<'py, PyAny>> {
    let mut kw = Kw::new(options)?;
    let p = kw.plant_args()?;
    let method = kw.string("method")?.unwrap_or_else(|| "all".into());
    let rules = kw.rule_args()?;
    let sim = kw.sim_args()?;
    kw.finish()?;
    let report = interruptible(py, move |stop| {
        let plant_args::Resolved {
            name,
            plant,
            opts,
            pbox,
            methods,
        } = plant_args::resolve_design(&p, &rules, &sim, &method, false)?;
        let ctx = plant_context(&plant);
        let m = tandem_tuning::pipeline::analyse_methods_until(
            &ctx,
            &methods,
            &opts,
            pbox.as_ref(),
            stop,
        )
        .map_err(explain)?;
        Ok(tandem_tuning::pipeline::TuneReport::new(
            &name, &ctx, &m, &opts,
        )?)
    })?;
    report_to_py(py, &report)
}

/// One design's sampled responses: method, the samples of the reference step and of the
/// load step, and t, y, u (reference step) then t, yd, ud (load step) in one float64 bytes
/// object (`3 n + 3 m` values).
type Curves<'py> = (String, usize, usize, Bound<'py, PyBytes>);

/// The plant context of the last plant designed for (its σ = 0 region and PI-sigma design,
/// a quarter of a sigma step's work): a notebook or sweep calls again and again for one
/// plant. One entry, so memory stays bounded; keyed by the plant (k, h, T equal).
static LAST_CONTEXT: std::sync::Mutex<Option<(tandem_plant::Fopdt, std::sync::Arc<PlantContext>)>> =
    std::sync::Mutex::new(None);

/// [`PlantContext::new`] of `plant`, or the cached one when it is the same plant.
fn plant_context(plant: &tandem_plant::Fopdt) -> std::sync::Arc<PlantContext> {
    if let Ok(last) = LAST_CONTEXT.lock() {
        if let Some((_, ctx)) = last.as_ref().filter(|(p, _)| p == plant) {
            return ctx.clone();
        }
    }
    // Built without the lock held: another thread's plant may take the slot meanwhile.
    let ctx = std::sync::Arc::new(PlantContext::new(plant));
    if let Ok(mut last) = LAST_CONTEXT.lock() {
        *last = Some((*plant, ctx.clone()));
    }
    ctx
}

/// One design's recorded responses: t, y, u of the reference step, then t, yd, ud of the
/// load step (owned, moved out of the analysis without a copy).
struct Recorded {
    method: String,
    series: [Vec<f64>; 6],
}

/// A step's results, held natively until Python reads them: the report becomes dicts when
/// read (`report()`, a new tree each time), the responses bytes for NumPy when
/// `StepResult.responses` is first read (`curves()`, after which Python frees the series
/// here with `release_curves()`). The call itself then builds one object, so its overhead
/// is the options and the call.
#[pyclass(frozen, module = "tandem._tandem")]
struct StepOutput {
    report: tandem_tuning::pipeline::StepReport,
    recorded: std::sync::Mutex<Vec<Recorded>>,
}

impl StepOutput {
    /// The series, or an error rather than a wait if another call on this object holds
    /// them (only a finalizer re-entering could: Python serialises the readers).
    fn recorded(&self) -> PyResult<std::sync::MutexGuard<'_, Vec<Recorded>>> {
        self.recorded.try_lock().map_err(|_| {
            PyRuntimeError::new_err("the step's responses are being read by another call")
        })
    }
}

#[pymethods]
impl StepOutput {
    /// The report as `json.loads` of `tandem step --json` gives it (a new tree per call).
    fn report<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        report_to_py(py, &self.report)
    }

    /// Every stable design's `(method, n, m, bytes)`: `n` reference-step and `m` load-step
    /// samples, and t, y, u (`n` each) then t, yd, ud (`m` each) as float64 bytes. An
    /// empty list after `release_curves()`.
    fn curves<'py>(&self, py: Python<'py>) -> PyResult<Vec<Curves<'py>>> {
        self.recorded()?
            .iter()
            .map(|r| {
                let [t, y, u, td, yd, ud] = &r.series;
                let (n, k) = (t.len(), td.len());
                if y.len() != n || u.len() != n || yd.len() != k || ud.len() != k {
                    return Err(PyRuntimeError::new_err(
                        "internal error: a response's series differ in length (please report it)",
                    ));
                }
                let parts: [&[f64]; 6] = [t, y, u, td, yd, ud];
                Ok((r.method.clone(), n, k, f64_bytes_of(py, &parts)?))
            })
            .collect()
    }

    /// Free the series (Python holds them as arrays now).
    fn release_curves(&self) -> PyResult<()> {
        *self.recorded()? = Vec::new();
        Ok(())
    }
}

/// `tandem step`: its results (see [`StepOutput`]) and the seconds the library call took
/// (for measuring this layer's overhead).
#[pyfunction]
fn step<'py>(
    py: Python<'py>,
    options: &Bound<'py, PyDict>,
) -> PyResult<(Bound<'py, StepOutput>, f64)> {
    let mut kw = Kw::new(options)?;
    let p = kw.plant_args()?;
    let method = kw.string("methods")?.unwrap_or_else(|| "all".into());
    let rules = kw.rule_args()?;
    let sim = kw.sim_args()?;
    kw.finish()?;
    let (out, native_s) = interruptible(py, move |stop| {
        let start = std::time::Instant::now();
        let plant_args::Resolved {
            name,
            plant,
            opts,
            pbox,
            methods,
        } = plant_args::resolve_design(&p, &rules, &sim, &method, true)?;
        let ctx = plant_context(&plant);
        let m = tandem_tuning::pipeline::analyse_methods_until(
            &ctx,
            &methods,
            &opts,
            pbox.as_ref(),
            stop,
        )
        .map_err(explain)?;
        let report = tandem_tuning::pipeline::StepReport::new(&name, &plant, &m);
        let recorded = m
            .analyses
            .into_iter()
            .map(|a| Recorded {
                method: a.report.method.to_string(),
                series: [
                    a.servo.t,
                    a.servo.y,
                    a.servo.u,
                    a.regulator.t,
                    a.regulator.y,
                    a.regulator.u,
                ],
            })
            .collect();
        Ok((
            StepOutput {
                report,
                recorded: std::sync::Mutex::new(recorded),
            },
            start.elapsed().as_secs_f64(),
        ))
    })?;
    Ok((Bound::new(py, out)?, native_s))
}

/// Busy-wait `seconds` natively with the GIL released, writing over 8 MiB, then return the
/// seconds spent: the machine's own floor for a call that computes that long
/// (`bench/python_step.py` times it beside `step`, to tell this layer's overhead from what
/// any native call of that length costs: the first Python work after milliseconds of native
/// work runs from cold caches, tens of microseconds on a virtual machine).
#[pyfunction]
#[pyo3(name = "_spin")]
fn spin(py: Python<'_>, seconds: f64) -> f64 {
    py.detach(|| {
        let start = std::time::Instant::now();
        let s = if seconds.is_finite() {
            seconds.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let d = std::time::Duration::from_secs_f64(s);
        // Streamed over 8 MiB, more than this machine's caches, as numeric work of
        // milliseconds streams over its data: the caches are as cold after it.
        let mut buf = vec![0u64; 1 << 20];
        let mut i = 0usize;
        while start.elapsed() < d {
            for x in buf.iter_mut().skip(i).step_by(8).take(4096) {
                *x = x.wrapping_add(1);
            }
            i = (i + 4096 * 8) % buf.len();
        }
        std::hint::black_box(&buf);
        start.elapsed().as_secs_f64()
    })
}

/// `tandem region --json`: `sigma` (a list of decay levels [1/s]), `methods`, `points` and the
/// rule flags.
#[pyfunction]
fn region<'py>(py: Python<'py>, options: &Bound<'py, PyDict>) -> PyResult<Bound<'py, PyAny>> {
    use tandem_tuning::pipeline::RegionReport;
    let mut kw = Kw::new(options)?;
    let p = kw.plant_args()?;
    let region = tandem_request::RegionRequest {
        sigma: kw.f64_list("sigma")?,
        points: kw.usize("points")?.unwrap_or(240),
    };
    let methods_text = kw.string("methods")?.unwrap_or_else(|| "all".into());
    let rules = kw.rule_args()?;
    kw.finish()?;
    let report = interruptible(py, move |stop| {
        let (name, plant) = p.resolve()?;
        let levels = region.levels(&plant)?;
        let points = region.points;
        let methods = if methods_text == "none" {
            Vec::new()
        } else {
            plant_args::methods(&rules, &methods_text, 0.02, None)?
        };
        let single =
            tandem_request::split_list(&methods_text).len() == 1 && methods_text.trim() != "all";
        RegionReport::new_until(&name, &plant, &levels, points, &methods, single, stop)
            .map_err(explain)
    })?;
    report_to_py(py, &report)
}

/// `tandem identify --json` on the samples `t`, `u`, `y` (float64 bytes), named `source`,
/// with the options of the CLI's flags (`swarm`, `iterations`, `seed`, `bounds`, `refine`,
/// units, `tune` and the rule/simulation flags for it).
#[pyfunction]
#[pyo3(signature = (t, u, y, source, options))]
fn identify<'py>(
    py: Python<'py>,
    t: &[u8],
    u: &[u8],
    y: &[u8],
    source: &str,
    options: &Bound<'py, PyDict>,
) -> PyResult<Bound<'py, PyAny>> {
    use tandem_ident::Dataset;
    let (t, u, y) = (bytes_f64("t", t)?, bytes_f64("u", u)?, bytes_f64("y", y)?);
    let mut kw = Kw::new(options)?;
    let d = tandem_request::IdentifyRequest::default();
    let request = tandem_request::IdentifyRequest {
        swarm: kw.usize("swarm")?.unwrap_or(d.swarm),
        iterations: kw.usize("iterations")?.unwrap_or(d.iterations),
        seed: kw.u64("seed")?.unwrap_or(d.seed),
        bounds: kw.string("bounds")?,
        no_refine: !kw.bool("refine")?.unwrap_or(true),
        time_unit: kw.string("time_unit")?.unwrap_or(d.time_unit),
        input_unit: kw.string("input_unit")?.unwrap_or(d.input_unit),
        output_unit: kw.string("output_unit")?.unwrap_or(d.output_unit),
        ..tandem_request::IdentifyRequest::default()
    };
    let tune_list = kw.string("tune")?;
    let rules = kw.rule_args()?;
    let sim = kw.sim_args()?;
    kw.finish()?;
    let source = source.to_string();
    let v = interruptible(py, move |stop| {
        // The CLI's `flagged` (commands/identify.rs): the library's field names.
        let flagged = |e: IdentError| -> anyhow::Error {
            match tandem_request::ident_field(&e) {
                Some(f) => anyhow::anyhow!(e).context(f.to_string()),
                None => anyhow::anyhow!(e),
            }
        };
        let (_, opts) = request.resolve()?;
        let data = Dataset::new(t, u, y, &source)?;
        let id = tandem_ident::identify_until(&data, &opts, |_, _| {}, stop)
            .map_err(flagged)
            .with_context(|| format!("identification of {source} failed"))?;
        let mut v = serde_json::to_value(&id)?;
        if let Some(list) = &tune_list {
            let ctx = PlantContext::new(&id.plant);
            let m = tandem_tuning::pipeline::analyse_methods(
                &ctx,
                &plant_args::methods(&rules, list, sim.settling_band, None)?,
                &sim.options_for(&id.plant, false)?,
                None,
            )
            .map_err(explain)?;
            let reports: Vec<_> = m.analyses.iter().map(|x| &x.report).collect();
            v["designs"] = serde_json::to_value(reports)?;
            v["skipped"] = serde_json::to_value(&m.skipped)?;
        }
        Ok(v)
    })?;
    report_to_py(py, &v)
}

/// Scenario TOML from `kind` (`toml`: the text; `path`: a file; `json`: a JSON object, e.g.
/// a Python dict, turned into TOML) with the CLI's `--set` overrides; returns the source
/// name and the text.
fn scenario_text(kind: &str, payload: &str) -> anyhow::Result<(String, String)> {
    match kind {
        "toml" => Ok(("python string".into(), payload.to_string())),
        "default" => Ok((
            "built-in default".into(),
            tandem_scenario::DEFAULT_TOML.to_string(),
        )),
        "path" => {
            let p = PathBuf::from(payload);
            let text = tandem_run::read_scenario(&p).with_context(|| p.display().to_string())?;
            Ok((p.display().to_string(), text))
        }
        "json" => {
            let v: toml::Value = serde_json::from_str(payload)
                .context("scenario: a dict of TOML-representable values (no None)")?;
            Ok((
                "python dict".into(),
                toml::to_string(&v).context("scenario: not representable as TOML")?,
            ))
        }
        other => anyhow::bail!("unknown scenario kind '{other}'"),
    }
}

/// A run's summary, its column names and its columns (float64 bytes).
type Simulated<'py> = (Bound<'py, PyAny>, Vec<String>, Vec<Bound<'py, PyBytes>>);

/// `tandem simulate --json`: the run's summary, and its `timeseries.csv` as columns (header
/// names, then one float64-bytes column per name).
#[pyfunction]
#[pyo3(signature = (kind, payload, sets))]
fn simulate<'py>(
    py: Python<'py>,
    kind: &str,
    payload: &str,
    sets: Vec<String>,
) -> PyResult<Simulated<'py>> {
    let (kind, payload) = (kind.to_string(), payload.to_string());
    let (report, header, cols) = interruptible(py, move |stop| {
        let (mut source, text) = scenario_text(&kind, &payload)?;
        let valid = tandem_scenario::Scenario::parse_with_overrides(&text, &sets)
            .and_then(|s| s.validate())
            .with_context(|| source.clone())?;
        if !sets.is_empty() {
            source = format!("{source} with --set {}", sets.join(" --set "));
        }
        let mut csv = tandem_run::sinks::CsvSink::new(Vec::new(), valid.config());
        let report = tandem_run::run_until(&valid, &source, &mut csv, |_| {}, stop)
            .with_context(|| format!("simulation of {source}"))?;
        let bytes = csv.finish()?;
        let (header, cols) = columns(&bytes)?;
        Ok((report, header, cols))
    })?;
    let cols = cols
        .iter()
        .map(|c| f64_bytes(py, c))
        .collect::<PyResult<Vec<_>>>()?;
    Ok((report_to_py(py, &report)?, header, cols))
}

/// `timeseries.csv` text as named numeric columns.
fn columns(bytes: &[u8]) -> anyhow::Result<(Vec<String>, Vec<Vec<f64>>)> {
    let mut r = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_reader(bytes);
    let header: Vec<String> = r.headers()?.iter().map(str::to_string).collect();
    let mut cols = vec![Vec::new(); header.len()];
    for row in r.records() {
        let row = row?;
        for (c, field) in cols.iter_mut().zip(row.iter()) {
            c.push(match field {
                "true" => 1.0,
                "false" => 0.0,
                f => f
                    .parse::<f64>()
                    .with_context(|| format!("timeseries value '{f}' is not a number"))?,
            });
        }
    }
    Ok((header, cols))
}

/// The built-in default scenario (what `tandem scenario` prints).
#[pyfunction]
fn default_scenario() -> &'static str {
    tandem_scenario::DEFAULT_TOML
}

/// The native module.
#[pymodule]
fn _tandem(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("TandemError", py.get_type::<TandemError>())?;
    m.add("InvalidInput", py.get_type::<InvalidInput>())?;
    m.add("NotConverged", py.get_type::<NotConverged>())?;
    m.add_function(wrap_pyfunction!(plant, m)?)?;
    m.add_function(wrap_pyfunction!(tune, m)?)?;
    m.add_function(wrap_pyfunction!(step, m)?)?;
    m.add_class::<StepOutput>()?;
    m.add_function(wrap_pyfunction!(spin, m)?)?;
    m.add_function(wrap_pyfunction!(region, m)?)?;
    m.add_function(wrap_pyfunction!(identify, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(default_scenario, m)?)?;
    shards::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
