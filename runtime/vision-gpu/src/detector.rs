//! The GPU detector: pipelines created once, buffers once per frame size, per frame only the
//! upload, the dispatches and the readback of what the consumer needs.

use crate::context::Gpu;
use crate::error::GpuError;
use std::time::{Duration, Instant};
use vision::chains::{BandTracer, edge_point};
use vision::harris::{Candidate, refine_peak, window};
use vision::hysteresis::{applied, drop_small_components};
use vision::otsu::{BIN_SHIFT, BINS, Histogram};
use vision::thresholds::{ThresholdInputs, choose};
use vision::{
    Chain, Corner, CornerResponse, DetectorParams, EdgePoint, Features, Frame, GradientOperator, Norm, Plane,
    StageTimes, ThresholdMode, Thresholds,
};
use wgpu::util::DeviceExt;

const SHADER: &str = include_str!("pipeline.wgsl");
/// Pixels per row segment of the row kernels; 16x16 for the others; 32x32 hysteresis tiles.
const ROW: u32 = 256;
const TILE: u32 = 32;
/// Counters (see pipeline.wgsl).
const COUNTERS: usize = 8;
const C_EDGES: usize = 0;
const C_CANDS: usize = 1;
const C_PASS: usize = 3;
const C_LAST: usize = 7;
const C_PASSES: usize = 6;
/// u32 words per edge-list entry and per corner candidate.
const EDGE_WORDS: u64 = 3;
const CAND_WORDS: u64 = 12;
/// Never more hysteresis passes than this in one frame.
const MAX_PASSES: u32 = 1 << 14;
/// How long a frame may take on the device before it counts as failed.
const TIMEOUT: Duration = Duration::from_secs(10);
/// Timestamp pairs: gaussian, gradient, nms, corners, hysteresis.
const STAGES: u32 = 5;

#[repr(C)]
#[derive(Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    width: u32,
    height: u32,
    stride: u32,
    format: u32,
    radius: u32,
    edge_op: u32,
    norm: u32,
    hists: u32,
    tiles_x: u32,
    tiles_y: u32,
    win_radius: u32,
    response: u32,
    harris_k: f32,
    quality: f32,
    nms_radius: u32,
    cand_cap: u32,
    edge_cap: u32,
    zero: u32,
    pad: [u32; 2],
    /// `vision::colour::lightness_table`, four levels a word, the lowest byte first.
    lightness: [[u32; 4]; 16],
}

struct Pipelines {
    bgl: wgpu::BindGroupLayout,
    bgl_args: wgpu::BindGroupLayout,
    gauss_h: wgpu::ComputePipeline,
    gauss_v: wgpu::ComputePipeline,
    gradient: wgpu::ComputePipeline,
    suppress: wgpu::ComputePipeline,
    hyst_init: wgpu::ComputePipeline,
    hyst_pass: wgpu::ComputePipeline,
    hyst_arm: wgpu::ComputePipeline,
    hyst_finish: wgpu::ComputePipeline,
    harris_h: wgpu::ComputePipeline,
    harris_v: wgpu::ComputePipeline,
    harris_peaks: wgpu::ComputePipeline,
}

/// Device buffers, bind groups and staging buffers for one frame size.
struct Sized {
    w: u32,
    h: u32,
    src_bytes: u64,
    edge_cap: u64,
    cand_cap: u64,
    params: wgpu::Buffer,
    src: wgpu::Buffer,
    hist: wgpu::Buffer,
    counters: wgpu::Buffer,
    edgemap: wgpu::Buffer,
    edgelist: wgpu::Buffer,
    cands: wgpu::Buffer,
    ctrl: wgpu::Buffer,
    args: wgpu::Buffer,
    group: wgpu::BindGroup,
    group_args: wgpu::BindGroup,
    read_hist: wgpu::Buffer,
    read_counters: wgpu::Buffer,
    read_map: wgpu::Buffer,
    read_list: wgpu::Buffer,
    read_cands: wgpu::Buffer,
    timing: Option<(wgpu::QuerySet, wgpu::Buffer, wgpu::Buffer)>,
}

/// BFS-Canny edges and Harris corners on a wgpu device, equal to [`vision::EdgeDetector`]:
/// the same edge map pixel for pixel, the same corners.
pub struct GpuDetector {
    gpu: Gpu,
    params: DetectorParams,
    /// Radii of the Gaussian and of the Harris window.
    radius: u32,
    win_radius: u32,
    pipes: Pipelines,
    sized: Option<Sized>,
    gauss_buf: wgpu::Buffer,
    win_buf: wgpu::Buffer,
    // What the consumer gets, reused frame to frame.
    edges: Plane<u8>,
    points: Vec<EdgePoint>,
    chains: Vec<Chain>,
    corners: Vec<Corner>,
    order: Vec<u32>,
    list: Vec<u32>,
    slot: Vec<u32>,
    queue: Vec<u32>,
    /// Traces the chains on the host, by bands on the caller's rayon pool.
    tracer: BandTracer,
    hists: [Histogram; 3],
    thresholds: Thresholds,
    times: StageTimes,
    device_times: Option<[Duration; STAGES as usize]>,
    // Readback sizes and pass counts guessed from the previous frame.
    guess_edges: u64,
    guess_cands: u64,
    guess_passes: u32,
    last_passes: u32,
}

