//! Thin PyO3 binding of the dem2d engine and the imaging kernels as `pavedem._core`.
//!
//! Bulk data crosses as NumPy arrays; argument checks with messages live in the engine, documentation and
//! conveniences in the Python package (`pavedem.dem`). Long runs release the GIL.

use dem2d::timefn::{Term, TimeFn};
use dem2d::{ContactModel, Damping, DemError, Motion, RecorderKind, Settings, Stiffness};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

mod imaging;

create_exception!(
    _core,
    SimulationError,
    PyRuntimeError,
    "A run stopped: instability, runaway overlap or escape."
);
create_exception!(
    _core,
    SnapshotError,
    PyValueError,
    "A snapshot could not be read."
);

fn err(e: DemError) -> PyErr {
    match e {
        DemError::NonFinite { .. }
        | DemError::RunawayOverlap { .. }
        | DemError::EscapedDomain { .. }
        | DemError::Tunnelling { .. }
        | DemError::Internal { .. } => SimulationError::new_err(e.to_string()),
        DemError::CorruptSnapshot(_) => SnapshotError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// Run a binding entry point so that no panic crosses into Python: an unexpected one (a bug) becomes a
/// `SimulationError` naming its cause instead of pyo3's `PanicException`, which `except Exception` misses.
fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or_else(|p| {
        let cause = p
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| p.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic".to_string());
        Err(SimulationError::new_err(format!(
            "internal engine error ({cause}); the world may be inconsistent: reload the last snapshot, and please report this with the scene"
        )))
    })
}

type TermSpec = (String, Vec<f64>, Vec<f64>);

fn timefn(spec: Vec<TermSpec>) -> PyResult<TimeFn> {
    let mut terms = Vec::with_capacity(spec.len());
    for (kind, a, b) in spec {
        terms.push(match (kind.as_str(), a.len()) {
            ("constant", 1) => Term::Constant(a[0]),
            ("sine", 3) => Term::Sine {
                amplitude: a[0],
                freq_hz: a[1],
                phase: a[2],
            },
            ("piecewise", _) => Term::PiecewiseLinear { t: a, v: b },
            _ => {
                return Err(PyValueError::new_err(format!(
                "unknown time-function term {kind:?} with {} parameters: use ('constant', [c]), \
                     ('sine', [amplitude, freq_hz, phase]) or ('piecewise', times, values)",
                a.len()
            )))
            }
        });
    }
    Ok(TimeFn { terms })
}

fn motion(kind: &str, fns: Vec<Vec<TermSpec>>, params: Vec<f64>) -> PyResult<Motion> {
    let mut it = fns.into_iter();
    let mut next = || -> PyResult<TimeFn> { timefn(it.next().unwrap_or_default()) };
    Ok(match kind {
        "velocity" => Motion::Velocity {
            vx: next()?,
            vy: next()?,
            omega: next()?,
        },
        "position" => Motion::Position {
            x: next()?,
            y: next()?,
            angle: next()?,
        },
        "servo" => {
            if params.len() != 5 {
                return Err(PyValueError::new_err(
                    "servo needs [axis_x, axis_y, target_N, gain, max_speed]",
                ));
            }
            Motion::Servo {
                axis: [params[0], params[1]],
                target: params[2],
                gain: params[3],
                max_speed: params[4],
                base_vx: next()?,
                base_vy: next()?,
            }
        }
        _ => {
            return Err(PyValueError::new_err(format!(
                "unknown wall motion {kind:?}: velocity, position or servo"
            )))
        }
    })
}

fn same_len(name: &str, n: usize, arrays: &[usize]) -> PyResult<()> {
    if arrays.iter().any(|&l| l != n) {
        return Err(PyValueError::new_err(format!(
            "{name}: arrays of different lengths {arrays:?}"
        )));
    }
    Ok(())
}

fn table<'py>(py: Python<'py>, data: Vec<f64>, cols: usize) -> PyResult<Bound<'py, PyAny>> {
    let rows = data.len().checked_div(cols).unwrap_or(0);
    Ok(PyArray1::from_vec(py, data)
        .reshape([rows, cols])?
        .into_any())
}

