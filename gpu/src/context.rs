//! The wgpu device the kernels run on: adapter choice, limits, and the few buffer helpers every
//! kernel needs (upload, zeroed storage, blocking read-back).
use crate::error::{GpuError, Result};
use wgpu::util::DeviceExt;

/// Which adapter [`GpuContext::new`] takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AdapterChoice {
    /// Any Vulkan adapter, a discrete or integrated GPU before a CPU one (lavapipe).
    Any,
    /// Only a real GPU: `Err` where the only adapter is a CPU device (how `auto` decides).
    HardwareOnly,
    /// Only a CPU device (lavapipe), as the tests use it.
    CpuOnly,
}

/// A wgpu device and queue with the adapter's description.
#[derive(Debug)]
pub struct GpuContext {
    /// The logical device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// Adapter name, type, driver and backend.
    pub info: wgpu::AdapterInfo,
}

/// Bytes of workgroup memory the dense kernels need (a 64 × 64 weight tile of f32).
pub const WORKGROUP_STORAGE_BYTES: u32 = 64 * 64 * 4;
/// Storage buffers the widest kernel binds (rays.wgsl's `composite`), one above WebGPU's
/// portable 8.
pub const STORAGE_BUFFERS_PER_STAGE: u32 = 9;

impl GpuContext {
    /// Opens a Vulkan adapter of the given kind; `Err` naming what was found where there is none
    /// (no Vulkan loader, no driver, or only a CPU device under [`AdapterChoice::HardwareOnly`]).
    pub fn new(choice: AdapterChoice) -> Result<GpuContext> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        // Vulkan only: lavapipe also appears through GL/EGL, and CI tests the Vulkan path.
        desc.backends = wgpu::Backends::VULKAN;
        let instance = wgpu::Instance::new(desc);
        let adapters: Vec<wgpu::Adapter> = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::VULKAN));
        let found: Vec<String> = adapters.iter().map(|a| describe(&a.get_info())).collect();
        let is_cpu = |a: &wgpu::Adapter| a.get_info().device_type == wgpu::DeviceType::Cpu;
        let rank = |a: &wgpu::Adapter| match a.get_info().device_type {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu | wgpu::DeviceType::Other => 2,
            wgpu::DeviceType::Cpu => 3,
        };
        let mut usable: Vec<wgpu::Adapter> = adapters
            .into_iter()
            .filter(|a| match choice {
                AdapterChoice::Any => true,
                AdapterChoice::HardwareOnly => !is_cpu(a),
                AdapterChoice::CpuOnly => is_cpu(a),
            })
            .collect();
        usable.sort_by_key(rank);
        let Some(adapter) = usable.into_iter().next() else {
            let seen = if found.is_empty() { "no Vulkan adapter at all".to_string() } else { found.join("; ") };
            return Err(GpuError::NoAdapter(format!(
                "{choice:?} wanted, found: {seen} (a CPU Vulkan device comes with Debian's mesa-vulkan-drivers and libvulkan1, \
                 see scripts/setup.sh)"
            )));
        };
        let info = adapter.get_info();
        let have = adapter.limits();
        if have.max_compute_workgroup_storage_size < WORKGROUP_STORAGE_BYTES {
            return Err(GpuError::NoAdapter(format!(
                "{}: {} bytes of workgroup memory, the kernels need {WORKGROUP_STORAGE_BYTES}",
                describe(&info),
                have.max_compute_workgroup_storage_size
            )));
        }
        if have.max_storage_buffers_per_shader_stage < STORAGE_BUFFERS_PER_STAGE {
            return Err(GpuError::NoAdapter(format!(
                "{}: {} storage buffers per shader stage, the compositing kernel binds {STORAGE_BUFFERS_PER_STAGE}",
                describe(&info),
                have.max_storage_buffers_per_shader_stage
            )));
        }
        // The adapter's own buffer limits: a data set's pixels exceed the portable 128 MiB.
        let limits = wgpu::Limits {
            max_storage_buffer_binding_size: have.max_storage_buffer_binding_size,
            max_buffer_size: have.max_buffer_size,
            max_storage_buffers_per_shader_stage: STORAGE_BUFFERS_PER_STAGE,
            max_compute_workgroup_storage_size: WORKGROUP_STORAGE_BYTES.max(16384),
            ..wgpu::Limits::default()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("glassgrasp"),
            required_features: wgpu::Features::empty(),
            required_limits: limits,
            ..Default::default()
        }))
        .map_err(|e| GpuError::NoAdapter(format!("{}: request_device failed: {e}", describe(&info))))?;
        Ok(GpuContext { device, queue, info })
    }

    /// The device tests run on: any adapter, or None (printing why) where there is none, unless
    /// `GLASSGRASP_REQUIRE_GPU=1` (set by `scripts/test.sh` after installing lavapipe) makes a
    /// missing adapter a panic, so that CI cannot skip the GPU tests.
    pub fn for_tests() -> Option<GpuContext> {
        match GpuContext::new(AdapterChoice::Any) {
            Ok(ctx) => {
                eprintln!("adapter: {}", ctx.describe());
                Some(ctx)
            }
            Err(e) if std::env::var("GLASSGRASP_REQUIRE_GPU").is_ok_and(|v| v == "1") => {
                panic!("GLASSGRASP_REQUIRE_GPU=1 but {e}")
            }
            Err(e) => {
                eprintln!("skipped: {e}");
                None
            }
        }
    }

    /// "name (type, driver, backend)".
    pub fn describe(&self) -> String {
        describe(&self.info)
    }

    /// Whether the device is a CPU implementation (lavapipe).
    pub fn is_cpu(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// A storage buffer holding `data` (also a copy source and destination).
    pub fn upload<T: bytemuck::Pod>(&self, label: &str, data: &[T]) -> wgpu::Buffer {
        // A zero-sized binding is invalid: an empty slice gets one zeroed element's room.
        let bytes: &[u8] = bytemuck::cast_slice(data);
        if bytes.is_empty() {
            return self.zeroed(label, 4);
        }
        self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents: bytes,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
        })
    }

    /// A zero-filled storage buffer of `bytes` (at least 4).
    pub fn zeroed(&self, label: &str, bytes: u64) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: bytes.max(4).next_multiple_of(4),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// A uniform buffer holding `value`.
    pub fn uniform<T: bytemuck::Pod>(&self, label: &str, value: &T) -> wgpu::Buffer {
        self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents: bytemuck::bytes_of(value),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        })
    }

    /// Copies the first `len` elements of `buffer` back to the host, waiting for all submitted
    /// work first.
    pub fn download<T: bytemuck::Pod>(&self, buffer: &wgpu::Buffer, len: usize) -> Result<Vec<T>> {
        let bytes = (len * std::mem::size_of::<T>()) as u64;
        if bytes == 0 {
            return Ok(Vec::new());
        }
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("read-back"),
            size: bytes.next_multiple_of(4),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = self.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(buffer, 0, &staging, 0, bytes.next_multiple_of(4));
        self.queue.submit([enc.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        staging.slice(..).map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| GpuError::Device(format!("poll: {e}")))?;
        rx.recv()
            .map_err(|e| GpuError::Device(format!("read-back channel: {e}")))?
            .map_err(|e| GpuError::Device(format!("map_async: {e}")))?;
        let view = staging.slice(..).get_mapped_range().map_err(|e| GpuError::Device(format!("get_mapped_range: {e}")))?;
        let out = bytemuck::cast_slice::<u8, T>(&view[..bytes as usize]).to_vec();
        drop(view);
        staging.unmap();
        Ok(out)
    }
}