impl GpuDetector {
    /// A detector on `gpu` with `params` (the CPU path's parameters, same meaning).
    pub fn new(gpu: Gpu, params: DetectorParams) -> Result<Self, GpuError> {
        params.validate()?;
        if params.support != vision::EdgeSupport::All {
            return Err(GpuError::Unsupported {
                what: "EDPS's pyramid support".into(),
                why: "it runs on the CPU path only (`--device cpu`, or `auto`, which falls back)".into(),
            });
        }
        let kernel = vision::gaussian::GaussianKernel::new(params.sigma)?;
        let weights: Vec<u32> = kernel.weights().iter().map(|&w| w as u32).collect();
        let win = window(params.corners.window_sigma);
        let d = &gpu.device;
        let scope = d.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("pipeline.wgsl"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
        let entry = |binding: u32, ty: wgpu::BufferBindingType| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer { ty, has_dynamic_offset: false, min_binding_size: None },
            count: None,
        };
        let entries: Vec<_> = (0..19)
            .map(|b| match b {
                0 => entry(0, wgpu::BufferBindingType::Uniform),
                1 | 2 | 3 | 18 => entry(b, wgpu::BufferBindingType::Storage { read_only: true }),
                _ => entry(b, wgpu::BufferBindingType::Storage { read_only: false }),
            })
            .collect();
        let bgl =
            d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some("pipeline"), entries: &entries });
        let bgl_args = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("hysteresis args"),
            entries: &[entry(0, wgpu::BufferBindingType::Storage { read_only: false })],
        });
        let layout = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: None,
            bind_group_layouts: &[Some(&bgl)],
            immediate_size: 0,
        });
        let layout_args = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: None,
            bind_group_layouts: &[Some(&bgl), Some(&bgl_args)],
            immediate_size: 0,
        });
        let pipe = |name: &str, l: &wgpu::PipelineLayout| {
            d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(name),
                layout: Some(l),
                module: &module,
                entry_point: Some(name),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let pipes = Pipelines {
            gauss_h: pipe("gauss_h", &layout),
            gauss_v: pipe("gauss_v", &layout),
            gradient: pipe("gradient", &layout),
            suppress: pipe("suppress", &layout),
            hyst_init: pipe("hyst_init", &layout),
            hyst_pass: pipe("hyst_pass", &layout),
            hyst_arm: pipe("hyst_arm", &layout_args),
            hyst_finish: pipe("hyst_finish", &layout),
            harris_h: pipe("harris_h", &layout),
            harris_v: pipe("harris_v", &layout),
            harris_peaks: pipe("harris_peaks", &layout),
            bgl,
            bgl_args,
        };
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Dispatch { stage: "pipeline creation", reason: e.to_string() });
        }
        let gauss_buf = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("gauss"),
            contents: bytemuck::cast_slice(&weights),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let win_buf = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("window"),
            contents: bytemuck::cast_slice(&win),
            usage: wgpu::BufferUsages::STORAGE,
        });
        Ok(Self {
            gpu,
            params,
            radius: kernel.radius() as u32,
            win_radius: (win.len() / 2) as u32,
            pipes,
            sized: None,
            gauss_buf,
            win_buf,
            edges: Plane::default(),
            points: Vec::new(),
            chains: Vec::new(),
            corners: Vec::new(),
            order: Vec::new(),
            list: Vec::new(),
            slot: Vec::new(),
            queue: Vec::new(),
            tracer: BandTracer::default(),
            hists: [Histogram::new(BIN_SHIFT), Histogram::new(BIN_SHIFT), Histogram::new(4)],
            thresholds: Thresholds::default(),
            times: StageTimes::default(),
            device_times: None,
            guess_edges: 0,
            guess_cands: 0,
            guess_passes: 8,
            last_passes: 0,
        })
    }

    /// The device it runs on.
    pub fn gpu(&self) -> &Gpu {
        &self.gpu
    }

    /// The parameters.
    pub fn params(&self) -> &DetectorParams {
        &self.params
    }

    /// Device time of each stage of the last frame (gaussian, gradient, nms, corners,
    /// hysteresis: every pass, the waits between batches of passes and the edge list), where
    /// the adapter has timestamp queries.
    pub fn device_times(&self) -> Option<[(&'static str, Duration); STAGES as usize]> {
        let t = self.device_times?;
        Some([("gaussian", t[0]), ("gradient", t[1]), ("nms", t[2]), ("corners", t[3]), ("hysteresis", t[4])])
    }

    /// Hysteresis passes the last frame needed.
    pub fn hysteresis_passes(&self) -> u32 {
        self.last_passes
    }

    /// What the last successful [`GpuDetector::run`] produced.
    pub fn features(&self) -> Features<'_> {
        Features {
            edges: &self.edges,
            points: &self.points,
            chains: &self.chains,
            corners: &self.corners,
            suppressed: None,
            thresholds: self.thresholds,
            times: self.times,
        }
    }

    /// Runs the pipeline on one frame.
    pub fn detect(&mut self, frame: Frame<'_>) -> Result<Features<'_>, GpuError> {
        self.run(frame)?;
        Ok(self.features())
    }

    /// Allocates the device buffers for `width` x `height` frames of up to `src_bytes` bytes.
    pub fn prepare(&mut self, width: usize, height: usize, src_bytes: usize) -> Result<(), GpuError> {
        let (w, h) = (width as u32, height as u32);
        let src_bytes = (src_bytes as u64).next_multiple_of(4).max(4);
        if let Some(s) = &self.sized
            && s.w == w
            && s.h == h
            && s.src_bytes >= src_bytes
        {
            return Ok(());
        }
        self.sized = None;
        let d = &self.gpu.device;
        let limits = d.limits();
        let n = w as u64 * h as u64;
        let r = self.params.corners.nms_radius as u64 + 1;
        let cand_cap = (w as u64).div_ceil(r) * (h as u64).div_ceil(r);
        let max_binding = limits.max_storage_buffer_binding_size;
        let edge_cap = n.min(max_binding / (4 * EDGE_WORDS));
        let need = [
            ("a plane of 4-byte pixels", 4 * n),
            ("the Harris tensor (3 planes)", 12 * n),
            ("the input frame", src_bytes),
            ("the corner candidates", cand_cap * CAND_WORDS * 4),
        ];
        if let Some((what, bytes)) = need.into_iter().find(|&(_, bytes)| bytes > max_binding) {
            return Err(GpuError::Unsupported {
                what: format!("{width}x{height} frames"),
                why: format!(
                    "{what} needs {bytes} bytes, more than the device's largest storage binding ({max_binding} bytes)"
                ),
            });
        }
        let scope = d.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let storage = wgpu::BufferUsages::STORAGE;
        let buf = |label: &str, size: u64, usage: wgpu::BufferUsages| {
            d.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: size.max(4),
                usage,
                mapped_at_creation: false,
            })
        };
        let copy_src = storage | wgpu::BufferUsages::COPY_SRC;
        let read =
            |label: &str, size: u64| buf(label, size, wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST);
        let params = buf(
            "params",
            std::mem::size_of::<Params>() as u64,
            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        );
        let src = buf("src", src_bytes, storage | wgpu::BufferUsages::COPY_DST);
        let plane = |label: &str| buf(label, 4 * n, storage);
        let (hbuf, smooth, grad, magdir, nms, state) =
            (plane("hbuf"), plane("smooth"), plane("grad"), plane("magdir"), plane("nms"), plane("state"));
        let hist = buf("hist", 3 * BINS as u64 * 4, copy_src | wgpu::BufferUsages::COPY_DST);
        let tiles = (w.div_ceil(TILE) * h.div_ceil(TILE)) as u64;
        let tflags = buf("tile flags", 2 * tiles * 4, storage | wgpu::BufferUsages::COPY_DST);
        let counters = buf("counters", COUNTERS as u64 * 4, copy_src | wgpu::BufferUsages::COPY_DST);
        let map_bytes = n.next_multiple_of(4);
        let edgemap = buf("edge map", map_bytes, copy_src);
        let edgelist = buf("edge list", edge_cap * EDGE_WORDS * 4, copy_src);
        let tensor = buf("tensor", 12 * n, storage);
        let resp = plane("response");
        let cands = buf("candidates", cand_cap * CAND_WORDS * 4, copy_src);
        let ctrl = buf("thresholds", 8, storage | wgpu::BufferUsages::COPY_DST);
        let args = buf("hysteresis args", 12, storage | wgpu::BufferUsages::INDIRECT | wgpu::BufferUsages::COPY_DST);
        let bufs: [&wgpu::Buffer; 19] = [
            &params,
            &self.gauss_buf,
            &self.win_buf,
            &src,
            &hbuf,
            &smooth,
            &grad,
            &magdir,
            &nms,
            &hist,
            &state,
            &tflags,
            &counters,
            &edgemap,
            &edgelist,
            &tensor,
            &resp,
            &cands,
            &ctrl,
        ];
        let entries: Vec<_> = bufs
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry { binding: i as u32, resource: b.as_entire_binding() })
            .collect();
        let group = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("pipeline"),
            layout: &self.pipes.bgl,
            entries: &entries,
        });
        let group_args = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("hysteresis args"),
            layout: &self.pipes.bgl_args,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: args.as_entire_binding() }],
        });
        let timing = self.gpu.timestamps.then(|| {
            let set = d.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("stages"),
                ty: wgpu::QueryType::Timestamp,
                count: 2 * STAGES,
            });
            let resolve =
                buf("timestamps", 16 * STAGES as u64, wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC);
            (set, resolve, read("read timestamps", 16 * STAGES as u64))
        });
        let sized = Sized {
            w,
            h,
            src_bytes,
            edge_cap,
            cand_cap,
            read_hist: read("read hist", 3 * BINS as u64 * 4),
            read_counters: read("read counters", COUNTERS as u64 * 4),
            read_map: read("read edge map", map_bytes),
            read_list: read("read edge list", edge_cap * EDGE_WORDS * 4),
            read_cands: read("read candidates", cand_cap * CAND_WORDS * 4),
            params,
            src,
            hist,
            counters,
            edgemap,
            edgelist,
            cands,
            ctrl,
            args,
            group,
            group_args,
            timing,
        };
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Dispatch { stage: "buffer allocation", reason: e.to_string() });
        }
        self.sized = Some(sized);
        self.edges.resize(width, height);
        self.queue.resize(if self.params.min_component > 1 { width * height } else { 0 }, 0);
        if self.params.chains {
            self.slot.resize(width * height, 0);
        }
        self.guess_edges = (n / 16).min(edge_cap);
        self.guess_cands = 4096.min(cand_cap);
        Ok(())
    }

    /// Runs the pipeline on one frame; [`GpuDetector::features`] then holds the results.
    pub fn run(&mut self, frame: Frame<'_>) -> Result<(), GpuError> {
        let t0 = Instant::now();
        if let Some(why) = self.gpu.lost() {
            return Err(GpuError::Lost(why));
        }
        let (bytes, stride, format) = match frame {
            Frame::Grey(v) => (v.bytes(), v.stride(), 0u32),
            Frame::Rgb(_) if self.params.colour_gradient() => {
                return Err(GpuError::Unsupported { what: "the colour gradient".into(), why: "Di Zenzo's gradient runs on the CPU path only (for grey: `colour = \"grey\"` in the config, `--colour grey` on the command line)".into() });
            }
            Frame::Rgb(v) => (v.bytes(), v.stride(), 1u32),
        };
        let (w, h) = frame.size();
        self.prepare(w, h, bytes.len())?;
        let scope = self.gpu.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let result = self.frame(bytes, stride as u32, format, t0);
        let validation = pollster::block_on(scope.pop());
        if let Some(why) = self.gpu.lost() {
            return Err(GpuError::Lost(why));
        }
        if let Some(e) = validation {
            return Err(GpuError::Dispatch { stage: "frame", reason: e.to_string() });
        }
        if let Some(e) = self.gpu.take_uncaptured() {
            return Err(GpuError::Dispatch { stage: "frame", reason: e });
        }
        result
    }

    /// Writes the frame's parameters and its pixels (`bytes`, rows `stride` apart, `format`)
    /// to the device.
    fn upload(&self, bytes: &[u8], stride: u32, format: u32) {
        let p = self.params;
        let s = self.sized.as_ref().expect("prepared");
        let (w, h) = (s.w, s.h);
        let (tiles_x, tiles_y) = (w.div_ceil(TILE), h.div_ceil(TILE));
        let adaptive = matches!(p.thresholds, ThresholdMode::Adaptive { .. });
        let grey_hist = p.thresholds == ThresholdMode::Otsu3Grey;
        let (response, harris_k) = match p.corners.response {
            CornerResponse::Harris { k } => (0, k),
            CornerResponse::ShiTomasi => (1, 0.0),
        };
        let params = Params {
            width: w,
            height: h,
            stride,
            format,
            radius: self.radius,
            edge_op: (p.operator == GradientOperator::Kirsch) as u32,
            norm: (p.norm == Norm::L1) as u32,
            hists: adaptive as u32 | (grey_hist as u32) << 1,
            tiles_x,
            tiles_y,
            win_radius: self.win_radius,
            response,
            harris_k,
            quality: p.corners.quality,
            nms_radius: p.corners.nms_radius as u32,
            cand_cap: s.cand_cap as u32,
            edge_cap: s.edge_cap as u32,
            zero: 0,
            pad: [0; 2],
            lightness: lightness_words(),
        };
        let q = &self.gpu.queue;
        q.write_buffer(&s.params, 0, bytemuck::bytes_of(&params));
        // Copies must be whole words: the last partial word goes padded.
        let whole = bytes.len() / 4 * 4;
        if whole > 0 {
            q.write_buffer(&s.src, 0, &bytes[..whole]);
        }
        if whole < bytes.len() {
            let mut tail = [0u8; 4];
            tail[..bytes.len() - whole].copy_from_slice(&bytes[whole..]);
            q.write_buffer(&s.src, whole as u64, &tail);
        }
    }

    /// Encodes and submits the edges up to the histograms the thresholds need (returned: the
    /// submission to wait on), then the corners, which do not wait for the thresholds: they run
    /// while the host chooses them.
    fn submit_front(&self, needs_hist: bool, corners: bool) -> wgpu::SubmissionIndex {
        let s = self.sized.as_ref().expect("prepared");
        let (w, h) = (s.w, s.h);
        let q = &self.gpu.queue;
        let ts = |i: u32| {
            s.timing.as_ref().map(|(set, _, _)| wgpu::ComputePassTimestampWrites {
                query_set: set,
                beginning_of_pass_write_index: Some(2 * i),
                end_of_pass_write_index: Some(2 * i + 1),
            })
        };
        let pp = &self.pipes;
        let grid = (w.div_ceil(16), h.div_ceil(16));
        // Edges up to the histograms the thresholds need.
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        enc.clear_buffer(&s.hist, 0, None);
        enc.clear_buffer(&s.counters, 0, None);
        {
            let mut c = enc
                .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("gaussian"), timestamp_writes: ts(0) });
            c.set_bind_group(0, &s.group, &[]);
            c.set_pipeline(&pp.gauss_h);
            c.dispatch_workgroups(w.div_ceil(ROW), h, 1);
            c.set_pipeline(&pp.gauss_v);
            c.dispatch_workgroups(grid.0, grid.1, 1);
        }
        for (i, name, pipe) in [(1, "gradient", &pp.gradient), (2, "nms", &pp.suppress)] {
            let mut c =
                enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(name), timestamp_writes: ts(i) });
            c.set_bind_group(0, &s.group, &[]);
            c.set_pipeline(pipe);
            c.dispatch_workgroups(grid.0, grid.1, 1);
        }
        if needs_hist {
            enc.copy_buffer_to_buffer(&s.hist, 0, &s.read_hist, 0, None);
        }
        let edges_done = q.submit([enc.finish()]);
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        if corners {
            let mut c = enc
                .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("corners"), timestamp_writes: ts(3) });
            c.set_bind_group(0, &s.group, &[]);
            c.set_pipeline(&pp.harris_h);
            c.dispatch_workgroups(w.div_ceil(ROW), h, 1);
            c.set_pipeline(&pp.harris_v);
            c.dispatch_workgroups(grid.0, grid.1, 1);
            c.set_pipeline(&pp.harris_peaks);
            c.dispatch_workgroups(grid.0, grid.1, 1);
        }
        q.submit([enc.finish()]);
        edges_done
    }

    /// Runs hysteresis passes to the fixpoint, in batches that double from the last frame's
    /// guess; returns the counters.
    fn run_hysteresis(&self) -> Result<[u32; COUNTERS], GpuError> {
        let s = self.sized.as_ref().expect("prepared");
        let (w, h) = (s.w, s.h);
        let (q, pp, grid) = (&self.gpu.queue, &self.pipes, (w.div_ceil(16), h.div_ceil(16)));
        let ts = |i: u32| {
            s.timing.as_ref().map(|(set, _, _)| wgpu::ComputePassTimestampWrites {
                query_set: set,
                beginning_of_pass_write_index: Some(2 * i),
                end_of_pass_write_index: Some(2 * i + 1),
            })
        };
        // Hysteresis: the pass counter and changed flags start at zero (cleared above), the
        // edge count too; passes beyond the fixpoint dispatch no workgroups.
        let mut passes_run = 0u32;
        let mut batch = self.guess_passes.max(2);
        let counters = loop {
            let mut enc = self.gpu.device.create_command_encoder(&Default::default());
            {
                let start = ts(4)
                    .filter(|_| passes_run == 0)
                    .map(|t| wgpu::ComputePassTimestampWrites { end_of_pass_write_index: None, ..t });
                let mut c = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("hysteresis"),
                    timestamp_writes: start,
                });
                c.set_bind_group(0, &s.group, &[]);
                if passes_run == 0 {
                    c.set_pipeline(&pp.hyst_init);
                    c.dispatch_workgroups(grid.0, grid.1, 1);
                }
                for _ in 0..batch {
                    c.set_pipeline(&pp.hyst_pass);
                    c.dispatch_workgroups_indirect(&s.args, 0);
                    c.set_pipeline(&pp.hyst_arm);
                    c.set_bind_group(1, &s.group_args, &[]);
                    c.dispatch_workgroups(1, 1, 1);
                }
            }
            passes_run += batch;
            enc.copy_buffer_to_buffer(&s.counters, 0, &s.read_counters, 0, None);
            let idx = q.submit([enc.finish()]);
            let c = read_counters(&self.gpu, &s.read_counters, idx)?;
            if c[C_LAST] == 0 {
                break c;
            }
            if passes_run >= MAX_PASSES {
                return Err(GpuError::Unsettled { passes: passes_run });
            }
            batch = (2 * batch).min(MAX_PASSES - passes_run);
        };
        Ok(counters)
    }

    /// The device's time per stage from the timestamp queries, where the adapter has them (the
    /// corners' none when they did not run).
    fn read_device_times(&self, corners: bool) -> Result<Option<[Duration; STAGES as usize]>, GpuError> {
        let s = self.sized.as_ref().expect("prepared");
        Ok(match &s.timing {
            Some((_, _, read)) => {
                let raw = map_read(&self.gpu, read, 16 * STAGES as u64, None)?;
                let ticks: &[u64] = bytemuck::cast_slice(&raw.view[..]);
                let period = self.gpu.queue.get_timestamp_period() as f64;
                let d = |i: usize| {
                    Duration::from_nanos((ticks[2 * i + 1].saturating_sub(ticks[2 * i]) as f64 * period) as u64)
                };
                Some(std::array::from_fn(|i| if i == 3 && !corners { Duration::ZERO } else { d(i) }))
            }
            None => None,
        })
    }

    /// Reads the histograms once the edges are done (`edges_done`), chooses the thresholds and
    /// hands them to the device with the hysteresis dispatch size; returns the host's time.
    fn choose_thresholds(&mut self, needs_hist: bool, edges_done: wgpu::SubmissionIndex) -> Result<Duration, GpuError> {
        let p = self.params;
        let s = self.sized.as_ref().expect("prepared");
        let (tiles_x, tiles_y) = (s.w.div_ceil(TILE), s.h.div_ceil(TILE));
        let q = &self.gpu.queue;
        let t_thresholds = Instant::now();
        if needs_hist {
            let raw = map_read(&self.gpu, &s.read_hist, 3 * BINS as u64 * 4, Some(edges_done))?;
            let raw: &[u32] = bytemuck::cast_slice(&raw.view[..]);
            for (k, hist) in self.hists.iter_mut().enumerate() {
                hist.counts_mut().copy_from_slice(&raw[k * BINS..(k + 1) * BINS]);
            }
        }
        self.thresholds = choose(
            p.thresholds,
            ThresholdInputs { survivors: &self.hists[0], all: &self.hists[1], grey: &self.hists[2] },
        );
        // No magnitude reaches u32::MAX, so "no edges" needs no case of its own in the shader.
        let ctrl: [u32; 2] = applied(self.thresholds).map_or([u32::MAX; 2], |(low, high)| [low as u32, high as u32]);
        let threshold_time = t_thresholds.elapsed();
        q.write_buffer(&s.ctrl, 0, bytemuck::cast_slice(&ctrl));
        q.write_buffer(&s.args, 0, bytemuck::cast_slice(&[tiles_x, tiles_y, 1u32]));
        Ok(threshold_time)
    }

    /// After hysteresis (`counters`): the edge list, the readback of the edge map, the corner
    /// candidates and the edge list (beyond the guessed sizes in a second copy), the next
    /// frame's guesses. Returns the candidates and edge pixels there are.
    fn finish_and_read(&mut self, counters: [u32; COUNTERS], corners: bool) -> Result<(u64, u64), GpuError> {
        let p = self.params;
        let s = self.sized.as_ref().expect("prepared");
        let (w, h) = (s.w, s.h);
        let (q, pp) = (&self.gpu.queue, &self.pipes);
        let ts = |i: u32| {
            s.timing.as_ref().map(|(set, _, _)| wgpu::ComputePassTimestampWrites {
                query_set: set,
                beginning_of_pass_write_index: Some(2 * i),
                end_of_pass_write_index: Some(2 * i + 1),
            })
        };
        // Passes that changed something, plus the last one that found nothing to change.
        self.last_passes = counters[C_PASSES] + 1;
        self.guess_passes = self.last_passes + 2;
        debug_assert!(counters[C_PASS] >= self.last_passes);
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        {
            let end = ts(4).map(|t| wgpu::ComputePassTimestampWrites { beginning_of_pass_write_index: None, ..t });
            let mut c = enc
                .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("edge list"), timestamp_writes: end });
            c.set_bind_group(0, &s.group, &[]);
            c.set_pipeline(&pp.hyst_finish);
            let words = (w as u64 * h as u64).div_ceil(4).div_ceil(ROW as u64);
            c.dispatch_workgroups(words.min(65535) as u32, words.div_ceil(65535) as u32, 1);
        }
        let cand_words = self.guess_cands.min(s.cand_cap) * CAND_WORDS;
        let list_words = if p.chains { self.guess_edges.min(s.edge_cap) * EDGE_WORDS } else { 0 };
        enc.copy_buffer_to_buffer(&s.counters, 0, &s.read_counters, 0, None);
        enc.copy_buffer_to_buffer(&s.edgemap, 0, &s.read_map, 0, None);
        if cand_words > 0 && corners {
            enc.copy_buffer_to_buffer(&s.cands, 0, &s.read_cands, 0, cand_words * 4);
        }
        if list_words > 0 {
            enc.copy_buffer_to_buffer(&s.edgelist, 0, &s.read_list, 0, list_words * 4);
        }
        if let Some((set, resolve, read)) = &s.timing {
            enc.resolve_query_set(set, 0..2 * STAGES, resolve, 0);
            enc.copy_buffer_to_buffer(resolve, 0, read, 0, None);
        }
        let idx = q.submit([enc.finish()]);
        let c = read_counters(&self.gpu, &s.read_counters, idx)?;
        let n = w as usize * h as usize;
        {
            let map = map_read(&self.gpu, &s.read_map, n.next_multiple_of(4) as u64, None)?;
            self.edges.as_mut_slice().copy_from_slice(&map.view[..n]);
        }
        // Candidates and edge-list entries beyond the guessed readback: one more copy.
        let n_cands = (c[C_CANDS] as u64).min(s.cand_cap);
        let n_edges = c[C_EDGES] as u64;
        if p.chains && n_edges > s.edge_cap {
            return Err(GpuError::Unsupported {
                what: format!("{n_edges} edge pixels"),
                why: format!(
                    "the edge list holds {} of them, as many as the device's largest storage binding allows",
                    s.edge_cap
                ),
            });
        }
        let more_cands = corners && n_cands * CAND_WORDS > cand_words;
        let more_edges = p.chains && n_edges * EDGE_WORDS > list_words;
        if more_cands || more_edges {
            let mut enc = self.gpu.device.create_command_encoder(&Default::default());
            if more_cands {
                enc.copy_buffer_to_buffer(
                    &s.cands,
                    cand_words * 4,
                    &s.read_cands,
                    cand_words * 4,
                    (n_cands * CAND_WORDS - cand_words) * 4,
                );
            }
            if more_edges {
                enc.copy_buffer_to_buffer(
                    &s.edgelist,
                    list_words * 4,
                    &s.read_list,
                    list_words * 4,
                    (n_edges * EDGE_WORDS - list_words) * 4,
                );
            }
            q.submit([enc.finish()]);
        }
        self.guess_cands = (n_cands + n_cands / 4 + 256).min(s.cand_cap);
        self.guess_edges = (n_edges + n_edges / 4 + 4096).min(s.edge_cap);
        Ok((n_cands, n_edges))
    }

    fn frame(&mut self, bytes: &[u8], stride: u32, format: u32, t0: Instant) -> Result<(), GpuError> {
        let p = self.params;
        self.upload(bytes, stride, format);
        let needs_hist = !matches!(p.thresholds, ThresholdMode::Fixed { .. });
        let corners = p.corners.max_corners > 0;
        let edges_done = self.submit_front(needs_hist, corners);
        let threshold_time = self.choose_thresholds(needs_hist, edges_done)?;
        let counters = self.run_hysteresis()?;
        let (n_cands, n_edges) = self.finish_and_read(counters, corners)?;
        let s = self.sized.as_ref().expect("prepared");
        rank_corners(
            &self.gpu,
            &s.read_cands,
            if corners { n_cands } else { 0 },
            p.corners.max_corners,
            &mut self.order,
            &mut self.corners,
        )?;
        let t_chains = Instant::now();
        if p.min_component > 1 {
            drop_small_components(&mut self.edges, p.min_component, &mut self.queue);
        }
        if p.chains {
            self.list.clear();
            if n_edges > 0 {
                let raw = map_read(&self.gpu, &s.read_list, n_edges * EDGE_WORDS * 4, None)?;
                self.list.extend_from_slice(bytemuck::cast_slice(&raw.view[..]));
            }
            for (i, e) in self.list.chunks_exact(EDGE_WORDS as usize).enumerate() {
                self.slot[(e[0] & 0x3ff_ffff) as usize] = i as u32;
            }
            let (list, slot, wu) = (&self.list, &self.slot, s.w as usize);
            self.tracer.trace(
                &self.edges,
                |x, y| {
                    let e = &list[slot[y * wu + x] as usize * EDGE_WORDS as usize..][..EDGE_WORDS as usize];
                    edge_point(x, y, (e[0] >> 26) as u8, [(e[1] & 0xffff) as u16, (e[1] >> 16) as u16, e[2] as u16])
                },
                &mut self.points,
                &mut self.chains,
            );
        } else {
            self.points.clear();
            self.chains.clear();
        }
        let chains_time = t_chains.elapsed();
        self.device_times = self.read_device_times(corners)?;
        let dt = self.device_times.unwrap_or_default();
        self.times = StageTimes {
            grey: Duration::ZERO,
            gaussian: dt[0],
            gradient: dt[1],
            nms: dt[2],
            thresholds: threshold_time,
            hysteresis: dt[4],
            chains: chains_time,
            corners: dt[3],
            total: t0.elapsed(),
        };
        Ok(())
    }
}

