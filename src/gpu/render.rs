//! Stage `render` (`shaders/render.wgsl`): spheres to an RGBA8 picture, headless, with a wgpu render pipeline (one
//! instanced draw of camera-facing squares, depth-tested). CPU twin: `cpu::render::render_cpu`.
use super::layout::GpuCamera;
use super::{GpuContext, GpuError};
use crate::engine::picture::{BACKGROUND, Camera, Frame, Sphere};
use glam::{DMat4, DVec3, DVec4, Mat4, Vec4};
use wgpu::util::DeviceExt;

const COLOUR: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// Projection times view (glam: column-major, right-handed, depth in [0, 1]), with the camera target at the
/// origin, computed in f64 and rounded once.
fn view_proj(camera: &Camera, spheres: &[Sphere]) -> Mat4 {
    let (right, up, forward) = camera.basis();
    // Near and far planes bracket every sphere.
    let (mut near, mut far) = (f64::INFINITY, 0.0f64);
    for s in spheres {
        let z = (s.centre - camera.eye).dot(&forward);
        near = near.min(z - s.radius);
        far = far.max(z + s.radius);
    }
    far = (far * 1.01).max(1e-9);
    near = near.max(far * 1e-6);
    // The view from the camera's own basis (which has an answer where `up` lies along the view direction).
    let (r, u, f, e) = (
        dvec3(right),
        dvec3(up),
        dvec3(forward),
        dvec3(camera.eye - camera.target),
    );
    let view = DMat4::from_cols(
        DVec4::new(r.x, u.x, -f.x, 0.0),
        DVec4::new(r.y, u.y, -f.y, 0.0),
        DVec4::new(r.z, u.z, -f.z, 0.0),
        DVec4::new(-r.dot(e), -u.dot(e), f.dot(e), 1.0),
    );
    let aspect = camera.width as f64 / camera.height as f64;
    // WebGPU's clip space: depth in [0, 1], y up (as DirectX's).
    let proj =
        glam::dcamera::rh::proj::directx::perspective(camera.fov.to_radians(), aspect, near, far);
    (proj * view).as_mat4()
}

fn dvec3(v: crate::Vec3) -> DVec3 {
    DVec3::new(v.x, v.y, v.z)
}

fn v4(v: crate::Vec3) -> Vec4 {
    dvec3(v).as_vec3().extend(0.0)
}

/// Draw the spheres as the camera sees them.
pub fn render(ctx: &GpuContext, spheres: &[Sphere], camera: &Camera) -> Result<Frame, GpuError> {
    let device = &ctx.device;
    let (w, h) = (camera.width, camera.height);
    let max = ctx.limits.max_texture_dimension_2d;
    if w == 0 || h == 0 || w > max || h > max {
        return Err(GpuError::TooLarge {
            what: "picture".into(),
            needed: w.max(h) as u64,
            fits: max as u64,
            limit: "max_texture_dimension_2d pixels per side".into(),
        });
    }
    let (right, up, _) = camera.basis();
    let uniform = GpuCamera {
        view_proj: view_proj(camera, spheres),
        eye: v4(camera.eye - camera.target),
        right: v4(right),
        up: v4(up),
        light: v4(camera.light()),
    };
    let instances: Vec<[f32; 8]> = spheres
        .iter()
        .map(|s| {
            let c = s.centre - camera.target;
            [
                c.x as f32,
                c.y as f32,
                c.z as f32,
                s.radius as f32,
                s.colour[0] as f32,
                s.colour[1] as f32,
                s.colour[2] as f32,
                1.0,
            ]
        })
        .collect();
    let camera_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("render camera"),
        contents: bytemuck::bytes_of(&uniform),
        usage: wgpu::BufferUsages::UNIFORM,
    });
    let instance_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("render spheres"),
        contents: if instances.is_empty() {
            &[0u8; 32]
        } else {
            bytemuck::cast_slice(&instances)
        },
        usage: wgpu::BufferUsages::VERTEX,
    });
    let source = super::shader::source("render").map_err(GpuError::Shader)?;
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("render"),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let bind_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("render"),
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }],
    });
    let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("render"),
        layout: &bind_layout,
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: camera_buf.as_entire_binding(),
        }],
    });
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("render"),
        bind_group_layouts: &[Some(&bind_layout)],
        immediate_size: 0,
    });
    let attributes = [
        wgpu::VertexAttribute {
            format: wgpu::VertexFormat::Float32x4,
            offset: 0,
            shader_location: 0,
        },
        wgpu::VertexAttribute {
            format: wgpu::VertexFormat::Float32x4,
            offset: 16,
            shader_location: 1,
        },
    ];
    let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("render"),
        layout: Some(&layout),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vertex"),
            compilation_options: Default::default(),
            buffers: &[Some(wgpu::VertexBufferLayout {
                array_stride: 32,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: &attributes,
            })],
        },
        primitive: wgpu::PrimitiveState::default(),
        depth_stencil: Some(wgpu::DepthStencilState {
            format: DEPTH,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: wgpu::MultisampleState::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some("fragment"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: COLOUR,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    });
    let size = wgpu::Extent3d {
        width: w,
        height: h,
        depth_or_array_layers: 1,
    };
    let texture = |label, format, usage| {
        device.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage,
            view_formats: &[],
        })
    };
    let colour = texture(
        "render colour",
        COLOUR,
        wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
    );
    let depth = texture(
        "render depth",
        DEPTH,
        wgpu::TextureUsages::RENDER_ATTACHMENT,
    );
    let colour_view = colour.create_view(&Default::default());
    let depth_view = depth.create_view(&Default::default());
    let row =
        (4 * w).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    let staging = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("render readback"),
        size: row as u64 * h as u64,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
        label: Some("render"),
    });
    {
        let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("render"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &colour_view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color {
                        r: BACKGROUND[0],
                        g: BACKGROUND[1],
                        b: BACKGROUND[2],
                        a: 1.0,
                    }),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &depth_view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        if !spheres.is_empty() {
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &group, &[]);
            pass.set_vertex_buffer(0, instance_buf.slice(..));
            pass.draw(0..6, 0..spheres.len() as u32);
        }
    }
    enc.copy_texture_to_buffer(
        wgpu::TexelCopyTextureInfo {
            texture: &colour,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        wgpu::TexelCopyBufferInfo {
            buffer: &staging,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(row),
                rows_per_image: Some(h),
            },
        },
        size,
    );
    ctx.queue.submit([enc.finish()]);
    let (tx, rx) = std::sync::mpsc::channel();
    staging.map_async(wgpu::MapMode::Read, .., move |r| {
        let _ = tx.send(r);
    });
    device
        .poll(wgpu::PollType::wait_indefinitely())
        .map_err(|e| GpuError::Readback(e.to_string()))?;
    rx.recv()
        .map_err(|e| GpuError::Readback(e.to_string()))?
        .map_err(|e| GpuError::Readback(e.to_string()))?;
    if let Some(e) = ctx.take_error() {
        return Err(GpuError::Validation(e));
    }
    let view = staging
        .get_mapped_range(..)
        .map_err(|e| GpuError::Readback(e.to_string()))?;
    let mut rgba = Vec::with_capacity(4 * w as usize * h as usize);
    for y in 0..h as usize {
        let start = y * row as usize;
        rgba.extend_from_slice(&view[start..start + 4 * w as usize]);
    }
    drop(view);
    staging.unmap();
    Ok(Frame {
        width: w,
        height: h,
        rgba,
    })
}