fn describe(info: &wgpu::AdapterInfo) -> String {
    format!("{} ({:?}, {} {}, {:?})", info.name, info.device_type, info.driver, info.driver_info, info.backend)
}

/// A compute pipeline with its bind-group layout derived from the shader (`layout: None`).
pub struct Kernel {
    /// The pipeline.
    pub pipeline: wgpu::ComputePipeline,
    /// Entry point name, for error messages.
    pub name: &'static str,
}

impl Kernel {
    /// Compiles `entry` of the WGSL module `module`.
    pub fn new(ctx: &GpuContext, module: &wgpu::ShaderModule, entry: &'static str) -> Kernel {
        Self::with_constants(ctx, module, entry, &[])
    }

    /// Compiles `entry` with values for the module's `override` constants.
    pub fn with_constants(
        ctx: &GpuContext,
        module: &wgpu::ShaderModule,
        entry: &'static str,
        constants: &[(&str, f64)],
    ) -> Kernel {
        let pipeline = ctx.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(entry),
            layout: None,
            module,
            entry_point: Some(entry),
            // Every kernel writes its workgroup memory before reading it.
            compilation_options: wgpu::PipelineCompilationOptions { constants, zero_initialize_workgroup_memory: false },
            cache: None,
        });
        Kernel { pipeline, name: entry }
    }

    /// A bind group of group 0 from (binding, buffer) pairs.
    pub fn bind(&self, ctx: &GpuContext, buffers: &[(u32, &wgpu::Buffer)]) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> =
            buffers.iter().map(|(i, b)| wgpu::BindGroupEntry { binding: *i, resource: b.as_entire_binding() }).collect();
        ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(self.name),
            layout: &self.pipeline.get_bind_group_layout(0),
            entries: &entries,
        })
    }

    /// Records one dispatch of `workgroups` (x, y) with `group` bound.
    pub fn dispatch(&self, enc: &mut wgpu::CommandEncoder, group: &wgpu::BindGroup, workgroups: (u32, u32)) {
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(self.name), timestamp_writes: None });
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, group, &[]);
        pass.dispatch_workgroups(workgroups.0.max(1), workgroups.1.max(1), 1);
    }
}

/// Compiles a WGSL source, reporting a compilation error with the module's name.
pub fn module(ctx: &GpuContext, name: &str, source: &str) -> Result<wgpu::ShaderModule> {
    let scope = ctx.device.push_error_scope(wgpu::ErrorFilter::Validation);
    let m = ctx.device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(name),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    if let Some(e) = pollster::block_on(scope.pop()) {
        return Err(GpuError::Shader(format!("{name}: {e}")));
    }
    Ok(m)
}

/// Workgroups of `size` threads covering `n` items in x (and y beyond the 65 535 limit).
pub fn groups(n: usize, size: usize) -> (u32, u32) {
    let g = n.div_ceil(size).max(1);
    if g <= 65_535 { (g as u32, 1) } else { (65_535, g.div_ceil(65_535) as u32) }
}
