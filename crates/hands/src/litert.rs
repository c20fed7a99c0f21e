//! The LiteRT backend: Google's runtime (the one MediaPipe uses, XNNPACK on CPU) loaded at run time
//! from `libLiteRt.so` (PyPI wheel `ai-edge-litert==2.2.0`, fetched by `diversign models fetch`),
//! through its C API (headers of LiteRT v2.2.0: `litert/c/*.h`).
//!
//! Loading at run time keeps a default build free of native link dependencies: the backend is
//! always compiled in and is used when the library is present.

use crate::backend::Backend;
use crate::HandsError;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::path::Path;
use std::sync::Arc;

type Status = c_int;
type Handle = *mut c_void;

/// `LiteRtRankedTensorType` is 72 bytes in the v2.2.0 ABI; kept opaque.
#[repr(C, align(8))]
#[derive(Clone, Copy)]
struct RankedTensorType([u8; 72]);

#[repr(C, align(64))]
#[derive(Clone, Copy)]
struct Chunk([f32; 16]);

struct Api {
    _lib: libloading::Library,
    create_env: unsafe extern "C" fn(c_int, *const c_void, *mut Handle) -> Status,
    destroy_env: unsafe extern "C" fn(Handle),
    model_from_buffer: unsafe extern "C" fn(Handle, *const c_void, usize, *mut Handle) -> Status,
    destroy_model: unsafe extern "C" fn(Handle),
    get_signature: unsafe extern "C" fn(Handle, usize, *mut Handle) -> Status,
    num_sig_inputs: unsafe extern "C" fn(Handle, *mut usize) -> Status,
    num_sig_outputs: unsafe extern "C" fn(Handle, *mut usize) -> Status,
    sig_input: unsafe extern "C" fn(Handle, usize, *mut Handle) -> Status,
    sig_output: unsafe extern "C" fn(Handle, usize, *mut Handle) -> Status,
    tensor_name: unsafe extern "C" fn(Handle, *mut *const c_char) -> Status,
    ranked_type: unsafe extern "C" fn(Handle, *mut RankedTensorType) -> Status,
    create_options: unsafe extern "C" fn(*mut Handle) -> Status,
    destroy_options: unsafe extern "C" fn(Handle),
    set_accelerators: unsafe extern "C" fn(Handle, c_int) -> Status,
    create_opaque: unsafe extern "C" fn(
        *const c_char,
        *mut c_void,
        Option<unsafe extern "C" fn(*mut c_void)>,
        *mut Handle,
    ) -> Status,
    add_opaque: unsafe extern "C" fn(Handle, Handle) -> Status,
    create_compiled: unsafe extern "C" fn(Handle, Handle, Handle, *mut Handle) -> Status,
    destroy_compiled: unsafe extern "C" fn(Handle),
    buffer_from_host: unsafe extern "C" fn(
        *const RankedTensorType,
        *mut c_void,
        usize,
        *const c_void,
        *mut Handle,
    ) -> Status,
    destroy_buffer: unsafe extern "C" fn(Handle),
    run: unsafe extern "C" fn(Handle, usize, usize, *mut Handle, usize, *mut Handle) -> Status,
    status_string: Option<unsafe extern "C" fn(Status) -> *const c_char>,
}

