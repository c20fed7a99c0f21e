//! Load-time rewrite of the MediaPipe `.tflite` models into a form tract-tflite can run.
//!
//! tract-tflite 0.23 lacks DEQUANTIZE and PRELU and lowers float MEAN through a rounding op. The
//! model is parsed with the flatbuffer schema tract-tflite exports and written out again with:
//! - DEQUANTIZE of an fp16 constant folded into an fp32 constant;
//! - `PRELU(x, α)` expanded to `RELU(x) + MINIMUM(x, 0)·α`;
//! - `MEAN(x, axes)` replaced by `SUM(x, axes) · (1/N)`.
//!
//! Every other operator, tensor and option is copied unchanged. The same reader and writer serve
//! the int8 versions ([`quantize_weights`], [`int8`]) and the models' operation counts.

use crate::HandsError;

pub mod int8;
use flatbuffers::{FlatBufferBuilder, WIPOffset};
use tract_tflite::tflite::{self, BuiltinOperator as B, BuiltinOptions as O, TensorType};

#[derive(Clone, Debug)]
pub(crate) struct Tensor {
    pub(crate) name: String,
    pub(crate) shape: Vec<i32>,
    pub(crate) ty: TensorType,
    pub(crate) data: Option<Vec<u8>>,
    /// Quantization parameters (written for the int8 models; the float models carry none).
    pub(crate) quant: Option<Quant>,
}

/// A quantized tensor's parameters: one scale and zero point per channel of dimension `dim`, or
/// one of each for the whole tensor.
#[derive(Clone, Debug)]
pub(crate) struct Quant {
    scale: Vec<f32>,
    zero: Vec<i64>,
    dim: i32,
}

#[derive(Clone, Debug)]
pub(crate) enum Opts {
    None,
    Conv {
        padding: tflite::Padding,
        sw: i32,
        sh: i32,
        act: tflite::ActivationFunctionType,
        dw: i32,
        dh: i32,
    },
    Depthwise {
        padding: tflite::Padding,
        sw: i32,
        sh: i32,
        mult: i32,
        act: tflite::ActivationFunctionType,
        dw: i32,
        dh: i32,
    },
    Pool {
        padding: tflite::Padding,
        sw: i32,
        sh: i32,
        fw: i32,
        fh: i32,
        act: tflite::ActivationFunctionType,
    },
    FullyConnected {
        act: tflite::ActivationFunctionType,
        format: tflite::FullyConnectedOptionsWeightsFormat,
        keep: bool,
    },
    Concat {
        axis: i32,
        act: tflite::ActivationFunctionType,
    },
    Add {
        act: tflite::ActivationFunctionType,
    },
    Mul {
        act: tflite::ActivationFunctionType,
    },
    Resize {
        align: bool,
        half: bool,
    },
    Reshape {
        shape: Option<Vec<i32>>,
    },
    Reducer {
        keep: bool,
    },
    Pad,
}

#[derive(Clone, Debug)]
pub(crate) struct Op {
    pub(crate) code: B,
    pub(crate) inputs: Vec<i32>,
    pub(crate) outputs: Vec<i32>,
    pub(crate) opts: Opts,
}

pub(crate) fn bad(msg: impl Into<String>) -> HandsError {
    HandsError::Model(msg.into())
}

fn f16_to_f32(h: u16) -> f32 {
    let sign = ((h >> 15) & 1) as u32;
    let exp = ((h >> 10) & 0x1f) as u32;
    let frac = (h & 0x3ff) as u32;
    let bits = match (exp, frac) {
        (0, 0) => sign << 31,
        (0, f) => {
            // Subnormal: normalise.
            let mut e = 127 - 15 + 1;
            let mut f = f;
            while f & 0x400 == 0 {
                f <<= 1;
                e -= 1;
            }
            (sign << 31) | ((e as u32) << 23) | ((f & 0x3ff) << 13)
        }
        (0x1f, f) => (sign << 31) | (0xff << 23) | (f << 13),
        (e, f) => (sign << 31) | ((e + 127 - 15) << 23) | (f << 13),
    };
    f32::from_bits(bits)
}

