//! Helpers shared by the fuzz targets.
//!
//! Every target feeds its input to the same library entry point that the `handsynth` binary
//! calls for that kind of file, through a real file on disk where the binary reads one (the
//! readers take paths, check UTF-8 and pick formats by name or content), so a crash found
//! here is a crash a user can hit. Inputs are written into one scratch folder per process
//! under `$TMPDIR` (`bench/fuzz.sh` points it at a folder it removes afterwards).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use std::sync::atomic::AtomicBool;

use handsynth_kinematics::{generate_task, io, nominal_hand, GenOptions, Task, TreeModel};
use handsynth_synth::ga::{run, GaOptions, MechanismGa, RandomBox, Variant};
use handsynth_synth::{LmOptions, Problem};
use handsynth_vision::render::{render, RenderOptions};
use handsynth_vision::testing::{flea2_camera, hand_scene};
use handsynth_vision::track::FingerLabels;
use handsynth_vision::{Camera, GrayImage};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// This process's scratch folder (created on first use).
pub fn scratch() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = std::env::temp_dir().join(format!("handsynth-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&d).expect("cannot create the fuzz scratch folder");
        d
    })
}

/// Writes `data` to `name` in the scratch folder and returns its path.
pub fn input_file(name: &str, data: &[u8]) -> PathBuf {
    let p = scratch().join(name);
    std::fs::write(&p, data).expect("cannot write the fuzz input file");
    p
}

/// A fresh, empty sub-folder `name` of the scratch folder (a thesis task folder).
pub fn empty_dir(name: &str) -> PathBuf {
    let d = scratch().join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("cannot create the fuzz input folder");
    d
}

/// Splits `data` into at most `n` parts at the separator `\n%%\n` (the multi-file targets'
/// input format: one file's bytes after another).
pub fn split_parts(data: &[u8], n: usize) -> Vec<&[u8]> {
    const SEP: &[u8] = b"\n%%\n";
    let mut parts = Vec::with_capacity(n);
    let mut rest = data;
    while parts.len() + 1 < n {
        match rest.windows(SEP.len()).position(|w| w == SEP) {
            Some(i) => {
                parts.push(&rest[..i]);
                rest = &rest[i + SEP.len()..];
            }
            None => break,
        }
    }
    parts.push(rest);
    parts
}

/// Exercises a camera read from a calibration file the way `detect` and `track` use it:
/// projection, undistortion and the round trips through the writers.
pub fn use_camera(c: &Camera) {
    let w = f64::from(c.width);
    let h = f64::from(c.height);
    for (u, v) in [(0.0, 0.0), (w, h), (0.5 * w, 0.5 * h), (0.1 * w, 0.9 * h)] {
        let px = nalgebra::Point2::new(u, v);
        let n = c.normalized_from_pixel(px);
        let _ = c.undistort_pixel(px);
        let _ = c.project(&nalgebra::Vector3::new(n.x, n.y, 1.0));
    }
    // What the writers give, the reader takes back.
    for text in [c.to_opencv_yaml(), c.to_opencv_xml(), c.to_json()] {
        if let Err(e) = Camera::from_calibration_str(&text) {
            panic!("a written calibration does not read back: {e:?}\n{text}");
        }
    }
}

/// The scaled-down Flea 2 camera (322 × 241 px) of the image and labels targets: the test
/// scene's markers are ~16 px wide in it, so detection runs at every input but stays fast.
pub fn small_camera() -> Camera {
    let mut c = flea2_camera();
    c.fx /= 4.0;
    c.fy /= 4.0;
    c.cx /= 4.0;
    c.cy /= 4.0;
    c.width = 322;
    c.height = 241;
    c
}

/// Frame 0 of the five-marker test scene seen by [`small_camera`].
pub fn small_frame() -> &'static GrayImage {
    static FRAME: OnceLock<GrayImage> = OnceLock::new();
    FRAME.get_or_init(|| {
        render(
            &small_camera(),
            &hand_scene(3, 0, 20.0),
            &RenderOptions::default(),
        )
    })
}

/// The generated one-finger task (index, 6 poses, with its truth) of the seeds and of the
/// checkpoint target's problem.
pub fn small_task() -> Task {
    let model = index_model();
    let opts = GenOptions {
        poses: 6,
        ..GenOptions::default()
    };
    generate_task(&model, &opts, &mut ChaCha8Rng::seed_from_u64(1))
}

fn index_model() -> TreeModel {
    nominal_hand()
        .select_branches(&["index"])
        .expect("the nominal hand has an index finger")
}

/// The design problem of [`small_task`] (what `solve -S ga` builds before it resumes).
pub fn small_problem() -> &'static Problem {
    static P: OnceLock<Problem> = OnceLock::new();
    P.get_or_init(|| Problem::new(&index_model(), &small_task(), 1.0).expect("a generated task"))
}

/// The GA of [`small_problem`], as `solve -S ga --init random` sets it up.
pub fn small_ga() -> MechanismGa<'static> {
    let p = small_problem();
    MechanismGa::new(p, None, LmOptions::default(), RandomBox::around(p))
}

