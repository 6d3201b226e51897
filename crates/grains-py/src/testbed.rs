//! Bindings of the particle test bed (`crates/grains-testbed`): `SettledBed` and `ProbeRun`.
//!
//! Private: users call `grains.testbed.GranularBed`, which wraps these. Bad input raises
//! `grains._errors.InvalidInputError` (a `ValueError`); the long calls release the GIL.

use crate::errors::{catch, internal_error};
use grains_testbed as tb;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// `grains._errors.InvalidInputError(msg)`, the error of every bad argument here.
fn invalid(_py: Python<'_>, msg: impl Into<String>) -> PyErr {
    crate::errors::invalid_input(msg)
}

fn to_pyerr(py: Python<'_>, e: tb::TestbedError) -> PyErr {
    match e {
        // Raised only when `check_signals` failed: the pending KeyboardInterrupt.
        tb::TestbedError::Interrupted => pyo3::exceptions::PyKeyboardInterrupt::new_err("interrupted"),
        // Every other test-bed error is bad input (see `TestbedError`).
        e => invalid(py, e.to_string()),
    }
}

fn get<'py, T: FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, key: &str) -> PyResult<T> {
    let py = d.py();
    match d.get_item(key)? {
        Some(v) => v.extract::<T>().map_err(|e| {
            let e: PyErr = e.into();
            invalid(py, format!("{key}: {e}"))
        }),
        None => Err(invalid(py, format!("missing key {key:?}"))),
    }
}

fn get_opt<'py, T: FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, key: &str) -> PyResult<Option<T>> {
    let py = d.py();
    match d.get_item(key)? {
        Some(v) if !v.is_none() => v.extract::<T>().map(Some).map_err(|e| {
            let e: PyErr = e.into();
            invalid(py, format!("{key}: {e}"))
        }),
        _ => Ok(None),
    }
}

fn material_from_dict(d: &Bound<'_, PyDict>) -> PyResult<tb::Material> {
    let aspect: Option<f64> = get_opt(d, "clump_aspect")?;
    let angular: Option<(u32, u32)> = get_opt(d, "angular_spheres")?;
    let roundness: Option<f64> = get_opt(d, "roundness")?;
    let core: Option<f64> = get_opt(d, "core")?;
    Ok(tb::Material {
        name: get(d, "name")?,
        grain_diameter_m: get(d, "grain_diameter_m")?,
        diameter_spread: get(d, "diameter_spread")?,
        density_kg_m3: get(d, "density_kg_m3")?,
        friction: get(d, "friction")?,
        restitution: get(d, "restitution")?,
        angular_damping: get(d, "angular_damping")?,
        rolling_friction: get_opt(d, "rolling_friction")?.unwrap_or(0.0),
        rolling_stiffness: get_opt(d, "rolling_stiffness")?,
        rolling_damping: get_opt(d, "rolling_damping")?,
        shape: match (angular, aspect) {
            (Some((min_spheres, max_spheres)), _) => tb::GrainShape::Angular {
                min_spheres,
                max_spheres,
                roundness: roundness.unwrap_or(0.6),
                core: core.unwrap_or(0.0),
            },
            (None, None) => tb::GrainShape::Sphere,
            (None, Some(aspect)) => tb::GrainShape::Clump { aspect },
        },
        coarse_grain_factor: get(d, "coarse_grain_factor")?,
    })
}

fn material_to_dict<'py>(py: Python<'py>, m: &tb::Material) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("name", &m.name)?;
    d.set_item("grain_diameter_m", m.grain_diameter_m)?;
    d.set_item("diameter_spread", m.diameter_spread)?;
    d.set_item("density_kg_m3", m.density_kg_m3)?;
    d.set_item("friction", m.friction)?;
    d.set_item("restitution", m.restitution)?;
    d.set_item("angular_damping", m.angular_damping)?;
    d.set_item("rolling_friction", m.rolling_friction)?;
    d.set_item("rolling_stiffness", m.rolling_stiffness)?;
    d.set_item("rolling_damping", m.rolling_damping)?;
    d.set_item("clump_aspect", py.None())?;
    d.set_item("angular_spheres", py.None())?;
    d.set_item("roundness", py.None())?;
    d.set_item("core", py.None())?;
    match m.shape {
        tb::GrainShape::Sphere => {}
        tb::GrainShape::Clump { aspect } => d.set_item("clump_aspect", aspect)?,
        tb::GrainShape::Angular { min_spheres, max_spheres, roundness, core } => {
            d.set_item("angular_spheres", (min_spheres, max_spheres))?;
            d.set_item("roundness", roundness)?;
            d.set_item("core", core)?;
        }
    }
    d.set_item("coarse_grain_factor", m.coarse_grain_factor)?;
    Ok(d)
}

