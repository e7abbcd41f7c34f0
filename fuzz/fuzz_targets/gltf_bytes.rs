//! Raw bytes as a glTF or GLB file: a scene or an error, never a panic, a hang or an
//! allocation beyond what the limits allow.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = bidirlab::scene::load_from_slice_with("fuzz.gltf", data, &bidirlab_fuzz::options());
});
