//! The fmi2* functions of FMI 2.0 co-simulation (the standard's
//! fmi2Functions.h) over [`Instance`]. Every entry point checks its
//! pointers, catches panics (nothing unwinds into the importer) and
//! reports errors through the importer's logger.

use super::{Instance, Kind, Value};
use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr;

type Fmi2Status = c_int;
const OK: Fmi2Status = 0;
const ERROR: Fmi2Status = 3;
const FATAL: Fmi2Status = 4;
const CO_SIMULATION: c_int = 1;

type Logger = unsafe extern "C" fn(*mut c_void, *const c_char, Fmi2Status, *const c_char, *const c_char, ...);

#[repr(C)]
pub struct CallbackFunctions {
    logger: Option<Logger>,
    allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    step_finished: Option<unsafe extern "C" fn(*mut c_void, Fmi2Status)>,
    component_environment: *mut c_void,
}

struct Component {
    inst: Instance,
    name: CString,
    logger: Option<Logger>,
    env: *mut c_void,
    logging: bool,
    /// Strings handed out by fmi2GetString, valid until the next call.
    strings: Vec<CString>,
}

impl Component {
    fn log(&self, status: Fmi2Status, msg: &str) {
        if let Some(l) = self.logger {
            let m = CString::new(msg.replace('\0', " ")).unwrap_or_default();
            // SAFETY: the importer's logger, called as fmi2CallbackLogger with a
            // "%s" format so that the message is never read as one.
            unsafe { l(self.env, self.name.as_ptr(), status, c"fluidamp".as_ptr(), c"%s".as_ptr(), m.as_ptr()) };
        }
    }
}

/// Runs `f` on the component behind `c`; a null pointer or a panic is an error.
fn with<F: FnOnce(&mut Component) -> Fmi2Status>(c: *mut c_void, f: F) -> Fmi2Status {
    if c.is_null() {
        return ERROR;
    }
    // SAFETY: `c` is what fmi2Instantiate returned (a leaked Box<Component>),
    // and FMI allows one call at a time per instance.
    let comp = unsafe { &mut *(c as *mut Component) };
    match catch_unwind(AssertUnwindSafe(|| f(comp))) {
        Ok(s) => s,
        Err(_) => FATAL,
    }
}

fn result(comp: &Component, r: Result<(), String>) -> Fmi2Status {
    match r {
        Ok(()) => OK,
        Err(e) => {
            comp.log(ERROR, &e);
            ERROR
        }
    }
}