fn object_from_dict(d: &Bound<'_, PyDict>) -> PyResult<tb::ObjectSpec> {
    let py = d.py();
    let kind: String = get(d, "kind")?;
    let shape = match kind.as_str() {
        "cylinder" => tb::ObjectShape::Cylinder {
            center_xy_m: get(d, "center_xy_m")?,
            radius_m: get(d, "radius_m")?,
            top_depth_m: get(d, "top_depth_m")?,
            height_m: get_opt(d, "height_m")?,
        },
        "box" => tb::ObjectShape::Box {
            center_xy_m: get(d, "center_xy_m")?,
            size_m: get(d, "size_m")?,
            top_depth_m: get(d, "top_depth_m")?,
            yaw_rad: get_opt(d, "yaw_rad")?.unwrap_or(0.0),
        },
        "sphere" => tb::ObjectShape::Sphere {
            center_xy_m: get(d, "center_xy_m")?,
            radius_m: get(d, "radius_m")?,
            top_depth_m: get(d, "top_depth_m")?,
        },
        other => {
            return Err(invalid(py, format!("unknown object kind {other:?}; use \"cylinder\", \"box\" or \"sphere\"")))
        }
    };
    Ok(tb::ObjectSpec { shape, density_kg_m3: get_opt(d, "density_kg_m3")? })
}

/// The names of the material presets.
#[pyfunction]
fn testbed_material_names() -> Vec<&'static str> {
    tb::Material::PRESETS.to_vec()
}

/// A material preset as a dict (raises InvalidInputError for an unknown name).
#[pyfunction]
fn testbed_material<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyDict>> {
    let m = tb::Material::preset(name).map_err(|e| to_pyerr(py, e))?;
    material_to_dict(py, &m)
}

/// Test-bed constants: sample rate, probe size, default engine settings.
#[pyfunction]
fn testbed_constants<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let s = tb::SimSettings::default();
    d.set_item("sample_rate_hz", tb::SAMPLE_RATE_HZ)?;
    d.set_item("probe_diameter_m", tb::PROBE_DIAMETER_M)?;
    d.set_item("probe_length_m", tb::PROBE_LENGTH_M)?;
    d.set_item("dt_s", s.dt_s)?;
    d.set_item("substeps", s.substeps)?;
    d.set_item("settle_dt_s", s.settle_dt_s)?;
    d.set_item("settle_substeps", s.settle_substeps)?;
    d.set_item("prediction_distance", s.prediction_distance)?;
    d.set_item("settle_prediction_distance", s.settle_prediction_distance)?;
    d.set_item("quench_every", s.quench_every)?;
    d.set_item("contact_hz", s.contact_hz)?;
    d.set_item("static_contact_hz", s.static_contact_hz)?;
    d.set_item("contact_damping_ratio", s.contact_damping_ratio)?;
    d.set_item("max_corrective_velocity_m_s", s.max_corrective_velocity_m_s)?;
    d.set_item("max_omega_h", tb::MAX_OMEGA_H)?;
    d.set_item("shape_library_size", tb::SHAPE_LIBRARY_SIZE)?;
    d.set_item("max_settle_steps", s.max_settle_steps)?;
    d.set_item("settle_speed_m_s", s.settle_speed_m_s)?;
    Ok(d)
}

/// Sets the threads every bed of this process steps on from now on (1 to 256; raises
/// InvalidInputError). The physics is the same on any number of them.
#[pyfunction]
fn testbed_set_threads(py: Python<'_>, n: usize) -> PyResult<()> {
    tb::set_threads(n).map_err(|e| to_pyerr(py, e))
}

/// The threads the next bed steps on.
#[pyfunction]
fn testbed_threads() -> usize {
    tb::threads()
}

