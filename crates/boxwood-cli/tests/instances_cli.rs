//! `render --scene forest` and `bench --instances` end to end, small.

mod common;

use common::stdout_of;

#[test]
fn forest_renders_a_png_of_instances() {
    let dir = std::env::temp_dir().join(format!("boxwood-forest-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join("forest.png");
    let text = stdout_of(&[
        "render",
        "--scene",
        "forest",
        "--instances",
        "300",
        "--width",
        "48",
        "--height",
        "32",
        "--spp",
        "1",
        "--max-bounces",
        "1",
        "-o",
        png.to_str().unwrap(),
    ]);
    assert!(
        text.starts_with("forest of 300 spot: 1,756,802 triangles"),
        "{text}"
    );
    assert!(text.contains("Mrays/s"), "{text}");
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut rgb = vec![0; reader.output_buffer_size().unwrap()];
    reader.next_frame(&mut rgb).unwrap();
    // Cows (warm) and sky (blue) both show: the instances were traced, not just the sky and ground.
    let pixels: Vec<&[u8]> = rgb.chunks(3).collect();
    let warm = pixels
        .iter()
        .filter(|p| p[0] as i32 > p[2] as i32 + 25)
        .count();
    let blue = pixels
        .iter()
        .filter(|p| p[2] as i32 > p[0] as i32 + 25)
        .count();
    assert!(warm > 20 && blue > 20, "{warm} warm, {blue} blue pixels");
}

#[test]
fn bench_instances_prints_json_lines() {
    let text = stdout_of(&[
        "bench",
        "--instances",
        "100",
        "spot",
        "--passes",
        "1",
        "--json",
    ]);
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    let tlas = lines
        .iter()
        .find(|v| v["kind"] == "tlas")
        .expect("a TLAS line");
    assert_eq!(tlas["instances"], 100);
    assert!(tlas["tlas_build_ms"].as_f64().unwrap() > 0.0);
    assert_eq!(
        (tlas["tlas_leaves"].as_u64(), tlas["tlas_nodes"].as_u64()),
        (Some(100), Some(199))
    );
    let memory = lines
        .iter()
        .find(|v| v["kind"] == "memory")
        .expect("a memory line");
    // 100 copies of spot flatten without extrapolation, and cost far more than one BLAS.
    assert_eq!(memory["extrapolated"], false);
    assert!(memory["memory_ratio"].as_f64().unwrap() > 30.0, "{memory}");
    // The instanced scene is traced over the binned SAH's TLAS and over the LBVH's.
    for (kind, count) in [("instanced", 8), ("flattened", 4)] {
        let traces: Vec<_> = lines.iter().filter(|v| v["kind"] == kind).collect();
        assert_eq!(
            traces.len(),
            count,
            "{kind}: closest and occlusion, 1 and all threads"
        );
        assert!(traces
            .iter()
            .all(|v| v["mrays_per_s"].as_f64().unwrap() > 0.0));
    }
    // The same rays see the same scene both ways.
    let hits = |kind: &str| {
        lines
            .iter()
            .find(|v| v["kind"] == kind && v["query"] == "closest")
            .unwrap()["hits"]
            .as_u64()
            .unwrap()
    };
    let (a, b) = (hits("instanced"), hits("flattened"));
    assert!(a > 1000 && a.abs_diff(b) * 1000 <= a, "{a} vs {b} hits");
    // Whichever builder made the TLAS, the rays hit the same surfaces.
    let [sah, lbvh] = ["sah", "lbvh"].map(|builder| {
        lines
            .iter()
            .find(|v| v["tlas_builder"] == builder && v["query"] == "closest")
            .unwrap()["hits"]
            .clone()
    });
    assert_eq!(sah, lbvh);
}