/// Decodes a resource location URI (file:///path, file:/path, file://localhost/path) to a path.
fn uri_to_path(uri: &str) -> Option<String> {
    let rest = uri.strip_prefix("file://localhost").or_else(|| uri.strip_prefix("file://")).or_else(|| uri.strip_prefix("file:"))?;
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            if let Ok(b) = u8::from_str_radix(std::str::from_utf8(&bytes[i + 1..i + 3]).ok()?, 16) {
                out.push(b);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8(out).ok()
}

fn cstr<'a>(p: *const c_char) -> &'a str {
    if p.is_null() {
        return "";
    }
    // SAFETY: FMI strings are NUL-terminated and live for the call.
    unsafe { CStr::from_ptr(p) }.to_str().unwrap_or("")
}

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2Instantiate(
    instance_name: *const c_char,
    fmu_type: c_int,
    guid: *const c_char,
    resource_location: *const c_char,
    functions: *const CallbackFunctions,
    _visible: c_int,
    logging_on: c_int,
) -> *mut c_void {
    let r = catch_unwind(|| {
        let (logger, env) = if functions.is_null() {
            (None, ptr::null_mut())
        } else {
            // SAFETY: the importer's callback table, valid for the instance's life.
            let f = unsafe { &*functions };
            (f.logger, f.component_environment)
        };
        let name = CString::new(cstr(instance_name)).unwrap_or_default();
        let fail = |msg: String| {
            if let Some(l) = logger {
                let m = CString::new(msg).unwrap_or_default();
                // SAFETY: as in Component::log.
                unsafe { l(env, name.as_ptr(), ERROR, c"fluidamp".as_ptr(), c"%s".as_ptr(), m.as_ptr()) };
            }
            ptr::null_mut()
        };
        if fmu_type != CO_SIMULATION {
            return fail("this FMU supports co-simulation only".into());
        }
        let Some(dir) = uri_to_path(cstr(resource_location)) else {
            return fail(format!("resource location {:?} is not a file URI", cstr(resource_location)));
        };
        let file = std::path::Path::new(&dir).join("fmu.json");
        let text = match std::fs::read_to_string(&file) {
            Ok(t) => t,
            Err(e) => return fail(format!("{}: {e}", file.display())),
        };
        match Instance::new(&text, cstr(guid)) {
            Ok(inst) => Box::into_raw(Box::new(Component { inst, name: name.clone(), logger, env, logging: logging_on != 0, strings: Vec::new() })) as *mut c_void,
            Err(e) => fail(e),
        }
    });
    r.unwrap_or(ptr::null_mut())
}

#[no_mangle]
pub extern "C" fn fmi2FreeInstance(c: *mut c_void) {
    if !c.is_null() {
        // SAFETY: `c` came from Box::into_raw in fmi2Instantiate and is freed once.
        drop(unsafe { Box::from_raw(c as *mut Component) });
    }
}

#[no_mangle]
pub extern "C" fn fmi2SetDebugLogging(c: *mut c_void, logging_on: c_int, _n: usize, _categories: *const *const c_char) -> Fmi2Status {
    with(c, |comp| {
        comp.logging = logging_on != 0;
        OK
    })
}

#[no_mangle]
pub extern "C" fn fmi2SetupExperiment(c: *mut c_void, _tol_defined: c_int, _tol: f64, start: f64, _stop_defined: c_int, _stop: f64) -> Fmi2Status {
    with(c, |comp| {
        if start != 0.0 {
            comp.log(ERROR, &format!("start time {start}: the scenario's time starts at 0"));
            return ERROR;
        }
        OK
    })
}

#[no_mangle]
pub extern "C" fn fmi2EnterInitializationMode(c: *mut c_void) -> Fmi2Status {
    with(c, |_| OK)
}

#[no_mangle]
pub extern "C" fn fmi2ExitInitializationMode(c: *mut c_void) -> Fmi2Status {
    with(c, |comp| {
        let r = comp.inst.exit_initialization();
        if comp.logging && r.is_ok() {
            comp.log(OK, &format!("{} {} initialised", comp.inst.name, comp.inst.part.name()));
        }
        result(comp, r)
    })
}

#[no_mangle]
pub extern "C" fn fmi2Terminate(c: *mut c_void) -> Fmi2Status {
    with(c, |_| OK)
}

#[no_mangle]
pub extern "C" fn fmi2Reset(c: *mut c_void) -> Fmi2Status {
    with(c, |comp| {
        comp.inst.reset();
        OK
    })
}

/// The value references and a value slice of length `n` (null with n = 0 allowed).
fn slices<'a, T>(vr: *const c_uint, n: usize, v: *const T) -> Option<(&'a [c_uint], *const T)> {
    if n == 0 {
        return Some((&[], v));
    }
    if vr.is_null() || v.is_null() {
        return None;
    }
    // SAFETY: the importer passes `n` value references.
    Some((unsafe { std::slice::from_raw_parts(vr, n) }, v))
}

fn get<T: Copy>(c: *mut c_void, vr: *const c_uint, n: usize, out: *mut T, kind: Kind, conv: fn(&Value) -> Option<T>) -> Fmi2Status {
    with(c, |comp| {
        let Some((vrs, _)) = slices(vr, n, out as *const T) else { return ERROR };
        for (i, &r) in vrs.iter().enumerate() {
            let Some(var) = comp.inst.vars.get(r as usize) else {
                comp.log(ERROR, &format!("no variable with value reference {r}"));
                return ERROR;
            };
            let val = if var.kind == kind { conv(&comp.inst.values[r as usize]) } else { None };
            let Some(x) = val else {
                comp.log(ERROR, &format!("{} is not of the requested type", var.name));
                return ERROR;
            };
            // SAFETY: `out` has room for `n` values.
            unsafe { *out.add(i) = x };
        }
        OK
    })
}

