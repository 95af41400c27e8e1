//! From linear radiance to an 8-bit sRGB PNG: tone mapping, gamma and encoding.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use anyhow::{ensure, Context, Result};
use boxwood::Vec3;

/// Narkowicz's fit of the ACES filmic curve: 0 maps to 0, the curve rises monotonically and rolls
/// highlights off towards 1 instead of clipping them.
pub fn tone_map(x: f32) -> f32 {
    let x = x.max(0.0);
    ((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14)).clamp(0.0, 1.0)
}

/// The sRGB transfer function, linear `[0, 1]` to encoded `[0, 1]`.
pub fn srgb_encode(x: f32) -> f32 {
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// One pixel of linear radiance to 8-bit sRGB.
pub fn to_rgb8(radiance: Vec3) -> [u8; 3] {
    radiance
        .to_array()
        .map(|c| (srgb_encode(tone_map(c)) * 255.0 + 0.5) as u8)
}

/// Writes `rgb` (3 bytes per pixel, rows top to bottom) as an 8-bit RGB PNG.
pub fn write_png(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<()> {
    ensure!(
        rgb.len() == width as usize * height as usize * 3,
        "image buffer does not match {width}x{height}"
    );
    let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut encoder = png::Encoder::new(BufWriter::new(file), width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(rgb)?;
    writer
        .finish()
        .with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tone_map_is_zero_at_zero_and_monotonic() {
        assert_eq!(tone_map(0.0), 0.0);
        assert_eq!(tone_map(-1.0), 0.0);
        let mut last = 0.0;
        for i in 1..=2000 {
            let y = tone_map(i as f32 * 0.01);
            assert!(y >= last && y <= 1.0, "at {}", i as f32 * 0.01);
            last = y;
        }
        assert!(tone_map(100.0) > 0.99);
    }

    #[test]
    fn srgb_endpoints_and_pixels() {
        assert_eq!(srgb_encode(0.0), 0.0);
        assert!((srgb_encode(1.0) - 1.0).abs() < 1e-6);
        assert_eq!(to_rgb8(Vec3::ZERO), [0, 0, 0]);
        assert_eq!(to_rgb8(Vec3::splat(1e6)), [255, 255, 255]);
    }

    #[test]
    fn png_round_trip() {
        let dir = std::env::temp_dir().join(format!("boxwood-render-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.png");
        let rgb: Vec<u8> = (0..2 * 3 * 3).map(|i| i as u8 * 10).collect();
        write_png(&path, 3, 2, &rgb).unwrap();
        let decoder = png::Decoder::new(std::io::BufReader::new(File::open(&path).unwrap()));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (3, 2));
        assert_eq!(&buf[..info.buffer_size()], &rgb[..]);
        assert!(write_png(&path, 4, 2, &rgb).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
