//! `hagg render`: size, determinism, distinguishable labels, clear errors.

use super::common::{run, sample, tempdir};
use hagg::cloud::{Column, Property, Source, Values};
use hagg::synthetic::{self, Order, Shape};

fn decode(path: &std::path::Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

/// Two unit spheres side by side along x, labelled 0 and 1 (and a few points labelled -1).
fn two_labelled_spheres(dir: &std::path::Path) -> std::path::PathBuf {
    let mut s = synthetic::sample(Shape::Sphere, 20_000, 0.0, Order::Shuffled, 4);
    let mut label = Vec::with_capacity(s.xyz.len());
    for (i, p) in s.xyz.iter_mut().enumerate() {
        let left = i % 2 == 0;
        p[0] += if left { -1.5 } else { 1.5 };
        label.push(if i % 997 == 0 {
            -1
        } else if left {
            0
        } else {
            1
        });
    }
    let mut cloud = synthetic::to_cloud(&s, true);
    if let Source::Ply(d) = &mut cloud.source {
        d.elements[0].properties.push(Property {
            name: "label".into(),
            values: Values::Scalar(Column::I32(label)),
        });
    }
    let path = dir.join("two.ply");
    hagg::io::write_cloud(&path, &cloud, &[], &Default::default()).unwrap();
    path
}

#[test]
fn size_is_honoured_and_labels_differ() {
    let dir = tempdir("render-labels");
    let input = two_labelled_spheres(&dir);
    let out = dir.join("two.png");
    let (code, _, err) = run(&[
        &"render", &input, &"-o", &out, &"--view", &"top", &"--size", &"640x400",
    ]);
    assert_eq!(code, 0, "{err}");
    let (w, h, rgb) = decode(&out);
    assert_eq!((w, h), (640, 400));
    // The spheres' centres project to about a quarter and three quarters of the width.
    let px = |x: u32, y: u32| {
        let at = ((y * w + x) * 3) as usize;
        [rgb[at], rgb[at + 1], rgb[at + 2]]
    };
    let mid = 400 / 2 + 10;
    let (a, b) = (px(w / 4 + 10, mid), px(3 * w / 4 - 10, mid));
    let d = hagg::render::color::distance(a, b);
    assert!(d > 60.0, "labels 0 and 1 drawn {a:?} and {b:?}");
    let background = px(w / 2, mid);
    assert!(
        hagg::render::color::distance(a, background) > 40.0,
        "{a:?} vs background"
    );
}

#[test]
fn same_input_gives_the_same_bytes_for_any_thread_count() {
    let dir = tempdir("render-determinism");
    let input = sample("b9_training.ply");
    let outs: Vec<_> = ["1", "2", "2"]
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let out = dir.join(format!("{i}.png"));
            let (code, _, err) = run(&[
                &"render",
                &input,
                &"-o",
                &out,
                &"--threads",
                t,
                &"--views",
                &"iso,top,front,side",
            ]);
            assert_eq!(code, 0, "{err}");
            std::fs::read(out).unwrap()
        })
        .collect();
    assert_eq!(outs[0], outs[1]);
    assert_eq!(outs[1], outs[2]);
}

#[test]
fn every_colouring_renders() {
    let dir = tempdir("render-colourings");
    for (input, by) in [
        (sample("autzen_trim.laz"), "classification"),
        (sample("autzen_trim.laz"), "rgb"),
        (sample("autzen_trim.laz"), "intensity"),
        (sample("armadillo.ply"), "z"),
    ] {
        let out = dir.join(format!("{by}.png"));
        let (code, _, err) = run(&[
            &"render",
            &input,
            &"-o",
            &out,
            &"--color-by",
            &by,
            &"--size",
            &"300x200",
        ]);
        assert_eq!(code, 0, "{by}: {err}");
        let (_, _, rgb) = decode(&out);
        let distinct: std::collections::HashSet<&[u8]> = rgb.chunks(3).collect();
        assert!(distinct.len() > 20, "{by}: only {} colours", distinct.len());
    }
}

#[test]
fn features_can_draw_its_result() {
    let dir = tempdir("render-features");
    let (out, png) = (dir.join("o.ply"), dir.join("o.png"));
    let (code, _, err) = run(&[
        &"features",
        &sample("armadillo.ply"),
        &"-o",
        &out,
        &"--png",
        &png,
        &"-q",
    ]);
    assert_eq!(code, 0, "{err}");
    let (w, h, _) = decode(&png);
    assert_eq!((w, h), (1200, 900));
}

#[test]
fn bad_requests_get_clear_errors() {
    let dir = tempdir("render-errors");
    let out = dir.join("x.png");
    let (code, _, err) = run(&[
        &"render",
        &sample("b9_training.ply"),
        &"-o",
        &out,
        &"--color-by",
        &"nope",
    ]);
    assert_ne!(code, 0);
    assert!(
        err.contains("no property 'nope'") && err.contains("label") && err.contains("red"),
        "{err}"
    );
    let empty = super::common::conformance("ply/empty_ok_ascii.ply");
    let (code, _, err) = run(&[&"render", &empty, &"-o", &out]);
    assert_ne!(code, 0);
    assert!(err.contains("nothing to render"), "{err}");
    let nan = dir.join("nan.ply");
    std::fs::write(&nan, "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\nnan 0 0\n0 inf 0\n").unwrap();
    let (code, _, err) = run(&[&"render", &nan, &"-o", &out]);
    assert_ne!(code, 0);
    assert!(err.contains("no point has finite coordinates"), "{err}");
    let (code, _, err) = run(&[
        &"render",
        &sample("b9_training.ply"),
        &"-o",
        &out,
        &"--size",
        &"12x9000000",
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("--size"), "{err}");
    assert!(!out.exists());
}
