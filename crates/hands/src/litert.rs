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
        let api = rt.0.clone();
        let (in_names, out_names, in_shape) = io_of(bytes)?;
        let mut b = LiteRtBackend {
            api: api.clone(),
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
        // SAFETY: every call follows the v2.2.0 C API contract: out-pointers are valid, handles
        // come from the matching create call, and `Drop` releases them once.
        unsafe {
            api.check("create environment", (api.create_env)(0, std::ptr::null(), &mut b.env))?;
            api.check(
                "create model",
                (api.model_from_buffer)(
                    b.env,
                    b._bytes.as_ptr() as *const c_void,
                    b._bytes.len(),
                    &mut b.model,
                ),
            )?;
            let mut opts: Handle = std::ptr::null_mut();
            api.check("create options", (api.create_options)(&mut opts))?;
            let res = (|| {
                api.check("set accelerators", (api.set_accelerators)(opts, 1))?;
                let payload = CString::new(format!("num_threads = {}\n", threads.max(1))).unwrap_or_default();
                let mut opq: Handle = std::ptr::null_mut();
                let id = c"xnnpack";
                api.check(
                    "cpu options",
                    (api.create_opaque)(
                        id.as_ptr(),
                        payload.into_raw() as *mut c_void,
                        Some(free_cstring),
                        &mut opq,
                    ),
                )?;
                api.check("add cpu options", (api.add_opaque)(opts, opq))?;
                api.check("compile", (api.create_compiled)(b.env, b.model, opts, &mut b.compiled))
            })();
            (api.destroy_options)(opts);
            res?;
            let mut sig: Handle = std::ptr::null_mut();
            api.check("signature", (api.get_signature)(b.model, 0, &mut sig))?;
            let (mut ni, mut no) = (0usize, 0usize);
            api.check("inputs", (api.num_sig_inputs)(sig, &mut ni))?;
            api.check("outputs", (api.num_sig_outputs)(sig, &mut no))?;
            if ni != in_names.len() || no != out_names.len() {
                return Err(HandsError::Model(format!(
                    "signature has {ni}/{no} inputs/outputs, model {}/{}",
                    in_names.len(),
                    out_names.len()
                )));
            }
            let mut sig_out_names = Vec::new();
            for (k, count) in [(0, ni), (1, no)] {
                for i in 0..count {
                    let mut t: Handle = std::ptr::null_mut();
                    let f = if k == 0 { api.sig_input } else { api.sig_output };
                    api.check("tensor", f(sig, i, &mut t))?;
                    let mut name: *const c_char = std::ptr::null();
                    api.check("tensor name", (api.tensor_name)(t, &mut name))?;
                    let name = if name.is_null() {
                        String::new()
                    } else {
                        CStr::from_ptr(name).to_string_lossy().into_owned()
                    };
                    let mut ty = RankedTensorType([0; 72]);
                    api.check("tensor type", (api.ranked_type)(t, &mut ty))?;
                    let len = element_count(&ty)?;
                    let mut mem = vec![Chunk([0.0; 16]); len.div_ceil(16).max(1)];
                    let mut handle: Handle = std::ptr::null_mut();
                    api.check(
                        "buffer",
                        (api.buffer_from_host)(
                            &ty,
                            mem.as_mut_ptr() as *mut c_void,
                            len * 4,
                            std::ptr::null(),
                            &mut handle,
                        ),
                    )?;
                    let buf = Buffer { mem, len, handle };
                    if k == 0 {
                        b.inputs.push(buf);
                    } else {
                        b.outputs.push(buf);
                        sig_out_names.push(name);
                    }
                }
            }
            // Report outputs in the subgraph's order (what the graph code expects).
            b.order = out_names
                .iter()
                .enumerate()
                .map(|(i, n)| sig_out_names.iter().position(|s| s == n).unwrap_or(i))
                .collect();
        }
        let want: usize = b.shape.iter().product();
        if b.inputs.len() != 1 || b.inputs[0].len != want {
            return Err(HandsError::Model("LiteRT input does not match the model's input shape".into()));
        }
        b.in_handles = b.inputs.iter().map(|x| x.handle).collect();
        b.out_handles = b.outputs.iter().map(|x| x.handle).collect();
        Ok(b)
    }
}

/// Reads the dimensions from an opaque `LiteRtRankedTensorType` (element type u32 at 0; layout at 4:
/// a 32-bit word with rank in its low 7 bits, then 8 i32 dimensions).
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
