use bidirlab::scene::builtin;
use glam::{Vec2, Vec3, Vec3A};
use obvhs::{
    ray::{Ray, RayHit},
    rt_triangle::RtTriangle,
    BvhBuildParams,
};
fn main() {
    let scene = builtin::open("cornell-box").unwrap();
    let tris: Vec<obvhs::triangle::Triangle> = scene
        .triangles
        .iter()
        .map(|t| obvhs::triangle::Triangle {
            v0: t.p[0].into(),
            v1: t.p[1].into(),
            v2: t.p[2].into(),
        })
        .collect();
    for (name, params) in [
        ("fast", BvhBuildParams::fast_build()),
        ("medium", BvhBuildParams::medium_build()),
        ("slow", BvhBuildParams::slow_build()),
    ] {
        let bvh =
            obvhs::bvh2::builder::build_bvh2_from_tris(&tris, params, &mut Default::default());
        let rt: Vec<RtTriangle> = bvh
            .primitive_indices
            .iter()
            .map(|&i| RtTriangle::from(&tris[i as usize]))
            .collect();
        let mut rng = bidirlab::sampler::Pcg32::new(1, 2);
        let n = 2_000_000;
        let rays: Vec<(Vec3, Vec3)> = (0..n)
            .map(|_| {
                let o = Vec3::new(
                    rng.next_f32() - 0.5,
                    rng.next_f32() - 0.5,
                    rng.next_f32() - 0.5,
                ) * 1.6;
                let d = bidirlab::math::square_to_uniform_sphere(Vec2::new(
                    rng.next_f32(),
                    rng.next_f32(),
                ));
                (o, d)
            })
            .collect();
        let t = std::time::Instant::now();
        let mut hits = 0;
        for (o, d) in &rays {
            let mut h = RayHit::none();
            if bvh.ray_traverse(
                Ray::new(Vec3A::from(*o), Vec3A::from(*d), 0.0, f32::INFINITY),
                &mut h,
                |r, i| rt[i].intersect(r),
            ) {
                hits += 1;
            }
        }
        let e = t.elapsed().as_secs_f64();
        println!(
            "bvh2 {name} closest: {:.2} M rays/s ({hits}) nodes {}",
            n as f64 / e * 1e-6,
            bvh.nodes.len()
        );
        let cw =
            obvhs::cwbvh::builder::build_cwbvh_from_tris(&tris, params, &mut Default::default());
        let rt: Vec<RtTriangle> = cw
            .primitive_indices
            .iter()
            .map(|&i| RtTriangle::from(&tris[i as usize]))
            .collect();
        let t = std::time::Instant::now();
        let mut hits = 0;
        for (o, d) in &rays {
            let mut h = RayHit::none();
            if cw.ray_traverse(
                Ray::new(Vec3A::from(*o), Vec3A::from(*d), 0.0, f32::INFINITY),
                &mut h,
                |r, i| rt[i].intersect(r),
            ) {
                hits += 1;
            }
        }
        let e = t.elapsed().as_secs_f64();
        println!(
            "cwbvh {name} closest: {:.2} M rays/s ({hits}) nodes {}",
            n as f64 / e * 1e-6,
            cw.nodes.len()
        );
    }
}