fn read_options(op: &tflite::Operator) -> Result<Opts, HandsError> {
    Ok(match op.builtin_options_type() {
        O::NONE => Opts::None,
        O::Conv2DOptions => {
            let o = op.builtin_options_as_conv_2_doptions().ok_or_else(|| bad("conv options"))?;
            Opts::Conv {
                padding: o.padding(),
                sw: o.stride_w(),
                sh: o.stride_h(),
                act: o.fused_activation_function(),
                dw: o.dilation_w_factor(),
                dh: o.dilation_h_factor(),
            }
        }
        O::DepthwiseConv2DOptions => {
            let o =
                op.builtin_options_as_depthwise_conv_2_doptions().ok_or_else(|| bad("depthwise options"))?;
            Opts::Depthwise {
                padding: o.padding(),
                sw: o.stride_w(),
                sh: o.stride_h(),
                mult: o.depth_multiplier(),
                act: o.fused_activation_function(),
                dw: o.dilation_w_factor(),
                dh: o.dilation_h_factor(),
            }
        }
        O::Pool2DOptions => {
            let o = op.builtin_options_as_pool_2_doptions().ok_or_else(|| bad("pool options"))?;
            Opts::Pool {
                padding: o.padding(),
                sw: o.stride_w(),
                sh: o.stride_h(),
                fw: o.filter_width(),
                fh: o.filter_height(),
                act: o.fused_activation_function(),
            }
        }
        O::FullyConnectedOptions => {
            let o = op.builtin_options_as_fully_connected_options().ok_or_else(|| bad("fc options"))?;
            Opts::FullyConnected {
                act: o.fused_activation_function(),
                format: o.weights_format(),
                keep: o.keep_num_dims(),
            }
        }
        O::ConcatenationOptions => {
            let o = op.builtin_options_as_concatenation_options().ok_or_else(|| bad("concat options"))?;
            Opts::Concat { axis: o.axis(), act: o.fused_activation_function() }
        }
        O::AddOptions => {
            let o = op.builtin_options_as_add_options().ok_or_else(|| bad("add options"))?;
            Opts::Add { act: o.fused_activation_function() }
        }
        O::MulOptions => {
            let o = op.builtin_options_as_mul_options().ok_or_else(|| bad("mul options"))?;
            Opts::Mul { act: o.fused_activation_function() }
        }
        O::ResizeBilinearOptions => {
            let o = op.builtin_options_as_resize_bilinear_options().ok_or_else(|| bad("resize options"))?;
            Opts::Resize { align: o.align_corners(), half: o.half_pixel_centers() }
        }
        O::ReshapeOptions => {
            let o = op.builtin_options_as_reshape_options().ok_or_else(|| bad("reshape options"))?;
            Opts::Reshape { shape: o.new_shape().map(|v| v.iter().collect()) }
        }
        O::ReducerOptions => {
            let o = op.builtin_options_as_reducer_options().ok_or_else(|| bad("reducer options"))?;
            Opts::Reducer { keep: o.keep_dims() }
        }
        O::PadOptions => Opts::Pad,
        other => return Err(bad(format!("unsupported builtin options {other:?}"))),
    })
}

fn opcode(model: &tflite::Model, op: &tflite::Operator) -> Result<B, HandsError> {
    let codes = model.operator_codes().ok_or_else(|| bad("no operator codes"))?;
    let idx = op.opcode_index() as usize;
    if idx >= codes.len() {
        return Err(bad(format!("operator code index {idx} out of range")));
    }
    let c = codes.get(idx);
    let dep = c.deprecated_builtin_code() as i32;
    Ok(if dep == B::PLACEHOLDER_FOR_GREATER_OP_CODES.0 { c.builtin_code() } else { B(dep) })
}

/// A model's first subgraph as the rewrites take it: tensors with their constant data, operators,
/// and the subgraph's inputs and outputs.
pub(crate) struct Graph {
    pub(crate) tensors: Vec<Tensor>,
    pub(crate) ops: Vec<Op>,
    pub(crate) inputs: Vec<i32>,
    pub(crate) outputs: Vec<i32>,
}

