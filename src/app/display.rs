//! The live display: linear float pixels uploaded to a wgpu texture with `queue.write_texture`
//! (only when a new snapshot arrives) and tonemapped in a WGSL paint callback. Measured on
//! llvmpipe, this is about three times cheaper per frame than an egui `TextureHandle` at
//! 1024² (no 8-bit conversion on the CPU, no blending), and it keeps exposure, the sRGB curve,
//! false colour, the split and the difference as uniforms: changing them costs no upload.
//!
//! The view's mode, false colour and sRGB curve select one of a few pipelines (WGSL pipeline
//! constants, built on first use): see `display.wgsl` for why they are not uniforms.
//!
//! [`tonemap`] mirrors the shader on the CPU so an exported screenshot is the picture shown.

use eframe::egui;
use eframe::egui_wgpu::{self, wgpu};
use std::collections::HashMap;
use std::sync::Arc;

/// Linear RGBA float pixels, row-major, y down, as the texture takes them.
#[derive(Clone, Debug, PartialEq)]
pub struct GpuImage {
    /// Increases with every image the feed makes: what the GPU copy is checked against.
    pub seq: u64,
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<[f32; 4]>,
}

impl GpuImage {
    pub fn get(&self, x: u32, y: u32) -> [f32; 4] {
        self.pixels[(y.min(self.height - 1) * self.width + x.min(self.width - 1)) as usize]
    }

