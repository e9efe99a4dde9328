//! `angles.csv` and `angles.npz` beside `anglesTest.txt`: `solve` (LM and GA) writes the same
//! numbers in all three, the columns named like the URDF's revolute joints.

use std::path::Path;
use std::process::Command;

fn ok(args: &[&str]) {
    let o = Command::new(env!("CARGO_BIN_EXE_handsynth"))
        .args(args)
        .output()
        .expect("binary runs");
    assert!(
        o.status.success(),
        "handsynth {args:?} failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// `anglesTest.txt` as `[joint][frame]`: one `{a, b, ...}` line per joint.
fn thesis_angles(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .expect("anglesTest.txt")
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.trim()
                .trim_start_matches('{')
                .trim_end_matches('}')
                .split(',')
                .map(|x| x.trim().parse::<f64>().expect("a number"))
                .collect()
        })
        .collect()
}

/// The names of the `revolute` joints of a URDF, in file order.
fn urdf_revolute_names(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).expect("model.urdf");
    text.split("<joint ")
        .skip(1)
        .filter(|tag| {
            tag.split('>')
                .next()
                .is_some_and(|t| t.contains("type=\"revolute\""))
        })
        .map(|tag| {
            let rest = &tag[tag.find("name=\"").expect("a name") + 6..];
            rest[..rest.find('"').expect("closing quote")].to_string()
        })
        .collect()
}

/// `angles.csv` as its header and `[frame][joint]` (`None` for an empty cell), checking the
/// frame column counts 0, 1, ...
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<Option<f64>>>) {
    let text = std::fs::read_to_string(path).expect("angles.csv");
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("a header")
        .split(',')
        .map(String::from)
        .collect();
    assert_eq!(header[0], "frame");
    let rows: Vec<Vec<Option<f64>>> = lines
        .enumerate()
        .map(|(f, l)| {
            let cells: Vec<&str> = l.split(',').collect();
            assert_eq!(cells.len(), header.len(), "row {f}: {l}");
            assert_eq!(cells[0], f.to_string());
            cells[1..]
                .iter()
                .map(|c| (!c.is_empty()).then(|| c.parse::<f64>().expect("a number")))
                .collect()
        })
        .collect();
    (header[1..].to_vec(), rows)
}

/// Checks OUT's angles.csv and angles.npz against its anglesTest.txt and model.urdf.
fn check_out(out: &Path, frames: usize) {
    let (names, rows) = read_csv(&out.join("angles.csv"));
    assert_eq!(names, urdf_revolute_names(&out.join("model.urdf")));
    let thesis = thesis_angles(&out.join("anglesTest.txt"));
    assert_eq!(thesis.len(), names.len(), "one anglesTest line per joint");
    assert_eq!(rows.len(), frames);
    for (f, row) in rows.iter().enumerate() {
        for (j, q) in row.iter().enumerate() {
            let q = q.unwrap_or_else(|| panic!("frame {f}, {}: empty cell", names[j]));
            let t = thesis[j][f];
            assert!(
                (q - t).abs() <= 1e-12 * t.abs().max(1.0),
                "frame {f}, {}: csv {q} vs anglesTest {t}",
                names[j]
            );
        }
    }
    let mut npz = npyz::npz::NpzArchive::open(out.join("angles.npz")).expect("angles.npz");
    let arr = npz.by_name("angles").expect("read").expect("`angles`");
    assert_eq!(arr.shape(), &[frames as u64, names.len() as u64]);
    let v: Vec<f64> = arr.into_vec().expect("float64");
    for (f, row) in rows.iter().enumerate() {
        for (j, q) in row.iter().enumerate() {
            assert_eq!(Some(v[f * names.len() + j]), *q, "npz frame {f}, joint {j}");
        }
    }
    let n: Vec<String> = npz
        .by_name("joint_names")
        .expect("read")
        .expect("`joint_names`")
        .into_vec()
        .expect("unicode");
    assert_eq!(n, names);
    let fr: Vec<i64> = npz
        .by_name("frame")
        .expect("read")
        .expect("`frame`")
        .into_vec()
        .expect("int64");
    assert_eq!(fr, (0..frames as i64).collect::<Vec<_>>());
}

#[test]
fn solve_writes_angles_csv_and_npz_equal_to_the_thesis_file() {
    let dir = tempfile::tempdir().expect("tmp");
    let task = dir.path().join("t.json");
    ok(&[
        "gen-data",
        "--subject",
        "--seed",
        "3",
        "--poses",
        "30",
        "-o",
        s(&task),
    ]);
    // 30 frames: the whole hand's 26 axes need at least 27 (thesis eq. 5.3).
    let out = dir.path().join("fit");
    ok(&["solve", s(&task), "-o", s(&out)]);
    check_out(&out, 30);
    let (names, _) = read_csv(&out.join("angles.csv"));
    assert_eq!(names.len(), 26);
    assert_eq!(names[0], "common_FE");
    assert!(names.iter().any(|n| n == "index_MCP_FE"), "{names:?}");
}

#[test]
fn ga_writes_angles_for_the_best_and_each_solution() {
    let dir = tempfile::tempdir().expect("tmp");
    let task = dir.path().join("t.json");
    ok(&[
        "gen-data",
        "--subject",
        "--seed",
        "2",
        "--poses",
        "45",
        "-o",
        s(&task),
    ]);
    // Seeded from the nominal hand's LM fit, so the square task (45 frames for index and
    // middle) has an exact solution to write.
    let out = dir.path().join("ga");
    ok(&[
        "solve",
        "-S",
        "ga",
        "-i",
        "nominal",
        "-f",
        "index,middle",
        "-p",
        "6",
        "-g",
        "2",
        "--keep-going",
        "--local-iterations",
        "8",
        "--seed",
        "5",
        s(&task),
        "-o",
        s(&out),
    ]);
    check_out(&out, 45);
    let sols = out.join("solutions");
    let listed: Vec<String> = std::fs::read_dir(&sols)
        .expect("solutions/")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    let jsons: Vec<&String> = listed.iter().filter(|n| n.ends_with(".json")).collect();
    assert!(!jsons.is_empty(), "no solution written: {listed:?}");
    for json in jsons {
        let stem = json.trim_end_matches(".json");
        let (names, rows) = read_csv(&sols.join(format!("{stem}.angles.csv")));
        assert_eq!(
            names,
            urdf_revolute_names(&sols.join(format!("{stem}.urdf")))
        );
        assert_eq!(rows.len(), 45);
        assert!(
            rows[0].iter().all(|q| *q == Some(0.0)),
            "frame 0 is the reference"
        );
        assert!(sols.join(format!("{stem}.angles.npz")).is_file());
    }
}
