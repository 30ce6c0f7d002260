//! The official benchmark's own test case (`test_2`, nthresh 5): every printed figure within
//! 0.005, as the data README allows for the original matcher's randomness.

use bsds::{MAX_DIST, collect, evaluate_image, load_ground_truth};
use std::path::PathBuf;

fn conformance() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/bsds500/conformance")
}

fn numbers(name: &str) -> Vec<Vec<f64>> {
    std::fs::read_to_string(conformance().join("expected").join(name))
        .unwrap()
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect()
}

fn close(what: &str, got: f64, want: f64) {
    assert!((got - want).abs() <= 0.005, "{what}: got {got:.6}, expected {want:.6}");
}

#[test]
fn reproduces_the_official_test_case() {
    let dir = conformance();
    let ids = ["2018", "3063", "5096", "6046", "8068"];
    let counts: Vec<_> = ids
        .iter()
        .map(|id| {
            let img = image_grey(&dir.join("png").join(format!("{id}.png")));
            let gts = load_ground_truth(&dir.join("groundTruth").join(format!("{id}.mat"))).unwrap();
            evaluate_image(&img.2, img.0, img.1, &gts, 5, MAX_DIST, true)
        })
        .collect();
    let s = collect(&counts);
    let bdry = &numbers("eval_bdry.txt")[0];
    close("ODS threshold", s.ods.threshold, bdry[0]);
    close("ODS R", s.ods.recall, bdry[1]);
    close("ODS P", s.ods.precision, bdry[2]);
    close("ODS F", s.ods.f, bdry[3]);
    close("OIS R", s.ois.recall, bdry[4]);
    close("OIS P", s.ois.precision, bdry[5]);
    close("OIS F", s.ois.f, bdry[6]);
    close("AP", s.ap, bdry[7]);
    for (row, t) in numbers("eval_bdry_thr.txt").iter().zip(&s.per_threshold) {
        close("threshold", t.threshold, row[0]);
        close(&format!("R at {}", row[0]), t.recall, row[1]);
        close(&format!("P at {}", row[0]), t.precision, row[2]);
        close(&format!("F at {}", row[0]), t.f, row[3]);
    }
    for (row, im) in numbers("eval_bdry_img.txt").iter().zip(&s.per_image) {
        assert_eq!(im.index as f64, row[0]);
        close(&format!("image {} threshold", row[0]), im.best.threshold, row[1]);
        close(&format!("image {} R", row[0]), im.best.recall, row[2]);
        close(&format!("image {} P", row[0]), im.best.precision, row[3]);
        close(&format!("image {} F", row[0]), im.best.f, row[4]);
    }
}

/// Reads an 8-bit PNG as values/255 (the benchmark's `double(imread(f))/255`).
fn image_grey(p: &std::path::Path) -> (usize, usize, Vec<f64>) {
    let img = image::open(p).unwrap().to_luma8();
    (img.width() as usize, img.height() as usize, img.as_raw().iter().map(|&v| v as f64 / 255.0).collect())
}

#[test]
fn ground_truth_mat_equals_the_png_copies() {
    let dir = conformance();
    let gts = load_ground_truth(&dir.join("groundTruth/5096.mat")).unwrap();
    assert_eq!(gts.len(), 5);
    for (k, g) in gts.iter().enumerate() {
        let png = image::open(dir.join(format!("boundaries/5096_{}.png", k + 1))).unwrap().to_luma8();
        assert_eq!((png.width() as usize, png.height() as usize), (g.width, g.height));
        let want: Vec<bool> = png.as_raw().iter().map(|&v| v != 0).collect();
        assert_eq!(g.data, want, "annotator {}", k + 1);
    }
}

#[test]
fn wrong_layouts_are_named() {
    let tmp = std::env::temp_dir().join(format!("ravs-bsds-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let bad = tmp.join("bad.mat");
    std::fs::write(&bad, b"not a mat file").unwrap();
    let e = load_ground_truth(&bad).unwrap_err().to_string();
    assert!(e.contains("bad.mat") && e.contains("not a MATLAB 5 .mat file"), "{e}");
    let mut truncated = std::fs::read(conformance().join("groundTruth/2018.mat")).unwrap();
    truncated.truncate(truncated.len() / 2);
    let cut = tmp.join("cut.mat");
    std::fs::write(&cut, &truncated).unwrap();
    let e = load_ground_truth(&cut).unwrap_err().to_string();
    assert!(e.contains("cut.mat") && e.contains("at byte"), "{e}");
    std::fs::remove_dir_all(&tmp).unwrap();
}
