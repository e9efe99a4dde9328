//! Reliability of the vision commands (`detect`, `track`) on hostile input: each test runs the
//! `handsynth` binary on the reproduction of one finding and checks that it is refused with a
//! clear, located error (exit 1, or 2 for a bad argument), quickly and within bounded memory.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const FIXTURE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/sequence");

fn fixture(name: &str) -> PathBuf {
    Path::new(FIXTURE).join(name)
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Runs the binary with a watchdog: a run that takes longer than `limit` is killed and fails
/// the test (a FIFO read or a quadratic parser would otherwise hang it).
fn run_within(args: &[&str], limit: Duration) -> (Output, Duration) {
    run_cmd(
        Command::new(env!("CARGO_BIN_EXE_handsynth")).args(args),
        limit,
    )
}

fn run_cmd(cmd: &mut Command, limit: Duration) -> (Output, Duration) {
    let start = Instant::now();
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("binary runs");
    loop {
        if child.try_wait().expect("wait").is_some() {
            break;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let out = child.wait_with_output().expect("output");
            panic!(
                "{cmd:?} still running after {limit:?}; stderr:\n{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let elapsed = start.elapsed();
    (child.wait_with_output().expect("output"), elapsed)
}

/// Runs a command that must exit with `code`; returns stderr.
fn fails_with(args: &[&str], code: i32) -> String {
    let (o, _) = run_within(args, Duration::from_secs(120));
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(
        o.status.code(),
        Some(code),
        "handsynth {args:?} should exit {code}; stderr:\n{err}"
    );
    err
}

/// The fixture's calibration with `from` replaced by `to` (which must occur).
fn edited_calibration(dir: &Path, name: &str, from: &str, to: &str) -> PathBuf {
    let text = std::fs::read_to_string(fixture("camera.yml")).expect("fixture calibration");
    assert!(
        text.contains(from),
        "`{from}` not in the fixture calibration"
    );
    let p = dir.join(name);
    std::fs::write(&p, text.replacen(from, to, 1)).expect("write calibration");
    p
}

/// `detect` of the first fixture frame with calibration `cam`.
fn detect_args(cam: &Path) -> Vec<String> {
    vec![
        "detect".into(),
        fixture("frame_0000.png").display().to_string(),
        "--camera".into(),
        cam.display().to_string(),
        "--marker-size".into(),
        "9".into(),
    ]
}

fn detect_fails(cam: &Path) -> String {
    let args = detect_args(cam);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    fails_with(&args, 1)
}

// ------------------------------------------------------------------ item 1: deep XML nesting

#[test]
fn deeply_nested_xml_calibration_is_refused_not_a_stack_overflow() {
    let d = tempfile::tempdir().expect("tempdir");
    let cam = d.path().join("c.xml");
    let mut text = String::from("<?xml version=\"1.0\"?>\n<opencv_storage>\n");
    text.push_str(&"<a>".repeat(20_000));
    std::fs::write(&cam, text).expect("write");
    let err = detect_fails(&cam);
    assert!(
        err.contains(&format!("{}:3:", cam.display())),
        "names the file and line: {err}"
    );
    assert!(err.contains("nested deeper than 64 levels"), "{err}");
}

// ------------------------------------------------------------------ item 2: XML reader time, file size

/// The fixture calibration as FileStorage XML with `extra` inserted before the closing tag.
fn xml_calibration(extra: &str) -> String {
    format!(
        "<?xml version=\"1.0\"?>\n<opencv_storage>\n<image_width>640</image_width>\n\
         <image_height>480</image_height>\n<camera_matrix type_id=\"opencv-matrix\">\n\
         <rows>3</rows>\n<cols>3</cols>\n<dt>d</dt>\n\
         <data>1050. 0. 319.5 0. 1050. 239.5 0. 0. 1.</data></camera_matrix>\n{extra}\
         </opencv_storage>\n"
    )
}

#[test]
fn xml_calibration_with_many_elements_reads_in_linear_time() {
    let d = tempfile::tempdir().expect("tempdir");
    // 40,000 empty elements (the reproduction took 65 s): distinct names, each on its own
    // line, so the file is valid and accepted.
    let mut extra = String::new();
    for i in 0..40_000 {
        writeln!(extra, "<k{i}/>").expect("string");
    }
    let cam = d.path().join("c.xml");
    std::fs::write(&cam, xml_calibration(&extra)).expect("write");
    let args = detect_args(&cam);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let (o, took) = run_within(&args, Duration::from_secs(60));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(took < Duration::from_secs(5), "took {took:?}");

    // The same elements after the root element: an error at their line, as quickly.
    let after = xml_calibration("") + &extra;
    std::fs::write(&cam, after).expect("write");
    let start = Instant::now();
    let err = detect_fails(&cam);
    assert!(start.elapsed() < Duration::from_secs(5));
    assert!(err.contains(&format!("{}:11:", cam.display())), "{err}");
    assert!(err.contains("after </opencv_storage>"), "{err}");
}

#[test]
fn oversized_calibration_file_is_refused_before_reading() {
    let d = tempfile::tempdir().expect("tempdir");
    let cam = d.path().join("big.yml");
    let limit = handsynth_vision::camera::MAX_CALIBRATION_BYTES;
    // A sparse file: nothing is written, so reading it would be the only cost.
    let f = std::fs::File::create(&cam).expect("create");
    f.set_len(limit + 1).expect("set_len");
    let start = Instant::now();
    let err = detect_fails(&cam);
    assert!(start.elapsed() < Duration::from_secs(5));
    assert!(
        err.contains(&format!(
            "{} bytes, more than the {limit}-byte limit",
            limit + 1
        )),
        "{err}"
    );
}

// ------------------------------------------------------------------ item 5: decompression bomb

/// CRC-32 (IEEE) as PNG chunks use it.
fn crc32(parts: &[&[u8]]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for b in parts.iter().flat_map(|p| p.iter()) {
        c ^= u32::from(*b);
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// Deflate bits, least significant first; Huffman codes are sent most significant first.
struct Bits {
    out: Vec<u8>,
    acc: u32,
    n: u32,
}

impl Bits {
    fn put(&mut self, value: u32, count: u32) {
        self.acc |= value << self.n;
        self.n += count;
        while self.n >= 8 {
            self.out.push(self.acc as u8);
            self.acc >>= 8;
            self.n -= 8;
        }
    }

    fn code(&mut self, code: u32, len: u32) {
        let rev = code.reverse_bits() >> (32 - len);
        self.put(rev, len);
    }
}

/// A valid, fully black `side` x `side` 1-bit greyscale PNG: the zlib stream of
/// `side * (1 + side / 8)` zero bytes in one fixed-Huffman block of length-258 matches, so a
/// 20000 x 20000 image (400 MB once decoded to 8-bit grey) takes about 315 KB.
fn black_png(side: u32) -> Vec<u8> {
    let raw_len = u64::from(side) * (1 + u64::from(side.div_ceil(8)));
    let mut b = Bits {
        out: vec![0x78, 0x01],
        acc: 0,
        n: 0,
    };
    b.put(1, 1); // final block
    b.put(1, 2); // fixed Huffman
    b.code(0x30, 8); // literal 0
    let mut left = raw_len - 1;
    while left >= 258 {
        b.code(0b1100_0101, 8); // length 258 (symbol 285)
        b.code(0, 5); // distance 1
        left -= 258;
    }
    for _ in 0..left {
        b.code(0x30, 8);
    }
    b.code(0, 7); // end of block (symbol 256)
    if b.n > 0 {
        b.out.push(b.acc as u8);
    }
    let adler = ((raw_len % 65521) as u32) << 16 | 1;
    let mut idat = b.out;
    idat.extend(adler.to_be_bytes());

    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut chunk = |kind: &[u8], data: &[u8]| {
        png.extend((data.len() as u32).to_be_bytes());
        png.extend(kind);
        png.extend(data);
        png.extend(crc32(&[kind, data]).to_be_bytes());
    };
    let mut ihdr = Vec::new();
    ihdr.extend(side.to_be_bytes());
    ihdr.extend(side.to_be_bytes());
    ihdr.extend([1, 0, 0, 0, 0]); // 1 bit, greyscale, deflate, adaptive filter, no interlace
    chunk(b"IHDR", &ihdr);
    chunk(b"IDAT", &idat);
    chunk(b"IEND", &[]);
    png
}

/// Runs the binary under a 1 GB address-space limit (`ulimit -v`, through `sh`): decoding
/// the bomb in full would need 2 GB.
fn run_limited(args: &[&str]) -> Output {
    let mut line = String::from("ulimit -v 1000000 && exec \"$0\"");
    for i in 1..=args.len() {
        write!(line, " \"${i}\"").expect("string");
    }
    let mut cmd = Command::new("sh");
    cmd.arg("-c")
        .arg(line)
        .arg(env!("CARGO_BIN_EXE_handsynth"))
        .args(args)
        .env("MALLOC_ARENA_MAX", "2")
        .env("RAYON_NUM_THREADS", "2");
    run_cmd(&mut cmd, Duration::from_secs(120)).0
}

#[test]
fn decompression_bomb_is_refused_from_its_header_in_detect_and_track() {
    let d = tempfile::tempdir().expect("tempdir");
    let frames = d.path().join("frames");
    std::fs::create_dir(&frames).expect("mkdir");
    let bomb = frames.join("frame_0000.png");
    let png = black_png(20_000);
    assert!(png.len() < 400_000, "{} bytes", png.len());
    std::fs::File::create(&bomb)
        .and_then(|mut f| f.write_all(&png))
        .expect("write png");
    // The encoder is right: a small image made the same way decodes.
    let small = d.path().join("small.png");
    std::fs::write(&small, black_png(37)).expect("write");
    let img = image::open(&small).expect("decodes").to_luma8();
    assert_eq!((img.width(), img.height()), (37, 37));
    assert!(img.pixels().all(|p| p.0[0] == 0));

    let cam = fixture("camera.yml");
    for args in [
        vec![
            "detect",
            s(&bomb),
            "--camera",
            s(&cam),
            "--marker-size",
            "9",
        ],
        vec![
            "track",
            s(&frames),
            "--camera",
            s(&cam),
            "--marker-size",
            "9",
            "-o",
            s(&d.path().join("t.json")),
        ],
    ] {
        let o = run_limited(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(&format!("{}", bomb.display())), "{err}");
        assert!(
            err.contains("20000x20000 px") && err.contains("before decoding"),
            "{err}"
        );
    }
    assert!(!d.path().join("t.json").exists());
}

// ------------------------------------------------------------------ item 8: unusable frames

#[test]
fn track_refuses_frames_that_are_links_folders_or_fifos_naming_them() {
    let cam = fixture("camera.yml");
    let labels = fixture("labels.json");
    for kind in ["dangling link", "folder", "fifo"] {
        let d = tempfile::tempdir().expect("tempdir");
        let frames = d.path().join("frames");
        std::fs::create_dir(&frames).expect("mkdir");
        for i in 0..3 {
            let name = format!("frame_{i:04}.png");
            std::fs::copy(fixture(&name), frames.join(&name)).expect("copy frame");
        }
        let bad = frames.join("frame_0001b.png");
        match kind {
            "dangling link" => {
                std::os::unix::fs::symlink(d.path().join("missing.png"), &bad).expect("symlink")
            }
            "folder" => std::fs::create_dir(&bad).expect("mkdir"),
            _ => {
                let st = Command::new("mkfifo")
                    .arg(&bad)
                    .status()
                    .expect("mkfifo runs");
                assert!(st.success(), "mkfifo failed");
            }
        }
        let out = d.path().join("t.json");
        let err = fails_with(
            &[
                "track",
                s(&frames),
                "--camera",
                s(&cam),
                "--marker-size",
                "9",
                "--labels",
                s(&labels),
                "-o",
                s(&out),
            ],
            1,
        );
        let expected = match kind {
            "dangling link" => "a dangling symbolic link",
            "folder" => "a folder",
            _ => "a FIFO (named pipe)",
        };
        assert!(
            err.contains(&format!(
                "frame 2 ({}) is {expected}, not an image file",
                bad.display()
            )),
            "{kind}: {err}"
        );
        assert!(!out.exists(), "{kind}: no task written");
    }
}

// ------------------------------------------------------------------ item 9: selection, empty results

#[test]
fn track_with_no_good_pose_exits_1_and_writes_nothing() {
    let d = tempfile::tempdir().expect("tempdir");
    let cam = fixture("camera.yml");
    let out = d.path().join("t.json");
    // A threshold inside the accepted range but below every observation's error.
    let err = fails_with(
        &[
            "track",
            FIXTURE,
            "--camera",
            s(&cam),
            "--marker-size",
            "9",
            "--labels",
            s(&fixture("labels.json")),
            "--max-reprojection",
            "0.001",
            "-o",
            s(&out),
        ],
        1,
    );
    assert!(err.contains("no good pose"), "{err}");
    assert!(!out.exists());
}

#[test]
fn implausible_track_and_detect_arguments_are_refused_at_parsing() {
    let cam = fixture("camera.yml");
    let frame = fixture("frame_0000.png");
    let cases: [(&str, &str, &str); 5] = [
        ("--marker-size", "1e308", "0.1 to 1000 mm"),
        ("--marker-size", "nan", "0.1 to 1000 mm"),
        ("--max-reprojection", "0", "0.001 to 100 px"),
        ("--max-reprojection", "nan", "0.001 to 100 px"),
        ("--select", "0", "1 to"),
    ];
    for (flag, value, range) in cases {
        let mut args = vec![
            "track",
            FIXTURE,
            "--camera",
            s(&cam),
            "--marker-size",
            "9",
            "-o",
            "/nonexistent/never-written.json",
        ];
        args.extend([flag, value]);
        if flag == "--marker-size" {
            args.drain(4..6);
        }
        let err = fails_with(&args, 2);
        assert!(
            err.contains(flag) && err.contains(range),
            "{flag} {value}: {err}"
        );
    }
    let err = fails_with(
        &[
            "detect",
            s(&frame),
            "--camera",
            s(&cam),
            "--marker-size",
            "1e308",
        ],
        2,
    );
    assert!(err.contains("0.1 to 1000 mm"), "{err}");
}

// ------------------------------------------------------------------ item 10: implausible calibrations

#[test]
fn implausible_calibrations_are_refused_naming_the_parameter_and_range() {
    let d = tempfile::tempdir().expect("tempdir");
    let fx = "data: [ 1.05e3, 0e0, 3.195e2";
    let cases: [(&str, &str, &str, &str); 7] = [
        (
            fx,
            "data: [ 1e-300, 0e0, 3.195e2",
            "`fx` = 0.000",
            "1 to 1e6 px",
        ),
        (
            fx,
            "data: [ 1e308, 0e0, 3.195e2",
            "`fx` = 1000",
            "1 to 1e6 px",
        ),
        (
            fx,
            "data: [ .nan, 0e0, 3.195e2",
            "`fx` = NaN",
            "1 to 1e6 px",
        ),
        (
            "3.195e2, 0e0, 1.05e3",
            "1e7, 0e0, 1.05e3",
            "`cx` = 10000000",
            "at most one image width",
        ),
        (
            "data: [ 0e0, 0e0, 0e0, 0e0, 0e0 ]",
            "data: [ 1e300, 0e0, 0e0, 0e0, 0e0 ]",
            "`k1` = 1000",
            "-1000 to 1000",
        ),
        (
            "data: [ 0e0, 0e0, 0e0, 0e0, 0e0 ]",
            "data: [ 0e0, 0e0, 0e0, .Inf, 0e0 ]",
            "`p2` = inf",
            "-1 to 1",
        ),
        (
            "image_width: 640",
            "image_width: 20000",
            "`image_width` = 20000",
            "1 to 16384 px",
        ),
    ];
    for (i, (from, to, what, range)) in cases.iter().enumerate() {
        let cam = edited_calibration(d.path(), &format!("c{i}.yml"), from, to);
        let err = detect_fails(&cam);
        let line = std::fs::read_to_string(&cam)
            .expect("read")
            .lines()
            .position(|l| l.contains(to.lines().next().unwrap_or(to)))
            .map(|l| l + 1)
            .expect("edited line");
        // The error is located at the key (the matrix or scalar the value belongs to).
        let key_line = match *what {
            w if w.starts_with("`image_width`") => line,
            w if w.starts_with("`k1`") || w.starts_with("`p2`") => 10,
            _ => 5,
        };
        assert!(
            err.contains(&format!("{}:{key_line}:", cam.display())),
            "{to}: {err}"
        );
        assert!(err.contains(what) && err.contains(range), "{to}: {err}");
    }
}

#[test]
fn yaml_key_given_twice_is_an_error() {
    let d = tempfile::tempdir().expect("tempdir");
    let cam = edited_calibration(
        d.path(),
        "twice.yml",
        "image_height: 480\n",
        "image_height: 480\nimage_width: 1280\n",
    );
    let err = detect_fails(&cam);
    assert!(
        err.contains(&format!(
            "{}:5: `image_width` is given twice (first on line 3)",
            cam.display()
        )),
        "{err}"
    );
}

/// Item 9: `track --select N` on the committed fixture keeps N frames (it kept 0 for every N:
/// the selection refused every tracked observation by the ratio of its two planar pose
/// minima's errors, which the tracker has already resolved with the previous pose).
#[test]
fn track_select_keeps_the_frames_asked_for() {
    let d = tempfile::tempdir().expect("tempdir");
    let cam = fixture("camera.yml");
    let labels = fixture("labels.json");
    for n in [1usize, 3, 5] {
        let out = d.path().join(format!("t{n}.json"));
        let (o, _) = run_within(
            &[
                "track",
                FIXTURE,
                "--camera",
                s(&cam),
                "--marker-size",
                "9",
                "--labels",
                s(&labels),
                "--select",
                &n.to_string(),
                "-o",
                s(&out),
            ],
            Duration::from_secs(300),
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "track --select {n} failed:\n{err}");
        let task: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&out).expect("task written"))
                .expect("task JSON");
        let poses = task["poses"].as_array().expect("poses");
        assert_eq!(poses.len(), 5, "five fingers");
        for b in poses {
            assert_eq!(b.as_array().expect("frames").len(), n, "--select {n}");
        }
    }
}

/// Item 7 for the image commands: an unusable output (under a file, or a folder given where a
/// file is written) is refused before any frame is tracked or rendered, naming the path.
#[test]
fn track_render_and_demo_check_their_output_first() {
    let d = tempfile::tempdir().expect("tempdir");
    let blocker = d.path().join("a_file");
    std::fs::write(&blocker, "not a folder").expect("write");
    let under_file = blocker.join("out.json");
    let cam = fixture("camera.yml");
    let labels = fixture("labels.json");
    let track = |out: &Path, format: &str| {
        fails_with(
            &[
                "track",
                FIXTURE,
                "--camera",
                s(&cam),
                "--marker-size",
                "9",
                "--labels",
                s(&labels),
                "--format",
                format,
                "-o",
                s(out),
            ],
            1,
        )
    };
    let err = track(&under_file, "json");
    assert!(err.contains("a_file"), "{err}");
    assert!(!err.contains("tracked"), "tracking ran first: {err}");
    let err = track(d.path(), "json");
    assert!(err.contains("is a folder"), "{err}");
    let err = track(&blocker, "thesis");
    assert!(err.contains("not a folder"), "{err}");

    let task = d.path().join("task.json");
    let (o, _) = run_within(
        &["gen-data", "--poses", "5", "-o", s(&task)],
        Duration::from_secs(60),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = fails_with(
        &[
            "render",
            s(&task),
            "--camera",
            s(&cam),
            "-o",
            s(&under_file),
        ],
        1,
    );
    assert!(err.contains("a_file"), "{err}");
    let err = fails_with(&["demo", "-o", s(&under_file)], 1);
    assert!(err.contains("a_file"), "{err}");
    assert_eq!(
        std::fs::read_to_string(&blocker).expect("file"),
        "not a folder"
    );
}