impl Api {
    fn load(path: &Path) -> Result<Api, HandsError> {
        let err = |e: libloading::Error| HandsError::Model(format!("{}: {e}", path.display()));
        // SAFETY: loading LiteRT runs its static initialisers, which have no preconditions.
        let lib = unsafe { libloading::Library::new(path) }.map_err(err)?;
        macro_rules! sym {
            ($name:literal) => {{
                // SAFETY: the symbol's type is the v2.2.0 C declaration it is named after.
                *unsafe { lib.get($name) }.map_err(err)?
            }};
        }
        Ok(Api {
            create_env: sym!(b"LiteRtCreateEnvironment\0"),
            destroy_env: sym!(b"LiteRtDestroyEnvironment\0"),
            model_from_buffer: sym!(b"LiteRtCreateModelFromBuffer\0"),
            destroy_model: sym!(b"LiteRtDestroyModel\0"),
            get_signature: sym!(b"LiteRtGetModelSignature\0"),
            num_sig_inputs: sym!(b"LiteRtGetNumSignatureInputs\0"),
            num_sig_outputs: sym!(b"LiteRtGetNumSignatureOutputs\0"),
            sig_input: sym!(b"LiteRtGetSignatureInputTensorByIndex\0"),
            sig_output: sym!(b"LiteRtGetSignatureOutputTensorByIndex\0"),
            tensor_name: sym!(b"LiteRtGetTensorName\0"),
            ranked_type: sym!(b"LiteRtGetRankedTensorType\0"),
            create_options: sym!(b"LiteRtCreateOptions\0"),
            destroy_options: sym!(b"LiteRtDestroyOptions\0"),
            set_accelerators: sym!(b"LiteRtSetOptionsHardwareAccelerators\0"),
            create_opaque: sym!(b"LiteRtCreateOpaqueOptions\0"),
            add_opaque: sym!(b"LiteRtAddOpaqueOptions\0"),
            create_compiled: sym!(b"LiteRtCreateCompiledModel\0"),
            destroy_compiled: sym!(b"LiteRtDestroyCompiledModel\0"),
            buffer_from_host: sym!(b"LiteRtCreateTensorBufferFromHostMemory\0"),
            destroy_buffer: sym!(b"LiteRtDestroyTensorBuffer\0"),
            run: sym!(b"LiteRtRunCompiledModel\0"),
            // SAFETY: as above; absent from some builds, so optional.
            status_string: unsafe { lib.get(b"LiteRtGetStatusString\0") }.ok().map(|f| *f),
            _lib: lib,
        })
    }

    fn check(&self, what: &str, s: Status) -> Result<(), HandsError> {
        if s == 0 {
            return Ok(());
        }
        // SAFETY: LiteRtGetStatusString returns a static NUL-terminated string (or null).
        let msg = self.status_string.map_or(String::new(), |f| unsafe {
            let p = f(s);
            if p.is_null() {
                String::new()
            } else {
                CStr::from_ptr(p).to_string_lossy().into_owned()
            }
        });
        Err(HandsError::Inference(format!("LiteRT {what}: status {s} {msg}")))
    }
}

/// A loaded `libLiteRt.so`, shared by every model.
#[derive(Clone)]
pub struct LiteRt(Arc<Api>);

impl LiteRt {
    /// Loads the library at `path`, once per process: it is never unloaded (unloading LiteRT runs
    /// C++ static destructors that are not safe to run while other code may still use it).
    pub fn load(path: &Path) -> Result<Self, HandsError> {
        use std::sync::{Mutex, OnceLock};
        type Loaded = Mutex<Vec<(std::path::PathBuf, Arc<Api>)>>;
        static LOADED: OnceLock<Loaded> = OnceLock::new();
        let mut l = LOADED.get_or_init(|| Mutex::new(Vec::new())).lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, a)) = l.iter().find(|(p, _)| p == path) {
            return Ok(LiteRt(a.clone()));
        }
        let a = Arc::new(Api::load(path)?);
        l.push((path.to_path_buf(), a.clone()));
        Ok(LiteRt(a))
    }
}

struct Buffer {
    mem: Vec<Chunk>,
    len: usize,
    handle: Handle,
}

/// One compiled model with its input and output buffers.
pub struct LiteRtBackend {
    api: Arc<Api>,
    env: Handle,
    model: Handle,
    compiled: Handle,
    inputs: Vec<Buffer>,
    outputs: Vec<Buffer>,
    /// The buffers' handles, in signature order, as `run` takes them.
    in_handles: Vec<Handle>,
    out_handles: Vec<Handle>,
    /// Signature output index for each subgraph output position.
    order: Vec<usize>,
    shape: Vec<usize>,
    _bytes: Vec<u8>,
}

// SAFETY: the LiteRT handles are only used through `&mut self`, one thread at a time; LiteRT
// objects are not tied to the thread that created them.
unsafe impl Send for LiteRtBackend {}