/// The corner candidates `read` holds (`n` of them), ranked on the host so that the order is
/// the CPU path's whatever the atomics did, the best `max` refined to sub-pixel into `corners`.
fn rank_corners(
    gpu: &Gpu,
    read: &wgpu::Buffer,
    n: u64,
    max: usize,
    order: &mut Vec<u32>,
    corners: &mut Vec<Corner>,
) -> Result<(), GpuError> {
    corners.clear();
    if n > 0 {
        let raw = map_read(gpu, read, n * CAND_WORDS * 4, None)?;
        let entries: &[[u32; CAND_WORDS as usize]] = bytemuck::cast_slice(&raw.view[..]);
        let cand = |e: &[u32; CAND_WORDS as usize]| Candidate {
            response: f32::from_bits(e[1 + 4]),
            x: (e[0] & 0xffff) as u16,
            y: (e[0] >> 16) as u16,
        };
        // Ranked on the host, so the order is that of the CPU path whatever the atomics did.
        order.clear();
        order.extend(0..entries.len() as u32);
        order.sort_unstable_by(|&a, &b| cand(&entries[b as usize]).cmp(&cand(&entries[a as usize])));
        for &i in order.iter().take(max) {
            let e = &entries[i as usize];
            let c = cand(e);
            let (ox, oy) =
                refine_peak(std::array::from_fn(|j| std::array::from_fn(|i| f32::from_bits(e[1 + 3 * j + i]))));
            corners.push(Corner { x: c.x as f32 + ox, y: c.y as f32 + oy, response: c.response });
        }
    }
    Ok(())
}