/// Checks a bed spec without settling it (raises InvalidInputError).
#[pyfunction]
#[pyo3(signature = (*, material, size_m, fill_height_m, seed, objects, sim = None))]
fn testbed_validate(
    py: Python<'_>,
    material: &Bound<'_, PyDict>,
    size_m: [f64; 3],
    fill_height_m: f64,
    seed: u64,
    objects: &Bound<'_, PyList>,
    sim: Option<&Bound<'_, PyDict>>,
) -> PyResult<()> {
    valid_spec(py, material, size_m, fill_height_m, seed, objects, sim).map(|_| ())
}

/// The default engine settings with the entries of `d` (keys as in `testbed_constants`)
/// replaced; an unknown key is an error.
fn sim_from(d: Option<&Bound<'_, PyDict>>) -> PyResult<tb::SimSettings> {
    let mut s = tb::SimSettings::default();
    let Some(d) = d else { return Ok(s) };
    for (k, _) in d.iter() {
        let k: String = k.extract().map_err(|_| invalid(d.py(), "sim keys must be strings"))?;
        match k.as_str() {
            "dt_s" => s.dt_s = get(d, &k)?,
            "substeps" => s.substeps = get(d, &k)?,
            "settle_dt_s" => s.settle_dt_s = get(d, &k)?,
            "settle_substeps" => s.settle_substeps = get(d, &k)?,
            "prediction_distance" => s.prediction_distance = get(d, &k)?,
            "settle_prediction_distance" => s.settle_prediction_distance = get(d, &k)?,
            "contact_hz" => s.contact_hz = get(d, &k)?,
            "static_contact_hz" => s.static_contact_hz = get(d, &k)?,
            "contact_damping_ratio" => s.contact_damping_ratio = get(d, &k)?,
            "max_corrective_velocity_m_s" => s.max_corrective_velocity_m_s = get(d, &k)?,
            "max_settle_steps" => s.max_settle_steps = get(d, &k)?,
            "settle_speed_m_s" => s.settle_speed_m_s = get(d, &k)?,
            "quench_every" => s.quench_every = get(d, &k)?,
            other => return Err(invalid(d.py(), format!("unknown sim setting {other:?}"))),
        }
    }
    Ok(s)
}

/// A poured and settled granular bed (private; see ``grains.testbed.GranularBed``).
#[pyclass(name = "SettledBed", module = "grains._grains", frozen)]
pub struct PySettledBed {
    inner: tb::SettledBed,
}

fn spec_from(
    material: &Bound<'_, PyDict>,
    size_m: [f64; 3],
    fill_height_m: f64,
    seed: u64,
    objects: &Bound<'_, PyList>,
    sim: Option<&Bound<'_, PyDict>>,
) -> PyResult<tb::BedSpec> {
    let material = material_from_dict(material)?;
    let mut objs = Vec::new();
    for o in objects.iter() {
        let d = o.cast::<PyDict>().map_err(|_| invalid(objects.py(), "each object must be a dict"))?;
        objs.push(object_from_dict(d)?);
    }
    Ok(tb::BedSpec { material, size_m, fill_height_m, seed, objects: objs, sim: sim_from(sim)? })
}

/// [`spec_from`], then the core's validation of the whole spec.
fn valid_spec(
    py: Python<'_>,
    material: &Bound<'_, PyDict>,
    size_m: [f64; 3],
    fill_height_m: f64,
    seed: u64,
    objects: &Bound<'_, PyList>,
    sim: Option<&Bound<'_, PyDict>>,
) -> PyResult<tb::BedSpec> {
    let spec = spec_from(material, size_m, fill_height_m, seed, objects, sim)?;
    spec.validate().map_err(|e| to_pyerr(py, e))?;
    Ok(spec)
}

#[pymethods]
impl PySettledBed {
    /// Pours and settles a bed (releases the GIL; tens of seconds for tens of thousands of
    /// grains).
    #[staticmethod]
    #[pyo3(signature = (*, material, size_m, fill_height_m, seed, objects, sim = None))]
    fn settle(
        py: Python<'_>,
        material: &Bound<'_, PyDict>,
        size_m: [f64; 3],
        fill_height_m: f64,
        seed: u64,
        objects: &Bound<'_, PyList>,
        sim: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let spec = valid_spec(py, material, size_m, fill_height_m, seed, objects, sim)?;
        let bed = py
            .detach(|| catch(|| tb::SettledBed::settle(&spec)))
            .map_err(internal_error)?
            .map_err(|e| to_pyerr(py, e))?;
        Ok(PySettledBed { inner: bed })
    }