impl Graph {
    /// Parses `bytes` (a `.tflite` flatbuffer); an unreadable model or one without a subgraph is
    /// an error.
    pub(crate) fn parse(bytes: &[u8]) -> Result<Graph, HandsError> {
        let model = tflite::root_as_model(bytes).map_err(|e| bad(format!("not a TFLite flatbuffer: {e}")))?;
        let subgraphs = model.subgraphs().ok_or_else(|| bad("no subgraphs"))?;
        if subgraphs.is_empty() {
            return Err(bad("no subgraphs"));
        }
        let sub = subgraphs.get(0);
        Ok(Graph {
            tensors: read_tensors(&model, &sub)?,
            ops: read_ops(&model, &sub)?,
            inputs: sub.inputs().map(|v| v.iter().collect()).unwrap_or_default(),
            outputs: sub.outputs().map(|v| v.iter().collect()).unwrap_or_default(),
        })
    }
}

/// Rewrites a `.tflite` model (bytes) so that tract-tflite can load it.
pub fn rewrite(bytes: &[u8]) -> Result<Vec<u8>, HandsError> {
    let Graph { mut tensors, ops, inputs, outputs } = Graph::parse(bytes)?;
    let mut out_ops: Vec<Op> = Vec::with_capacity(ops.len() + 16);
    for op in ops {
        match op.code {
            B::DEQUANTIZE => dequantize(&mut tensors, &op)?,
            B::PRELU => split_prelu(&mut tensors, &op, &mut out_ops)?,
            B::MEAN => split_mean(&mut tensors, op, &mut out_ops)?,
            _ => out_ops.push(op),
        }
    }
    Ok(serialize(&tensors, &out_ops, &inputs, &outputs))
}

/// The subgraph's tensors with their constant data.
fn read_tensors(model: &tflite::Model, sub: &tflite::SubGraph) -> Result<Vec<Tensor>, HandsError> {
    let buffers = model.buffers().ok_or_else(|| bad("no buffers"))?;
    let flat = sub.tensors().ok_or_else(|| bad("no tensors"))?;
    let mut tensors: Vec<Tensor> = Vec::with_capacity(flat.len());
    for t in flat.iter() {
        let b = t.buffer() as usize;
        let data = if b != 0 && b < buffers.len() {
            buffers.get(b).data().map(|d| d.bytes().to_vec()).filter(|d| !d.is_empty())
        } else {
            None
        };
        tensors.push(Tensor {
            name: t.name().unwrap_or("").to_string(),
            shape: t.shape().map(|s| s.iter().collect()).unwrap_or_default(),
            ty: t.type_(),
            data,
            quant: None,
        });
    }
    Ok(tensors)
}

/// The subgraph's operators.
fn read_ops(model: &tflite::Model, sub: &tflite::SubGraph) -> Result<Vec<Op>, HandsError> {
    let flat = sub.operators().ok_or_else(|| bad("no operators"))?;
    let mut ops: Vec<Op> = Vec::with_capacity(flat.len());
    for op in flat.iter() {
        ops.push(Op {
            code: opcode(model, &op)?,
            inputs: op.inputs().map(|v| v.iter().collect()).unwrap_or_default(),
            outputs: op.outputs().map(|v| v.iter().collect()).unwrap_or_default(),
            opts: read_options(&op)?,
        });
    }
    Ok(ops)
}

/// The `k`-th of an operator's tensor indices, checked against the tensor count.
pub(crate) fn tensor_at(ix: &[i32], k: usize, n: usize) -> Result<usize, HandsError> {
    let i = *ix.get(k).ok_or_else(|| bad(format!("an operator without its tensor {k}")))?;
    usize::try_from(i).ok().filter(|&i| i < n).ok_or_else(|| bad(format!("tensor index {i} out of range")))
}

/// DEQUANTIZE of an fp16 constant: the output becomes the fp32 constant (the op goes).
pub(crate) fn dequantize(tensors: &mut [Tensor], op: &Op) -> Result<(), HandsError> {
    let (i, o) = (tensor_at(&op.inputs, 0, tensors.len())?, tensor_at(&op.outputs, 0, tensors.len())?);
    let src = tensors[i].data.clone().ok_or_else(|| bad("DEQUANTIZE of a non-constant"))?;
    if tensors[i].ty != TensorType::FLOAT16 {
        return Err(bad(format!("DEQUANTIZE of {:?}: only fp16 constants are supported", tensors[i].ty)));
    }
    let f: Vec<u8> = src
        .chunks_exact(2)
        .flat_map(|c| f16_to_f32(u16::from_le_bytes([c[0], c[1]])).to_le_bytes())
        .collect();
    tensors[o].data = Some(f);
    tensors[o].ty = TensorType::FLOAT32;
    Ok(())
}

