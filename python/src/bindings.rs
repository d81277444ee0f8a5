//! The pyo3 bindings: the extension module `tawdi._tawdi` (the `python`
//! feature). Thin: every check and computation is in the plain-Rust modules;
//! here Python values become Rust ones, errors become `tawdi.TawdiError`
//! (a `ValueError`) with the Rust message, and long calls release the GIL.

use std::collections::BTreeMap;
use std::sync::Mutex;

use numpy::{
    AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayLikeDyn, PyArrayMethods, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyBytes, PyDict, PyFloat, PyInt, PyString};

use tawdi::TaskKind;
use tawdi::alg1::Method;
use tawdi::dataset::{Rollout, Trajectory};
use tawdi::policy::Policy;

use crate::error::{Error, check_finite};
use crate::learn::{self, Value};
use crate::task::{self, EnvTask};

pyo3::create_exception!(
    _tawdi,
    TawdiError,
    PyValueError,
    "Input tawdi refuses (a bad seed, a NaN action, a wrong shape, a malformed file, an unknown name), with the Rust message."
);

impl From<Error> for PyErr {
    fn from(e: Error) -> PyErr {
        TawdiError::new_err(e.to_string())
    }
}

/// A `u64` seed from any Python integer; anything else is a [`Error::Seed`].
fn seed(obj: &Bound<'_, PyAny>) -> PyResult<u64> {
    if obj.is_instance_of::<PyBool>() {
        return Err(Error::Seed(obj.repr()?.to_string()).into());
    }
    obj.extract::<u64>().map_err(|_| obj.repr().map(|r| Error::Seed(r.to_string()).into()).unwrap_or_else(|e| e))
}

fn kind(name: &str) -> PyResult<TaskKind> {
    Ok(name.parse::<TaskKind>().map_err(Error::from)?)
}

/// Any array-like as `f32` values in row-major order, with its shape.
fn floats(a: &PyArrayLikeDyn<'_, f32, AllowTypeChange>) -> (Vec<usize>, Vec<f32>) {
    let shape = a.shape().to_vec();
    let values = match a.as_slice() {
        Ok(s) => s.to_vec(),
        Err(_) => a.as_array().iter().copied().collect(),
    };
    (shape, values)
}

/// A flat `(dim,)` array of `what`.
fn vector(what: &'static str, a: &PyArrayLikeDyn<'_, f32, AllowTypeChange>, dim: usize) -> PyResult<Vec<f32>> {
    let (shape, values) = floats(a);
    if shape != [dim] {
        return Err(Error::Shape { what, got: shape, expected: format!("({dim},)") }.into());
    }
    Ok(values)
}

/// A `(T, dim)` array of `what`: its rows and values.
fn matrix(what: &'static str, a: &PyArrayLikeDyn<'_, f32, AllowTypeChange>, dim: usize) -> PyResult<Vec<f32>> {
    let (shape, values) = floats(a);
    if shape.len() != 2 || shape[1] != dim {
        return Err(Error::Shape { what, got: shape, expected: format!("(T, {dim})") }.into());
    }
    Ok(values)
}

fn rows<'py>(py: Python<'py>, values: &[f32], dim: usize) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let n = values.len().checked_div(dim).unwrap_or(0);
    values.to_vec().into_pyarray(py).reshape([n, dim])
}

