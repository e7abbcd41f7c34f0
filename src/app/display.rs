//! The live display: linear float pixels uploaded to a wgpu texture with `queue.write_texture`
//! (only when a new snapshot arrives), tonemapped on the GPU into an 8-bit texture of the
//! image's resolution (only when the pixels, exposure, curve, false colour or view mode
//! change), and that texture drawn into the window by an opaque paint callback. Measured on
//! llvmpipe, this is about three times cheaper per frame than an egui `TextureHandle` at
//! 1024² (no 8-bit conversion on the CPU, no blending), and it keeps exposure, the sRGB curve,
//! false colour, the split and the difference as uniforms: changing them costs no upload.
//! Caching the tonemapped image leaves a frame that shows nothing new one texel read per
//! screen pixel; the tonemap (an sRGB pow per channel) runs once per new image.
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

/// The sRGB curve's inverse, as the shader's `srgb_to_linear`.
fn srgb_to_linear(v: f32) -> f32 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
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
#[derive(Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
struct Uniforms {
    origin: [f32; 2],
    texel: [f32; 2],
    image_size: [f32; 2],
    scale: f32,
    divider: f32,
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

/// The tonemapped image and what it was made from: while that is unchanged, frames only draw
/// it.
struct Cache {
    view: wgpu::TextureView,
    size: (u32, u32),
    made_from: Option<CacheKey>,
}

#[derive(Clone, Copy, PartialEq)]
struct CacheKey {
    a: u64,
    b: Option<u64>,
    variant: Variant,
    uniforms: Uniforms,
}

/// The GPU side, kept in egui-wgpu's callback resources.
pub struct DisplayGpu {
    shader: wgpu::ShaderModule,
    pipeline_layout: wgpu::PipelineLayout,
    /// The tonemap pipelines' target: the cached texture, sRGB-encoded when the window's is.
    cache_format: wgpu::TextureFormat,
    pipelines: HashMap<Variant, wgpu::RenderPipeline>,
    layout: wgpu::BindGroupLayout,
    uniforms: wgpu::Buffer,
    slots: [Slot; 2],
    bind_group: wgpu::BindGroup,
    cache: Cache,
    blit_pipeline: wgpu::RenderPipeline,
    blit_layout: wgpu::BindGroupLayout,
    blit_uniforms: wgpu::Buffer,
    blit_bind_group: wgpu::BindGroup,
    target_srgb: bool,
    pub work: Work,
}

/// What the display has done so far, for tests and the benchmark.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Work {
    /// Bytes written by `write_texture`.
    pub uploaded_bytes: u64,
    /// Tonemap passes into the cached texture (a new image or new display settings).
    pub tonemap_passes: u64,
    /// Frames drawn from the cached texture.
    pub frames: u64,
}

fn make_cache(device: &wgpu::Device, format: wgpu::TextureFormat, w: u32, h: u32) -> Cache {
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("bidirlab tonemapped"),
        size: wgpu::Extent3d {
            width: w.max(1),
            height: h.max(1),
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::RENDER_ATTACHMENT,
        view_formats: &[],
    });
    Cache {
        view: texture.create_view(&wgpu::TextureViewDescriptor::default()),
        size: (w.max(1), h.max(1)),
        made_from: None,
    }
}

fn uniform_buffer(device: &wgpu::Device) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("bidirlab display"),
        size: std::mem::size_of::<Uniforms>() as u64,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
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