    /// The pixel covering image position (x, y) of a `size` image: a preview is stretched
    /// over the full size exactly as the shader's `fetch` does.
    pub fn fetch(&self, x: u32, y: u32, size: (u32, u32)) -> [f32; 4] {
        let tx = ((x as f64 + 0.5) * self.width as f64 / size.0 as f64) as u32;
        let ty = ((y as f64 + 0.5) * self.height as f64 / size.1 as f64) as u32;
        self.get(tx, ty)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Mode {
    Single,
    Split,
    Difference,
}

/// What the shader needs besides the pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tonemap {
    pub exposure: f32,
    pub srgb: bool,
    pub false_colour: bool,
    pub mode: Mode,
    /// Image x (pixels) where B starts in the split view.
    pub divider: f32,
}

pub const BACKGROUND: [f32; 3] = [0.11, 0.11, 0.12];

/// The CPU twin of `display.wgsl`'s colour path, for one image position: 8-bit display colour.
pub fn tonemap(t: &Tonemap, x: f32, a: [f32; 4], b: [f32; 4]) -> [u8; 4] {
    let scale = t.exposure.exp2();
    let lum = |c: [f32; 4]| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
    let srgb = |v: f32| crate::image_io::linear_to_srgb(v.clamp(0.0, 1.0));
    let out: [f32; 3] = match t.mode {
        Mode::Difference => {
            let s = (lum(a) - lum(b)) * scale;
            [srgb(s.max(0.0)), 0.0, srgb((-s).max(0.0))]
        }
        _ => {
            let c = if t.mode == Mode::Split && x >= t.divider {
                b
            } else {
                a
            };
            let v = [c[0] * scale, c[1] * scale, c[2] * scale].map(|v| {
                if v.is_finite() {
                    v.max(0.0)
                } else {
                    0.0
                }
            });
            if t.false_colour {
                turbo((lum([v[0], v[1], v[2], 0.0]).max(1e-12).log2() + 10.0) / 12.0)
            } else if t.srgb {
                v.map(srgb)
            } else {
                v.map(|v| v.clamp(0.0, 1.0))
            }
        }
    };
    let q = |v: f32| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
    [q(out[0]), q(out[1]), q(out[2]), 255]
}

/// The Turbo colour map's polynomial fit, as in the shader.
// The constants are the published fit, digit for digit the shader's.
#[allow(clippy::excessive_precision)]
pub fn turbo(t: f32) -> [f32; 3] {
    let x = t.clamp(0.0, 1.0);
    let v = [1.0, x, x * x, x * x * x, x * x * x * x, x * x * x * x * x];
    let dot = |k: [f32; 6]| (0..6).map(|i| v[i] * k[i]).sum::<f32>().clamp(0.0, 1.0);
    [
        dot([
            0.13572138,
            4.6153926,
            -42.66032258,
            132.13108234,
            -152.94239396,
            59.28637943,
        ]),
        dot([
            0.09140261,
            2.19418839,
            4.84296658,
            -14.18503333,
            4.27729857,
            2.82956604,
        ]),
        dot([
            0.1066733,
            12.64194608,
            -60.58204836,
            110.36276771,
            -89.90310912,
            27.34824973,
        ]),
    ]
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Uniforms {
    origin: [f32; 2],
    texel: f32,
    scale: f32,
    image_size: [f32; 2],
    divider: f32,
    _pad: u32,
    background: [f32; 4],
}

/// The pipeline constants of one view (see `display.wgsl`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct Variant {
    mode: Mode,
    false_colour: bool,
    srgb: bool,
}

impl Variant {
    /// The view of `t`; without an image, the plain single view (it shows the background).
    fn of(t: &Tonemap, has_image: bool) -> Self {
        Variant {
            mode: if has_image { t.mode } else { Mode::Single },
            false_colour: t.false_colour,
            srgb: t.srgb,
        }
    }
}

struct Slot {
    texture: wgpu::Texture,
    view: wgpu::TextureView,
    size: (u32, u32),
    seq: u64,
}

/// The GPU side, kept in egui-wgpu's callback resources.
pub struct DisplayGpu {
    shader: wgpu::ShaderModule,
    pipeline_layout: wgpu::PipelineLayout,
    target_format: wgpu::TextureFormat,
    pipelines: HashMap<Variant, wgpu::RenderPipeline>,
    layout: wgpu::BindGroupLayout,
    uniforms: wgpu::Buffer,
    slots: [Slot; 2],
    bind_group: wgpu::BindGroup,
    target_srgb: bool,
    /// Bytes written by `write_texture`, for the benchmark.
    pub uploaded_bytes: u64,
}

fn make_slot(device: &wgpu::Device, w: u32, h: u32) -> Slot {
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("bidirlab image"),
        size: wgpu::Extent3d {
            width: w.max(1),
            height: h.max(1),
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: wgpu::TextureFormat::Rgba32Float,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
    Slot {
        texture,
        view,
        size: (w.max(1), h.max(1)),
        seq: u64::MAX,
    }
}

impl DisplayGpu {
    /// Builds the pipeline for the window's target format and registers it with egui-wgpu.
    pub fn install(render_state: &egui_wgpu::RenderState) {
        let device = &render_state.device;
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("bidirlab display"),
            source: wgpu::ShaderSource::Wgsl(include_str!("display.wgsl").into()),
        });
        let texture_entry = |binding| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Texture {
                sample_type: wgpu::TextureSampleType::Float { filterable: false },
                view_dimension: wgpu::TextureViewDimension::D2,
                multisampled: false,
            },
            count: None,
        };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("bidirlab display"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                texture_entry(1),
                texture_entry(2),
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("bidirlab display"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("bidirlab display"),
            size: std::mem::size_of::<Uniforms>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let slots = [make_slot(device, 1, 1), make_slot(device, 1, 1)];
        let bind_group = Self::bind(device, &layout, &uniforms, &slots);
        let mut gpu = DisplayGpu {
            shader,
            pipeline_layout,
            target_format: render_state.target_format,
            pipelines: HashMap::new(),
            layout,
            uniforms,
            slots,
            bind_group,
            target_srgb: render_state.target_format.is_srgb(),
            uploaded_bytes: 0,
        };
        // The default view, so the first frame does not wait for a shader compile.
        let default_view = Variant {
            mode: Mode::Single,
            false_colour: false,
            srgb: true,
        };
        gpu.pipeline_for(device, default_view);
        render_state.renderer.write().callback_resources.insert(gpu);
    }

    /// The pipeline of view `v`, built the first time it is shown.
    fn pipeline_for(&mut self, device: &wgpu::Device, v: Variant) -> &wgpu::RenderPipeline {
        let (shader, layout, format, target_srgb) = (
            &self.shader,
            &self.pipeline_layout,
            self.target_format,
            self.target_srgb,
        );
        self.pipelines.entry(v).or_insert_with(|| {
            let mode = match v.mode {
                Mode::Single => 0.0,
                Mode::Split => 1.0,
                Mode::Difference => 2.0,
            };
            let flag = |b: bool| if b { 1.0 } else { 0.0 };
            let constants = [
                ("MODE", mode),
                ("FALSE_COLOUR", flag(v.false_colour)),
                ("SRGB_CURVE", flag(v.srgb)),
                ("TARGET_SRGB", flag(target_srgb)),
            ];
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some("bidirlab display"),
                layout: Some(layout),
                vertex: wgpu::VertexState {
                    module: shader,
                    entry_point: Some("vs"),
                    buffers: &[],
                    compilation_options: Default::default(),
                },
                fragment: Some(wgpu::FragmentState {
                    module: shader,
                    entry_point: Some("fs"),
                    // Opaque: blending the whole view would cost llvmpipe a read per pixel.
                    targets: &[Some(wgpu::ColorTargetState {
                        format,
                        blend: None,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                    compilation_options: wgpu::PipelineCompilationOptions {
                        constants: &constants,
                        ..Default::default()
                    },
                }),
                primitive: wgpu::PrimitiveState::default(),
                depth_stencil: None,
                multisample: wgpu::MultisampleState::default(),
                multiview_mask: None,
                cache: None,
            })
        })
    }

    fn bind(
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        uniforms: &wgpu::Buffer,
        slots: &[Slot; 2],
    ) -> wgpu::BindGroup {
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("bidirlab display"),
            layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: uniforms.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&slots[0].view),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::TextureView(&slots[1].view),
                },
            ],
        })
    }

    fn upload(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        slot: usize,
        image: &GpuImage,
    ) -> bool {
        let mut rebound = false;
        if self.slots[slot].size != (image.width, image.height) {
            self.slots[slot] = make_slot(device, image.width, image.height);
            rebound = true;
        }
        let s = &mut self.slots[slot];
        if s.seq == image.seq {
            return rebound;
        }
        s.seq = image.seq;
        let bytes: &[u8] = bytemuck::cast_slice(&image.pixels);
        queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &s.texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            bytes,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(image.width * 16),
                rows_per_image: Some(image.height),
            },
            wgpu::Extent3d {
                width: image.width,
                height: image.height,
                depth_or_array_layers: 1,
            },
        );
        self.uploaded_bytes += bytes.len() as u64;
        rebound
    }
}