fn sigma_rows(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<Vec<Vec<f64>>>> {
    match obj {
        None => Ok(None),
        Some(o) if o.is_none() => Ok(None),
        Some(o) => {
            let a: PyArrayLikeDyn<'_, f64, AllowTypeChange> = o.extract()?;
            let shape = a.shape().to_vec();
            if shape.len() != 2 {
                return Err(Error::Shape { what: "sigma", got: shape, expected: "(d, d)".into() }.into());
            }
            let v: Vec<f64> = a.as_array().iter().copied().collect();
            Ok(Some(v.chunks(shape[1].max(1)).map(<[f64]>::to_vec).collect()))
        }
    }
}

// ---------------------------------------------------------------------------
// The task.
// ---------------------------------------------------------------------------

/// A task of the registry with its demonstrators: the engine under
/// `tawdi.envs` (reset, step, bounds, metrics, images).
#[pyclass(module = "tawdi._tawdi", name = "Task", frozen)]
struct PyTask {
    env: Mutex<EnvTask>,
    kind: TaskKind,
}

impl PyTask {
    /// `f` on the task with the GIL released (the excavation's physics and
    /// images take milliseconds; other Python threads run meanwhile).
    fn with<R: Send>(&self, py: Python<'_>, f: impl FnOnce(&mut EnvTask) -> R + Send) -> PyResult<R> {
        py.detach(|| {
            let mut env =
                self.env.lock().map_err(|_| PyRuntimeError::new_err("an earlier call on this task failed"))?;
            Ok(f(&mut env))
        })
    }
}

#[pymethods]
impl PyTask {
    #[new]
    #[pyo3(signature = (name, demonstration_noise = None))]
    fn new(py: Python<'_>, name: &str, demonstration_noise: Option<f64>) -> PyResult<Self> {
        let kind = kind(name)?;
        let env = py.detach(|| EnvTask::new(kind, demonstration_noise))?;
        Ok(Self { env: Mutex::new(env), kind })
    }

    #[getter]
    fn name(&self) -> &'static str {
        self.kind.name()
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.kind.info().obs_dim
    }

    #[getter]
    fn action_dim(&self) -> usize {
        self.kind.info().action_dim
    }

    #[getter]
    fn horizon(&self) -> usize {
        self.kind.info().horizon
    }

    #[getter]
    fn dt(&self) -> f64 {
        self.kind.info().dt
    }

    #[getter]
    fn actuator_names(&self) -> Vec<&'static str> {
        self.kind.info().actuators.iter().map(|a| a.name).collect()
    }

    fn observation_bounds<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        let b = task::observation_bounds(&self.kind.info());
        (b.low.into_pyarray(py), b.high.into_pyarray(py))
    }

    fn action_bounds<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        let b = task::action_bounds(&self.kind.info());
        (b.low.into_pyarray(py), b.high.into_pyarray(py))
    }

    fn reset<'py>(&self, py: Python<'py>, seed: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let seed = self::seed(seed)?;
        Ok(self.with(py, |env| env.reset(seed))?.into_pyarray(py))
    }

    fn observe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        Ok(self.with(py, |env| env.observe())?.into_pyarray(py))
    }

    fn step<'py>(
        &self,
        py: Python<'py>,
        action: PyArrayLikeDyn<'py, f32, AllowTypeChange>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, bool, bool)> {
        let action = vector("action", &action, self.kind.info().action_dim)?;
        let out = self.with(py, |env| env.step(&action))??;
        Ok((out.obs.into_pyarray(py), out.terminated, out.truncated))
    }

    #[getter]
    fn t(&self, py: Python<'_>) -> PyResult<usize> {
        self.with(py, |env| env.t())
    }

    #[getter]
    fn done(&self, py: Python<'_>) -> PyResult<bool> {
        self.with(py, |env| env.done())
    }

    fn achievement(&self, py: Python<'_>) -> PyResult<f64> {
        self.with(py, |env| env.achievement())
    }

    fn metrics(&self, py: Python<'_>) -> PyResult<BTreeMap<&'static str, f64>> {
        self.with(py, |env| env.metrics().into_iter().collect())
    }

    fn demonstrator_names(&self, py: Python<'_>) -> PyResult<Vec<String>> {
        self.with(py, |env| env.demonstrator_names())
    }

    fn demonstrator(slf: &Bound<'_, Self>, name: &str) -> PyResult<PyDemonstrator> {
        let this = slf.get();
        let index = this.with(slf.py(), |env| env.demonstrator_index(name))??;
        Ok(PyDemonstrator { task: slf.clone().unbind(), index, name: name.to_string() })
    }

    #[pyo3(signature = (width = 640, height = 480))]
    fn render<'py>(&self, py: Python<'py>, width: usize, height: usize) -> PyResult<Bound<'py, PyArray3<u8>>> {
        if !(1..=8192).contains(&width) || !(1..=8192).contains(&height) {
            return Err(
                Error::Option(format!("an image of {width} × {height} pixels: each side must be 1..=8192")).into()
            );
        }
        let canvas = self.with(py, |env| crate::render::render(env, width, height))?;
        canvas.pixels.into_pyarray(py).reshape([height, width, 3])
    }

    fn __repr__(&self) -> String {
        format!("tawdi._tawdi.Task({:?})", self.kind.name())
    }
}

/// A demonstrator `π_{θ^D}` of a task: a feedback policy that labels any state.
#[pyclass(module = "tawdi._tawdi", name = "Demonstrator", frozen)]
struct PyDemonstrator {
    task: Py<PyTask>,
    index: usize,
    name: String,
}

#[pymethods]
impl PyDemonstrator {
    #[getter]
    fn name(&self) -> &str {
        &self.name
    }

