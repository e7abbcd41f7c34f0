// The image display, in two passes. `fs` tonemaps: linear float pixels in, display colours
// out, into an 8-bit texture of the image's own resolution, run only when the pixels, the
// exposure, the curve or the view mode change. `fs_blit` draws that texture into the window
// every frame: one opaque full-view triangle whose fragments find their image pixel from the
// view transform, so zoom and pan cost nothing but uniforms, and a frame costs a texel read
// per screen pixel instead of the tonemap's (on llvmpipe every fragment is CPU time).
// `display.rs` mirrors `tonemap` on the CPU for exported screenshots; change both together (a
// test compares them).
//
// The view's mode and curves are pipeline constants, not uniforms: llvmpipe runs a shader's
// branches with lane masks, so every branch costs every pixel, and a uniform-driven shader paid
// for all views at once (about 25 ms of CPU a frame at 1280×800). With constants, the shader
// compiler drops the branches a pipeline cannot take; `display.rs` keeps one pipeline per view.

// 0 single image, 1 split (B right of the divider), 2 difference.
override MODE: u32 = 0u;
override FALSE_COLOUR: bool = false;
override SRGB_CURVE: bool = true;
// The target encodes sRGB itself, so the shader must output linear values.
override TARGET_SRGB: bool = false;

struct Params {
    // Target pixel of the image's top-left corner, and target pixels per image pixel (for
    // the tonemap pass the target is the cached texture: origin 0, its size over the image's).
    origin: vec2<f32>,
    texel: vec2<f32>,
    // The image's size in pixels (a preview texture may be smaller: it is stretched over it).
    image_size: vec2<f32>,
    // 2^exposure.
    scale: f32,
    // Image x where side B starts in the split view.
    divider: f32,
    // Encoded as the target wants it (the blit writes it as it is).
    background: vec4<f32>,
};

@group(0) @binding(0) var<uniform> u: Params;
@group(0) @binding(1) var tex_a: texture_2d<f32>;
@group(0) @binding(2) var tex_b: texture_2d<f32>;
// The blit's bind group: the tonemapped image.
@group(0) @binding(3) var tonemapped: texture_2d<f32>;

@vertex
fn vs(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    // A triangle that covers the viewport (the callback's rect).
    let x = f32((i << 1u) & 2u) * 2.0 - 1.0;
    let y = f32(i & 2u) * 2.0 - 1.0;
    return vec4<f32>(x, y, 0.0, 1.0);
}

fn fetch(t: texture_2d<f32>, p: vec2<f32>) -> vec3<f32> {
    let d = vec2<i32>(textureDimensions(t));
    let c = vec2<i32>(floor(p * vec2<f32>(d) / u.image_size));
    return textureLoad(t, clamp(c, vec2<i32>(0), d - vec2<i32>(1)), 0).rgb;
}

fn luminance(c: vec3<f32>) -> f32 {
    return dot(c, vec3<f32>(0.2126, 0.7152, 0.0722));
}

fn srgb(v: vec3<f32>) -> vec3<f32> {
    let lo = v * 12.92;
    let hi = 1.055 * pow(v, vec3<f32>(1.0 / 2.4)) - 0.055;
    return select(hi, lo, v <= vec3<f32>(0.0031308));
}

fn srgb_to_linear(v: vec3<f32>) -> vec3<f32> {
    let lo = v / 12.92;
    let hi = pow((v + 0.055) / 1.055, vec3<f32>(2.4));
    return select(hi, lo, v <= vec3<f32>(0.04045));
}

// Polynomial fit of the Turbo colour map (Mikhailov 2019), t in [0, 1].
fn turbo(t: f32) -> vec3<f32> {
    let x = clamp(t, 0.0, 1.0);
    let v4 = vec4<f32>(1.0, x, x * x, x * x * x);
    let v2 = v4.zw * v4.z;
    return clamp(vec3<f32>(
        dot(v4, vec4<f32>(0.13572138, 4.61539260, -42.66032258, 132.13108234)) + dot(v2, vec2<f32>(-152.94239396, 59.28637943)),
        dot(v4, vec4<f32>(0.09140261, 2.19418839, 4.84296658, -14.18503333)) + dot(v2, vec2<f32>(4.27729857, 2.82956604)),
        dot(v4, vec4<f32>(0.10667330, 12.64194608, -60.58204836, 110.36276771)) + dot(v2, vec2<f32>(-89.90310912, 27.34824973)),
    ), vec3<f32>(0.0), vec3<f32>(1.0));
}

// Linear radiance to an encoded display colour in [0, 1].
fn tonemap(c: vec3<f32>) -> vec3<f32> {
    let v = max(c * u.scale, vec3<f32>(0.0));
    if FALSE_COLOUR {
        // log2 luminance from −10 to +2 stops around white.
        return turbo((log2(max(luminance(v), 1e-12)) + 10.0) / 12.0);
    }
    let v1 = clamp(v, vec3<f32>(0.0), vec3<f32>(1.0));
    if SRGB_CURVE {
        return srgb(v1);
    }
    return v1;
}

// The tonemap pass, into the cached texture. Outside the image (never, for this pass) it
// writes the background.
@fragment
fn fs(@builtin(position) pos: vec4<f32>) -> @location(0) vec4<f32> {
    let p = (pos.xy - u.origin) / u.texel;
    var out = u.background.rgb;
    if p.x >= 0.0 && p.y >= 0.0 && p.x < u.image_size.x && p.y < u.image_size.y {
        let a = fetch(tex_a, p);
        if MODE == 2u {
            let s = (luminance(a) - luminance(fetch(tex_b, p))) * u.scale;
            let d = clamp(vec3<f32>(max(s, 0.0), 0.0, max(-s, 0.0)), vec3<f32>(0.0), vec3<f32>(1.0));
            out = srgb(d);
        } else if MODE == 1u && p.x >= u.divider {
            out = tonemap(fetch(tex_b, p));
        } else {
            out = tonemap(a);
        }
    }
    if TARGET_SRGB {
        out = srgb_to_linear(out);
    }
    return vec4<f32>(out, 1.0);
}

// The window's pass: the cached texture where the image is, the background elsewhere. The
// cached texture is encoded as the target is (an sRGB target gets an sRGB texture), so this
// only copies.
@fragment
fn fs_blit(@builtin(position) pos: vec4<f32>) -> @location(0) vec4<f32> {
    let p = (pos.xy - u.origin) / u.texel;
    if p.x >= 0.0 && p.y >= 0.0 && p.x < u.image_size.x && p.y < u.image_size.y {
        return vec4<f32>(fetch(tonemapped, p), 1.0);
    }
    return vec4<f32>(u.background.rgb, 1.0);
}