/// A mapped staging buffer, unmapped when dropped.
struct Mapped<'a> {
    buffer: &'a wgpu::Buffer,
    view: std::mem::ManuallyDrop<wgpu::BufferView>,
}

impl Drop for Mapped<'_> {
    fn drop(&mut self) {
        // SAFETY: the view is dropped once, here, and never used after.
        unsafe { std::mem::ManuallyDrop::drop(&mut self.view) };
        self.buffer.unmap();
    }
}

/// Maps the first `bytes` of `buffer` for reading, waiting for `after` (or everything queued).
fn map_read<'a>(
    gpu: &Gpu,
    buffer: &'a wgpu::Buffer,
    bytes: u64,
    after: Option<wgpu::SubmissionIndex>,
) -> Result<Mapped<'a>, GpuError> {
    let (tx, rx) = std::sync::mpsc::channel();
    let slice = buffer.slice(..bytes);
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    gpu.device
        .poll(wgpu::PollType::Wait { submission_index: after, timeout: Some(TIMEOUT) })
        .map_err(|e| GpuError::Dispatch { stage: "wait", reason: e.to_string() })?;
    match rx.try_recv() {
        Ok(Ok(())) => {}
        Ok(Err(e)) => return Err(GpuError::Dispatch { stage: "readback", reason: e.to_string() }),
        Err(_) => {
            return Err(GpuError::Dispatch {
                stage: "readback",
                reason: "the buffer was not mapped after the wait".into(),
            });
        }
    }
    let view = slice.get_mapped_range().map_err(|e| GpuError::Dispatch { stage: "readback", reason: e.to_string() })?;
    Ok(Mapped { buffer, view: std::mem::ManuallyDrop::new(view) })
}

/// The counters, once submission `after` is done.
fn read_counters(gpu: &Gpu, buffer: &wgpu::Buffer, after: wgpu::SubmissionIndex) -> Result<[u32; COUNTERS], GpuError> {
    let m = map_read(gpu, buffer, COUNTERS as u64 * 4, Some(after))?;
    Ok(bytemuck::cast_slice::<u8, u32>(&m.view[..]).try_into().expect("counters"))
}

/// `vision::colour::lightness_table` as the shader reads it: four levels a word, the lowest
/// byte first, four words a vector.
fn lightness_words() -> [[u32; 4]; 16] {
    let t = vision::colour::lightness_table();
    std::array::from_fn(|v| std::array::from_fn(|w| u32::from_le_bytes(std::array::from_fn(|b| t[16 * v + 4 * w + b]))))
}
