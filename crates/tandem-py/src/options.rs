//! Keyword options from Python into the CLI's argument structs (the flag names with `_` for
//! `-`); a key nobody reads is refused, naming the accepted ones.

use pyo3::conversion::FromPyObjectOwned;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::plant_args::{AnalysisRequest, DesignRequest, PlantArgs, PlantRequest};
use crate::InvalidInput;

/// The options of one call, consumed key by key.
pub struct Kw<'py> {
    /// The options given, read once from the dict (a call has a handful: a linear search
    /// beats building Python strings for each of the twenty keys asked for).
    given: Vec<(String, Bound<'py, PyAny>)>,
    read: Vec<&'static str>,
}

impl<'py> Kw<'py> {
    /// The options of `options` to consume (keys must be strings).
    pub fn new(options: &Bound<'py, PyDict>) -> PyResult<Self> {
        let mut given = Vec::with_capacity(options.len());
        for (k, v) in options.iter() {
            // None is no option (as the Python layer's _strip_none has it).
            if v.is_none() {
                continue;
            }
            let key: String = k.extract().map_err(|_| {
                InvalidInput::new_err(format!(
                    "option names must be strings, got {}",
                    k.repr()
                        .map(|r| r.to_string())
                        .unwrap_or_else(|_| "?".into())
                ))
            })?;
            given.push((key, v));
        }
        Ok(Self {
            given,
            read: Vec::new(),
        })
    }

    /// The value of `key` unless it is absent (None values were dropped by [`Kw::new`]).
    fn take(&mut self, key: &'static str) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.read.push(key);
        let v = self
            .given
            .iter()
            .position(|(k, _)| k == key)
            .map(|i| self.given.remove(i).1);
        Ok(v.filter(|v| !v.is_none()))
    }

    fn typed<T>(&mut self, key: &'static str, what: &str) -> PyResult<Option<T>>
    where
        T: FromPyObjectOwned<'py>,
    {
        match self.take(key)? {
            None => Ok(None),
            Some(v) => v.extract::<T>().map(Some).map_err(|_| {
                let ty = v
                    .get_type()
                    .name()
                    .map(|n| n.to_string())
                    .unwrap_or_else(|_| "?".into());
                InvalidInput::new_err(format!("option {key} must be {what}, got {ty}"))
            }),
        }
    }

    /// A number (int or float).
    pub fn f64(&mut self, key: &'static str) -> PyResult<Option<f64>> {
        self.typed(key, "a number")
    }

    /// A string.
    pub fn string(&mut self, key: &'static str) -> PyResult<Option<String>> {
        self.typed(key, "a string")
    }

    /// A count >= 0.
    pub fn usize(&mut self, key: &'static str) -> PyResult<Option<usize>> {
        self.typed(key, "an integer >= 0")
    }

    /// An integer in 0..2^64.
    pub fn u64(&mut self, key: &'static str) -> PyResult<Option<u64>> {
        self.typed(key, "an integer in [0, 2**64)")
    }

    /// An integer in 0..2^32.
    pub fn u32(&mut self, key: &'static str) -> PyResult<Option<u32>> {
        self.typed(key, "an integer in [0, 2**32)")
    }

    /// True or False.
    pub fn bool(&mut self, key: &'static str) -> PyResult<Option<bool>> {
        match self.take(key)? {
            None => Ok(None),
            Some(v) if v.is_instance_of::<pyo3::types::PyBool>() => Ok(Some(v.extract()?)),
            Some(_) => Err(InvalidInput::new_err(format!(
                "option {key} must be True or False"
            ))),
        }
    }

    /// A list of numbers.
    pub fn f64_list(&mut self, key: &'static str) -> PyResult<Option<Vec<f64>>> {
        self.typed(key, "a list of numbers")
    }

    /// `plant` (a built-in name), `k`, `h`, `T`, or `from` (an identification JSON file).
    pub fn plant_args(&mut self) -> PyResult<PlantArgs> {
        Ok(PlantArgs {
            plant: PlantRequest {
                name: self.string("plant")?,
                k: self.f64("k")?,
                h: self.f64("h")?,
                t: self.f64("T")?,
            },
            from: self.string("from")?.map(std::path::PathBuf::from),
        })
    }

    /// The rule flags, with the CLI's defaults (the library's design request).
    pub fn rule_args(&mut self) -> PyResult<DesignRequest> {
        Ok(DesignRequest {
            lambda: self.f64("lambda")?,
            tau_c: self.f64("tau_c")?,
            kp: self.f64("kp")?,
            ki: self.f64("ki")?,
            max_overshoot: self.f64("max_overshoot")?.unwrap_or(0.0),
            max_ms: self.f64("max_ms")?,
            gain_tolerance: self.f64("gain_tolerance")?.unwrap_or(1.0),
            uncertainty: self.string("uncertainty")?,
            round_digits: self.u32("round_digits")?,
        })
    }

    /// The simulation flags, with the CLI's defaults (the library's analysis request).
    pub fn sim_args(&mut self) -> PyResult<AnalysisRequest> {
        Ok(AnalysisRequest {
            duration: self.f64("duration")?,
            dt: self.f64("dt")?,
            settling_band: self.f64("settling_band")?.unwrap_or(0.02),
            control_period: self.f64("control_period")?,
        })
    }

    /// Refuse any key left unread.
    pub fn finish(self) -> PyResult<()> {
        // The first unknown key, in the caller's order.
        if let Some((k, _)) = self.given.first() {
            let mut names = self.read.clone();
            names.sort_unstable();
            names.dedup();
            return Err(InvalidInput::new_err(format!(
                "unknown option '{k}': accepted {}",
                names.join(", ")
            )));
        }
        Ok(())
    }
}
