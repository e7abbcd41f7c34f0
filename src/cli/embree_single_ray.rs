//! Embree's single-ray queries (`rtcIntersect1`, `rtcOccluded1`), called in-process from a loop
//! over the recorded rays: the rate issue 12's traversal goal names. The library is the Embree
//! 3.13.4 inside Mitsuba 3's Python package (`libembree3.so` beside its modules, found by
//! asking `python3`), loaded at run time with `dlopen`: nothing of Embree is built or shipped
//! here, and nothing links against it. The scene is made the way Mitsuba makes it
//! (`src/render/scene_embree.inl`: build quality high, no scene flags, one triangle geometry
//! per mesh) and every ray is traced the way Mitsuba's scalar `ray_intersect_preliminary` and
//! `ray_test` trace it (tnear 0, tfar the ray's t_max, a fresh intersect context per query).
//!
//! Mitsuba builds Embree with its API inside the C++ namespace `mitsuba` (its
//! `EMBREE_API_NAMESPACE`), so the entry points are looked up by their mangled names; their
//! arguments are pointers, 32-bit enums and integers, passed the same way as by a C call on
//! x86-64 System V. The structs below follow the wheel's `include/embree3` headers
//! (`RTC_MAX_INSTANCE_LEVEL_COUNT` 1, `RTC_MIN_WIDTH` 0).

use bidirlab::tracer::LoggedRay;
use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};

/// `struct RTCIntersectContext` (24 bytes, as Mitsuba asserts).
#[repr(C)]
struct IntersectContext {
    flags: c_uint,
    filter: *const c_void,
    inst_id: [c_uint; 1],
}

/// `struct RTCRay`.
#[repr(C, align(16))]
#[derive(Clone, Copy)]
struct Ray {
    org: [f32; 3],
    tnear: f32,
    dir: [f32; 3],
    time: f32,
    tfar: f32,
    mask: c_uint,
    id: c_uint,
    flags: c_uint,
}

/// `struct RTCHit`.
#[repr(C, align(16))]
#[derive(Clone, Copy)]
struct RayHitPart {
    ng: [f32; 3],
    u: f32,
    v: f32,
    prim_id: c_uint,
    geom_id: c_uint,
    inst_id: [c_uint; 1],
}

/// `struct RTCRayHit`.
#[repr(C, align(16))]
struct RayHit {
    ray: Ray,
    hit: RayHitPart,
}

const INVALID_ID: c_uint = u32::MAX;
const BUILD_QUALITY_HIGH: c_int = 2;
const SCENE_FLAG_NONE: c_int = 0;
const GEOMETRY_TYPE_TRIANGLE: c_int = 0;
const BUFFER_TYPE_INDEX: c_int = 0;
const BUFFER_TYPE_VERTEX: c_int = 1;
const FORMAT_UINT3: c_int = 0x5003;
const FORMAT_FLOAT3: c_int = 0x9003;

type Handle = *mut c_void;

/// The entry points used, by their names in the `mitsuba` namespace.
struct Api {
    new_device: unsafe extern "C" fn(*const c_char) -> Handle,
    release_device: unsafe extern "C" fn(Handle),
    device_error: unsafe extern "C" fn(Handle) -> c_int,
    new_scene: unsafe extern "C" fn(Handle) -> Handle,
    release_scene: unsafe extern "C" fn(Handle),
    set_build_quality: unsafe extern "C" fn(Handle, c_int),
    set_scene_flags: unsafe extern "C" fn(Handle, c_int),
    commit_scene: unsafe extern "C" fn(Handle),
    new_geometry: unsafe extern "C" fn(Handle, c_int) -> Handle,
    new_buffer: unsafe extern "C" fn(Handle, c_int, c_uint, c_int, usize, usize) -> *mut c_void,
    commit_geometry: unsafe extern "C" fn(Handle),
    attach_geometry: unsafe extern "C" fn(Handle, Handle) -> c_uint,
    release_geometry: unsafe extern "C" fn(Handle),
    intersect1: unsafe extern "C" fn(Handle, *mut IntersectContext, *mut RayHit),
    occluded1: unsafe extern "C" fn(Handle, *mut IntersectContext, *mut Ray),
}

/// Looks up `name` in `lib` as a function pointer of type `F`.
///
/// # Safety
/// `F` must be the function's real signature.
unsafe fn symbol<F: Copy>(lib: Handle, name: &str) -> Result<F, String> {
    let c = CString::new(name).map_err(|e| e.to_string())?;
    let p = libc::dlsym(lib, c.as_ptr());
    if p.is_null() {
        return Err(format!("libembree3.so has no symbol {name}"));
    }
    Ok(std::mem::transmute_copy::<*mut c_void, F>(&p))
}

