//! Image sequences: a folder, a glob pattern or a single file of PNG, JPEG, PGM or PPM frames,
//! 8 or 16 bit, grey or colour (converted to grey with Rec. 709 luma weights), in natural
//! order (`frame2` before `frame10`).
//!
//! Natural ordering is a 30-line function here rather than a dependency: the crates that offer
//! it are small and unmaintained, and the rule needed (digit runs compared as numbers, the
//! rest byte-wise, ties broken by the plain string) is short.

use std::cmp::Ordering;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::GrayImage;

/// File extensions read as frames (compared case-insensitively).
pub const IMAGE_EXTENSIONS: [&str; 6] = ["png", "jpg", "jpeg", "pgm", "ppm", "pnm"];

/// An ordered list of frame files. Frames are decoded on demand by [`ImageSequence::load`].
#[derive(Clone, Debug)]
pub struct ImageSequence {
    paths: Vec<PathBuf>,
}

impl ImageSequence {
    /// Opens a folder (its image files), a glob pattern (`dir/frame_*.png`) or a single image
    /// file. An empty result is an [`Error::EmptySequence`]. Every path with an image
    /// extension is a frame: one that is not a regular file (a dangling link, a folder, a
    /// FIFO...) is an [`Error::NotAFile`] naming it, never skipped, and nothing is opened
    /// before its type is known (a FIFO would block the reader).
    pub fn open(spec: impl AsRef<Path>) -> Result<Self> {
        let spec = spec.as_ref();
        let io_err = |source| Error::Io {
            path: spec.to_path_buf(),
            source,
        };
        let mut paths = if spec.is_dir() {
            let mut v = Vec::new();
            for e in std::fs::read_dir(spec).map_err(io_err)? {
                let p = e.map_err(io_err)?.path();
                if has_image_extension(&p) {
                    v.push(p);
                }
            }
            v
        } else if std::fs::symlink_metadata(spec).is_ok() {
            // One file (or a dangling link, a FIFO...: refused below, by name).
            vec![spec.to_path_buf()]
        } else {
            let pattern = spec.to_string_lossy().into_owned();
            let it = glob::glob(&pattern).map_err(|e| Error::BadGlob {
                pattern: pattern.clone(),
                message: e.to_string(),
            })?;
            let mut v = Vec::new();
            for entry in it {
                let p = entry.map_err(|e| Error::Io {
                    path: e.path().to_path_buf(),
                    source: std::io::Error::new(e.error().kind(), e.error().to_string()),
                })?;
                if has_image_extension(&p) {
                    v.push(p);
                }
            }
            if v.is_empty() && !pattern.contains(['*', '?', '[']) {
                return Err(Error::Io {
                    path: spec.to_path_buf(),
                    source: std::io::Error::new(
                        std::io::ErrorKind::NotFound,
                        "no such file or folder",
                    ),
                });
            }
            v
        };
        if paths.is_empty() {
            return Err(Error::EmptySequence {
                path: spec.to_path_buf(),
            });
        }
        paths.sort_by(|a, b| natural_cmp(&a.to_string_lossy(), &b.to_string_lossy()));
        for (index, p) in paths.iter().enumerate() {
            check_frame_file(index, p)?;
        }
        Ok(Self { paths })
    }

    /// From explicit paths, kept in the given order; empty is an error, and so is a path
    /// that is not a regular file (as in [`ImageSequence::open`]).
    pub fn from_paths(paths: Vec<PathBuf>) -> Result<Self> {
        if paths.is_empty() {
            return Err(Error::EmptySequence {
                path: PathBuf::new(),
            });
        }
        for (index, p) in paths.iter().enumerate() {
            check_frame_file(index, p)?;
        }
        Ok(Self { paths })
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.paths.len()
    }

    /// Always false (an empty sequence is refused at construction).
    pub fn is_empty(&self) -> bool {
        self.paths.is_empty()
    }

    /// The frame files, in order.
    pub fn paths(&self) -> &[PathBuf] {
        &self.paths
    }

    /// Each frame's file name (the whole path where it has none), as written in the
    /// observations and labels files.
    pub fn file_names(&self) -> Vec<String> {
        self.paths
            .iter()
            .map(|p| {
                p.file_name().map_or_else(
                    || p.display().to_string(),
                    |n| n.to_string_lossy().into_owned(),
                )
            })
            .collect()
    }

    /// Decodes frame `index` to grey; an undecodable file is an [`Error::Frame`] naming it.
    /// Panics when `index >= len()` (a caller bug).
    #[track_caller]
    pub fn load(&self, index: usize) -> Result<GrayImage> {
        load_frame(index, &self.paths[index])
    }

    /// Decodes every frame in order, stopping at the first that fails.
    pub fn iter(&self) -> impl Iterator<Item = Result<GrayImage>> + '_ {
        (0..self.len()).map(|i| self.load(i))
    }
}

fn has_image_extension(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| IMAGE_EXTENSIONS.iter().any(|x| x.eq_ignore_ascii_case(e)))
}

