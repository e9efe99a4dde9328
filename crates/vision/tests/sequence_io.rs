//! Image sequences and calibration files from disk: formats, order and every error path.

use handsynth_vision::sequence::ImageSequence;
use handsynth_vision::{Camera, Error};

fn gradient_rgb(w: u32, h: u32) -> image::RgbImage {
    image::RgbImage::from_fn(w, h, |x, y| {
        image::Rgb([(x * 10) as u8, (y * 10) as u8, 128])
    })
}

#[test]
fn reads_formats_bit_depths_in_natural_order() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    image::GrayImage::from_pixel(8, 6, image::Luma([255]))
        .save(d.join("frame10.png"))
        .expect("png");
    image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_pixel(8, 6, image::Luma([32768]))
        .save(d.join("frame2.png"))
        .expect("png16");
    gradient_rgb(8, 6).save(d.join("frame1.jpg")).expect("jpg");
    image::GrayImage::from_pixel(8, 6, image::Luma([51]))
        .save(d.join("frame3.pgm"))
        .expect("pgm");
    gradient_rgb(8, 6).save(d.join("frame4.ppm")).expect("ppm");
    std::fs::write(d.join("notes.txt"), "not an image").expect("txt");

    let seq = ImageSequence::open(d).expect("folder");
    let names: Vec<_> = seq
        .paths()
        .iter()
        .map(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .unwrap_or("")
                .to_string()
        })
        .collect();
    assert_eq!(
        names,
        [
            "frame1.jpg",
            "frame2.png",
            "frame3.pgm",
            "frame4.ppm",
            "frame10.png"
        ]
    );
    let frames: Vec<_> = seq.iter().collect::<Result<_, _>>().expect("all decode");
    assert!((frames[1].get(0, 0) - 0.5).abs() < 1e-3, "16-bit scaled");
    assert!((frames[2].get(3, 3) - 0.2).abs() < 1e-3, "pgm");
    // Rec. 709 luma of (0, 0, 128) is 0.0722 * 128 / 255.
    assert!(
        (frames[3].get(0, 0) - 0.0362).abs() < 0.01,
        "colour to grey: {}",
        frames[3].get(0, 0)
    );
    let mean =
        |g: &handsynth_vision::GrayImage| g.data().iter().sum::<f32>() / g.data().len() as f32;
    assert!(
        (mean(&frames[3]) - mean(&frames[0])).abs() < 0.05,
        "jpeg like ppm"
    );
    assert_eq!(frames[4].width(), 8);
    assert!((frames[4].get(1, 1) - 1.0).abs() < 1e-6);

    let g = ImageSequence::open(d.join("frame?.p*m")).expect("glob");
    assert_eq!(g.len(), 2);
}

#[test]
fn bad_frames_empty_folders_and_bad_calibrations_are_named() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let empty = d.join("empty");
    std::fs::create_dir(&empty).expect("mkdir");
    assert!(matches!(
        ImageSequence::open(&empty),
        Err(Error::EmptySequence { .. })
    ));
    assert!(ImageSequence::open(d.join("missing")).is_err());

    image::GrayImage::from_pixel(64, 64, image::Luma([9]))
        .save(d.join("f1.png"))
        .expect("png");
    let bytes = std::fs::read(d.join("f1.png")).expect("read");
    std::fs::write(d.join("f2.png"), &bytes[..bytes.len() / 2]).expect("truncated");
    std::fs::write(d.join("f3.jpg"), b"\xff\xd8\xff\xe0garbage").expect("corrupt");
    let seq = ImageSequence::open(d).expect("three files");
    assert!(seq.load(0).is_ok());
    for (i, name) in [(1, "f2.png"), (2, "f3.jpg")] {
        let e = seq.load(i).expect_err("bad frame");
        assert!(matches!(e, Error::Frame { index, .. } if index == i), "{e}");
        assert!(e.to_string().contains(name), "{e}");
    }

    let calib = d.join("calib.yml");
    std::fs::write(&calib, "%YAML:1.0\nimage_width: 10\nimage_height: 10\ncamera_matrix: !!opencv-matrix\n  rows: 3\n  cols: 2\n  dt: d\n  data: [1, 2, 3, 4, 5, 6]\n").expect("write");
    let e = Camera::from_file(&calib).expect_err("3x2");
    let msg = e.to_string();
    assert!(msg.contains("calib.yml:4") && msg.contains("3x2"), "{msg}");
    let e = Camera::from_file(d.join("nope.yml")).expect_err("missing");
    assert!(matches!(e, Error::Io { .. }));
}