/// Mitsuba's Python package folder, which holds `libembree3.so`.
fn mitsuba_dir() -> Result<String, String> {
    let out = std::process::Command::new("python3")
        .args([
            "-c",
            "import mitsuba, os; print(os.path.dirname(os.path.abspath(mitsuba.__file__)))",
        ])
        .output()
        .map_err(|e| format!("cannot run python3 to find Mitsuba's Embree: {e}"))?;
    if !out.status.success() {
        return Err("python3 cannot import mitsuba (pip install mitsuba numpy)".into());
    }
    Ok(String::from_utf8_lossy(&out.stdout).trim().to_string())
}

impl Api {
    fn load() -> Result<Api, String> {
        let path = format!("{}/libembree3.so", mitsuba_dir()?);
        let c = CString::new(path.clone()).map_err(|e| e.to_string())?;
        // SAFETY: dlopen with a valid C string; the library stays loaded for the process.
        let lib = unsafe { libc::dlopen(c.as_ptr(), libc::RTLD_NOW | libc::RTLD_LOCAL) };
        if lib.is_null() {
            // SAFETY: dlerror returns a C string (or null) describing the last failure.
            let why = unsafe { libc::dlerror() };
            let why = if why.is_null() {
                String::new()
            } else {
                // SAFETY: non-null, NUL-terminated, owned by the loader.
                unsafe { CStr::from_ptr(why) }
                    .to_string_lossy()
                    .into_owned()
            };
            return Err(format!("{path}: cannot load ({why})"));
        }
        // SAFETY: each signature is the one the wheel's headers declare for that name.
        unsafe {
            Ok(Api {
                new_device: symbol(lib, "_ZN7mitsuba12rtcNewDeviceEPKc")?,
                release_device: symbol(lib, "_ZN7mitsuba16rtcReleaseDeviceEPNS_11RTCDeviceTyE")?,
                device_error: symbol(lib, "_ZN7mitsuba17rtcGetDeviceErrorEPNS_11RTCDeviceTyE")?,
                new_scene: symbol(lib, "_ZN7mitsuba11rtcNewSceneEPNS_11RTCDeviceTyE")?,
                release_scene: symbol(lib, "_ZN7mitsuba15rtcReleaseSceneEPNS_10RTCSceneTyE")?,
                set_build_quality: symbol(
                    lib,
                    "_ZN7mitsuba23rtcSetSceneBuildQualityEPNS_10RTCSceneTyENS_15RTCBuildQualityE",
                )?,
                set_scene_flags: symbol(
                    lib,
                    "_ZN7mitsuba16rtcSetSceneFlagsEPNS_10RTCSceneTyENS_13RTCSceneFlagsE",
                )?,
                commit_scene: symbol(lib, "_ZN7mitsuba14rtcCommitSceneEPNS_10RTCSceneTyE")?,
                new_geometry: symbol(
                    lib,
                    "_ZN7mitsuba14rtcNewGeometryEPNS_11RTCDeviceTyENS_15RTCGeometryTypeE",
                )?,
                new_buffer: symbol(
                    lib,
                    "_ZN7mitsuba23rtcSetNewGeometryBufferEPNS_13RTCGeometryTyENS_13RTCBufferTypeEjNS_9RTCFormatEmm",
                )?,
                commit_geometry: symbol(lib, "_ZN7mitsuba17rtcCommitGeometryEPNS_13RTCGeometryTyE")?,
                attach_geometry: symbol(
                    lib,
                    "_ZN7mitsuba17rtcAttachGeometryEPNS_10RTCSceneTyEPNS_13RTCGeometryTyE",
                )?,
                release_geometry: symbol(lib, "_ZN7mitsuba18rtcReleaseGeometryEPNS_13RTCGeometryTyE")?,
                intersect1: symbol(
                    lib,
                    "_ZN7mitsuba13rtcIntersect1EPNS_10RTCSceneTyEPNS_19RTCIntersectContextEPNS_9RTCRayHitE",
                )?,
                occluded1: symbol(
                    lib,
                    "_ZN7mitsuba12rtcOccluded1EPNS_10RTCSceneTyEPNS_19RTCIntersectContextEPNS_6RTCRayE",
                )?,
            })
        }
    }
}

/// An Embree scene of a list of triangles, with Mitsuba's settings.
pub struct EmbreeScene {
    api: Api,
    device: Handle,
    scene: Handle,
}

