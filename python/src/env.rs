//! The training environment's native part: `terraingen._native.VecEnv` wraps the crate's
//! [`terraingen::eval::env::VecEnv`] (N episodes of the evaluation model stepped in parallel
//! in Rust); `terraingen.gym` builds the gymnasium classes on it.
//!
//! Every output lives in a numpy array allocated once when the env is made
//! ([`PyVecEnv::buffers`] returns them); `reset` and `step` write into them in place with the
//! GIL released, so a batched step allocates no observation arrays. The envs use the
//! built-in tile library.

use std::sync::OnceLock;

use numpy::{PyArrayDyn, PyArrayMethods, PyReadonlyArray2, PyReadwriteArrayDyn};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use terraingen::courses::{Background, CourseSpec};
use terraingen::eval::env::{
    outcome_code, EnvConfig, ObsSlices, Outputs, Source, TrainingConfig, VecEnv, ACTION_LEN, TERMS,
};
use terraingen::eval::Outcome;
use terraingen::TileLibrary;

use crate::errors::{config_error, IntoPyResult};

/// The built-in tile library the envs borrow for the life of the process.
fn library() -> &'static TileLibrary {
    static L: OnceLock<TileLibrary> = OnceLock::new();
    L.get_or_init(TileLibrary::default)
}

/// The output arrays, allocated once.
struct Arrays {
    obs: Vec<Py<PyArrayDyn<f32>>>,
    final_obs: Vec<Py<PyArrayDyn<f32>>>,
    reward: Py<PyArrayDyn<f32>>,
    terms: Py<PyArrayDyn<f32>>,
    terminated: Py<PyArrayDyn<bool>>,
    truncated: Py<PyArrayDyn<bool>>,
    outcome: Py<PyArrayDyn<i8>>,
    progress: Py<PyArrayDyn<f32>>,
    time: Py<PyArrayDyn<f32>>,
    teacher: Py<PyArrayDyn<f32>>,
    privileged_rays: Py<PyArrayDyn<f32>>,
}

/// The observation names, in the order of the output arrays.
const OBS: [&str; 4] = ["voxels", "proprio", "rays", "height_scan"];

/// N environments of the evaluation model stepped together in Rust (see
/// `terraingen.gym.ConfinedNavVecEnv` for the gymnasium interface).
///
/// `config` is JSON of the crate's `EnvConfig` (fields `eval`, `rewards`, `observe`,
/// `teacher`, `privileged_rays`; each optional). The terrains come from `courses` (JSON list
/// of course specs) or `courses_name` (`all`, `paper` or comma-separated kinds, on
/// `background` with the background seed `course_seed`), walked with eval's seed `seed`; or,
/// when neither is given, from random training terrains (`training`: JSON of
/// `TrainingConfig`, its `seed` replaced by `seed` when given).
#[pyclass(module = "terraingen", name = "VecEnv")]
pub struct PyVecEnv {
    env: VecEnv<'static>,
    arrays: Arrays,
    actions: Vec<f32>,
}

/// Parses JSON `text` of the argument `what` into the type asked for.
macro_rules! json {
    ($t:ty, $what:expr, $text:expr) => {
        serde_json::from_str::<$t>($text).map_err(|e| config_error(format!("{}: {e}", $what)))
    };
}

fn zeros<'py, T: numpy::Element>(py: Python<'py>, shape: &[usize]) -> Py<PyArrayDyn<T>> {
    PyArrayDyn::<T>::zeros(py, shape, false).unbind()
}

type Rw<'py, T> = PyReadwriteArrayDyn<'py, T>;

fn rw<'py, T: numpy::Element>(py: Python<'py>, a: &Py<PyArrayDyn<T>>) -> PyResult<Rw<'py, T>> {
    a.bind(py)
        .try_readwrite()
        .map_err(|e| config_error(format!("an output array is in use: {e}")))
}

fn slice<'a, T: numpy::Element>(g: &'a mut Rw<'_, T>) -> PyResult<&'a mut [T]> {
    g.as_slice_mut()
        .map_err(|e| config_error(format!("an output array is not contiguous: {e}")))
}

