//! The parallel collapse into wide trees gives bit for bit the tree of a single thread: same nodes, same
//! triangle blocks, same order, same depth.

mod common;

use boxwood::wide::{Bvh4, Bvh8, TriPacket, WideNode};
use boxwood::{BuildConfig, BuilderKind, Bvh, TriangleMesh};
use common::{load_shared, sphere, triangle_soup, Rng};

/// Every bit of a wide tree: nodes (boxes, children, counts), blocks (corners, which may be NaN, and
/// prim ids), depth.
fn bits<const W: usize, const P: usize>(
    nodes: &[WideNode<W>],
    packets: &[TriPacket<P>],
    depth: u32,
) -> (Vec<u32>, Vec<u32>, u32) {
    let nodes = nodes
        .iter()
        .flat_map(|n| {
            let bounds = n.bounds.iter().flatten().map(|x| x.to_bits());
            bounds.chain(n.child).chain(n.count).collect::<Vec<_>>()
        })
        .collect();
    let blocks = packets
        .iter()
        .flat_map(|p| {
            let corners = p.corners.iter().flatten().flatten().map(|x| x.to_bits());
            corners.chain(p.prims).collect::<Vec<_>>()
        })
        .collect();
    (nodes, blocks, depth)
}

fn lanes_used<const P: usize>(blocks: &[TriPacket<P>]) -> usize {
    blocks.iter().map(|p| p.len()).sum()
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

/// Collapses one tree on 1, 2 and 3 threads into both widths and asserts the results are identical.
fn same_on_any_thread_count(mesh: &TriangleMesh, config: &BuildConfig, context: &str) {
    let bvh = Bvh::build(&mesh.triangle_bounds(), config).unwrap();
    let collapse = |threads: usize| {
        pool(threads).install(|| {
            let (w8, w4) = (
                Bvh8::from_bvh(&bvh, mesh).unwrap(),
                Bvh4::from_bvh(&bvh, mesh).unwrap(),
            );
            for lanes in [lanes_used(w8.packets()), lanes_used(w4.packets())] {
                assert_eq!(lanes, mesh.triangle_count(), "{context}: a triangle lost");
            }
            (
                bits(w8.nodes(), w8.packets(), w8.depth()),
                bits(w4.nodes(), w4.packets(), w4.depth()),
            )
        })
    };
    let single = collapse(1);
    for threads in [2, 3] {
        let parallel = collapse(threads);
        assert!(
            parallel.0 == single.0,
            "{context}: Bvh8 on {threads} threads differs"
        );
        assert!(
            parallel.1 == single.1,
            "{context}: Bvh4 on {threads} threads differs"
        );
    }
}

fn configs() -> [BuildConfig; 3] {
    [
        BuildConfig::default(),
        BuildConfig::new(BuilderKind::Lbvh),
        BuildConfig {
            max_leaf_size: 16,
            ..Default::default()
        },
    ]
}

#[test]
fn random_meshes_collapse_the_same_on_any_thread_count() {
    let mut rng = Rng(0xC011A95E);
    // Large enough that the collapse splits into parallel tasks, and a closed mesh.
    let meshes = [
        ("soup", triangle_soup(&mut rng, 60_000, 100.0, 1.0)),
        ("small soup", triangle_soup(&mut rng, 50, 10.0, 1.0)),
        ("sphere", sphere(6)),
    ];
    for (name, mesh) in &meshes {
        for (i, config) in configs().iter().enumerate() {
            same_on_any_thread_count(mesh, config, &format!("{name} config {i}"));
        }
    }
}

#[test]
fn real_mesh_collapses_the_same_on_any_thread_count() {
    let Some(mesh) = load_shared("dragon_res2") else {
        return;
    };
    for (i, config) in configs().iter().enumerate() {
        same_on_any_thread_count(&mesh, config, &format!("dragon_res2 config {i}"));
    }
}