/// A new fp32 tensor; returns its index.
fn push_tensor(tensors: &mut Vec<Tensor>, name: String, shape: Vec<i32>, data: Option<Vec<u8>>) -> i32 {
    tensors.push(Tensor { name, shape, ty: TensorType::FLOAT32, data, quant: None });
    (tensors.len() - 1) as i32
}

/// PRELU(x, a) = RELU(x) + a · MIN(x, 0), in the ops every backend has.
fn split_prelu(tensors: &mut Vec<Tensor>, op: &Op, out: &mut Vec<Op>) -> Result<(), HandsError> {
    let n = tensors.len();
    let (x, ai, yi) =
        (tensor_at(&op.inputs, 0, n)?, tensor_at(&op.inputs, 1, n)?, tensor_at(&op.outputs, 0, n)?);
    let (x, a, y) = (x as i32, ai as i32, yi as i32);
    let yshape = tensors[yi].shape.clone();
    let rank = yshape.len();
    let ashape = tensors[ai].shape.clone();
    if ashape.len() < rank {
        let mut s = vec![1; rank - ashape.len()];
        s.extend(ashape);
        tensors[ai].shape = s;
    }
    let base = format!("prelu{y}");
    let relu = push_tensor(tensors, format!("{base}/relu"), yshape.clone(), None);
    let zero = push_tensor(tensors, format!("{base}/zero"), vec![1; rank], Some(0f32.to_le_bytes().to_vec()));
    let neg = push_tensor(tensors, format!("{base}/neg"), yshape.clone(), None);
    let scaled = push_tensor(tensors, format!("{base}/scaled"), yshape, None);
    let none = tflite::ActivationFunctionType::NONE;
    out.push(Op { code: B::RELU, inputs: vec![x], outputs: vec![relu], opts: Opts::None });
    out.push(Op { code: B::MINIMUM, inputs: vec![x, zero], outputs: vec![neg], opts: Opts::None });
    out.push(Op { code: B::MUL, inputs: vec![neg, a], outputs: vec![scaled], opts: Opts::Mul { act: none } });
    out.push(Op {
        code: B::ADD,
        inputs: vec![relu, scaled],
        outputs: vec![y],
        opts: Opts::Add { act: none },
    });
    Ok(())
}

/// MEAN(x, axes) = SUM(x, axes) · (1 / n), n the number of elements averaged.
fn split_mean(tensors: &mut Vec<Tensor>, op: Op, out: &mut Vec<Op>) -> Result<(), HandsError> {
    let n_t = tensors.len();
    let (x, axes, yi) =
        (tensor_at(&op.inputs, 0, n_t)?, tensor_at(&op.inputs, 1, n_t)?, tensor_at(&op.outputs, 0, n_t)?);
    let xs = tensors[x].shape.clone();
    let ad = tensors[axes].data.clone().ok_or_else(|| bad("MEAN with non-constant axes"))?;
    let mut n: i64 = 1;
    for c in ad.chunks_exact(4) {
        let mut ax = i32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        if ax < 0 {
            ax += xs.len() as i32;
        }
        n *= *xs.get(ax as usize).ok_or_else(|| bad("MEAN axis out of range"))? as i64;
    }
    let y = yi as i32;
    let yshape = tensors[yi].shape.clone();
    let rank = yshape.len().max(1);
    let sum = push_tensor(tensors, format!("mean{y}/sum"), yshape, None);
    let inv = push_tensor(
        tensors,
        format!("mean{y}/inv_n"),
        vec![1; rank],
        Some((1.0f32 / n as f32).to_le_bytes().to_vec()),
    );
    out.push(Op { code: B::SUM, inputs: op.inputs, outputs: vec![sum], opts: op.opts });
    let none = tflite::ActivationFunctionType::NONE;
    out.push(Op { code: B::MUL, inputs: vec![sum, inv], outputs: vec![y], opts: Opts::Mul { act: none } });
    Ok(())
}