impl PyVecEnv {
    /// Runs `f` on the env and output slices of every array, with the GIL released.
    fn run(
        &mut self,
        py: Python<'_>,
        f: impl FnOnce(&mut VecEnv<'static>, &[f32], &mut Outputs) -> terraingen::Result<()> + Send,
    ) -> PyResult<()> {
        let a = &self.arrays;
        let mut obs = a
            .obs
            .iter()
            .map(|x| rw(py, x))
            .collect::<PyResult<Vec<_>>>()?;
        let mut fin = a
            .final_obs
            .iter()
            .map(|x| rw(py, x))
            .collect::<PyResult<Vec<_>>>()?;
        let mut floats = [
            &a.reward,
            &a.terms,
            &a.progress,
            &a.time,
            &a.teacher,
            &a.privileged_rays,
        ]
        .map(|x| rw(py, x));
        let mut flags = [&a.terminated, &a.truncated].map(|x| rw(py, x));
        let mut outcome = rw(py, &a.outcome)?;
        let mut o = obs
            .iter_mut()
            .map(slice)
            .collect::<PyResult<Vec<_>>>()?
            .into_iter();
        let mut f4 = fin
            .iter_mut()
            .map(slice)
            .collect::<PyResult<Vec<_>>>()?
            .into_iter();
        let mut fl = Vec::new();
        for g in floats.iter_mut() {
            match g {
                Ok(g) => fl.push(slice(g)?),
                Err(e) => return Err(e.clone_ref(py)),
            }
        }
        let mut bl = Vec::new();
        for g in flags.iter_mut() {
            match g {
                Ok(g) => bl.push(slice(g)?),
                Err(e) => return Err(e.clone_ref(py)),
            }
        }
        let mut fl = fl.into_iter();
        let mut bl = bl.into_iter();
        fn next<'s, T>(it: &mut std::vec::IntoIter<&'s mut [T]>) -> &'s mut [T] {
            it.next().unwrap_or_default()
        }
        let obs_slices = ObsSlices {
            voxels: next(&mut o),
            proprio: next(&mut o),
            rays: next(&mut o),
            height_scan: next(&mut o),
        };
        let final_slices = ObsSlices {
            voxels: next(&mut f4),
            proprio: next(&mut f4),
            rays: next(&mut f4),
            height_scan: next(&mut f4),
        };
        let mut out = Outputs {
            obs: obs_slices,
            final_obs: final_slices,
            reward: next(&mut fl),
            terms: next(&mut fl),
            progress: next(&mut fl),
            time: next(&mut fl),
            teacher: next(&mut fl),
            privileged_rays: next(&mut fl),
            terminated: next(&mut bl),
            truncated: next(&mut bl),
            outcome: slice(&mut outcome)?,
        };
        let env = &mut self.env;
        let actions = &self.actions;
        py.detach(move || f(env, actions, &mut out)).py()
    }
}