    fn act<'py>(
        &self,
        py: Python<'py>,
        obs: PyArrayLikeDyn<'py, f32, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let task = self.task.get();
        let obs = vector("observation", &obs, task.kind.info().obs_dim)?;
        let index = self.index;
        Ok(task.with(py, |env| env.demonstrator_act(index, &obs))??.into_pyarray(py))
    }

    fn reset(
        &self,
        py: Python<'_>,
        seed: &Bound<'_, PyAny>,
        obs: PyArrayLikeDyn<'_, f32, AllowTypeChange>,
    ) -> PyResult<()> {
        let seed = self::seed(seed)?;
        let task = self.task.get();
        let obs = vector("observation", &obs, task.kind.info().obs_dim)?;
        let index = self.index;
        Ok(task.with(py, |env| env.demonstrator_reset(index, seed, &obs))??)
    }

    fn __repr__(&self) -> String {
        format!("tawdi._tawdi.Demonstrator({:?} of {})", self.name, self.task.get().kind.name())
    }
}

// ---------------------------------------------------------------------------
// Policies and trajectories.
// ---------------------------------------------------------------------------

/// A trained policy `π_θ(s)`: the MLP of Eq. (rw_dart_policy).
#[pyclass(module = "tawdi._tawdi", name = "Policy", frozen)]
struct PyPolicy {
    policy: Policy,
}

#[pymethods]
impl PyPolicy {
    #[staticmethod]
    fn from_bytes(data: &[u8]) -> PyResult<Self> {
        Ok(Self { policy: Policy::from_safetensors(data).map_err(Error::from)? })
    }

    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.policy.to_safetensors())
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.policy.obs_dim()
    }

    #[getter]
    fn action_dim(&self) -> usize {
        self.policy.action_dim()
    }

    #[getter]
    fn num_parameters(&self) -> usize {
        self.policy.num_parameters()
    }

    #[getter]
    fn config(&self) -> String {
        serde_json::to_string(&self.policy.config).expect("a policy configuration serialises")
    }

    fn __call__<'py>(
        &self,
        py: Python<'py>,
        obs: PyArrayLikeDyn<'py, f32, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (od, ad) = (self.policy.obs_dim(), self.policy.action_dim());
        let (shape, values) = floats(&obs);
        let n = match shape.as_slice() {
            [d] if *d == od => None,
            [n, d] if *d == od => Some(*n),
            _ => {
                return Err(Error::Shape {
                    what: "observations",
                    got: shape,
                    expected: format!("({od},) or (n, {od})"),
                }
                .into());
            }
        };
        check_finite("observations", &values)?;
        let rows_n = n.unwrap_or(1);
        let out = py.detach(|| self.policy.forward_batch(&values, rows_n));
        Ok(match n {
            None => out.into_pyarray(py).into_any(),
            Some(n) => out.into_pyarray(py).reshape([n, ad])?.into_any(),
        })
    }

    fn __repr__(&self) -> String {
        format!("tawdi._tawdi.Policy(obs_dim={}, action_dim={})", self.policy.obs_dim(), self.policy.action_dim())
    }
}

/// One episode τ: observations `s_t`, labels `a_t^D`, executed actions, `R(τ)`.
#[pyclass(module = "tawdi._tawdi", name = "Trajectory", frozen)]
struct PyTrajectory {
    tau: Trajectory,
}

fn rollout_name(r: Rollout) -> &'static str {
    match r {
        Rollout::Demonstrator => "demonstrator",
        Rollout::Learner => "learner",
    }
}

#[pymethods]
impl PyTrajectory {
    #[staticmethod]
    #[pyo3(signature = (task, obs, labels, executed, achievement, demonstrator = "external", rollout = "demonstrator", flags = None, seed = None, sigma = None))]
    #[allow(clippy::too_many_arguments)]
    fn from_arrays(
        task: &str,
        obs: PyArrayLikeDyn<'_, f32, AllowTypeChange>,
        labels: PyArrayLikeDyn<'_, f32, AllowTypeChange>,
        executed: PyArrayLikeDyn<'_, f32, AllowTypeChange>,
        achievement: f64,
        demonstrator: &str,
        rollout: &str,
        flags: Option<Vec<u32>>,
        seed: Option<&Bound<'_, PyAny>>,
        sigma: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let kind = kind(task)?;
        let info = kind.info();
        let obs = matrix("obs", &obs, info.obs_dim)?;
        let labels = matrix("labels", &labels, info.action_dim)?;
        let executed = matrix("executed", &executed, info.action_dim)?;
        let rollout = match rollout {
            "demonstrator" => Rollout::Demonstrator,
            "learner" => Rollout::Learner,
            other => {
                return Err(
                    Error::Option(format!("rollout {other:?} is neither \"demonstrator\" nor \"learner\"")).into()
                );
            }
        };
        let seed = match seed {
            Some(s) => self::seed(s)?,
            None => 0,
        };
        let arrays = learn::Arrays {
            kind,
            demonstrator,
            rollout,
            obs: &obs,
            labels: &labels,
            executed: &executed,
            flags: flags.as_deref(),
            achievement,
            seed,
            sigma: sigma_rows(sigma)?,
        };
        Ok(Self { tau: arrays.trajectory()? })
    }

