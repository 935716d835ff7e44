//! Kernels apart from buffers (wgmath style): a `Stage` is one WGSL file with its explicit bind-group layout and
//! one pipeline per entry point; `dispatch` runs one entry point over a number of threads. Each stage declares its
//! bindings by the WGSL variables' names (`BINDINGS`: name and access, binding k at index k) and its entry points
//! with their workgroup sizes (`ENTRIES`), the one place the Rust side keeps them; `tests/it/gpu_shaders.rs`
//! checks both tables against naga's reflection of every variant. A bind group names each buffer's binding, and
//! an entry point or a binding the stage does not have is a programmer's mistake that panics, naming both.
use super::GpuError;
use super::shader::Precision;
use std::collections::HashMap;

/// How a stage binds a buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Slot {
    Uniform,
    Read,
    ReadWrite,
}

/// Threads per row of a two-dimensional dispatch (WGSL `Params::row_threads`), for workgroups of 64.
pub const ROW_THREADS: u32 = 65535 * 64;

/// A stage's bindings: the WGSL variable's name and how it is bound, binding k at index k.
pub type Bindings = [(&'static str, Slot)];
/// A stage's entry points and their workgroup sizes (`@workgroup_size` in the WGSL).
pub type Entries = [(&'static str, u32)];

pub struct Stage {
    pub name: &'static str,
    bindings: Vec<&'static str>,
    entries: Vec<(&'static str, u32)>,
    layout: wgpu::BindGroupLayout,
    /// Pipelines by (entry point, variant): one variant per set of override constants.
    pipelines: HashMap<(&'static str, usize), wgpu::ComputePipeline>,
}

impl Stage {
    pub fn new(
        device: &wgpu::Device,
        name: &'static str,
        bindings: &Bindings,
        entries: &Entries,
        constants: &[(&str, f64)],
    ) -> Result<Stage, GpuError> {
        Self::new_in(device, name, Precision::F32, bindings, entries, constants)
    }

    /// `new` with the stage's `real` of the given precision.
    pub fn new_in(
        device: &wgpu::Device,
        name: &'static str,
        precision: Precision,
        bindings: &Bindings,
        entries: &Entries,
        constants: &[(&str, f64)],
    ) -> Result<Stage, GpuError> {
        Self::with_variants(
            device,
            name,
            precision,
            bindings,
            entries,
            &[constants.to_vec()],
        )
    }

    /// A stage with one pipeline per entry point and variant (a set of override constants); all variants share
    /// the bind-group layout, so one bind group serves them all.
    pub fn with_variants(
        device: &wgpu::Device,
        name: &'static str,
        precision: Precision,
        bindings: &Bindings,
        entries: &Entries,
        variants: &[Vec<(&str, f64)>],
    ) -> Result<Stage, GpuError> {
        let source = super::shader::source_in(name, precision).map_err(GpuError::Shader)?;
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(name),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let layout_entries: Vec<wgpu::BindGroupLayoutEntry> = bindings
            .iter()
            .enumerate()
            .map(|(k, (_, slot))| wgpu::BindGroupLayoutEntry {
                binding: k as u32,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: match slot {
                        Slot::Uniform => wgpu::BufferBindingType::Uniform,
                        Slot::Read => wgpu::BufferBindingType::Storage { read_only: true },
                        Slot::ReadWrite => wgpu::BufferBindingType::Storage { read_only: false },
                    },
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            })
            .collect();
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(name),
            entries: &layout_entries,
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(name),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let mut pipelines = HashMap::new();
        for (v, constants) in variants.iter().enumerate() {
            for &(entry, _) in entries {
                let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(entry),
                    layout: Some(&pipeline_layout),
                    module: &module,
                    entry_point: Some(entry),
                    compilation_options: wgpu::PipelineCompilationOptions {
                        constants,
                        zero_initialize_workgroup_memory: true,
                    },
                    cache: None,
                });
                pipelines.insert((entry, v), pipeline);
            }
        }
        Ok(Stage {
            name,
            bindings: bindings.iter().map(|b| b.0).collect(),
            entries: entries.to_vec(),
            layout,
            pipelines,
        })
    }

    /// A bind group with each buffer at the binding it names, in the stage's order (`BINDINGS`).
    pub fn bind(
        &self,
        device: &wgpu::Device,
        buffers: &[(&'static str, &wgpu::Buffer)],
    ) -> wgpu::BindGroup {
        let names: Vec<&str> = buffers.iter().map(|b| b.0).collect();
        assert!(
            names == self.bindings,
            "stage `{}`: bind group names {names:?}, its bindings are {:?}",
            self.name,
            self.bindings
        );
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(k, (_, b))| wgpu::BindGroupEntry {
                binding: k as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(self.name),
            layout: &self.layout,
            entries: &entries,
        })
    }

    /// Run `entry` over `threads` threads, in workgroups of the size its `ENTRIES` row gives.
    pub fn dispatch(
        &self,
        pass: &mut wgpu::ComputePass<'_>,
        entry: &'static str,
        group: &wgpu::BindGroup,
        threads: u32,
    ) {
        self.dispatch_variant(pass, entry, 0, group, threads)
    }

    /// `dispatch` of variant `variant` (the index into `with_variants`' list).
    pub fn dispatch_variant(
        &self,
        pass: &mut wgpu::ComputePass<'_>,
        entry: &'static str,
        variant: usize,
        group: &wgpu::BindGroup,
        threads: u32,
    ) {
        let workgroup = self.workgroup_size(entry);
        let Some(pipeline) = self.pipelines.get(&(entry, variant)) else {
            panic!(
                "stage `{}`: entry point `{entry}` has no variant {variant}",
                self.name
            );
        };
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, group, &[]);
        let (x, y) = workgroups(threads, workgroup);
        if x > 0 {
            pass.dispatch_workgroups(x, y, 1);
        }
    }

    /// The workgroup size of one of the stage's entry points; an entry point it does not have panics, naming it.
    pub fn workgroup_size(&self, entry: &str) -> u32 {
        match self.entries.iter().find(|e| e.0 == entry) {
            Some(&(_, size)) => size,
            None => panic!(
                "stage `{}` has no entry point `{entry}` (its entry points: {:?})",
                self.name,
                self.entries.iter().map(|e| e.0).collect::<Vec<_>>()
            ),
        }
    }
}

/// Workgroup counts for `threads` threads: one row of up to 65,535 groups, more rows if needed.
pub fn workgroups(threads: u32, workgroup: u32) -> (u32, u32) {
    let groups = threads.div_ceil(workgroup);
    if groups <= 65535 {
        (groups, 1)
    } else {
        (65535, groups.div_ceil(65535))
    }
}