#[pymethods]
impl PyVecEnv {
    #[new]
    #[pyo3(signature = (num_envs, config=None, courses=None, courses_name=None, background="flat", course_seed=0, seed=None, training=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        num_envs: usize,
        config: Option<&str>,
        courses: Option<&str>,
        courses_name: Option<&str>,
        background: &str,
        course_seed: u64,
        seed: Option<u64>,
        training: Option<&str>,
    ) -> PyResult<PyVecEnv> {
        let cfg: EnvConfig = match config {
            Some(t) => json!(EnvConfig, "config", t)?,
            None => EnvConfig::default(),
        };
        cfg.validate().py()?;
        let background: Background = background.parse().py()?;
        let source = match (courses, courses_name) {
            (Some(_), Some(_)) => {
                return Err(config_error("give courses or courses_name, not both"));
            }
            (Some(t), None) => Source::Courses {
                specs: json!(Vec<CourseSpec>, "courses", t)?,
                seed: seed.unwrap_or(0),
            },
            (None, Some(name)) => Source::Courses {
                specs: Source::courses(&cfg.eval.courses, name, background, course_seed).py()?,
                seed: seed.unwrap_or(0),
            },
            (None, None) => {
                let mut t: TrainingConfig = match training {
                    Some(t) => json!(TrainingConfig, "terrains", t)?,
                    None => TrainingConfig::default(),
                };
                if let Some(s) = seed {
                    t.seed = s;
                }
                Source::Training(t)
            }
        };
        let env = py
            .detach(|| VecEnv::new(library(), cfg, source, num_envs))
            .py()?;
        let n = env.num_envs();
        let l = env.lens();
        let dims = env.config().eval.observations.voxels.dims;
        let shapes: [Vec<usize>; 4] = [
            if l.voxels > 0 {
                vec![n, dims[0], dims[1], dims[2]]
            } else {
                vec![n, 0]
            },
            vec![n, l.proprio],
            vec![n, l.rays],
            vec![n, l.height_scan],
        ];
        let arrays = Arrays {
            obs: shapes.iter().map(|s| zeros(py, s)).collect(),
            final_obs: shapes.iter().map(|s| zeros(py, s)).collect(),
            reward: zeros(py, &[n]),
            terms: zeros(py, &[n, TERMS.len()]),
            terminated: zeros(py, &[n]),
            truncated: zeros(py, &[n]),
            outcome: zeros(py, &[n]),
            progress: zeros(py, &[n]),
            time: zeros(py, &[n]),
            teacher: zeros(py, &[n, l.teacher]),
            privileged_rays: zeros(py, &[n, l.privileged_rays]),
        };
        Ok(PyVecEnv {
            env,
            arrays,
            actions: vec![0.0; n * ACTION_LEN],
        })
    }

    /// Number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.env.num_envs()
    }

    /// Number of courses (0 for training terrains).
    #[getter]
    fn course_count(&self) -> usize {
        self.env.course_count()
    }

    /// The observations returned, in the contract's names.
    #[getter]
    fn observations(&self) -> Vec<&'static str> {
        let l = self.env.lens();
        OBS.iter()
            .zip([l.voxels, l.proprio, l.rays, l.height_scan])
            .filter(|(_, len)| *len > 0)
            .map(|(n, _)| *n)
            .collect()
    }

    /// The reward term names, in the columns of `buffers()["terms"]`.
    #[getter]
    fn reward_terms(&self) -> Vec<&'static str> {
        TERMS.to_vec()
    }

    /// Outcome names by code (`buffers()["outcome"]`; -1 while an episode runs).
    #[getter]
    fn outcome_names(&self) -> Vec<&'static str> {
        Outcome::ALL.iter().map(|o| o.name()).collect()
    }

    /// The command's lower and upper bounds (vx, vy, yaw rate, roll, pitch, body height).
    fn action_bounds(&self) -> (Vec<f32>, Vec<f32>) {
        let (lo, hi) = self.env.action_bounds();
        (lo.to_vec(), hi.to_vec())
    }

    /// The config as JSON.
    fn config_json(&self) -> PyResult<String> {
        serde_json::to_string(self.env.config()).map_err(|e| config_error(e.to_string()))
    }

    /// The output arrays (written in place by `reset` and `step`): `obs` and `final_obs`
    /// (dicts by observation name; kinds not returned have shape (num_envs, 0)), `reward`,
    /// `terms` (num_envs × 6), `terminated`, `truncated`, `outcome` (int8 code, -1 running),
    /// `progress`, `time`, `teacher` (num_envs × 6 or × 0), `privileged_rays`.
    fn buffers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let a = &self.arrays;
        let d = PyDict::new(py);
        let obs = |v: &[Py<PyArrayDyn<f32>>]| -> PyResult<Bound<'py, PyDict>> {
            let o = PyDict::new(py);
            for (name, x) in OBS.iter().zip(v) {
                o.set_item(name, x.bind(py))?;
            }
            Ok(o)
        };
        d.set_item("obs", obs(&a.obs)?)?;
        d.set_item("final_obs", obs(&a.final_obs)?)?;
        d.set_item("reward", a.reward.bind(py))?;
        d.set_item("terms", a.terms.bind(py))?;
        d.set_item("terminated", a.terminated.bind(py))?;
        d.set_item("truncated", a.truncated.bind(py))?;
        d.set_item("outcome", a.outcome.bind(py))?;
        d.set_item("progress", a.progress.bind(py))?;
        d.set_item("time", a.time.bind(py))?;
        d.set_item("teacher", a.teacher.bind(py))?;
        d.set_item("privileged_rays", a.privileged_rays.bind(py))?;
        Ok(d)
    }

    /// Starts every env's next episode (with `seed`: restarts the episode counts under that
    /// master seed) and writes the first observations into the buffers.
    #[pyo3(signature = (seed=None))]
    fn reset(&mut self, py: Python<'_>, seed: Option<u64>) -> PyResult<()> {
        self.run(py, move |env, _, out| env.reset(seed, out))
    }

    /// Steps every env with `actions` (float32, num_envs × 6, C-contiguous), autoresetting
    /// the envs whose episode ends (same step), and writes the buffers. Non-finite actions and
    /// a wrong shape raise `ConfigError` naming the env, before any env changes.
    fn step(&mut self, py: Python<'_>, actions: PyReadonlyArray2<'_, f32>) -> PyResult<()> {
        let a = actions
            .as_slice()
            .map_err(|e| config_error(format!("actions must be C-contiguous: {e}")))?;
        if a.len() != self.actions.len() {
            return Err(config_error(format!(
                "actions: {} values, expected {} ({ACTION_LEN} per env × {} envs)",
                a.len(),
                self.actions.len(),
                self.env.num_envs()
            )));
        }
        self.actions.copy_from_slice(a);
        self.run(py, |env, actions, out| env.step(actions, out))
    }

    /// The last finished episode of each env as a dict (`outcome`, `time`, `progress`,
    /// `trunk_contact_steps`, `blocked_steps`, `stuck` (ended early by the stuck rule),
    /// `final_position`, `commands`), or None.
    fn last_results<'py>(&self, py: Python<'py>) -> PyResult<Vec<Option<Bound<'py, PyDict>>>> {
        (0..self.env.num_envs())
            .map(|i| {
                self.env
                    .last_result(i)
                    .map(|r| {
                        let d = PyDict::new(py);
                        d.set_item("outcome", r.outcome.name())?;
                        d.set_item("code", outcome_code(r.outcome))?;
                        d.set_item("time", r.time)?;
                        d.set_item("progress", r.progress)?;
                        d.set_item("trunk_contact_steps", r.trunk_contact_steps)?;
                        d.set_item("blocked_steps", r.blocked_steps)?;
                        d.set_item("stuck", r.stuck)?;
                        d.set_item("final_position", r.final_position.to_array().to_vec())?;
                        d.set_item("commands", r.commands.to_array().to_vec())?;
                        Ok(d)
                    })
                    .transpose()
            })
            .collect()
    }

    /// Where each env's current episode comes from: (course index or None, trial index, level).
    fn origins(&self) -> Vec<(Option<usize>, usize, usize)> {
        (0..self.env.num_envs())
            .filter_map(|i| self.env.origin(i))
            .collect()
    }
}

/// Adds `VecEnv` to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyVecEnv>()
}