/// Largest accepted image width or height, px (the limits of common GPU textures and image
/// editors). Checked from the file's header before decoding.
pub const MAX_IMAGE_SIDE_PX: u32 = 16_384;

/// Largest accepted number of pixels of one image (a 40-megapixel sensor): decoded to `f32`
/// grey it takes 160 MB. Checked from the file's header before decoding.
pub const MAX_IMAGE_PIXELS: u64 = 40_000_000;

/// Largest buffer the decoder may allocate, bytes (the decoded image in its own pixel
/// format, and the decoder's working memory); passed to the `image` crate's [`image::Limits`].
pub const MAX_DECODE_BYTES: u64 = 512 * 1024 * 1024;

/// Decodes one image file to grey; errors name it as frame 0.
pub fn load_gray(path: impl AsRef<Path>) -> Result<GrayImage> {
    load_frame(0, path.as_ref())
}

/// Refuses a frame path that is not a regular file (after following links), naming what it
/// is instead. Only metadata is read, so a FIFO is never opened.
fn check_frame_file(index: usize, path: &Path) -> Result<()> {
    let not_a_file = |kind| Error::NotAFile {
        index,
        path: path.to_path_buf(),
        kind,
    };
    match std::fs::metadata(path) {
        Ok(m) if m.is_file() => Ok(()),
        Ok(m) if m.is_dir() => Err(not_a_file("a folder")),
        Ok(m) => Err(not_a_file(special_file_kind(&m.file_type()))),
        Err(e)
            if e.kind() == std::io::ErrorKind::NotFound
                && std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink()) =>
        {
            Err(not_a_file("a dangling symbolic link"))
        }
        Err(source) => Err(Error::Io {
            path: path.to_path_buf(),
            source,
        }),
    }
}

#[cfg(unix)]
fn special_file_kind(t: &std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if t.is_fifo() {
        "a FIFO (named pipe)"
    } else if t.is_socket() {
        "a socket"
    } else if t.is_block_device() || t.is_char_device() {
        "a device"
    } else {
        "not a regular file"
    }
}

#[cfg(not(unix))]
fn special_file_kind(_: &std::fs::FileType) -> &'static str {
    "not a regular file"
}

fn load_frame(index: usize, path: &Path) -> Result<GrayImage> {
    check_frame_file(index, path)?;
    let frame_err = |source: image::ImageError| Error::Frame {
        index,
        path: path.to_path_buf(),
        source,
    };
    let mut reader = image::ImageReader::open(path)
        .map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?
        .with_guessed_format()
        .map_err(|e| frame_err(image::ImageError::IoError(e)))?;
    let mut limits = image::Limits::default();
    limits.max_alloc = Some(MAX_DECODE_BYTES);
    reader.limits(limits);
    // The decoder reads the header only; the size is checked before any pixel is decoded.
    let decoder = reader.into_decoder().map_err(frame_err)?;
    let (w, h) = image::ImageDecoder::dimensions(&decoder);
    let too_large = |limit: String| Error::ImageTooLarge {
        index,
        path: path.to_path_buf(),
        width: w,
        height: h,
        limit,
    };
    if w > MAX_IMAGE_SIDE_PX || h > MAX_IMAGE_SIDE_PX {
        return Err(too_large(format!(
            "a side is over the limit of {MAX_IMAGE_SIDE_PX} px"
        )));
    }
    if u64::from(w) * u64::from(h) > MAX_IMAGE_PIXELS {
        return Err(too_large(format!(
            "more than the limit of {MAX_IMAGE_PIXELS} pixels"
        )));
    }
    if image::ImageDecoder::total_bytes(&decoder) > MAX_DECODE_BYTES {
        return Err(too_large(format!(
            "its pixel format needs more than the decoding limit of {MAX_DECODE_BYTES} bytes"
        )));
    }
    let img = image::DynamicImage::from_decoder(decoder).map_err(frame_err)?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let data = match img {
        image::DynamicImage::ImageLuma8(g) => g
            .into_raw()
            .into_iter()
            .map(|v| f32::from(v) / 255.0)
            .collect(),
        image::DynamicImage::ImageLuma16(g) => g
            .into_raw()
            .into_iter()
            .map(|v| f32::from(v) / 65535.0)
            .collect(),
        other if other.color().bytes_per_pixel() / other.color().channel_count() >= 2 => other
            .to_luma16()
            .into_raw()
            .into_iter()
            .map(|v| f32::from(v) / 65535.0)
            .collect(),
        other => other
            .to_luma8()
            .into_raw()
            .into_iter()
            .map(|v| f32::from(v) / 255.0)
            .collect(),
    };
    GrayImage::from_vec(w, h, data).ok_or_else(|| {
        frame_err(image::ImageError::Limits(
            image::error::LimitError::from_kind(image::error::LimitErrorKind::DimensionError),
        ))
    })
}