fn set<T: Copy>(c: *mut c_void, vr: *const c_uint, n: usize, vals: *const T, kind: Kind, conv: fn(T) -> Value) -> Fmi2Status {
    with(c, |comp| {
        let Some((vrs, _)) = slices(vr, n, vals) else { return ERROR };
        for (i, &r) in vrs.iter().enumerate() {
            let Some(var) = comp.inst.vars.get(r as usize) else {
                comp.log(ERROR, &format!("no variable with value reference {r}"));
                return ERROR;
            };
            if var.kind != kind || var.causality == super::Causality::Output {
                comp.log(ERROR, &format!("{} cannot be set as this type", var.name));
                return ERROR;
            }
            if var.causality == super::Causality::Parameter && comp.inst.initialised() {
                comp.log(ERROR, &format!("{} is a fixed parameter: set it before initialisation ends (or after fmi2Reset)", var.name));
                return ERROR;
            }
            // SAFETY: `vals` holds `n` values.
            comp.inst.values[r as usize] = conv(unsafe { *vals.add(i) });
        }
        OK
    })
}

#[no_mangle]
pub extern "C" fn fmi2GetReal(c: *mut c_void, vr: *const c_uint, n: usize, v: *mut f64) -> Fmi2Status {
    get(c, vr, n, v, Kind::Real, |x| if let Value::Real(r) = x { Some(*r) } else { None })
}

#[no_mangle]
pub extern "C" fn fmi2GetInteger(c: *mut c_void, vr: *const c_uint, n: usize, v: *mut c_int) -> Fmi2Status {
    get(c, vr, n, v, Kind::Integer, |x| if let Value::Integer(i) = x { Some(*i) } else { None })
}

#[no_mangle]
pub extern "C" fn fmi2GetBoolean(c: *mut c_void, vr: *const c_uint, n: usize, v: *mut c_int) -> Fmi2Status {
    get(c, vr, n, v, Kind::Boolean, |x| if let Value::Boolean(b) = x { Some(*b as c_int) } else { None })
}

#[no_mangle]
pub extern "C" fn fmi2GetString(c: *mut c_void, vr: *const c_uint, n: usize, v: *mut *const c_char) -> Fmi2Status {
    with(c, |comp| {
        let Some((vrs, _)) = slices(vr, n, v as *const *const c_char) else { return ERROR };
        comp.strings.clear();
        for &r in vrs {
            match comp.inst.values.get(r as usize) {
                Some(Value::String(s)) => comp.strings.push(s.clone()),
                _ => {
                    comp.log(ERROR, &format!("value reference {r} is not a String"));
                    return ERROR;
                }
            }
        }
        for (i, s) in comp.strings.iter().enumerate() {
            // SAFETY: `v` has room for `n` pointers; the strings live in the component.
            unsafe { *v.add(i) = s.as_ptr() };
        }
        OK
    })
}

#[no_mangle]
pub extern "C" fn fmi2SetReal(c: *mut c_void, vr: *const c_uint, n: usize, v: *const f64) -> Fmi2Status {
    set(c, vr, n, v, Kind::Real, Value::Real)
}

#[no_mangle]
pub extern "C" fn fmi2SetInteger(c: *mut c_void, vr: *const c_uint, n: usize, v: *const c_int) -> Fmi2Status {
    set(c, vr, n, v, Kind::Integer, Value::Integer)
}

#[no_mangle]
pub extern "C" fn fmi2SetBoolean(c: *mut c_void, vr: *const c_uint, n: usize, v: *const c_int) -> Fmi2Status {
    set(c, vr, n, v, Kind::Boolean, |b| Value::Boolean(b != 0))
}

#[no_mangle]
pub extern "C" fn fmi2SetString(c: *mut c_void, vr: *const c_uint, n: usize, v: *const *const c_char) -> Fmi2Status {
    set(c, vr, n, v, Kind::String, |p| Value::String(CString::new(cstr(p)).unwrap_or_default()))
}

#[no_mangle]
pub extern "C" fn fmi2DoStep(c: *mut c_void, t: f64, h: f64, _no_set_prior: c_int) -> Fmi2Status {
    with(c, |comp| {
        let r = comp.inst.do_step(t, h);
        result(comp, r)
    })
}

/// Not supported (the model description says so): an error, logged.
fn unsupported(c: *mut c_void, what: &str) -> Fmi2Status {
    with(c, |comp| {
        comp.log(ERROR, &format!("{what} is not supported by this FMU"));
        ERROR
    })
}