fn write_opts<'a>(
    fbb: &mut FlatBufferBuilder<'a>,
    o: &Opts,
) -> (O, Option<WIPOffset<flatbuffers::UnionWIPOffset>>) {
    use tflite::*;
    match o {
        Opts::None => (O::NONE, None),
        Opts::Conv { padding, sw, sh, act, dw, dh } => {
            let a = Conv2DOptionsArgs {
                padding: *padding,
                stride_w: *sw,
                stride_h: *sh,
                fused_activation_function: *act,
                dilation_w_factor: *dw,
                dilation_h_factor: *dh,
            };
            (O::Conv2DOptions, Some(Conv2DOptions::create(fbb, &a).as_union_value()))
        }
        Opts::Depthwise { padding, sw, sh, mult, act, dw, dh } => {
            let a = DepthwiseConv2DOptionsArgs {
                padding: *padding,
                stride_w: *sw,
                stride_h: *sh,
                depth_multiplier: *mult,
                fused_activation_function: *act,
                dilation_w_factor: *dw,
                dilation_h_factor: *dh,
            };
            (O::DepthwiseConv2DOptions, Some(DepthwiseConv2DOptions::create(fbb, &a).as_union_value()))
        }
        Opts::Pool { padding, sw, sh, fw, fh, act } => {
            let a = Pool2DOptionsArgs {
                padding: *padding,
                stride_w: *sw,
                stride_h: *sh,
                filter_width: *fw,
                filter_height: *fh,
                fused_activation_function: *act,
            };
            (O::Pool2DOptions, Some(Pool2DOptions::create(fbb, &a).as_union_value()))
        }
        Opts::FullyConnected { act, format, keep } => {
            let a = FullyConnectedOptionsArgs {
                fused_activation_function: *act,
                weights_format: *format,
                keep_num_dims: *keep,
                ..Default::default()
            };
            (O::FullyConnectedOptions, Some(FullyConnectedOptions::create(fbb, &a).as_union_value()))
        }
        Opts::Concat { axis, act } => {
            let a = ConcatenationOptionsArgs { axis: *axis, fused_activation_function: *act };
            (O::ConcatenationOptions, Some(ConcatenationOptions::create(fbb, &a).as_union_value()))
        }
        Opts::Add { act } => {
            let a = AddOptionsArgs { fused_activation_function: *act, ..Default::default() };
            (O::AddOptions, Some(AddOptions::create(fbb, &a).as_union_value()))
        }
        Opts::Mul { act } => {
            let a = MulOptionsArgs { fused_activation_function: *act };
            (O::MulOptions, Some(MulOptions::create(fbb, &a).as_union_value()))
        }
        Opts::Resize { align, half } => {
            let a = ResizeBilinearOptionsArgs { align_corners: *align, half_pixel_centers: *half };
            (O::ResizeBilinearOptions, Some(ResizeBilinearOptions::create(fbb, &a).as_union_value()))
        }
        Opts::Reshape { shape } => {
            let new_shape = shape.as_ref().map(|s| fbb.create_vector(s));
            let a = ReshapeOptionsArgs { new_shape };
            (O::ReshapeOptions, Some(ReshapeOptions::create(fbb, &a).as_union_value()))
        }
        Opts::Reducer { keep } => {
            let a = ReducerOptionsArgs { keep_dims: *keep };
            (O::ReducerOptions, Some(ReducerOptions::create(fbb, &a).as_union_value()))
        }
        Opts::Pad => (O::PadOptions, Some(PadOptions::create(fbb, &PadOptionsArgs {}).as_union_value())),
    }
}