#[pyclass(module = "pavedem._core")]
struct World {
    inner: dem2d::World,
}

#[pymethods]
impl World {
    #[new]
    #[pyo3(signature = (dt, gravity=(0.0, -9.81), thickness=1.0, skin=None, domain=None, max_overlap=0.5, track_energy=false, record_walls_every=0, threads=0, sort_every=1000))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        dt: f64,
        gravity: (f64, f64),
        thickness: f64,
        skin: Option<f64>,
        domain: Option<(f64, f64, f64, f64)>,
        max_overlap: f64,
        track_energy: bool,
        record_walls_every: u64,
        threads: usize,
        sort_every: u64,
    ) -> PyResult<Self> {
        guard(|| {
            let settings = Settings {
                dt,
                gravity: [gravity.0, gravity.1],
                thickness,
                skin,
                domain: domain.map(|d| [d.0, d.1, d.2, d.3]),
                max_overlap,
                track_energy,
                record_walls_every,
                threads,
                sort_every,
            };
            Ok(World {
                inner: dem2d::World::new(settings).map_err(err)?,
            })
        })
    }

    fn configure(&mut self, key: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        guard(|| {
            let mut s = self.inner.settings().clone();
            match key {
                "dt" => s.dt = value.extract()?,
                "gravity" => {
                    let g: (f64, f64) = value.extract()?;
                    s.gravity = [g.0, g.1];
                }
                "skin" => s.skin = value.extract()?,
                "domain" => {
                    s.domain = value
                        .extract::<Option<(f64, f64, f64, f64)>>()?
                        .map(|d| [d.0, d.1, d.2, d.3])
                }
                "max_overlap" => s.max_overlap = value.extract()?,
                "track_energy" => s.track_energy = value.extract()?,
                "record_walls_every" => s.record_walls_every = value.extract()?,
                "threads" => s.threads = value.extract()?,
                "sort_every" => s.sort_every = value.extract()?,
                _ => return Err(PyValueError::new_err(format!("unknown setting {key:?}"))),
            }
            self.inner.set_settings(s).map_err(err)
        })
    }

    fn material(&mut self, name: &str) -> PyResult<usize> {
        guard(|| Ok(self.inner.material(name)))
    }

    fn material_names(&self) -> Vec<String> {
        self.inner.material_names().to_vec()
    }

    #[pyo3(signature = (a, b, stiffness, k1, k2, damping, d1, d2, friction, rolling_friction=0.0, no_tension=false, slip_cut=true))]
    #[allow(clippy::too_many_arguments)]
    fn set_contact(
        &mut self,
        a: &str,
        b: &str,
        stiffness: &str,
        k1: f64,
        k2: f64,
        damping: &str,
        d1: f64,
        d2: f64,
        friction: f64,
        rolling_friction: f64,
        no_tension: bool,
        slip_cut: bool,
    ) -> PyResult<()> {
        guard(|| {
            let stiffness = match stiffness {
                "direct" => Stiffness::Direct { kn: k1, ks: k2 },
                "deformability" => Stiffness::Deformability {
                    emod: k1,
                    kratio: k2,
                },
                _ => {
                    return Err(PyValueError::new_err(format!(
                        "stiffness {stiffness:?}: use 'direct' or 'deformability'"
                    )))
                }
            };
            let damping = match damping {
                "critical" => Damping::Critical {
                    beta_n: d1,
                    beta_s: d2,
                },
                "mass" => Damping::MassProportional {
                    gamma_n: d1,
                    gamma_t: d2,
                },
                _ => {
                    return Err(PyValueError::new_err(format!(
                        "damping {damping:?}: use 'critical' or 'mass'"
                    )))
                }
            };
            self.inner
                .set_contact(
                    a,
                    b,
                    ContactModel {
                        stiffness,
                        damping,
                        friction,
                        rolling_friction,
                        no_tension,
                        slip_cut,
                    },
                )
                .map_err(err)
        })
    }

    /// Returns the id of the first disc added.
    fn add_discs(
        &mut self,
        x: PyReadonlyArray1<f64>,
        y: PyReadonlyArray1<f64>,
        r: PyReadonlyArray1<f64>,
        density: f64,
        material: usize,
    ) -> PyResult<usize> {
        guard(|| {
            let (x, y, r) = (x.as_slice()?, y.as_slice()?, r.as_slice()?);
            same_len("add_discs", x.len(), &[y.len(), r.len()])?;
            let discs: Vec<(f64, f64, f64)> = (0..x.len()).map(|i| (x[i], y[i], r[i])).collect();
            self.inner.add_discs(&discs, density, material).map_err(err)
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn add_clump(
        &mut self,
        x: f64,
        y: f64,
        theta: f64,
        pebbles: PyReadonlyArray2<f64>,
        mass: f64,
        inertia: f64,
        material: usize,
    ) -> PyResult<usize> {
        guard(|| {
            let p = pebbles.as_array();
            if p.ncols() != 3 {
                return Err(PyValueError::new_err(
                    "pebbles must be an (P, 3) array of x, y, r in the body frame [m]",
                ));
            }
            let peb: Vec<(f64, f64, f64)> =
                p.rows().into_iter().map(|r| (r[0], r[1], r[2])).collect();
            self.inner
                .add_clump(x, y, theta, &peb, mass, inertia, material)
                .map_err(err)
        })
    }

    #[pyo3(signature = (vertices, closed, material, kind="velocity", fns=vec![], params=vec![], pivot=None))]
    #[allow(clippy::too_many_arguments)]
    fn add_wall(
        &mut self,
        vertices: PyReadonlyArray2<f64>,
        closed: bool,
        material: usize,
        kind: &str,
        fns: Vec<Vec<TermSpec>>,
        params: Vec<f64>,
        pivot: Option<(f64, f64)>,
    ) -> PyResult<usize> {
        guard(|| {
            let v = vertices.as_array();
            if v.ncols() != 2 {
                return Err(PyValueError::new_err(
                    "wall vertices must be a (K, 2) array [m]",
                ));
            }
            let verts: Vec<[f64; 2]> = v.rows().into_iter().map(|r| [r[0], r[1]]).collect();
            let m = motion(kind, fns, params)?;
            self.inner
                .add_wall(verts, closed, pivot.map(|p| [p.0, p.1]), material, m)
                .map_err(err)
        })
    }

    #[pyo3(signature = (wall, kind, fns, params=vec![]))]
    fn set_wall_motion(
        &mut self,
        wall: usize,
        kind: &str,
        fns: Vec<Vec<TermSpec>>,
        params: Vec<f64>,
    ) -> PyResult<()> {
        guard(|| {
            let m = motion(kind, fns, params)?;
            self.inner.set_wall_motion(wall, m).map_err(err)
        })
    }

    fn set_fixity(
        &mut self,
        ids: PyReadonlyArray1<i64>,
        flags: u8,
        vx: f64,
        vy: f64,
        w: f64,
    ) -> PyResult<()> {
        guard(|| {
            for &b in ids.as_slice()? {
                self.inner
                    .set_fixity(b as usize, flags, vx, vy, w)
                    .map_err(err)?;
            }
            Ok(())
        })
    }

    fn set_velocities(
        &mut self,
        ids: PyReadonlyArray1<i64>,
        vx: PyReadonlyArray1<f64>,
        vy: PyReadonlyArray1<f64>,
        w: PyReadonlyArray1<f64>,
    ) -> PyResult<()> {
        guard(|| {
            let (ids, vx, vy, w) = (
                ids.as_slice()?,
                vx.as_slice()?,
                vy.as_slice()?,
                w.as_slice()?,
            );
            same_len("set_velocities", ids.len(), &[vx.len(), vy.len(), w.len()])?;
            for i in 0..ids.len() {
                self.inner
                    .set_velocity(ids[i] as usize, vx[i], vy[i], w[i])
                    .map_err(err)?;
            }
            Ok(())
        })
    }

    fn set_poses(
        &mut self,
        ids: PyReadonlyArray1<i64>,
        x: PyReadonlyArray1<f64>,
        y: PyReadonlyArray1<f64>,
        theta: PyReadonlyArray1<f64>,
    ) -> PyResult<()> {
        guard(|| {
            let (ids, x, y, t) = (
                ids.as_slice()?,
                x.as_slice()?,
                y.as_slice()?,
                theta.as_slice()?,
            );
            same_len("set_poses", ids.len(), &[x.len(), y.len(), t.len()])?;
            for i in 0..ids.len() {
                self.inner
                    .set_pose(ids[i] as usize, x[i], y[i], t[i])
                    .map_err(err)?;
            }
            Ok(())
        })
    }

    fn set_local_damping(&mut self, ids: PyReadonlyArray1<i64>, alpha: f64) -> PyResult<()> {
        guard(|| {
            for &b in ids.as_slice()? {
                self.inner
                    .set_local_damping(b as usize, alpha)
                    .map_err(err)?;
            }
            Ok(())
        })
    }

    fn prepare(&mut self) -> PyResult<()> {
        guard(|| self.inner.prepare().map_err(err))
    }

    fn run(&mut self, py: Python<'_>, steps: u64) -> PyResult<()> {
        guard(|| {
            let w = &mut self.inner;
            py.allow_threads(|| w.run(steps)).map_err(err)
        })
    }

    fn critical_dt(&mut self) -> PyResult<(f64, usize)> {
        guard(|| self.inner.critical_dt().map_err(err))
    }

    #[getter]
    fn step(&self) -> u64 {
        self.inner.step
    }
    #[getter]
    fn time(&self) -> f64 {
        self.inner.time
    }
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.settings().dt
    }
    #[getter]
    fn thickness(&self) -> f64 {
        self.inner.settings().thickness
    }
    #[getter]
    fn threads(&self) -> usize {
        self.inner.threads()
    }
    #[getter]
    fn n_bodies(&self) -> usize {
        self.inner.n_bodies()
    }
    #[getter]
    fn n_walls(&self) -> usize {
        self.inner.n_walls()
    }
    #[getter]
    fn neighbor_builds(&self) -> u64 {
        self.inner.neighbor_builds()
    }

    // Per-body arrays are in id order (the engine stores bodies in a spatial order of its own).

    /// (N, 3): x, y, theta [m, m, rad].
    fn poses<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guard(|| {
            let w = &self.inner;
            table(
                py,
                (0..w.n_bodies())
                    .map(|id| w.body(id))
                    .flat_map(|s| [s.x, s.y, s.theta])
                    .collect(),
                3,
            )
        })
    }
    /// (N, 3): vx, vy, omega [m/s, rad/s].
    fn velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guard(|| {
            let w = &self.inner;
            table(
                py,
                (0..w.n_bodies())
                    .map(|id| w.body(id))
                    .flat_map(|s| [s.vx, s.vy, s.w])
                    .collect(),
                3,
            )
        })
    }
    /// (N, 3): fx, fy, moment of the last evaluation [N, N m].
    fn forces<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guard(|| {
            let w = &self.inner;
            table(
                py,
                (0..w.n_bodies())
                    .map(|id| w.body(id))
                    .flat_map(|s| [s.fx, s.fy, s.torque])
                    .collect(),
                3,
            )
        })
    }
    /// (N, 2): mass [kg], polar inertia [kg m^2].
    fn mass_properties<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guard(|| {
            let w = &self.inner;
            table(
                py,
                (0..w.n_bodies())
                    .flat_map(|id| [w.mass(id), w.inertia(id)])
                    .collect(),
                2,
            )
        })
    }
    /// (N,) material index of each body.
    fn body_materials<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<i64>>> {
        guard(|| {
            let w = &self.inner;
            Ok(PyArray1::from_vec(
                py,
                (0..w.n_bodies())
                    .map(|id| w.body_material(id) as i64)
                    .collect(),
            ))
        })
    }
    /// (E, 4): element x, y, r, body id, grouped by body in id order.
    fn elements<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guard(|| {
            let w = &self.inner;
            let d: Vec<f64> = (0..w.n_bodies())
                .flat_map(|id| {
                    w.elements(id)
                        .flat_map(move |(x, y, r)| [x, y, r, id as f64])
                })
                .collect();
            table(py, d, 4)
        })
    }
    /// (W, 9): t-independent wall state: fx, fy, moment, power, work, dx, dy, angle, pivot... see Python docs.
    fn wall_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guard(|| {
            let d: Vec<f64> = self
                .inner
                .walls()
                .iter()
                .flat_map(|w| {
                    [
                        w.force[0], w.force[1], w.moment, w.power, w.work, w.disp[0], w.disp[1],
                        w.angle, w.vel[0], w.vel[1], w.omega,
                    ]
                })
                .collect();
            table(py, d, 11)
        })
    }
    fn wall_vertices<'py>(&self, py: Python<'py>, wall: usize) -> PyResult<Bound<'py, PyAny>> {
        guard(|| {
            let w = self
                .inner
                .walls()
                .get(wall)
                .ok_or_else(|| PyValueError::new_err(format!("no wall {wall}")))?;
            let mut v: Vec<f64> = (0..w.vertices0.len()).flat_map(|k| w.vertex(k)).collect();
            if w.closed {
                v.extend_from_slice(&w.vertex(0));
            }
            table(py, v, 2)
        })
    }
    /// Add a step-periodic recorder ("walls", "energy", "contacts" or "bodies"); returns its id.
    #[pyo3(signature = (kind, every, ids=None))]
    fn add_recorder(
        &mut self,
        kind: &str,
        every: u64,
        ids: Option<PyReadonlyArray1<i64>>,
    ) -> PyResult<usize> {
        guard(|| {
            let kind = RecorderKind::parse(kind).map_err(err)?;
            let ids: Option<Vec<usize>> = match &ids {
                None => None,
                Some(a) => Some(
                    a.as_slice()?
                        .iter()
                        .map(|&i| {
                            usize::try_from(i).map_err(|_| {
                                PyValueError::new_err(format!(
                                    "recorder body id {i}: expected an id >= 0"
                                ))
                            })
                        })
                        .collect::<PyResult<_>>()?,
                ),
            };
            self.inner
                .add_recorder(kind, every, ids.as_deref())
                .map_err(err)
        })
    }
    /// Column names and the (R, C) table of a recorder.
    fn recorder_table<'py>(
        &self,
        py: Python<'py>,
        rid: usize,
    ) -> PyResult<(Vec<&'static str>, Bound<'py, PyAny>)> {
        guard(|| {
            let r = self.inner.recorder(rid).map_err(err)?;
            Ok((
                r.columns().to_vec(),
                table(py, r.data().to_vec(), r.columns().len())?,
            ))
        })
    }
    /// (id, kind, every) of every recorder.
    fn recorders(&self) -> Vec<(usize, &'static str, u64)> {
        self.inner
            .recorders()
            .iter()
            .map(|(i, r)| (i, r.kind.name(), r.every))
            .collect()
    }
    fn clear_recorder(&mut self, rid: usize) -> PyResult<()> {
        guard(|| self.inner.clear_recorder(rid).map_err(err))
    }
    fn remove_recorder(&mut self, rid: usize) -> PyResult<()> {
        guard(|| self.inner.remove_recorder(rid).map_err(err))
    }
    /// Id of the walls recorder behind record_walls_every, if that setting was ever on.
    fn wall_history_recorder(&self) -> Option<usize> {
        self.inner.wall_history_recorder()
    }

    fn kinetic_energy(&self) -> PyResult<(f64, f64)> {
        guard(|| Ok(self.inner.kinetic_energy()))
    }
    fn potential_energy(&self) -> PyResult<f64> {
        guard(|| Ok(self.inner.potential_energy()))
    }
    fn elastic_energy(&self) -> PyResult<f64> {
        guard(|| Ok(self.inner.elastic_energy()))
    }
    fn wall_work(&self) -> PyResult<f64> {
        guard(|| Ok(self.inner.wall_work()))
    }
    /// (dashpot, friction, rolling, local damping) dissipated so far [J].
    fn dissipated(&self) -> (f64, f64, f64, f64) {
        let e = self.inner.energy;
        (e.dashpot, e.friction, e.rolling, e.local_damping)
    }
    fn coordination_number(&self) -> PyResult<f64> {
        guard(|| Ok(self.inner.coordination_number()))
    }
    fn contact_counts(&self) -> PyResult<(usize, usize)> {
        guard(|| Ok(self.inner.contact_counts()))
    }
    /// (C, 6): body i, body j, contact x, y, force on i fx, fy.
    fn contact_list<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guard(|| {
            let d: Vec<f64> = self
                .inner
                .contact_list()
                .into_iter()
                .flat_map(|c| [c.0 as f64, c.1 as f64, c.2, c.3, c.4, c.5])
                .collect();
            table(py, d, 6)
        })
    }
    /// Seconds per stage: integrate, walls, neighbor, contacts, reduce.
    fn timers(&self) -> Vec<(String, f64)> {
        let t = self.inner.timers;
        vec![
            ("integrate".into(), t.integrate),
            ("walls".into(), t.walls),
            ("neighbor".into(), t.neighbor),
            ("contacts".into(), t.contacts),
            ("reduce".into(), t.reduce),
        ]
    }

    fn snapshot<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        guard(|| Ok(PyBytes::new(py, &self.inner.snapshot())))
    }

    #[staticmethod]
    fn from_snapshot(data: &[u8]) -> PyResult<Self> {
        guard(|| {
            Ok(World {
                inner: dem2d::World::from_snapshot(data).map_err(err)?,
            })
        })
    }
}