/// Writes the seed corpus of `target` into `dir`, made by the library's own writers so that
/// the seeds are valid files of the current formats (`bench/fuzz.sh --seeds`).
pub fn write_seeds(target: &str, dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let put = |name: &str, data: &[u8]| std::fs::write(dir.join(name), data);
    let task = small_task();
    let tool = |e: String| std::io::Error::other(e);
    match target {
        "thesis" => {
            let d = scratch().join("seed-thesis");
            let _ = std::fs::remove_dir_all(&d);
            io::thesis::write_thesis_dir(&d, &task).map_err(|e| tool(e.to_string()))?;
            let read = |n: &str| std::fs::read(d.join(n));
            let fk = read("indexFK.txt")?;
            let mut all = fk.clone();
            for n in ["axes.txt", "anglesTest.txt"] {
                all.extend_from_slice(b"\n%%\n");
                all.extend_from_slice(&read(n)?);
            }
            put("fk_only", &fk)?;
            put("fk_axes_angles", &all)?;
        }
        "task_json" => {
            put("with_truth.json", io::task_to_json(&task).as_bytes())?;
            let mut bare = task.clone();
            bare.truth = None;
            put("no_truth.json", io::task_to_json(&bare).as_bytes())?;
        }
        "model_json" => {
            put("index.json", io::model_to_json(&index_model()).as_bytes())?;
            put("task_truth.json", io::task_to_json(&task).as_bytes())?;
        }
        "urdf" => {
            let u = io::urdf::model_to_urdf(&index_model()).map_err(|e| tool(e.to_string()))?;
            put("index.urdf", u.as_bytes())?;
        }
        "camera_yaml" => put("flea2.yml", flea2_camera().to_opencv_yaml().as_bytes())?,
        "camera_xml" => put("flea2.xml", flea2_camera().to_opencv_xml().as_bytes())?,
        "camera_json" => put("flea2.json", flea2_camera().to_json().as_bytes())?,
        "image" => {
            // A 96 × 72 crop around one marker, in each decoder's common forms.
            let (crop, _, _) = small_frame().crop(60, 40, 96, 72);
            let g = crop.to_luma8();
            let encode = |img: image::DynamicImage, f: image::ImageFormat| {
                let mut v = std::io::Cursor::new(Vec::new());
                img.write_to(&mut v, f).map(|()| v.into_inner())
            };
            let d = image::DynamicImage::ImageLuma8(g);
            let err = |e: image::ImageError| tool(e.to_string());
            put(
                "gray8.png",
                &encode(d.clone(), image::ImageFormat::Png).map_err(err)?,
            )?;
            put(
                "rgb8.png",
                &encode(d.to_rgb8().into(), image::ImageFormat::Png).map_err(err)?,
            )?;
            put(
                "gray16.png",
                &encode(d.to_luma16().into(), image::ImageFormat::Png).map_err(err)?,
            )?;
            put(
                "gray.jpg",
                &encode(d.clone(), image::ImageFormat::Jpeg).map_err(err)?,
            )?;
            put(
                "gray.pgm",
                &encode(d.clone(), image::ImageFormat::Pnm).map_err(err)?,
            )?;
            put(
                "rgb.ppm",
                &encode(d.to_rgb8().into(), image::ImageFormat::Pnm).map_err(err)?,
            )?;
        }
        "labels" => {
            let cam = small_camera();
            let centre = |k: usize| {
                let c = hand_scene(3, 0, 20.0)[k].corners_px(&cam)?;
                let s = c
                    .iter()
                    .fold(nalgebra::Vector2::zeros(), |a, p| a + p.coords)
                    / 4.0;
                Some([s.x, s.y])
            };
            let all = FingerLabels {
                thumb: centre(0),
                index: centre(1),
                middle: centre(2),
                third: centre(3),
                fourth: centre(4),
            };
            let two = FingerLabels {
                thumb: all.thumb,
                index: all.index,
                ..FingerLabels::default()
            };
            for (n, l) in [("all.json", all), ("two.json", two)] {
                let text = serde_json::to_string_pretty(&l).map_err(|e| tool(e.to_string()))?;
                put(n, text.as_bytes())?;
            }
        }
        "checkpoint" => {
            let ga = small_ga();
            for (n, variant, islands) in [
                ("genetic.json", Variant::Genetic, 1),
                ("differential_2_islands.json", Variant::Differential, 2),
            ] {
                let opts = GaOptions {
                    population: 6,
                    generations: 1,
                    islands,
                    variant,
                    local_search: true,
                    local_iterations: 5,
                    checkpoint_every: None,
                    ..GaOptions::default()
                };
                let p = dir.join(n);
                let stop = AtomicBool::new(false);
                run(&ga, &opts, None, Some(&p), &stop, &mut |_| true)
                    .map_err(|e| tool(e.to_string()))?;
            }
        }
        other => return Err(tool(format!("no fuzz target `{other}`"))),
    }
    Ok(())
}

/// With `HANDSYNTH_FUZZ_SEEDS=DIR` in the environment, writes `target`'s seeds into `DIR` and
/// exits (the targets call it at start-up).
pub fn seeds_from_env(target: &str) {
    if let Some(dir) = std::env::var_os("HANDSYNTH_FUZZ_SEEDS") {
        match write_seeds(target, Path::new(&dir)) {
            Ok(()) => std::process::exit(0),
            Err(e) => {
                eprintln!("cannot write the seeds of {target}: {e}");
                std::process::exit(1);
            }
        }
    }
}
