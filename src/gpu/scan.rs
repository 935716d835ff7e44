//! Stage `scan` (`shaders/scan.wgsl`): exclusive prefix sum of one buffer into another, in blocks of 256 with the
//! block sums scanned level by level in place. CPU twin: `twin`.
use super::GpuError;
use super::kernel::{Slot, Stage};
use super::layout::GpuScanParams;
use wgpu::util::DeviceExt;

/// params, data (the sums), block sums, status, counts (see `shaders/scan.wgsl`).
pub const BINDINGS: [(&str, Slot); 5] = [
    ("sp", Slot::Uniform),
    ("data", Slot::ReadWrite),
    ("block_sums", Slot::ReadWrite),
    ("status", Slot::Read),
    ("counts", Slot::ReadWrite),
];
pub const ENTRIES: [(&str, u32); 2] = [("scan_blocks", 256), ("scan_add", 256)];

pub fn stage(device: &wgpu::Device) -> Result<Stage, GpuError> {
    Stage::new(device, "scan", &BINDINGS, &ENTRIES, &[])
}

struct Level {
    group: wgpu::BindGroup,
    count: u32,
    _params: wgpu::Buffer,
    _sums: wgpu::Buffer,
}

/// The dispatches that scan one buffer of `count` u32 in place.
pub struct ScanPlan {
    levels: Vec<Level>,
}

impl ScanPlan {
    /// The sums of `counts` (left as they are) into `data`, `count` u32 each. `gated`: skipped at the steps that do
    /// not build the lists and while the device is frozen by an overflow (`status`), as the cells' scan of the list
    /// build is.
    pub fn new(
        device: &wgpu::Device,
        stage: &Stage,
        counts: &wgpu::Buffer,
        data: &wgpu::Buffer,
        count: u32,
        status: &wgpu::Buffer,
        gated: bool,
    ) -> ScanPlan {
        let mut levels = Vec::new();
        let mut count = count.max(1);
        let mut sums_of: Option<wgpu::Buffer> = None;
        loop {
            let blocks = count.div_ceil(256);
            let params = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("scan params"),
                contents: bytemuck::bytes_of(&GpuScanParams {
                    count,
                    gated: u32::from(gated),
                    ..Default::default()
                }),
                usage: wgpu::BufferUsages::UNIFORM,
            });
            let sums = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("scan block sums"),
                size: 4 * blocks.max(1) as u64,
                usage: wgpu::BufferUsages::STORAGE,
                mapped_at_creation: false,
            });
            // The first level from `counts` into `data`, a higher one its block sums in place.
            let (from, target) = match &sums_of {
                Some(s) => (s, s),
                None => (counts, data),
            };
            let group = stage.bind(
                device,
                &[
                    ("sp", &params),
                    ("data", target),
                    ("block_sums", &sums),
                    ("status", status),
                    ("counts", from),
                ],
            );
            let next = sums.clone();
            levels.push(Level {
                group,
                count,
                _params: params,
                _sums: sums,
            });
            if blocks <= 1 {
                break;
            }
            sums_of = Some(next);
            count = blocks;
        }
        ScanPlan { levels }
    }

    /// Dispatches per scan: one per level up, one per level back down but the top.
    pub fn dispatches(&self) -> u32 {
        2 * self.levels.len() as u32 - 1
    }

    pub fn encode(&self, stage: &Stage, pass: &mut wgpu::ComputePass<'_>) {
        for l in &self.levels {
            stage.dispatch(pass, "scan_blocks", &l.group, l.count);
        }
        for l in self.levels.iter().rev().skip(1) {
            stage.dispatch(pass, "scan_add", &l.group, l.count);
        }
    }
}

/// CPU twin: exclusive prefix sum.
pub fn twin(data: &[u32]) -> Vec<u32> {
    let mut acc = 0u32;
    data.iter()
        .map(|&v| {
            let out = acc;
            acc = acc.wrapping_add(v);
            out
        })
        .collect()
}