impl EmbreeScene {
    /// Loads Mitsuba's Embree and builds `triangles` (three corners each, unshared, as the PLY
    /// the packet comparison gives Mitsuba), so Embree's primitive index is our triangle index.
    pub fn new(triangles: &[[glam::Vec3; 3]]) -> Result<Self, String> {
        let api = Api::load()?;
        // SAFETY: the calls follow Embree's API: a device, a scene on it, one geometry whose
        // buffers Embree allocates (and pads) and we fill with exactly the counts we gave.
        unsafe {
            // One build thread: the queries run on the calling thread.
            let device = (api.new_device)(c"threads=1".as_ptr());
            if device.is_null() {
                return Err("Embree: rtcNewDevice failed".into());
            }
            let scene = (api.new_scene)(device);
            (api.set_build_quality)(scene, BUILD_QUALITY_HIGH);
            (api.set_scene_flags)(scene, SCENE_FLAG_NONE);
            let mesh = (api.new_geometry)(device, GEOMETRY_TYPE_TRIANGLE);
            let n = triangles.len();
            let vertices =
                (api.new_buffer)(mesh, BUFFER_TYPE_VERTEX, 0, FORMAT_FLOAT3, 12, 3 * n) as *mut f32;
            let indices =
                (api.new_buffer)(mesh, BUFFER_TYPE_INDEX, 0, FORMAT_UINT3, 12, n) as *mut u32;
            if n > 0 && (vertices.is_null() || indices.is_null()) {
                return Err(format!(
                    "Embree: no geometry buffers (error {})",
                    (api.device_error)(device)
                ));
            }
            for (i, corners) in triangles.iter().enumerate() {
                for (k, p) in corners.iter().enumerate() {
                    let v = 3 * i + k;
                    std::ptr::copy_nonoverlapping(p.to_array().as_ptr(), vertices.add(3 * v), 3);
                    *indices.add(v) = v as u32;
                }
            }
            (api.commit_geometry)(mesh);
            (api.attach_geometry)(scene, mesh);
            (api.release_geometry)(mesh);
            (api.commit_scene)(scene);
            let error = (api.device_error)(device);
            if error != 0 {
                return Err(format!("Embree: error {error} while building the scene"));
            }
            Ok(EmbreeScene { api, device, scene })
        }
    }

    fn ray(r: &LoggedRay) -> Ray {
        Ray {
            org: r.origin.to_array(),
            tnear: 0.0,
            dir: r.dir.to_array(),
            time: 0.0,
            tfar: r.t_max,
            mask: u32::MAX,
            id: 0,
            flags: 0,
        }
    }

    fn context() -> IntersectContext {
        // rtcInitIntersectContext: incoherent, no filter, no instance.
        IntersectContext {
            flags: 0,
            filter: std::ptr::null(),
            inst_id: [INVALID_ID],
        }
    }

    /// The closest hit of `r`: its distance and triangle.
    pub fn closest(&self, r: &LoggedRay) -> Option<(f32, u32)> {
        let mut rh = RayHit {
            ray: Self::ray(r),
            hit: RayHitPart {
                ng: [0.0; 3],
                u: 0.0,
                v: 0.0,
                prim_id: INVALID_ID,
                geom_id: INVALID_ID,
                inst_id: [INVALID_ID],
            },
        };
        let mut context = Self::context();
        // SAFETY: a valid scene, context and ray-hit record.
        unsafe { (self.api.intersect1)(self.scene, &mut context, &mut rh) };
        (rh.hit.geom_id != INVALID_ID).then_some((rh.ray.tfar, rh.hit.prim_id))
    }

    /// Whether something blocks `r` before its t_max (Embree sets tfar to −∞ then).
    pub fn occluded(&self, r: &LoggedRay) -> bool {
        let mut ray = Self::ray(r);
        let mut context = Self::context();
        // SAFETY: a valid scene, context and ray.
        unsafe { (self.api.occluded1)(self.scene, &mut context, &mut ray) };
        ray.tfar < 0.0
    }
}

impl Drop for EmbreeScene {
    fn drop(&mut self) {
        // SAFETY: both were made by this scene's `new` and are released once.
        unsafe {
            (self.api.release_scene)(self.scene);
            (self.api.release_device)(self.device);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    /// The sizes and offset `sizeof` / `offsetof` give for the wheel's headers (24, 48, 80, 48),
    /// so that Embree reads and writes the fields these structs name.
    fn layouts_follow_the_headers() {
        assert_eq!(std::mem::size_of::<IntersectContext>(), 24);
        assert_eq!(std::mem::size_of::<Ray>(), 48);
        assert_eq!(std::mem::size_of::<RayHit>(), 80);
        assert_eq!(std::mem::offset_of!(RayHit, hit), 48);
    }
}