    /// A bed from cached grains: positions (N, 3), rotations (N, 4) as (x, y, z, w) and
    /// diameters (N,), float32 or float64.
    #[staticmethod]
    #[pyo3(signature = (*, material, size_m, fill_height_m, seed, objects, positions, rotations, diameters, settle_steps, final_max_speed_m_s, shapes = None, sim = None))]
    #[allow(clippy::too_many_arguments)]
    fn from_grains(
        py: Python<'_>,
        material: &Bound<'_, PyDict>,
        size_m: [f64; 3],
        fill_height_m: f64,
        seed: u64,
        objects: &Bound<'_, PyList>,
        positions: PyReadonlyArray2<'_, f64>,
        rotations: PyReadonlyArray2<'_, f64>,
        diameters: PyReadonlyArray1<'_, f64>,
        settle_steps: usize,
        final_max_speed_m_s: f64,
        shapes: Option<PyReadonlyArray1<'_, i64>>,
        sim: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let spec = spec_from(material, size_m, fill_height_m, seed, objects, sim)?;
        let (p, r, d) = (positions.as_array(), rotations.as_array(), diameters.as_array());
        let n = d.len();
        let n_shapes = spec.material.shapes().len() as i64;
        let shape_ids: Vec<u16> = match &shapes {
            None => vec![0; n],
            Some(a) => {
                let a = a.as_array();
                if a.len() != n || a.iter().any(|&k| !(0..n_shapes).contains(&k)) {
                    return Err(invalid(py, format!("shapes must be (N,) integers in [0, {n_shapes})")));
                }
                a.iter().map(|&k| k as u16).collect()
            }
        };
        if p.shape() != [n, 3] || r.shape() != [n, 4] {
            return Err(invalid(
                py,
                format!(
                    "expected positions (N, 3), rotations (N, 4), diameters (N,), got {:?}, {:?}, ({n},)",
                    p.shape(),
                    r.shape()
                ),
            ));
        }
        let grains = (0..n)
            .map(|i| tb::Grain {
                position: [p[[i, 0]] as f32, p[[i, 1]] as f32, p[[i, 2]] as f32],
                rotation: [r[[i, 0]] as f32, r[[i, 1]] as f32, r[[i, 2]] as f32, r[[i, 3]] as f32],
                diameter: d[i] as f32,
                shape: shape_ids[i],
            })
            .collect();
        let bed = tb::SettledBed::from_grains(&spec, grains, settle_steps, final_max_speed_m_s)
            .map_err(|e| to_pyerr(py, e))?;
        Ok(PySettledBed { inner: bed })
    }

    /// This bed with `objects` (dicts, as for `settle`) buried in it: the grains in their way
    /// are removed and those near them settle again, the rest stay as they are (releases the
    /// GIL; a fraction of a second to a few seconds).
    fn bury(&self, py: Python<'_>, objects: &Bound<'_, PyList>) -> PyResult<Self> {
        let mut objs = Vec::new();
        for o in objects.iter() {
            let d = o.cast::<PyDict>().map_err(|_| invalid(py, "each object must be a dict"))?;
            objs.push(object_from_dict(d)?);
        }
        let bed =
            py.detach(|| catch(|| self.inner.bury(&objs))).map_err(internal_error)?.map_err(|e| to_pyerr(py, e))?;
        Ok(PySettledBed { inner: bed })
    }

    /// This bed dug for `objects` (dicts) and filled again with its own grains, without them:
    /// the control of a burial (releases the GIL).
    fn sham_bury(&self, py: Python<'_>, objects: &Bound<'_, PyList>) -> PyResult<Self> {
        let mut objs = Vec::new();
        for o in objects.iter() {
            let d = o.cast::<PyDict>().map_err(|_| invalid(py, "each object must be a dict"))?;
            objs.push(object_from_dict(d)?);
        }
        let bed = py
            .detach(|| catch(|| self.inner.sham_bury(&objs)))
            .map_err(internal_error)?
            .map_err(|e| to_pyerr(py, e))?;
        Ok(PySettledBed { inner: bed })
    }

