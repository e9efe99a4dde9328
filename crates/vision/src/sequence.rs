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
    /// file. An empty result is an [`Error::EmptySequence`].
    pub fn open(spec: impl AsRef<Path>) -> Result<Self> {
        let spec = spec.as_ref();
        let mut paths = if spec.is_dir() {
            let rd = std::fs::read_dir(spec).map_err(|source| Error::Io {
                path: spec.to_path_buf(),
                source,
            })?;
            let mut v = Vec::new();
            for e in rd {
                let e = e.map_err(|source| Error::Io {
                    path: spec.to_path_buf(),
                    source,
                })?;
                let p = e.path();
                if p.is_file() && has_image_extension(&p) {
                    v.push(p);
                }
            }
            v
        } else if spec.is_file() {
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
                if p.is_file() && has_image_extension(&p) {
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
        Ok(Self { paths })
    }

    /// From explicit paths, kept in the given order; empty is an error.
    pub fn from_paths(paths: Vec<PathBuf>) -> Result<Self> {
        if paths.is_empty() {
            return Err(Error::EmptySequence {
                path: PathBuf::new(),
            });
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

/// Decodes one image file to grey; errors name it as frame 0.
pub fn load_gray(path: impl AsRef<Path>) -> Result<GrayImage> {
    load_frame(0, path.as_ref())
}

fn load_frame(index: usize, path: &Path) -> Result<GrayImage> {
    let frame_err = |source: image::ImageError| Error::Frame {
        index,
        path: path.to_path_buf(),
        source,
    };
    let reader = image::ImageReader::open(path)
        .map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?
        .with_guessed_format()
        .map_err(|e| frame_err(image::ImageError::IoError(e)))?;
    let img = reader.decode().map_err(frame_err)?;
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
}
