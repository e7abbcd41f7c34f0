//! Structure-aware glTF fuzzing: the input chooses a built-in scene and a list of edits to its
//! JSON (see `bidirlab_fuzz::mutate`), so counts, offsets, indices, strides, URIs and
//! extension values take hostile values while the rest of the file stays valid enough to
//! reach the loader's deeper checks, which random bytes rarely get past the JSON parser to.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let json = bidirlab_fuzz::mutate(data);
    let _ = bidirlab::scene::load_from_slice_with("fuzz.gltf", &json, &bidirlab_fuzz::options());
});
