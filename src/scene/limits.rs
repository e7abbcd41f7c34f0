//! What a scene file may make bidirlab allocate: every count and size a file states is checked
//! against these limits before anything of that size is allocated or read, so a small hostile
//! file (a PNG whose header claims 65535 × 65535 pixels, an accessor of ten billion elements,
//! a million nodes) fails at once with an error naming the field and the limit instead of
//! exhausting the machine. The defaults are far above the built-in and real-world scenes; the
//! `render`, `info` and `converge` commands override each with the flag named in its error.

/// The limits on what a scene (or a reference image) may ask for. [`LoadLimits::default`]
/// holds the stated defaults, in this one place.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LoadLimits {
    /// Bytes of any one buffer's `byteLength`, and of any one file read: the scene file, an
    /// external buffer or image file, a reference image. `--max-buffer-bytes`.
    pub max_buffer_bytes: u64,
    /// Elements of one accessor. A sparse accessor without a buffer view is `count` zeros that
    /// no buffer bounds, so this limit is what bounds it. `--max-accessor-count`.
    pub max_accessor_count: u64,
    /// Width and height of one image, read from its header before it is decoded.
    /// `--max-image-size`.
    pub max_image_size: u32,
    /// Texels of all a scene's textures together (an image used by two textures, or as sRGB
    /// and linear, counts twice: each is decoded into its own texture), or of one reference
    /// image. A texel takes 16 bytes once decoded. `--max-image-pixels`.
    pub max_image_pixels: u64,
    /// Triangles of the whole scene, counted from each primitive's accessor counts before its
    /// indices are read (a mesh instanced by many nodes counts once per node). Loading takes
    /// about 450 bytes a triangle at its peak (measured: 1 M triangles, 463 MB), so the
    /// default allows about 7 GB. `--max-triangles`.
    pub max_triangles: u64,
    /// Nodes in the file. `--max-nodes`.
    pub max_nodes: u64,
    /// Levels of the node hierarchy below a scene's root nodes. `--max-node-depth`.
    pub max_node_depth: u64,
}

impl Default for LoadLimits {
    fn default() -> Self {
        LoadLimits {
            max_buffer_bytes: 2 << 30,
            max_accessor_count: 1 << 24,
            max_image_size: 16384,
            max_image_pixels: 1 << 27,
            max_triangles: 1 << 24,
            max_nodes: 1 << 20,
            max_node_depth: 1024,
        }
    }
}

impl LoadLimits {
    /// Checks an image's header dimensions against the size and pixel limits; `used` is the
    /// texels already taken by earlier textures. `what` names the image ("image 3").
    pub fn check_image(&self, what: &str, (w, h): (u32, u32), used: u64) -> Result<(), String> {
        if w > self.max_image_size || h > self.max_image_size {
            return Err(format!(
                "{what} is {w} × {h} pixels, over the limit of {m} × {m} (--max-image-size)",
                m = self.max_image_size
            ));
        }
        let total = used + w as u64 * h as u64;
        if total > self.max_image_pixels {
            let with = if used > 0 {
                format!(" which with the textures before it makes {total}")
            } else {
                String::new()
            };
            return Err(format!(
                "{what} is {w} × {h} pixels{with}, over the limit of {} pixels (--max-image-pixels)",
                self.max_image_pixels
            ));
        }
        Ok(())
    }

    /// Checks the size of a file or buffer before it is read or allocated.
    pub fn check_bytes(&self, what: &str, bytes: u64) -> Result<(), String> {
        if bytes > self.max_buffer_bytes {
            return Err(format!(
                "{what} is {bytes} bytes, over the limit of {} bytes (--max-buffer-bytes)",
                self.max_buffer_bytes
            ));
        }
        Ok(())
    }
}