    /// (positions (N, 3), rotations (N, 4), diameters (N,)) as float64 arrays.
    #[allow(clippy::type_complexity)]
    fn grains<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>) {
        let g = &self.inner.grains;
        let n = g.len();
        let p = Array2::from_shape_fn((n, 3), |(i, j)| g[i].position[j] as f64);
        let r = Array2::from_shape_fn((n, 4), |(i, j)| g[i].rotation[j] as f64);
        let d: Vec<f64> = g.iter().map(|x| x.diameter as f64).collect();
        (p.into_pyarray(py), r.into_pyarray(py), PyArray1::from_vec(py, d))
    }

    /// Index of each grain's shape in its material's shape library, (N,) int64.
    fn shapes<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        PyArray1::from_vec(py, self.inner.grains.iter().map(|g| g.shape as i64).collect())
    }

    /// Solid volume of each grain, (N,) m^3.
    fn grain_volumes<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.spec.material.grain_volumes(&self.inner.grains))
    }

    /// This bed, grain for grain, probed with other engine settings (`sim`: keys as in
    /// `testbed_constants`, the rest default).
    fn with_sim(&self, py: Python<'_>, sim: &Bound<'_, PyDict>) -> PyResult<Self> {
        let s = sim_from(Some(sim))?;
        Ok(PySettledBed { inner: self.inner.with_sim(s).map_err(|e| to_pyerr(py, e))? })
    }

    /// The slump test: the +x wall taken away, the grains flow out `run_out_m` over a rough
    /// floor; returns (positions (N, 3) at rest, steps, final 99.5th-percentile speed)
    /// (releases the GIL).
    #[allow(clippy::type_complexity)]
    fn slump<'py>(
        &self,
        py: Python<'py>,
        run_out_m: f64,
        max_steps: usize,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, usize, f64)> {
        let r = py
            .detach(|| catch(|| self.inner.slump(run_out_m, max_steps)))
            .map_err(internal_error)?
            .map_err(|e| to_pyerr(py, e))?;
        let g = &r.grains;
        let p = Array2::from_shape_fn((g.len(), 3), |(i, j)| g[i].position[j] as f64);
        Ok((p.into_pyarray(py), r.steps, r.final_max_speed_m_s))
    }

    /// (mean, largest) overlap of touching spheres of different grains over the mean grain
    /// diameter, and the number of touching pairs.
    fn overlap_stats(&self) -> (f64, f64, usize) {
        self.inner.overlap_stats()
    }

    /// Solid fraction of the box `lo`–`hi` by Monte Carlo over `n_points` seeded points: (the
    /// share inside some grain, the mean number of grains a point is inside) (releases the GIL).
    fn solid_fraction(
        &self,
        py: Python<'_>,
        lo: [f64; 3],
        hi: [f64; 3],
        n_points: usize,
        seed: u64,
    ) -> PyResult<(f64, f64)> {
        py.detach(|| catch(|| self.inner.solid_fraction(lo, hi, n_points, seed)))
            .map_err(internal_error)?
            .map_err(|e| to_pyerr(py, e))
    }

    /// Number of grains.
    #[getter]
    fn n_grains(&self) -> usize {
        self.inner.grains.len()
    }

    /// Settled surface height, m.
    #[getter]
    fn surface_height_m(&self) -> f64 {
        self.inner.surface_height_m
    }

    /// Physics steps the settling took.
    #[getter]
    fn settle_steps(&self) -> usize {
        self.inner.settle_steps
    }

    /// 99.5th percentile of grain speed when settling stopped, m/s.
    #[getter]
    fn final_max_speed_m_s(&self) -> f64 {
        self.inner.final_max_speed_m_s
    }

    /// The material as a dict.
    #[getter]
    fn material<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        material_to_dict(py, &self.inner.spec.material)
    }

    /// [(z_bottom_m, z_top_m)] of the objects.
    fn object_z_ranges(&self) -> Vec<(f64, f64)> {
        self.inner.objects.iter().map(|o| (o.z_bottom_m, o.z_top_m)).collect()
    }

    fn __repr__(&self) -> String {
        format!(
            "SettledBed(material={:?}, grains={}, surface_height_m={:.4})",
            self.inner.spec.material.name,
            self.inner.grains.len(),
            self.inner.surface_height_m
        )
    }
}

/// One probe run through a settled bed (private; see ``GranularBed.run_probe``).
#[pyclass(name = "ProbeRun", module = "grains._grains")]
pub struct PyProbeRun {
    inner: tb::ProbeRun,
}

