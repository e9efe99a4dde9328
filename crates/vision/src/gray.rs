//! A single-channel `f32` image in `[0, 1]`, row-major, and the filters the detector needs.

/// A grey image, intensities in `[0, 1]` (0 black), row-major, `data[y * width + x]`.
#[derive(Clone, Debug, PartialEq)]
pub struct GrayImage {
    width: usize,
    height: usize,
    data: Vec<f32>,
}

impl GrayImage {
    /// A `width x height` image filled with `value`.
    pub fn filled(width: usize, height: usize, value: f32) -> Self {
        Self {
            width,
            height,
            data: vec![value; width * height],
        }
    }

    /// From row-major data; `None` when `data.len() != width * height`.
    pub fn from_vec(width: usize, height: usize, data: Vec<f32>) -> Option<Self> {
        (data.len() == width * height).then_some(Self {
            width,
            height,
            data,
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The pixels, row-major.
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// The pixels, row-major, mutable.
    pub fn data_mut(&mut self) -> &mut [f32] {
        &mut self.data
    }

    /// Pixel `(x, y)`; panics out of bounds (an internal contract).
    #[inline]
    #[track_caller]
    pub fn get(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// Sets pixel `(x, y)`.
    #[inline]
    #[track_caller]
    pub fn set(&mut self, x: usize, y: usize, v: f32) {
        self.data[y * self.width + x] = v;
    }

    /// Pixel with coordinates clamped to the border.
    #[inline]
    pub fn get_clamped(&self, x: isize, y: isize) -> f32 {
        let xc = x.clamp(0, self.width as isize - 1) as usize;
        let yc = y.clamp(0, self.height as isize - 1) as usize;
        self.data[yc * self.width + xc]
    }

    /// Bilinear sample at real coordinates (pixel centres at integers), clamped to the border.
    pub fn sample_bilinear(&self, x: f64, y: f64) -> f32 {
        let x0 = x.floor();
        let y0 = y.floor();
        let fx = (x - x0) as f32;
        let fy = (y - y0) as f32;
        let (xi, yi) = (x0 as isize, y0 as isize);
        let a = self.get_clamped(xi, yi);
        let b = self.get_clamped(xi + 1, yi);
        let c = self.get_clamped(xi, yi + 1);
        let d = self.get_clamped(xi + 1, yi + 1);
        (a * (1.0 - fx) + b * fx) * (1.0 - fy) + (c * (1.0 - fx) + d * fx) * fy
    }

    /// To an 8-bit `image` buffer (values clamped to `[0, 1]`).
    pub fn to_luma8(&self) -> image::GrayImage {
        let buf: Vec<u8> = self
            .data
            .iter()
            .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
            .collect();
        // The length is width * height by construction.
        image::GrayImage::from_raw(self.width as u32, self.height as u32, buf)
            .unwrap_or_else(|| image::GrayImage::new(self.width as u32, self.height as u32))
    }

    /// From an 8-bit `image` buffer.
    pub fn from_luma8(img: &image::GrayImage) -> Self {
        Self {
            width: img.width() as usize,
            height: img.height() as usize,
            data: img.as_raw().iter().map(|&v| f32::from(v) / 255.0).collect(),
        }
    }

    /// Separable Gaussian blur with standard deviation `sigma` px (kernel radius `ceil(3 sigma)`,
    /// border clamped). `sigma <= 0` returns a copy.
    pub fn gaussian_blur(&self, sigma: f64) -> Self {
        if sigma.is_nan() || sigma <= 0.0 {
            return self.clone();
        }
        let k = gaussian_kernel(sigma);
        let r = (k.len() / 2) as isize;
        let (w, h) = (self.width, self.height);
        let mut tmp = vec![0.0f32; w * h];
        for y in 0..h {
            let row = &self.data[y * w..(y + 1) * w];
            let out = &mut tmp[y * w..(y + 1) * w];
            for (x, o) in out.iter_mut().enumerate() {
                let mut acc = 0.0;
                let xi = x as isize;
                if xi >= r && xi + r < w as isize {
                    let base = (xi - r) as usize;
                    for (j, kv) in k.iter().enumerate() {
                        acc += kv * row[base + j];
                    }
                } else {
                    for (j, kv) in k.iter().enumerate() {
                        let xx = (xi + j as isize - r).clamp(0, w as isize - 1) as usize;
                        acc += kv * row[xx];
                    }
                }
                *o = acc;
            }
        }
        let mut out = vec![0.0f32; w * h];
        for (j, kv) in k.iter().enumerate() {
            for y in 0..h {
                let yy = (y as isize + j as isize - r).clamp(0, h as isize - 1) as usize;
                let src = &tmp[yy * w..(yy + 1) * w];
                let dst = &mut out[y * w..(y + 1) * w];
                for (d, s) in dst.iter_mut().zip(src) {
                    *d += kv * s;
                }
            }
        }
        Self {
            width: w,
            height: h,
            data: out,
        }
    }

    /// A copy of the rectangle `[x0, x0 + w) x [y0, y0 + h)` clipped to the image; returns the
    /// crop and its actual origin.
    pub fn crop(&self, x0: isize, y0: isize, w: usize, h: usize) -> (Self, usize, usize) {
        let xa = x0.clamp(0, self.width as isize) as usize;
        let ya = y0.clamp(0, self.height as isize) as usize;
        let xb = (x0 + w as isize).clamp(0, self.width as isize) as usize;
        let yb = (y0 + h as isize).clamp(0, self.height as isize) as usize;
        let (cw, ch) = (xb.saturating_sub(xa), yb.saturating_sub(ya));
        let mut data = Vec::with_capacity(cw * ch);
        for y in ya..yb {
            data.extend_from_slice(&self.data[y * self.width + xa..y * self.width + xb]);
        }
        (
            Self {
                width: cw,
                height: ch,
                data,
            },
            xa,
            ya,
        )
    }
}

/// A normalised Gaussian kernel of radius `ceil(3 sigma)` (at least 1).
pub fn gaussian_kernel(sigma: f64) -> Vec<f32> {
    let r = ((3.0 * sigma).ceil() as usize).max(1);
    let mut k: Vec<f32> = (0..=2 * r)
        .map(|i| {
            let d = i as f64 - r as f64;
            (-(d * d) / (2.0 * sigma * sigma)).exp() as f32
        })
        .collect();
    let s: f32 = k.iter().sum();
    for v in &mut k {
        *v /= s;
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blur_preserves_constant_and_mass() {
        let mut img = GrayImage::filled(40, 30, 0.5);
        let b = img.gaussian_blur(2.0);
        assert!(b.data().iter().all(|v| (v - 0.5).abs() < 1e-5));
        img.set(20, 15, 1.5);
        let b = img.gaussian_blur(1.5);
        let sum: f32 = b.data().iter().map(|v| v - 0.5).sum();
        assert!((sum - 1.0).abs() < 1e-3, "{sum}");
        assert!(b.get(20, 15) < 1.0 && b.get(20, 15) > b.get(24, 15));
    }

    #[test]
    fn bilinear_interpolates() {
        let img = GrayImage::from_vec(2, 1, vec![0.0, 1.0]).expect("2x1");
        assert!((img.sample_bilinear(0.25, 0.0) - 0.25).abs() < 1e-6);
        assert!(GrayImage::from_vec(2, 2, vec![0.0]).is_none());
    }
}
