//! GPU time per kernel from timestamp queries (adapters with TIMESTAMP_QUERY): in a profiled step every kernel runs
//! in a compute pass of its own whose beginning and end are stamped; unprofiled steps put a stage's kernels in one
//! pass. Used by `wgdem bench` (`cli::bench`); the counted-bytes twin is `gpu::traffic`.

/// One kernel to encode: its name (the time's label) and what it records into a pass.
pub type Kernel<'a> = (&'static str, &'a dyn Fn(&mut wgpu::ComputePass<'_>));

/// The most timestamps one query set holds (wgpu's limit on queries per set).
pub const MAX_QUERIES: u32 = 4096;

/// Timestamps of the kernels encoded while it is set, two per kernel.
pub struct Profiler {
    set: wgpu::QuerySet,
    pub(crate) resolve: wgpu::Buffer,
    names: Vec<&'static str>,
}

impl Profiler {
    pub fn new(device: &wgpu::Device) -> Self {
        Profiler {
            set: device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("profile"),
                ty: wgpu::QueryType::Timestamp,
                count: MAX_QUERIES,
            }),
            resolve: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("profile resolve"),
                size: 8 * MAX_QUERIES as u64,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            }),
            names: Vec::new(),
        }
    }

    /// Copy the stamps taken so far into `resolve` (read it back after this encoder is submitted).
    pub fn resolve(&self, enc: &mut wgpu::CommandEncoder) {
        let used = 2 * self.names.len() as u32;
        if used > 0 {
            enc.resolve_query_set(&self.set, 0..used, &self.resolve, 0);
        }
    }

    /// Nanoseconds per kernel name, summed over the profiled kernels (in first-seen order), from the resolved
    /// stamps (`period`: nanoseconds per tick, `Queue::get_timestamp_period`).
    pub fn times(&self, stamps: &[u8], period: f64) -> Vec<(String, f64)> {
        let mut out: Vec<(String, f64)> = Vec::new();
        for (k, name) in self.names.iter().enumerate() {
            let at = |q: usize| -> u64 {
                stamps
                    .get(8 * q..8 * q + 8)
                    .map_or(0, |b| u64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
            };
            let ns = at(2 * k + 1).saturating_sub(at(2 * k)) as f64 * period;
            match out.iter_mut().find(|(n, _)| n == name) {
                Some(e) => e.1 += ns,
                None => out.push((name.to_string(), ns)),
            }
        }
        out
    }
}

/// Encode `kernels`: one pass named `label`, or — with a profiler that has room — one stamped pass each.
pub fn encode(
    enc: &mut wgpu::CommandEncoder,
    label: &'static str,
    kernels: &[Kernel<'_>],
    profiler: Option<&mut Profiler>,
) {
    match profiler {
        Some(p) if 2 * (p.names.len() + kernels.len()) as u32 <= MAX_QUERIES => {
            for &(name, record) in kernels {
                let k = 2 * p.names.len() as u32;
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some(name),
                    timestamp_writes: Some(wgpu::ComputePassTimestampWrites {
                        query_set: &p.set,
                        beginning_of_pass_write_index: Some(k),
                        end_of_pass_write_index: Some(k + 1),
                    }),
                });
                record(&mut pass);
                p.names.push(name);
            }
        }
        _ => {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(label),
                timestamp_writes: None,
            });
            for &(_, record) in kernels {
                record(&mut pass);
            }
        }
    }
}