/// Runs `f` with the process's stderr sent to /dev/null: LiteRT prints its initialisation and
/// teardown chatter (accelerator registry, XNNPACK delegate) there and offers no way to turn it
/// off through its exported C API. Errors still come back as status codes.
fn quiet<T>(f: impl FnOnce() -> T) -> T {
    // SAFETY: plain POSIX descriptor calls; the original stderr is restored before returning.
    unsafe {
        let saved = libc::dup(2);
        let null = libc::open(c"/dev/null".as_ptr(), libc::O_WRONLY);
        if saved < 0 || null < 0 || std::env::var_os("DIVERSIGN_LITERT_LOG").is_some() {
            if saved >= 0 {
                libc::close(saved);
            }
            if null >= 0 {
                libc::close(null);
            }
            return f();
        }
        libc::dup2(null, 2);
        libc::close(null);
        let r = f();
        libc::dup2(saved, 2);
        libc::close(saved);
        r
    }
}

unsafe extern "C" fn free_cstring(p: *mut c_void) {
    if !p.is_null() {
        // SAFETY: `p` came from `CString::into_raw` in `LiteRtBackend::new`.
        drop(unsafe { CString::from_raw(p as *mut c_char) });
    }
}

impl LiteRtBackend {
    /// Compiles `bytes` (a `.tflite` model) for the CPU with `threads` XNNPACK threads.
    pub fn new(rt: &LiteRt, bytes: &[u8], threads: usize) -> Result<Self, HandsError> {
        quiet(|| Self::create(rt, bytes, threads))
    }

    fn create(rt: &LiteRt, bytes: &[u8], threads: usize) -> Result<Self, HandsError> {
        let (in_names, out_names, in_shape) = io_of(bytes)?;
        // Every handle lives in `b` from the moment it exists, so that an error at any step
        // releases what was made (Drop).
        let mut b = LiteRtBackend {
            api: rt.0.clone(),
            env: std::ptr::null_mut(),
            model: std::ptr::null_mut(),
            compiled: std::ptr::null_mut(),
            inputs: Vec::new(),
            outputs: Vec::new(),
            in_handles: Vec::new(),
            out_handles: Vec::new(),
            order: Vec::new(),
            shape: in_shape,
            _bytes: bytes.to_vec(),
        };
        b.load_model()?;
        b.compile(threads)?;
        let sig = b.signature(in_names.len(), out_names.len())?;
        for i in 0..in_names.len() {
            let (_, buf) = b.tensor_buffer(sig, Side::Input, i)?;
            b.inputs.push(buf);
        }
        let mut sig_out_names = Vec::new();
        for i in 0..out_names.len() {
            let (name, buf) = b.tensor_buffer(sig, Side::Output, i)?;
            b.outputs.push(buf);
            sig_out_names.push(name);
        }
        // Report outputs in the subgraph's order (what the graph code expects).
        b.order = out_names
            .iter()
            .enumerate()
            .map(|(i, n)| sig_out_names.iter().position(|s| s == n).unwrap_or(i))
            .collect();
        let want: usize = b.shape.iter().product();
        if b.inputs.len() != 1 || b.inputs[0].len != want {
            return Err(HandsError::Model("LiteRT input does not match the model's input shape".into()));
        }
        b.in_handles = b.inputs.iter().map(|x| x.handle).collect();
        b.out_handles = b.outputs.iter().map(|x| x.handle).collect();
        Ok(b)
    }

    /// The environment and the model, from the bytes this backend keeps.
    fn load_model(&mut self) -> Result<(), HandsError> {
        let api = &self.api;
        // SAFETY: the out-pointers are this backend's fields; the model reads `_bytes`, which this
        // backend owns and keeps until Drop has released the model.
        unsafe {
            api.check("create environment", (api.create_env)(0, std::ptr::null(), &mut self.env))?;
            let (ptr, len) = (self._bytes.as_ptr() as *const c_void, self._bytes.len());
            api.check("create model", (api.model_from_buffer)(self.env, ptr, len, &mut self.model))
        }
    }