fn serialize(tensors: &[Tensor], ops: &[Op], inputs: &[i32], outputs: &[i32]) -> Vec<u8> {
    use tflite::*;
    let mut fbb = FlatBufferBuilder::with_capacity(8 << 20);
    let mut buffers = vec![Buffer::create(&mut fbb, &BufferArgs { data: None })];
    let mut flat_tensors = Vec::with_capacity(tensors.len());
    for t in tensors {
        let buffer = match &t.data {
            Some(d) => {
                let data = fbb.create_vector(d);
                buffers.push(Buffer::create(&mut fbb, &BufferArgs { data: Some(data) }));
                (buffers.len() - 1) as u32
            }
            None => 0,
        };
        let shape = fbb.create_vector(&t.shape);
        let name = fbb.create_string(&t.name);
        let quantization = t.quant.as_ref().map(|q| {
            let scale = fbb.create_vector(&q.scale);
            let zero_point = fbb.create_vector(&q.zero);
            QuantizationParameters::create(
                &mut fbb,
                &QuantizationParametersArgs {
                    scale: Some(scale),
                    zero_point: Some(zero_point),
                    quantized_dimension: q.dim,
                    ..Default::default()
                },
            )
        });
        flat_tensors.push(Tensor::create(
            &mut fbb,
            &TensorArgs {
                shape: Some(shape),
                type_: t.ty,
                buffer,
                name: Some(name),
                quantization,
                ..Default::default()
            },
        ));
    }
    let mut codes: Vec<BuiltinOperator> = Vec::new();
    let mut flat_ops = Vec::with_capacity(ops.len());
    for op in ops {
        let idx = match codes.iter().position(|c| *c == op.code) {
            Some(i) => i,
            None => {
                codes.push(op.code);
                codes.len() - 1
            }
        };
        let (kind, opts) = write_opts(&mut fbb, &op.opts);
        let inputs = fbb.create_vector(&op.inputs);
        let outputs = fbb.create_vector(&op.outputs);
        flat_ops.push(Operator::create(
            &mut fbb,
            &OperatorArgs {
                opcode_index: idx as u32,
                inputs: Some(inputs),
                outputs: Some(outputs),
                builtin_options_type: kind,
                builtin_options: opts,
                ..Default::default()
            },
        ));
    }
    let op_codes: Vec<_> = codes
        .iter()
        .map(|c| {
            let dep = if c.0 < 127 { c.0 as i8 } else { 127 };
            OperatorCode::create(
                &mut fbb,
                &OperatorCodeArgs {
                    deprecated_builtin_code: dep,
                    builtin_code: *c,
                    version: 1,
                    custom_code: None,
                },
            )
        })
        .collect();
    let t = fbb.create_vector(&flat_tensors);
    let o = fbb.create_vector(&flat_ops);
    let i = fbb.create_vector(inputs);
    let out = fbb.create_vector(outputs);
    let sg = SubGraph::create(
        &mut fbb,
        &SubGraphArgs {
            tensors: Some(t),
            inputs: Some(i),
            outputs: Some(out),
            operators: Some(o),
            name: None,
        },
    );
    let sgs = fbb.create_vector(&[sg]);
    let codes = fbb.create_vector(&op_codes);
    let bufs = fbb.create_vector(&buffers);
    let m = Model::create(
        &mut fbb,
        &ModelArgs {
            version: 3,
            operator_codes: Some(codes),
            subgraphs: Some(sgs),
            buffers: Some(bufs),
            ..Default::default()
        },
    );
    fbb.finish(m, Some("TFL3"));
    fbb.finished_data().to_vec()
}

/// Little-endian f32 values of a constant's bytes.
pub(crate) fn floats(data: &[u8]) -> Vec<f32> {
    data.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
}

/// Per-channel symmetric int8 values of a weight of `shape`, channels along `dim`: scale = max |w|
/// / 127 per channel (the other channels' median for an all-zero one), zero point 0. Returns the
/// values and the scales.
fn per_channel(vals: &[f32], shape: &[i32], dim: usize) -> Result<(Vec<i8>, Vec<f32>), HandsError> {
    let shape: Vec<usize> = shape.iter().map(|&d| d.max(1) as usize).collect();
    let channels = *shape.get(dim).ok_or_else(|| bad("a weight of too few dimensions"))?;
    // How many values follow each channel index before the next one.
    let inner: usize = shape[dim + 1..].iter().product();
    let mut max = vec![0f32; channels];
    for (i, v) in vals.iter().enumerate() {
        let c = (i / inner) % channels;
        max[c] = max[c].max(v.abs());
    }
    // An all-zero channel takes the median scale of the others: its output is its bias alone,
    // which an int8 layer stores at input scale × this scale, so it must be a scale of the
    // layer's own size (1.0 would round that bias to a grid far coarser than the output's).
    let mut live: Vec<f32> = max.iter().filter(|m| **m > 0.0).map(|m| m / 127.0).collect();
    live.sort_by(f32::total_cmp);
    let idle = live.get(live.len() / 2).copied().unwrap_or(1.0);
    let scales: Vec<f32> = max.iter().map(|m| if *m > 0.0 { m / 127.0 } else { idle }).collect();
    let q = vals
        .iter()
        .enumerate()
        .map(|(i, v)| (v / scales[(i / inner) % channels]).round().clamp(-127.0, 127.0) as i8)
        .collect();
    Ok((q, scales))
}