    #[getter]
    fn task(&self) -> &str {
        &self.tau.header.task
    }

    #[getter]
    fn demonstrator(&self) -> &str {
        &self.tau.header.demonstrator
    }

    #[getter]
    fn rollout(&self) -> &'static str {
        rollout_name(self.tau.header.rollout)
    }

    #[getter]
    fn iteration(&self) -> usize {
        self.tau.header.iteration
    }

    #[getter]
    fn episode(&self) -> usize {
        self.tau.header.episode
    }

    #[getter]
    fn seed(&self) -> u64 {
        self.tau.header.seed
    }

    #[getter]
    fn obs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        rows(py, &self.tau.obs, self.tau.header.obs_dim)
    }

    #[getter]
    fn labels<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        rows(py, &self.tau.labels, self.tau.header.action_dim)
    }

    #[getter]
    fn executed<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        rows(py, &self.tau.executed, self.tau.header.action_dim)
    }

    #[getter]
    fn flags<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        self.tau.flags.clone().into_pyarray(py)
    }

    #[getter]
    fn sigma<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        PyArray2::from_vec2(py, &self.tau.header.sigma).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    #[getter]
    fn achievement(&self) -> f64 {
        self.tau.achievement()
    }

    /// The end line's other numbers (the excavation's `deepest_cut_m`, …).
    #[getter]
    fn metrics(&self) -> BTreeMap<String, f64> {
        self.tau.footer.extra.iter().filter_map(|(k, v)| v.as_f64().map(|x| (k.clone(), x))).collect()
    }

    fn __len__(&self) -> usize {
        self.tau.len()
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<PyTrajectory>().is_ok_and(|o| o.get().tau == self.tau)
    }

    fn __repr__(&self) -> String {
        let h = &self.tau.header;
        format!(
            "tawdi._tawdi.Trajectory(task={:?}, demonstrator={:?}, steps={}, achievement={})",
            h.task,
            h.demonstrator,
            self.tau.len(),
            self.tau.achievement()
        )
    }
}

fn wrap(taus: Vec<Trajectory>) -> Vec<PyTrajectory> {
    taus.into_iter().map(|tau| PyTrajectory { tau }).collect()
}

// ---------------------------------------------------------------------------
// Functions.
// ---------------------------------------------------------------------------

/// The trajectories as JSON Lines (docs/formats.md).
#[pyfunction]
fn trajectories_to_jsonl(trajectories: Vec<PyRef<'_, PyTrajectory>>) -> PyResult<String> {
    Ok(learn::to_jsonl(trajectories.iter().map(|t| t.tau.clone()).collect())?)
}

/// The trajectories of JSON Lines data, read strictly.
#[pyfunction]
fn trajectories_from_jsonl(py: Python<'_>, data: &[u8]) -> PyResult<Vec<PyTrajectory>> {
    let data = data.to_vec();
    Ok(wrap(py.detach(|| learn::from_jsonl(&data))?))
}

/// Demonstrations as Alg. 1 collects them (the GIL released).
#[pyfunction]
#[pyo3(signature = (task, demonstrator = "optimal", seed = None, episodes = 1, sigma = None, demonstration_noise = None))]
fn rollout(
    py: Python<'_>,
    task: &str,
    demonstrator: &str,
    seed: Option<&Bound<'_, PyAny>>,
    episodes: usize,
    sigma: Option<&Bound<'_, PyAny>>,
    demonstration_noise: Option<f64>,
) -> PyResult<Vec<PyTrajectory>> {
    let kind = kind(task)?;
    let seed = match seed {
        Some(s) => self::seed(s)?,
        None => 0,
    };
    if !(1..=100_000).contains(&episodes) {
        return Err(Error::Option(format!("episodes = {episodes} must be in 1..=100000")).into());
    }
    let sigma = sigma_rows(sigma)?;
    let taus =
        py.detach(|| learn::rollout(kind, demonstrator, seed, episodes, sigma.as_deref(), demonstration_noise))?;
    Ok(wrap(taus))
}

