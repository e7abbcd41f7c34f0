//! Raw bytes as a reference image (EXR, PNG or JPEG, told by its first bytes): an image or an
//! error within the fuzzing limits.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let limits = bidirlab_fuzz::options().limits;
    let _ = bidirlab::image_io::read_image_bytes(std::path::Path::new("fuzz.exr"), data, &limits);
});