/// The model with the weights of its convolutions, depthwise convolutions and fully connected
/// layers in int8 (per-channel symmetric: scale = max |w| / 127 per output channel, zero point
/// 0), fp16 constants folded to fp32 first; activations stay float (dynamic range). Every other
/// operator is kept as it is.
pub fn quantize_weights(bytes: &[u8]) -> Result<Vec<u8>, HandsError> {
    let Graph { mut tensors, ops, inputs, outputs } = Graph::parse(bytes)?;
    let mut kept = Vec::with_capacity(ops.len());
    for op in ops {
        match op.code {
            B::DEQUANTIZE => dequantize(&mut tensors, &op)?,
            _ => kept.push(op),
        }
    }
    let n = tensors.len();
    for op in &kept {
        let dim = match op.code {
            B::CONV_2D | B::FULLY_CONNECTED => 0,
            B::DEPTHWISE_CONV_2D => 3,
            _ => continue,
        };
        let w = &mut tensors[tensor_at(&op.inputs, 1, n)?];
        if w.ty != TensorType::FLOAT32 || w.quant.is_some() {
            continue;
        }
        let Some(data) = &w.data else { continue };
        let (q, scales) = per_channel(&floats(data), &w.shape, dim as usize)?;
        w.data = Some(q.into_iter().map(|v| v as u8).collect());
        w.ty = TensorType::INT8;
        w.quant = Some(Quant { zero: vec![0; scales.len()], scale: scales, dim });
    }
    Ok(serialize(&tensors, &kept, &inputs, &outputs))
}

/// The arithmetic of a model: multiply-accumulates of its convolutions, depthwise convolutions
/// and fully connected layers (from the weight and output shapes), the bulk of its time.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OpCounts {
    /// CONV_2D multiply-accumulates.
    pub conv: u64,
    /// DEPTHWISE_CONV_2D multiply-accumulates.
    pub depthwise: u64,
    /// FULLY_CONNECTED multiply-accumulates.
    pub fully_connected: u64,
}

impl OpCounts {
    /// All multiply-accumulates.
    pub fn total(&self) -> u64 {
        self.conv + self.depthwise + self.fully_connected
    }
}

/// Counts a `.tflite` model's multiply-accumulates (see [`OpCounts`]).
pub fn op_counts(bytes: &[u8]) -> Result<OpCounts, HandsError> {
    let Graph { tensors, ops, .. } = Graph::parse(bytes)?;
    let n = tensors.len();
    let elems = |s: &[i32]| s.iter().map(|&d| d.max(1) as u64).product::<u64>();
    let mut c = OpCounts::default();
    for op in ops {
        if !matches!(op.code, B::CONV_2D | B::DEPTHWISE_CONV_2D | B::FULLY_CONNECTED) {
            continue;
        }
        let w = &tensors[tensor_at(&op.inputs, 1, n)?].shape;
        let out = elems(&tensors[tensor_at(&op.outputs, 0, n)?].shape);
        match op.code {
            // Weights [Cout, kh, kw, Cin]: each output element sums kh·kw·Cin products.
            B::CONV_2D => c.conv += out * elems(w.get(1..).unwrap_or(&[])),
            // Weights [1, kh, kw, C·m]: each output element sums kh·kw products.
            B::DEPTHWISE_CONV_2D => c.depthwise += out * elems(w.get(1..3).unwrap_or(&[])),
            // Weights [out, in]: each output element sums `in` products.
            _ => c.fully_connected += out * w.get(1).map(|&d| d.max(1) as u64).unwrap_or(1),
        }
    }
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_floats_convert_exactly() {
        assert_eq!(f16_to_f32(0x3c00), 1.0);
        assert_eq!(f16_to_f32(0xc000), -2.0);
        assert_eq!(f16_to_f32(0x3555), 0.33325195);
        assert_eq!(f16_to_f32(0x0001), 5.9604645e-8);
        assert_eq!(f16_to_f32(0x7bff), 65504.0);
        assert_eq!(f16_to_f32(0x0000), 0.0);
        assert!(f16_to_f32(0x8000).is_sign_negative());
    }

    #[test]
    fn garbage_is_an_error_not_a_panic() {
        assert!(rewrite(b"not a model at all").is_err());
        assert!(rewrite(&[]).is_err());
    }
}