    /// Compiles the model for the CPU (XNNPACK) with `threads` threads.
    fn compile(&mut self, threads: usize) -> Result<(), HandsError> {
        let api = Arc::clone(&self.api);
        let opts = Options::new(&api)?;
        // SAFETY: `opts.0` is a live options handle.
        unsafe { api.check("set accelerators", (api.set_accelerators)(opts.0, 1))? };
        let payload = CString::new(format!("num_threads = {}\n", threads.max(1))).unwrap_or_default();
        let mut opq: Handle = std::ptr::null_mut();
        // SAFETY: the payload passes to LiteRT, which frees it with `free_cstring`; the opaque
        // options pass to the options object, released with it.
        unsafe {
            let raw = payload.into_raw() as *mut c_void;
            api.check(
                "cpu options",
                (api.create_opaque)(c"xnnpack".as_ptr(), raw, Some(free_cstring), &mut opq),
            )?;
            api.check("add cpu options", (api.add_opaque)(opts.0, opq))?;
        }
        // SAFETY: environment, model and options are live; the compiled model is released by Drop.
        unsafe {
            api.check("compile", (api.create_compiled)(self.env, self.model, opts.0, &mut self.compiled))
        }
    }

    /// The model's first signature, checked to have the model's inputs and outputs.
    fn signature(&self, inputs: usize, outputs: usize) -> Result<Handle, HandsError> {
        let api = &self.api;
        let mut sig: Handle = std::ptr::null_mut();
        let (mut ni, mut no) = (0usize, 0usize);
        // SAFETY: the model is live; the signature belongs to it; out-pointers are locals.
        unsafe {
            api.check("signature", (api.get_signature)(self.model, 0, &mut sig))?;
            api.check("inputs", (api.num_sig_inputs)(sig, &mut ni))?;
            api.check("outputs", (api.num_sig_outputs)(sig, &mut no))?;
        }
        if ni != inputs || no != outputs {
            return Err(HandsError::Model(format!(
                "signature has {ni}/{no} inputs/outputs, model {inputs}/{outputs}"
            )));
        }
        Ok(sig)
    }

    /// Tensor `i` of the signature's inputs or outputs: its name and a host buffer bound to it.
    fn tensor_buffer(&self, sig: Handle, side: Side, i: usize) -> Result<(String, Buffer), HandsError> {
        let api = &self.api;
        let get = match side {
            Side::Input => api.sig_input,
            Side::Output => api.sig_output,
        };
        let mut t: Handle = std::ptr::null_mut();
        let mut name: *const c_char = std::ptr::null();
        let mut ty = RankedTensorType([0; 72]);
        // SAFETY: `sig` is the live model's signature and `i` is below its tensor count; the name
        // is a NUL-terminated string owned by the model, copied at once.
        let name = unsafe {
            api.check("tensor", get(sig, i, &mut t))?;
            api.check("tensor name", (api.tensor_name)(t, &mut name))?;
            api.check("tensor type", (api.ranked_type)(t, &mut ty))?;
            if name.is_null() {
                String::new()
            } else {
                CStr::from_ptr(name).to_string_lossy().into_owned()
            }
        };
        let len = element_count(&ty)?;
        let mut mem = vec![Chunk([0.0; 16]); len.div_ceil(16).max(1)];
        let mut handle: Handle = std::ptr::null_mut();
        // SAFETY: `mem` holds at least `len` floats, 64-byte aligned; it moves into the Buffer
        // with the handle (its heap block stays put) and Drop releases the handle before it.
        unsafe {
            let host = mem.as_mut_ptr() as *mut c_void;
            api.check("buffer", (api.buffer_from_host)(&ty, host, len * 4, std::ptr::null(), &mut handle))?;
        }
        Ok((name, Buffer { mem, len, handle }))
    }
}

/// A signature's inputs or outputs.
#[derive(Clone, Copy)]
enum Side {
    Input,
    Output,
}

/// LiteRT compilation options, destroyed when dropped.
struct Options<'a>(Handle, &'a Api);

impl<'a> Options<'a> {
    fn new(api: &'a Api) -> Result<Options<'a>, HandsError> {
        let mut h: Handle = std::ptr::null_mut();
        // SAFETY: the out-pointer is a local.
        unsafe { api.check("create options", (api.create_options)(&mut h))? };
        Ok(Options(h, api))
    }
}

impl Drop for Options<'_> {
    fn drop(&mut self) {
        // SAFETY: the handle came from `create_options` and is destroyed once, here.
        unsafe { (self.1.destroy_options)(self.0) }
    }
}