#[pymethods]
impl PyProbeRun {
    /// Builds a fresh world from `bed` and pushes the probe in at `start_xy_m` (releases the GIL).
    #[new]
    #[pyo3(signature = (bed, *, depth_m, start_xy_m, noise_std_n = 0.0, zero_offset_n = [0.0, 0.0], noise_seed = 0, active_radius_m = None, active_behind_m = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        bed: &Bound<'_, PySettledBed>,
        depth_m: f64,
        start_xy_m: [f64; 2],
        noise_std_n: f64,
        zero_offset_n: [f64; 2],
        noise_seed: u64,
        active_radius_m: Option<f64>,
        active_behind_m: Option<f64>,
    ) -> PyResult<Self> {
        let opts = tb::RunOptions {
            depth_m,
            start_xy_m,
            noise_std_n,
            zero_offset_n,
            noise_seed,
            active_radius_m,
            active_behind_m,
            ..tb::RunOptions::default()
        };
        let bed = bed.get();
        let run = py
            .detach(|| catch(|| tb::ProbeRun::new(&bed.inner, opts)))
            .map_err(internal_error)?
            .map_err(|e| to_pyerr(py, e))?;
        Ok(PyProbeRun { inner: run })
    }

    /// Moves the probe one sample to (x, y); returns (fx, fy, fz, gap_m, touching, dynamic_grains).
    fn advance(&mut self, py: Python<'_>, x: f64, y: f64) -> PyResult<(f64, f64, f64, f64, bool, usize)> {
        let inner = &mut self.inner;
        let r = py.detach(|| catch(|| inner.advance([x, y]))).map_err(internal_error)?.map_err(|e| to_pyerr(py, e))?;
        Ok((r.force_n[0], r.force_n[1], r.force_z_n, r.gap_m, r.touching, r.dynamic_grains))
    }

    /// Current grain centres (N, 3), m.
    fn grain_positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let g = self.inner.grain_positions();
        Array2::from_shape_fn((g.len(), 3), |(i, j)| g[i][j] as f64).into_pyarray(py)
    }

    /// Current grain speeds (N,), m/s (0 for frozen grains).
    fn grain_speeds<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.grain_speeds().into_iter().map(f64::from).collect())
    }

    /// How the rolling joints held over the run's steps so far: (joint-steps, slipping, at
    /// the cap), a diagnostic of rolling friction (all zero without it).
    fn rolling_tally(&self) -> (u64, u64, u64) {
        let t = self.inner.rolling_tally();
        (t.joint_steps, t.slipping, t.at_cap)
    }

    /// Grain centres at the start of the run (N, 3), m.
    fn initial_positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let g = self.inner.initial_positions();
        Array2::from_shape_fn((g.len(), 3), |(i, j)| g[i][j] as f64).into_pyarray(py)
    }

    /// Gap to the nearest object now, m.
    fn gap_m(&self) -> f64 {
        self.inner.gap()
    }

    /// (x, y, tip z) of the probe, m.
    fn probe_position(&self) -> (f64, f64, f64) {
        let p = self.inner.probe_position();
        (p[0], p[1], p[2])
    }

    /// Physics steps so far, insertion included.
    #[getter]
    fn steps(&self) -> u64 {
        self.inner.steps()
    }

    /// Samples so far.
    #[getter]
    fn samples(&self) -> u64 {
        self.inner.samples()
    }

    /// Most grains that were dynamic at once.
    #[getter]
    fn max_dynamic_grains(&self) -> usize {
        self.inner.dynamic_grains().1
    }

    /// Reach of the dynamic region ahead of the probe, m.
    #[getter]
    fn active_radius_m(&self) -> f64 {
        self.inner.active_radius_m()
    }

    /// The settled surface height, m.
    #[getter]
    fn surface_height_m(&self) -> f64 {
        self.inner.surface_height_m()
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySettledBed>()?;
    m.add_class::<PyProbeRun>()?;
    m.add_function(wrap_pyfunction!(testbed_material_names, m)?)?;
    m.add_function(wrap_pyfunction!(testbed_material, m)?)?;
    m.add_function(wrap_pyfunction!(testbed_constants, m)?)?;
    m.add_function(wrap_pyfunction!(testbed_validate, m)?)?;
    m.add_function(wrap_pyfunction!(testbed_set_threads, m)?)?;
    m.add_function(wrap_pyfunction!(testbed_threads, m)?)?;
    Ok(())
}