/// Random non-overlapping placement of discs inside region (xmin, xmax, ymin, ymax); returns (N, 2) centres.
#[pyfunction]
#[pyo3(signature = (radii, region, obstacles=None, seed=0, max_attempts=10000))]
fn place_discs<'py>(
    py: Python<'py>,
    radii: PyReadonlyArray1<f64>,
    region: (f64, f64, f64, f64),
    obstacles: Option<PyReadonlyArray2<f64>>,
    seed: u64,
    max_attempts: usize,
) -> PyResult<Bound<'py, PyAny>> {
    guard(|| {
        let obs: Vec<(f64, f64, f64)> = match &obstacles {
            Some(o) => o
                .as_array()
                .rows()
                .into_iter()
                .map(|r| (r[0], r[1], r[2]))
                .collect(),
            None => vec![],
        };
        let r = radii.as_slice()?.to_vec();
        let out = py
            .allow_threads(|| {
                dem2d::generate::place_discs(
                    &r,
                    [region.0, region.1, region.2, region.3],
                    &obs,
                    seed,
                    max_attempts,
                )
            })
            .map_err(err)?;
        table(py, out.into_iter().flat_map(|p| [p.0, p.1]).collect(), 2)
    })
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<World>()?;
    m.add_function(wrap_pyfunction!(place_discs, m)?)?;
    imaging::register(m)?;
    m.add("SimulationError", m.py().get_type::<SimulationError>())?;
    m.add("SnapshotError", m.py().get_type::<SnapshotError>())?;
    m.add("FIX_X", dem2d::FIX_X)?;
    m.add("FIX_Y", dem2d::FIX_Y)?;
    m.add("FIX_ROT", dem2d::FIX_ROT)?;
    Ok(())
}