fn element_count(t: &RankedTensorType) -> Result<usize, HandsError> {
    let word = |o: usize| u32::from_le_bytes([t.0[o], t.0[o + 1], t.0[o + 2], t.0[o + 3]]);
    let rank = (word(4) & 0x7f) as usize;
    if rank > 8 {
        return Err(HandsError::Model(format!("LiteRT tensor rank {rank}")));
    }
    let mut n = 1usize;
    for i in 0..rank {
        let d = word(8 + 4 * i) as i32;
        if d <= 0 {
            return Err(HandsError::Model(format!("LiteRT tensor with dynamic dimension {d}")));
        }
        n *= d as usize;
    }
    Ok(n)
}

/// Input names, output names (subgraph order) and the input shape of a model.
type Io = (Vec<String>, Vec<String>, Vec<usize>);

/// Input names, output names (subgraph order) and the input shape, from the flatbuffer.
fn io_of(bytes: &[u8]) -> Result<Io, HandsError> {
    let m = tract_tflite::tflite::root_as_model(bytes)
        .map_err(|e| HandsError::Model(format!("not a TFLite model: {e}")))?;
    let sg = m
        .subgraphs()
        .filter(|s| !s.is_empty())
        .ok_or_else(|| HandsError::Model("no subgraph".into()))?
        .get(0);
    let tensors = sg.tensors().ok_or_else(|| HandsError::Model("no tensors".into()))?;
    let name = |i: i32| -> String {
        usize::try_from(i)
            .ok()
            .filter(|&i| i < tensors.len())
            .and_then(|i| tensors.get(i).name())
            .unwrap_or("")
            .to_string()
    };
    let ins: Vec<i32> = sg.inputs().map(|v| v.iter().collect()).unwrap_or_default();
    let outs: Vec<i32> = sg.outputs().map(|v| v.iter().collect()).unwrap_or_default();
    let first = *ins.first().ok_or_else(|| HandsError::Model("no input".into()))?;
    let shape: Vec<usize> = usize::try_from(first)
        .ok()
        .filter(|&i| i < tensors.len())
        .and_then(|i| tensors.get(i).shape())
        .map(|s| s.iter().map(|d| d.max(0) as usize).collect())
        .ok_or_else(|| HandsError::Model("input shape".into()))?;
    Ok((ins.into_iter().map(name).collect(), outs.into_iter().map(name).collect(), shape))
}

impl Backend for LiteRtBackend {
    fn input_mut(&mut self) -> &mut [f32] {
        let buf = &mut self.inputs[0];
        // SAFETY: `mem` holds at least `len` f32 values, contiguous and 64-byte aligned, and is
        // the host memory LiteRT reads the input tensor from.
        unsafe { std::slice::from_raw_parts_mut(buf.mem.as_mut_ptr() as *mut f32, buf.len) }
    }

    fn invoke(&mut self, outputs: &mut Vec<Vec<f32>>) -> Result<(), HandsError> {
        let (ins, outs) = (&mut self.in_handles, &mut self.out_handles);
        // SAFETY: the buffers were created for this compiled model's signature 0, in order.
        let s = unsafe {
            (self.api.run)(self.compiled, 0, ins.len(), ins.as_mut_ptr(), outs.len(), outs.as_mut_ptr())
        };
        self.api.check("run", s)?;
        outputs.resize(self.order.len(), Vec::new());
        for (o, &k) in outputs.iter_mut().zip(&self.order) {
            let b = &self.outputs[k];
            // SAFETY: as above, for the output buffer.
            let src = unsafe { std::slice::from_raw_parts(b.mem.as_ptr() as *const f32, b.len) };
            o.clear();
            o.extend_from_slice(src);
        }
        Ok(())
    }

    fn input_shape(&self) -> &[usize] {
        &self.shape
    }

    fn name(&self) -> &'static str {
        "litert"
    }
}

impl Drop for LiteRtBackend {
    fn drop(&mut self) {
        // SAFETY: each handle was created by the matching LiteRT call and is released once.
        quiet(|| unsafe {
            for b in self.inputs.iter().chain(&self.outputs) {
                if !b.handle.is_null() {
                    (self.api.destroy_buffer)(b.handle);
                }
            }
            if !self.compiled.is_null() {
                (self.api.destroy_compiled)(self.compiled);
            }
            if !self.model.is_null() {
                (self.api.destroy_model)(self.model);
            }
            if !self.env.is_null() {
                (self.api.destroy_env)(self.env);
            }
        })
    }
}