fn value(obj: &Bound<'_, PyAny>) -> Value {
    if obj.is_none() {
        Value::None
    } else if obj.is_instance_of::<PyBool>() {
        Value::Bool(obj.extract().unwrap_or(false))
    } else if obj.is_instance_of::<PyInt>() {
        obj.extract::<i128>().map(Value::Int).unwrap_or_else(|_| Value::Other(format!("{obj}")))
    } else if obj.is_instance_of::<PyFloat>() {
        obj.extract::<f64>().map(Value::Float).unwrap_or(Value::Float(f64::NAN))
    } else if obj.is_instance_of::<PyString>() {
        obj.extract::<String>().map(Value::Str).unwrap_or_else(|_| Value::Other(format!("{obj}")))
    } else if let Ok(i) = obj.extract::<i64>() {
        Value::Int(i128::from(i))
    } else {
        Value::Other(obj.repr().map(|r| r.to_string()).unwrap_or_else(|_| "?".into()))
    }
}

/// Alg. 1 for one method and one seed with the protocol keywords, the GIL
/// released while it runs; the record's parts for `tawdi.run` to assemble.
#[pyfunction]
#[pyo3(signature = (task, method, seed, **protocol))]
fn run<'py>(
    py: Python<'py>,
    task: &str,
    method: &str,
    seed: &Bound<'py, PyAny>,
    protocol: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let kind = kind(task)?;
    let method: Method = method.parse().map_err(Error::from)?;
    let seed = self::seed(seed)?;
    let mut options = Vec::new();
    if let Some(d) = protocol {
        for (k, v) in d.iter() {
            options.push((k.extract::<String>()?, value(&v)));
        }
    }
    let overrides = learn::overrides(&options)?;
    let protocol = learn::protocol(kind, method, seed, &overrides)?;
    let record = py.detach(|| learn::run(&protocol));
    let out = PyDict::new(py);
    out.set_item("task", kind.name())?;
    out.set_item("method", record.method.name())?;
    out.set_item("seed", record.seed)?;
    out.set_item("config", serde_json::to_string(&protocol.config).expect("a configuration serialises"))?;
    out.set_item("demonstration_noise", protocol.demonstration_noise)?;
    out.set_item("iterations", learn::iterations_json(&record))?;
    out.set_item("policy", record.policy.map(|policy| PyPolicy { policy }))?;
    out.set_item("dataset", wrap(record.dataset.trajectories))?;
    out.set_item("last_tests", wrap(record.last_tests))?;
    Ok(out)
}

/// A task's facts without building it: `name`, `obs_dim`, `action_dim`,
/// `horizon` (T), `dt` (s), `actuators` (names) and the protocol defaults
/// (`temperature` β, `optimal_threshold`, `max_disturbance_trace`,
/// `tests_per_iteration`).
#[pyfunction]
fn task_info<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyDict>> {
    let info = kind(name)?.info();
    let d = PyDict::new(py);
    d.set_item("name", info.name)?;
    d.set_item("obs_dim", info.obs_dim)?;
    d.set_item("action_dim", info.action_dim)?;
    d.set_item("horizon", info.horizon)?;
    d.set_item("dt", info.dt)?;
    d.set_item("actuators", info.actuators.iter().map(|a| a.name).collect::<Vec<_>>())?;
    d.set_item("temperature", info.defaults.temperature)?;
    d.set_item("optimal_threshold", info.defaults.optimal_threshold)?;
    d.set_item("max_disturbance_trace", info.defaults.max_disturbance_trace)?;
    d.set_item("tests_per_iteration", info.defaults.tests_per_iteration)?;
    Ok(d)
}

/// The registry's task names.
#[pyfunction]
fn task_names() -> Vec<&'static str> {
    TaskKind::ALL.iter().map(|k| k.name()).collect()
}

/// The paper's method names.
#[pyfunction]
fn method_names() -> Vec<&'static str> {
    Method::ALL.iter().map(|m| m.name()).collect()
}

/// The extension module.
#[pymodule]
fn _tawdi(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("TawdiError", m.py().get_type::<TawdiError>())?;
    m.add_class::<PyTask>()?;
    m.add_class::<PyDemonstrator>()?;
    m.add_class::<PyPolicy>()?;
    m.add_class::<PyTrajectory>()?;
    m.add_function(wrap_pyfunction!(trajectories_to_jsonl, m)?)?;
    m.add_function(wrap_pyfunction!(trajectories_from_jsonl, m)?)?;
    m.add_function(wrap_pyfunction!(rollout, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(task_names, m)?)?;
    m.add_function(wrap_pyfunction!(task_info, m)?)?;
    m.add_function(wrap_pyfunction!(method_names, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