/// Natural order: runs of ASCII digits compare by value (`frame2` < `frame10`), other
/// characters by code point; equal keys fall back to the plain string order.
pub fn natural_cmp(a: &str, b: &str) -> Ordering {
    let (ab, bb) = (a.as_bytes(), b.as_bytes());
    let (mut i, mut j) = (0, 0);
    while i < ab.len() && j < bb.len() {
        if ab[i].is_ascii_digit() && bb[j].is_ascii_digit() {
            let si = i;
            while i < ab.len() && ab[i].is_ascii_digit() {
                i += 1;
            }
            let sj = j;
            while j < bb.len() && bb[j].is_ascii_digit() {
                j += 1;
            }
            let da = trim_zeros(&ab[si..i]);
            let db = trim_zeros(&bb[sj..j]);
            let o = da.len().cmp(&db.len()).then_with(|| da.cmp(db));
            if o != Ordering::Equal {
                return o;
            }
        } else {
            let o = ab[i].cmp(&bb[j]);
            if o != Ordering::Equal {
                return o;
            }
            i += 1;
            j += 1;
        }
    }
    (ab.len() - i).cmp(&(bb.len() - j)).then_with(|| a.cmp(b))
}

fn trim_zeros(d: &[u8]) -> &[u8] {
    let k = d.iter().position(|&c| c != b'0').unwrap_or(d.len());
    &d[k..]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn natural_order() {
        let mut v = vec![
            "frame10.png",
            "frame2.png",
            "frame1.png",
            "frame02.png",
            "a.png",
        ];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(
            v,
            [
                "a.png",
                "frame1.png",
                "frame02.png",
                "frame2.png",
                "frame10.png"
            ]
        );
        assert_eq!(natural_cmp("x9y", "x10"), Ordering::Less);
    }

    fn write_pgm(path: &Path, w: u32, h: u32, pixels: usize) {
        let mut bytes = format!("P5\n{w} {h}\n255\n").into_bytes();
        bytes.resize(bytes.len() + pixels, 128);
        std::fs::write(path, bytes).expect("write pgm");
    }

    #[cfg(unix)]
    #[test]
    fn frames_that_are_not_files_are_errors_naming_them() {
        let d = tempfile::tempdir().expect("tempdir");
        write_pgm(&d.path().join("f0.pgm"), 4, 3, 12);
        write_pgm(&d.path().join("f2.pgm"), 4, 3, 12);
        let bad = d.path().join("f1.pgm");
        let check = |kind: &str| match ImageSequence::open(d.path()) {
            Err(Error::NotAFile {
                index,
                path,
                kind: k,
            }) => {
                assert_eq!((index, path.as_path(), k), (1, bad.as_path(), kind));
            }
            other => panic!("{kind}: {other:?}"),
        };
        std::os::unix::fs::symlink(d.path().join("missing.pgm"), &bad).expect("symlink");
        check("a dangling symbolic link");
        // The same through a glob and as the single file given.
        assert!(matches!(
            ImageSequence::open(d.path().join("f*.pgm")),
            Err(Error::NotAFile { index: 1, .. })
        ));
        assert!(matches!(
            ImageSequence::open(&bad),
            Err(Error::NotAFile { index: 0, .. })
        ));
        std::fs::remove_file(&bad).expect("rm");
        std::fs::create_dir(&bad).expect("mkdir");
        check("a folder");
        std::fs::remove_dir(&bad).expect("rmdir");
        let _socket = std::os::unix::net::UnixListener::bind(&bad).expect("socket");
        check("a socket");
        assert!(matches!(load_gray(&bad), Err(Error::NotAFile { .. })));
        std::fs::remove_file(&bad).expect("rm");
        // A link to a frame is a frame; files without an image extension are not frames.
        std::os::unix::fs::symlink(d.path().join("f0.pgm"), &bad).expect("symlink");
        std::fs::write(d.path().join("notes.txt"), "x").expect("write");
        let seq = ImageSequence::open(d.path()).expect("three frames");
        assert_eq!(seq.len(), 3);
        assert!(seq.iter().all(|f| f.is_ok()));
    }

    #[test]
    fn oversized_images_are_refused_from_the_header() {
        let d = tempfile::tempdir().expect("tempdir");
        let p = d.path().join("bomb.pgm");
        // The header claims 20000 x 20000 px; the pixels are never read.
        write_pgm(&p, 20_000, 20_000, 16);
        match load_gray(&p) {
            Err(Error::ImageTooLarge {
                width: 20_000,
                height: 20_000,
                limit,
                ..
            }) => assert!(limit.contains("16384"), "{limit}"),
            other => panic!("{other:?}"),
        }
        write_pgm(&p, 10_000, 10_000, 16);
        match load_gray(&p) {
            Err(Error::ImageTooLarge { limit, .. }) => {
                assert!(limit.contains("40000000 pixels"), "{limit}")
            }
            other => panic!("{other:?}"),
        }
        // Within the limits a truncated file is a decoding error of that frame.
        write_pgm(&p, 100, 100, 16);
        assert!(matches!(load_gray(&p), Err(Error::Frame { index: 0, .. })));
        write_pgm(&p, 5, 2, 10);
        let g = load_gray(&p).expect("valid");
        assert_eq!((g.width(), g.height()), (5, 2));
    }
}