/// One frame's display: the image rect on screen (points, may reach past the view), the
/// images and the tonemap.
pub struct DisplayCallback {
    pub image_rect: egui::Rect,
    pub image_size: (u32, u32),
    pub a: Option<Arc<GpuImage>>,
    pub b: Option<Arc<GpuImage>>,
    pub tonemap: Tonemap,
}

impl egui_wgpu::CallbackTrait for DisplayCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        screen: &egui_wgpu::ScreenDescriptor,
        _encoder: &mut wgpu::CommandEncoder,
        resources: &mut egui_wgpu::CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        let Some(gpu) = resources.get_mut::<DisplayGpu>() else {
            return Vec::new();
        };
        let mut rebound = false;
        if let Some(a) = &self.a {
            rebound |= gpu.upload(device, queue, 0, a);
        }
        if let Some(b) = &self.b {
            rebound |= gpu.upload(device, queue, 1, b);
        }
        if rebound {
            gpu.bind_group = DisplayGpu::bind(device, &gpu.layout, &gpu.uniforms, &gpu.slots);
        }
        gpu.pipeline_for(device, Variant::of(&self.tonemap, self.a.is_some()));
        let ppp = screen.pixels_per_point;
        let t = &self.tonemap;
        let u = Uniforms {
            origin: [self.image_rect.min.x * ppp, self.image_rect.min.y * ppp],
            texel: self.image_rect.width() * ppp / self.image_size.0.max(1) as f32,
            scale: t.exposure.exp2(),
            image_size: [self.image_size.0 as f32, self.image_size.1 as f32],
            divider: t.divider,
            _pad: 0,
            background: [BACKGROUND[0], BACKGROUND[1], BACKGROUND[2], 1.0],
        };
        let u = if self.a.is_some() {
            u
        } else {
            // Nothing rendered yet: the whole view is background.
            Uniforms {
                image_size: [0.0, 0.0],
                ..u
            }
        };
        queue.write_buffer(&gpu.uniforms, 0, bytemuck::bytes_of(&u));
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &egui_wgpu::CallbackResources,
    ) {
        let Some(gpu) = resources.get::<DisplayGpu>() else {
            return;
        };
        // Built in `prepare`, which runs first.
        let Some(pipeline) = gpu
            .pipelines
            .get(&Variant::of(&self.tonemap, self.a.is_some()))
        else {
            return;
        };
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, &gpu.bind_group, &[]);
        pass.draw(0..3, 0..1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_tonemap_matches_the_png_mapping() {
        let t = Tonemap {
            exposure: 1.0,
            srgb: true,
            false_colour: false,
            mode: Mode::Single,
            divider: 0.0,
        };
        // As image_io's test: 0.25 × 2 = 0.5 → sRGB 0.735 → 188.
        assert_eq!(
            tonemap(&t, 0.0, [0.25, 0.0, 2.0, 1.0], [0.0; 4]),
            [188, 0, 255, 255]
        );
        let split = Tonemap {
            mode: Mode::Split,
            divider: 10.0,
            ..t
        };
        assert_eq!(
            tonemap(&split, 10.0, [0.0; 4], [0.25, 0.25, 0.25, 1.0])[0],
            188
        );
        let diff = Tonemap {
            mode: Mode::Difference,
            ..t
        };
        let d = tonemap(&diff, 0.0, [0.0; 4], [1.0, 1.0, 1.0, 1.0]);
        assert!(d[0] == 0 && d[2] == 255, "B brighter shows blue: {d:?}");
        assert_eq!(turbo(0.0).map(|v| (v * 100.0).round()), [14.0, 9.0, 11.0]);
    }
}
