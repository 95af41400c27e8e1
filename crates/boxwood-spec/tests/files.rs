//! `.rays` and `.hits` files: round trips, and rejection of damaged or foreign files.

use boxwood_spec::{
    decode_hits, decode_rays, encode_hits, encode_rays, load_hits, load_rays, read_rays, save_hits,
    save_rays, write_hits, Hits, SpecError, SpecRay,
};

fn some_rays() -> Vec<SpecRay> {
    (0..1000)
        .map(|i| {
            let x = i as f32;
            SpecRay {
                origin: [x, -x, 0.5 * x],
                direction: [f32::MIN_POSITIVE, -0.0, 1.0 / (x + 1.0)],
            }
        })
        .collect()
}

fn some_hits() -> Hits {
    let mut hits = Hits::misses(5);
    hits.t[1] = 2.5;
    hits.prim[1] = 7;
    hits.t[3] = 0.0; // occluded
    hits.prim[3] = 0;
    hits
}

fn temp_path(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("boxwood-spec-{}-{name}", std::process::id()))
}

#[test]
fn rays_round_trip_bit_exactly() {
    let rays = some_rays();
    let bytes = encode_rays(&rays).unwrap();
    assert_eq!(bytes.len(), 16 + rays.len() * 24);
    assert_eq!(&bytes[..8], b"ABRAYS01");
    assert_eq!(&bytes[8..12], &1000u32.to_le_bytes());
    assert_eq!(&bytes[12..16], &[0; 4]);
    // Ray 1, origin x = 1.0, little-endian.
    assert_eq!(&bytes[16 + 24..16 + 28], &1.0f32.to_le_bytes());
    let back = decode_rays(&bytes).unwrap();
    let bits = |r: &[SpecRay]| -> Vec<u32> {
        r.iter()
            .flat_map(|r| r.origin.into_iter().chain(r.direction))
            .map(f32::to_bits)
            .collect()
    };
    assert_eq!(bits(&back), bits(&rays)); // -0.0 survives
    assert_eq!(read_rays(&bytes[..]).unwrap(), rays);
    assert!(decode_rays(&encode_rays(&[]).unwrap()).unwrap().is_empty());

    let path = temp_path("round.rays");
    save_rays(&path, &rays).unwrap();
    assert_eq!(load_rays(&path).unwrap(), rays);
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn hits_round_trip() {
    let hits = some_hits();
    assert_eq!(hits.hit_count(), 2);
    let bytes = encode_hits(&hits).unwrap();
    assert_eq!(bytes.len(), 16 + 5 * 8);
    assert_eq!(&bytes[..8], b"ABHITS01");
    // All distances first, then all ids.
    assert_eq!(&bytes[16..20], &f32::INFINITY.to_le_bytes());
    assert_eq!(&bytes[16 + 20..16 + 24], &u32::MAX.to_le_bytes());
    assert_eq!(decode_hits(&bytes).unwrap(), hits);

    let mut buf = Vec::new();
    write_hits(&mut buf, &hits).unwrap();
    assert_eq!(buf, bytes);
    let path = temp_path("round.hits");
    save_hits(&path, &hits).unwrap();
    assert_eq!(load_hits(&path).unwrap(), hits);
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn hits_with_unequal_lengths_are_refused() {
    let mut hits = some_hits();
    hits.prim.pop();
    let e = encode_hits(&hits).unwrap_err();
    assert!(
        matches!(e, SpecError::LengthMismatch { t: 5, prim: 4 }),
        "{e}"
    );
}

#[test]
fn truncated_files_are_rejected_with_sizes() {
    let bytes = encode_rays(&some_rays()).unwrap();
    let e = decode_rays(&bytes[..bytes.len() - 1]).unwrap_err();
    assert!(
        matches!(
            e,
            SpecError::Truncated {
                expected: 24016,
                actual: 24015,
                ..
            }
        ),
        "{e}"
    );
    let msg = e.to_string();
    assert!(
        msg.contains("24016") && msg.contains("24015") && msg.contains("n = 1000"),
        "{msg}"
    );
    // Every cut, header included, is an error and never a panic.
    for len in (0..bytes.len()).step_by(7) {
        assert!(decode_rays(&bytes[..len]).is_err(), "length {len}");
    }
    let e = decode_rays(&bytes[..10]).unwrap_err();
    assert!(
        matches!(
            e,
            SpecError::Truncated {
                expected: 16,
                actual: 10,
                ..
            }
        ),
        "{e}"
    );

    let hits = encode_hits(&some_hits()).unwrap();
    for len in 0..hits.len() {
        assert!(
            matches!(decode_hits(&hits[..len]), Err(SpecError::Truncated { .. })),
            "length {len}"
        );
    }
}

#[test]
fn trailing_bytes_are_rejected() {
    let mut bytes = encode_hits(&some_hits()).unwrap();
    bytes.push(0);
    let e = decode_hits(&bytes).unwrap_err();
    assert!(
        matches!(e, SpecError::TrailingBytes { extra: 1, .. }),
        "{e}"
    );
}

#[test]
fn bad_magic_and_flags_are_rejected() {
    let rays = encode_rays(&some_rays()).unwrap();
    // A .rays file is not a .hits file, and vice versa.
    let e = decode_hits(&rays).unwrap_err();
    assert!(matches!(e, SpecError::BadMagic { .. }), "{e}");
    assert!(e.to_string().contains("ABRAYS01"), "{e}");
    assert!(matches!(
        decode_rays(&encode_hits(&some_hits()).unwrap()),
        Err(SpecError::BadMagic { .. })
    ));
    let mut binary = rays.clone();
    binary[..8].copy_from_slice(&[0xff, 0, b'A', b'B', 1, 2, 3, 4]);
    let e = decode_rays(&binary).unwrap_err();
    assert!(e.to_string().contains("\\xff"), "{e}");

    let mut flagged = rays;
    flagged[12] = 1;
    let e = decode_rays(&flagged).unwrap_err();
    assert!(matches!(e, SpecError::BadFlags { flags: 1, .. }), "{e}");
}

#[test]
fn file_errors_name_the_file() {
    let path = temp_path("missing.rays");
    let e = load_rays(&path).unwrap_err();
    assert!(e.to_string().contains("missing.rays"), "{e}");
    let path = temp_path("short.hits");
    std::fs::write(&path, b"ABHITS01\x05\0\0\0\0\0\0\0").unwrap();
    let e = load_hits(&path).unwrap_err();
    std::fs::remove_file(&path).unwrap();
    let msg = e.to_string();
    assert!(
        msg.contains("short.hits") && msg.contains("56") && msg.contains("16"),
        "{msg}"
    );
}