#[no_mangle]
pub extern "C" fn fmi2GetFMUstate(c: *mut c_void, _s: *mut *mut c_void) -> Fmi2Status {
    unsupported(c, "fmi2GetFMUstate")
}

#[no_mangle]
pub extern "C" fn fmi2SetFMUstate(c: *mut c_void, _s: *mut c_void) -> Fmi2Status {
    unsupported(c, "fmi2SetFMUstate")
}

#[no_mangle]
pub extern "C" fn fmi2FreeFMUstate(c: *mut c_void, _s: *mut *mut c_void) -> Fmi2Status {
    unsupported(c, "fmi2FreeFMUstate")
}

#[no_mangle]
pub extern "C" fn fmi2SerializedFMUstateSize(c: *mut c_void, _s: *mut c_void, _n: *mut usize) -> Fmi2Status {
    unsupported(c, "fmi2SerializedFMUstateSize")
}

#[no_mangle]
pub extern "C" fn fmi2SerializeFMUstate(c: *mut c_void, _s: *mut c_void, _b: *mut c_char, _n: usize) -> Fmi2Status {
    unsupported(c, "fmi2SerializeFMUstate")
}

#[no_mangle]
pub extern "C" fn fmi2DeSerializeFMUstate(c: *mut c_void, _b: *const c_char, _n: usize, _s: *mut *mut c_void) -> Fmi2Status {
    unsupported(c, "fmi2DeSerializeFMUstate")
}

#[no_mangle]
pub extern "C" fn fmi2GetDirectionalDerivative(c: *mut c_void, _a: *const c_uint, _na: usize, _b: *const c_uint, _nb: usize, _dv: *const f64, _df: *mut f64) -> Fmi2Status {
    unsupported(c, "fmi2GetDirectionalDerivative")
}

#[no_mangle]
pub extern "C" fn fmi2SetRealInputDerivatives(c: *mut c_void, _vr: *const c_uint, _n: usize, _order: *const c_int, _v: *const f64) -> Fmi2Status {
    unsupported(c, "fmi2SetRealInputDerivatives")
}

#[no_mangle]
pub extern "C" fn fmi2GetRealOutputDerivatives(c: *mut c_void, _vr: *const c_uint, _n: usize, _order: *const c_int, _v: *mut f64) -> Fmi2Status {
    unsupported(c, "fmi2GetRealOutputDerivatives")
}

#[no_mangle]
pub extern "C" fn fmi2CancelStep(c: *mut c_void) -> Fmi2Status {
    unsupported(c, "fmi2CancelStep")
}

#[no_mangle]
pub extern "C" fn fmi2GetStatus(c: *mut c_void, _kind: c_int, _v: *mut c_int) -> Fmi2Status {
    unsupported(c, "fmi2GetStatus")
}

#[no_mangle]
pub extern "C" fn fmi2GetRealStatus(c: *mut c_void, _kind: c_int, _v: *mut f64) -> Fmi2Status {
    unsupported(c, "fmi2GetRealStatus")
}

#[no_mangle]
pub extern "C" fn fmi2GetIntegerStatus(c: *mut c_void, _kind: c_int, _v: *mut c_int) -> Fmi2Status {
    unsupported(c, "fmi2GetIntegerStatus")
}

#[no_mangle]
pub extern "C" fn fmi2GetBooleanStatus(c: *mut c_void, _kind: c_int, _v: *mut c_int) -> Fmi2Status {
    unsupported(c, "fmi2GetBooleanStatus")
}

#[no_mangle]
pub extern "C" fn fmi2GetStringStatus(c: *mut c_void, _kind: c_int, _v: *mut *const c_char) -> Fmi2Status {
    unsupported(c, "fmi2GetStringStatus")
}

#[cfg(test)]
mod tests {
    use super::uri_to_path;

    #[test]
    fn resource_uris() {
        assert_eq!(uri_to_path("file:///tmp/a%20b/resources").as_deref(), Some("/tmp/a b/resources"));
        assert_eq!(uri_to_path("file:/tmp/x").as_deref(), Some("/tmp/x"));
        assert_eq!(uri_to_path("file://localhost/tmp/x").as_deref(), Some("/tmp/x"));
        assert_eq!(uri_to_path("http://x"), None);
    }
}
