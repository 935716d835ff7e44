//! The wgpu adapter and device: hardware preferred, a software adapter (lavapipe, llvmpipe) otherwise;
//! `WGPU_BACKEND` (vulkan, gl, metal, dx12) picks the backend. Also what `wgdem info` prints.
use super::GpuError;

/// Bytes of device memory per sphere for the per-sphere buffers of the f32 kernels (see `GpuEngine::new`; one of
/// the nine rows is the position at the last list build; the velocities before step one live in the lists being
/// built).
pub const BYTES_PER_SPHERE: u64 = 9 * 16 + 3 * 4;
/// Bytes per directed list entry: partner id and history, in the lists in use and in the lists being built.
pub const BYTES_PER_CONTACT_ENTRY: u64 = 2 * (4 + 12);

pub struct GpuContext {
    /// The first error wgpu reported (validation, out of memory), instead of its default panic.
    pub errors: std::sync::Arc<std::sync::Mutex<Option<String>>>,
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
}

impl GpuContext {
    /// Open the best adapter (hardware first) of the backends `WGPU_BACKEND` allows (all by default), with the
    /// limits it offers.
    pub fn new() -> Result<Self, GpuError> {
        Self::open(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
    }

    /// Open the best adapter of the given backends (ignoring `WGPU_BACKEND`).
    pub fn with_backends(backends: wgpu::Backends) -> Result<Self, GpuError> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = backends;
        Self::open(desc)
    }

    fn open(desc: wgpu::InstanceDescriptor) -> Result<Self, GpuError> {
        let instance = wgpu::Instance::new(desc);
        let options = wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
            apply_limit_buckets: false,
        };
        let adapter = pollster::block_on(instance.request_adapter(&options))
            .map_err(|e| GpuError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let limits = adapter.limits();
        let desc = wgpu::DeviceDescriptor {
            label: Some("wgdem"),
            // f64 kernels where the adapter can run them (`gpu::shader::Precision::F64`); timestamps for
            // `wgdem bench`'s time per kernel (`gpu::profile`).
            required_features: adapter.features()
                & (wgpu::Features::SHADER_F64 | wgpu::Features::TIMESTAMP_QUERY),
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&desc))
            .map_err(|e| GpuError::Device(e.to_string()))?;
        let errors = std::sync::Arc::new(std::sync::Mutex::new(None));
        let sink = errors.clone();
        device.on_uncaptured_error(std::sync::Arc::new(move |e: wgpu::Error| {
            if let Ok(mut slot) = sink.lock() {
                slot.get_or_insert_with(|| e.to_string());
            }
        }));
        Ok(GpuContext {
            errors,
            adapter,
            device,
            queue,
            info,
            limits,
        })
    }

    /// Whether the device runs the f64 kernels.
    pub fn has_f64(&self) -> bool {
        self.device.features().contains(wgpu::Features::SHADER_F64)
    }

    /// The first error the device reported, if any.
    pub fn take_error(&self) -> Option<String> {
        self.errors.lock().ok().and_then(|mut e| e.take())
    }

    /// A software rasteriser (lavapipe, llvmpipe): correct but slow; `auto` then stays on the CPU engine.
    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// The largest number of spheres whose buffers fit one storage binding, at `entries` contact entries per sphere.
    pub fn max_spheres(&self, entries_per_sphere: u64) -> u64 {
        let binding = self.limits.max_storage_buffer_binding_size;
        let per_sphere = (binding / 16).min(binding / (16 * entries_per_sphere.max(1)));
        let groups = self.limits.max_compute_workgroups_per_dimension as u64;
        per_sphere.min(groups * groups * 64)
    }

    /// What `wgdem info` prints.
    pub fn describe(&self) -> String {
        let i = &self.info;
        let l = &self.limits;
        let f = self.adapter.features();
        let yes = |b: bool| if b { "yes" } else { "no" };
        format!(
            "adapter       {}\nbackend       {:?}\ndevice type   {:?}{}\ndriver        {} {}\n\
             storage binding   {} MiB (max_storage_buffer_binding_size)\nbuffer size       {} MiB (max_buffer_size)\n\
             storage buffers   {} per stage\nworkgroups        {} per dimension\n\
             largest scene     about {} spheres (at 16 contact entries per sphere; {} B per sphere + {} B per entry)\n\
             SHADER_F64    {}\nTIMESTAMP_QUERY {}\nSUBGROUP      {}\n",
            i.name,
            i.backend,
            i.device_type,
            if self.is_software() {
                " (software: the default backend stays cpu)"
            } else {
                ""
            },
            i.driver,
            i.driver_info,
            l.max_storage_buffer_binding_size / (1 << 20),
            l.max_buffer_size / (1 << 20),
            l.max_storage_buffers_per_shader_stage,
            l.max_compute_workgroups_per_dimension,
            self.max_spheres(16),
            BYTES_PER_SPHERE,
            BYTES_PER_CONTACT_ENTRY,
            yes(f.contains(wgpu::Features::SHADER_F64)),
            yes(f.contains(wgpu::Features::TIMESTAMP_QUERY)),
            yes(f.contains(wgpu::Features::SUBGROUP)),
        )
    }
}