/// An opaque full-view triangle pipeline with fragment entry point `fs` of `shader`.
fn render_pipeline(
    device: &wgpu::Device,
    shader: &wgpu::ShaderModule,
    layout: &wgpu::PipelineLayout,
    format: wgpu::TextureFormat,
    fs: &str,
    constants: &[(&str, f64)],
) -> wgpu::RenderPipeline {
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
            entry_point: Some(fs),
            // Opaque: blending the whole view would cost llvmpipe a read per pixel.
            targets: &[Some(wgpu::ColorTargetState {
                format,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })],
            compilation_options: wgpu::PipelineCompilationOptions {
                constants,
                ..Default::default()
            },
        }),
        primitive: wgpu::PrimitiveState::default(),
        depth_stencil: None,
        multisample: wgpu::MultisampleState::default(),
        multiview_mask: None,
        cache: None,
    })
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
        let uniforms = uniform_buffer(device);
        let slots = [make_slot(device, 1, 1), make_slot(device, 1, 1)];
        let bind_group = Self::bind(device, &layout, &uniforms, &slots);
        let target_srgb = render_state.target_format.is_srgb();
        let cache_format = if target_srgb {
            wgpu::TextureFormat::Rgba8UnormSrgb
        } else {
            wgpu::TextureFormat::Rgba8Unorm
        };
        let cache = make_cache(device, cache_format, 1, 1);
        let blit_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("bidirlab display blit"),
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
                texture_entry(3),
            ],
        });
        let blit_pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("bidirlab display blit"),
            bind_group_layouts: &[Some(&blit_layout)],
            immediate_size: 0,
        });
        let blit_pipeline = render_pipeline(
            device,
            &shader,
            &blit_pipeline_layout,
            render_state.target_format,
            "fs_blit",
            &[],
        );
        let blit_uniforms = uniform_buffer(device);
        let blit_bind_group = Self::bind_blit(device, &blit_layout, &blit_uniforms, &cache);
        let mut gpu = DisplayGpu {
            shader,
            pipeline_layout,
            cache_format,
            pipelines: HashMap::new(),
            layout,
            uniforms,
            slots,
            bind_group,
            cache,
            blit_pipeline,
            blit_layout,
            blit_uniforms,
            blit_bind_group,
            target_srgb,
            work: Work::default(),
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

    /// The tonemap pipeline of view `v`, built the first time it is shown.
    fn pipeline_for(&mut self, device: &wgpu::Device, v: Variant) -> &wgpu::RenderPipeline {
        let (shader, layout, format, target_srgb) = (
            &self.shader,
            &self.pipeline_layout,
            self.cache_format,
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
            render_pipeline(device, shader, layout, format, "fs", &constants)
        })
    }

    fn bind_blit(
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        uniforms: &wgpu::Buffer,
        cache: &Cache,
    ) -> wgpu::BindGroup {
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("bidirlab display blit"),
            layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: uniforms.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: wgpu::BindingResource::TextureView(&cache.view),
                },
            ],
        })
    }

    /// Tonemaps the images into the cached texture unless it already holds this.
    #[allow(clippy::too_many_arguments)]
    fn tonemap_into_cache(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        a: &GpuImage,
        b: Option<&GpuImage>,
        image_size: (u32, u32),
        t: &Tonemap,
    ) {
        let variant = Variant::of(t, true);
        // One texel per texel of A when it is shown alone (a preview stays small); the full
        // size when two images are combined.
        let size = match variant.mode {
            Mode::Single => (a.width, a.height),
            _ => (image_size.0.max(1), image_size.1.max(1)),
        };
        let uniforms = Uniforms {
            origin: [0.0, 0.0],
            texel: [
                size.0 as f32 / image_size.0.max(1) as f32,
                size.1 as f32 / image_size.1.max(1) as f32,
            ],
            image_size: [image_size.0 as f32, image_size.1 as f32],
            scale: t.exposure.exp2(),
            divider: t.divider,
            background: [0.0, 0.0, 0.0, 1.0],
        };
        let key = CacheKey {
            a: a.seq,
            b: b.map(|b| b.seq),
            variant,
            uniforms,
        };
        if self.cache.size != size {
            self.cache = make_cache(device, self.cache_format, size.0, size.1);
            self.blit_bind_group =
                Self::bind_blit(device, &self.blit_layout, &self.blit_uniforms, &self.cache);
        }
        if self.cache.made_from == Some(key) {
            return;
        }
        self.cache.made_from = Some(key);
        self.work.tonemap_passes += 1;
        queue.write_buffer(&self.uniforms, 0, bytemuck::bytes_of(&uniforms));
        self.pipeline_for(device, variant);
        let Some(pipeline) = self.pipelines.get(&variant) else {
            return;
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("bidirlab tonemap"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &self.cache.view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    // Every texel is written.
                    load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: None,
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.draw(0..3, 0..1);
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
        self.work.uploaded_bytes += bytes.len() as u64;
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
        encoder: &mut wgpu::CommandEncoder,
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
            gpu.cache.made_from = None;
        }
        if let Some(a) = &self.a {
            let b = self
                .b
                .as_deref()
                .filter(|_| self.tonemap.mode != Mode::Single);
            gpu.tonemap_into_cache(device, queue, encoder, a, b, self.image_size, &self.tonemap);
        }
        let ppp = screen.pixels_per_point;
        let texel = self.image_rect.width() * ppp / self.image_size.0.max(1) as f32;
        let background = if gpu.target_srgb {
            BACKGROUND.map(srgb_to_linear)
        } else {
            BACKGROUND
        };
        let u = Uniforms {
            origin: [self.image_rect.min.x * ppp, self.image_rect.min.y * ppp],
            texel: [texel, texel],
            // Nothing rendered yet: the whole view is background.
            image_size: match self.a {
                Some(_) => [self.image_size.0 as f32, self.image_size.1 as f32],
                None => [0.0, 0.0],
            },
            scale: 1.0,
            divider: 0.0,
            background: [background[0], background[1], background[2], 1.0],
        };
        queue.write_buffer(&gpu.blit_uniforms, 0, bytemuck::bytes_of(&u));
        gpu.work.frames += 1;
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
        pass.set_pipeline(&gpu.blit_pipeline);
        pass.set_bind_group(0, &gpu.blit_bind_group, &[]);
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
