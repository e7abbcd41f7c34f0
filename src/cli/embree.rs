//! `bidirlab bench --embree`: our BVH against Embree (inside Mitsuba 3) ray for ray: the rays
//! `mis` traces on a scene, through both traversals on the same triangles, single-threaded,
//! with how often the two find the same hits (bench/mitsuba/traversal_bench.py is Mitsuba's
//! side).

use super::bench::BenchOptions;
use super::embree_single_ray::EmbreeScene;
use super::script::Script;
use bidirlab::bench::{
    export_traversal, f32_bytes, height_field, integrator_rays, median, queries_timed, trace_all,
    u32_bytes, write_npy,
};
use bidirlab::scene::{builtin, MaterialModel, Scene};
use bidirlab::tracer::LoggedRay;
use serde_json::Value;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::Arc;

/// The recorded rays: `mis` (the bench's depth, 8 segments) on passes of a square image.
const RAY_IMAGE: u32 = 128;
const RAY_PASSES: u64 = 8;

/// The scene for a name: `height-field` (the bench's, --grid), `glass-ball` (written by
/// bench/scenes/make_scenes.py into `dir`), else a built-in scene or a file.
fn open_scene(name: &str, grid: u32, dir: &Path) -> Result<Scene, String> {
    match name {
        "height-field" => Ok(height_field(grid)),
        "glass-ball" => {
            let status = Command::new("python3")
                .args(["bench/scenes/make_scenes.py", "glass-ball", "-o"])
                .arg(dir)
                .stdout(Stdio::null())
                .status()
                .map_err(|e| format!("cannot run python3 to write glass-ball: {e}"))?;
            if !status.success() {
                return Err("bench/scenes/make_scenes.py glass-ball failed".into());
            }
            builtin::open(&dir.join("glass-ball.gltf").to_string_lossy()).map_err(|e| e.to_string())
        }
        _ => builtin::open(name).map_err(|e| e.to_string()),
    }
}

/// (wall, CPU) rays/s of the closest-hit and the shadow queries, one pair a repeat.
type Runs = [Vec<(f64, f64)>; 2];

/// Our rates and Mitsuba's for one scene.
#[derive(Default)]
struct Rates {
    ours: Runs,
    /// Each Mitsuba variant's, by name.
    theirs: Vec<(String, Runs)>,
    /// Ours and Embree's single-ray rates by what the rays leave.
    kinds: Vec<KindRates>,
}

/// The rays of one [`RayKind`] and the medians of ours and Embree's single-ray rays per
/// CPU-second on them.
struct KindRates {
    kind: RayKind,
    rays: usize,
    ours: f64,
    embree: f64,
}

/// What a recorded ray leaves, for the rates by kind: rays that start on a dense glass object
/// visit several times the nodes of the others, in any BVH (README, "What a bounce in glass
/// costs").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum RayKind {
    /// A closest-hit ray from no triangle: the camera (or a punctual light).
    Camera,
    /// A closest-hit ray from any other surface: diffuse, glossy, or a blend of lobes (which
    /// may hold a mirror or glass lobe: a blend is not split by the lobe a ray took).
    Other,
    /// A closest-hit ray from a mirror, or from glass on the side its normal faces.
    SpecularOutward,
    /// A closest-hit ray from glass heading against its normal: into the object, or on through
    /// it (glTF's front faces face out of a closed mesh).
    InsideGlass,
    /// Any shadow ray.
    Shadow,
}

impl RayKind {
    const ALL: [RayKind; 5] = [
        RayKind::Camera,
        RayKind::Other,
        RayKind::SpecularOutward,
        RayKind::InsideGlass,
        RayKind::Shadow,
    ];

    fn of(scene: &Scene, r: &LoggedRay) -> RayKind {
        if r.shadow {
            return RayKind::Shadow;
        }
        if r.skip[0] as usize >= scene.triangles.len() {
            return RayKind::Camera;
        }
        match scene.material_of(r.skip[0]).model() {
            MaterialModel::Mirror => RayKind::SpecularOutward,
            MaterialModel::Dielectric => {
                if r.dir.dot(scene.geometric_normals[r.skip[0] as usize]) < 0.0 {
                    RayKind::InsideGlass
                } else {
                    RayKind::SpecularOutward
                }
            }
            _ => RayKind::Other,
        }
    }

    fn label(self) -> &'static str {
        match self {
            RayKind::Camera => "camera",
            RayKind::Other => "from any other surface",
            RayKind::SpecularOutward => "from a mirror or glass, outward",
            RayKind::InsideGlass => "from glass, inside it",
            RayKind::Shadow => "shadow",
        }
    }
}

pub fn embree(o: &BenchOptions) -> Result<(), String> {
    let scenes = if o.scenes.is_empty() {
        vec![
            "cornell-box".into(),
            "glass-ball".into(),
            "height-field".into(),
        ]
    } else {
        o.scenes.clone()
    };
    let dir = std::env::temp_dir().join(format!("bidirlab-embree-{}", std::process::id()));
    println!(
        "traversal against Embree (Mitsuba 3, bench/mitsuba/traversal_bench.py): the rays of \
         `mis` ({RAY_PASSES} passes of {RAY_IMAGE}², max depth 8) on each scene, the same \
         triangles and rays through both, 1 thread each, median of {} runs alternated; \
         M rays per CPU-second of the thread (per wall second in brackets); Mitsuba's LLVM \
         kernels compiled in an untimed run first",
        o.repeats
    );
    let mut agreements = Vec::new();
    let mut table = Vec::new();
    for name in &scenes {
        let scene_dir = dir.join(name.replace('/', "_"));
        std::fs::create_dir_all(&scene_dir).map_err(|e| format!("{}: {e}", scene_dir.display()))?;
        let scene = Arc::new(open_scene(name, o.grid, &scene_dir)?);
        let params = [("max_depth".to_string(), "8".to_string())];
        let (rays, _) = integrator_rays(&scene, "mis", &params, RAY_IMAGE, RAY_PASSES)?;
        let (closest, shadow): (Vec<LoggedRay>, Vec<LoggedRay>) =
            rays.into_iter().partition(|r| !r.shadow);
        // Mitsuba sees them in the same order: closest-hit rays first, then shadow rays.
        let ordered: Vec<LoggedRay> = closest.iter().chain(&shadow).copied().collect();
        export_traversal(&scene_dir, &scene, &ordered)
            .map_err(|e| format!("{}: {e}", scene_dir.display()))?;
        let rates = alternate(o, &scene, [&closest, &shadow], &scene_dir)?;
        table.push((
            name.clone(),
            scene.triangles.len(),
            closest.len(),
            shadow.len(),
            rates.0,
        ));
        agreements.push((name.clone(), rates.1));
        let _ = std::fs::remove_dir_all(&scene_dir);
    }
    let _ = std::fs::remove_dir_all(&dir);
    print_rates(&table);
    print_kinds(&table);
    print_agreement(&agreements);
    Ok(())
}

/// Times our queries and Mitsuba's in turn, `o.repeats` times each; returns the rates and
/// Mitsuba's agreement report.
fn alternate(
    o: &BenchOptions,
    scene: &Scene,
    sets: [&[LoggedRay]; 2],
    dir: &Path,
) -> Result<(Rates, Value), String> {
    let (mut script, ready) = Script::start(
        "traversal_bench.py",
        Command::new("python3")
            .arg("bench/mitsuba/traversal_bench.py")
            .arg(dir)
            .args(["--threads", "1"]),
    )?;
    if ready["threads"].as_u64() != Some(1) {
        return Err(format!("Dr.Jit did not take one thread: {ready}"));
    }
    let single = EmbreeScene::new(&scene.triangles.iter().map(|t| t.p).collect::<Vec<_>>())?;
    export_single_ray_answers(dir, &single, sets).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut rates = Rates::default();
    let mut single_rates: Runs = Default::default();
    for _ in 0..o.repeats.max(1) {
        for (k, set) in sets.iter().enumerate() {
            let (ours, embree) = time_pair(scene, &single, set, k == 1, 1);
            rates.ours[k].push(ours);
            single_rates[k].push(embree);
        }
        let run = script.run()?;
        for (variant, v) in run.as_object().into_iter().flatten() {
            let i = match rates.theirs.iter().position(|(n, _)| n == variant) {
                Some(i) => i,
                None => {
                    rates.theirs.push((variant.clone(), Default::default()));
                    rates.theirs.len() - 1
                }
            };
            for (k, query) in ["closest", "shadow"].iter().enumerate() {
                let q = &v[query];
                let pair = (
                    q["per_s"].as_f64().unwrap_or(0.0),
                    q["per_cpu_s"].as_f64().unwrap_or(0.0),
                );
                rates.theirs[i].1[k].push(pair);
            }
        }
    }
    rates.theirs.push(("embree_1".into(), single_rates));
    rates.kinds = rates_by_kind(o, scene, sets, &single);
    let agreement = script.finish(true)?.unwrap_or_default()["agreement"].clone();
    Ok((rates, agreement))
}

/// Ours, then Embree's single-ray queries, on `set` (shadow rays or closest-hit rays), each
/// run `loops` times over: their (wall, CPU) rays per second.
fn time_pair(
    scene: &Scene,
    single: &EmbreeScene,
    set: &[LoggedRay],
    shadow: bool,
    loops: usize,
) -> ((f64, f64), (f64, f64)) {
    let n = set.len() * loops;
    let (wall, cpu, _) = queries_timed(n, || (0..loops).map(|_| trace_all(scene, set)).sum());
    let ours = (wall, cpu.unwrap_or(wall));
    let (wall, cpu, _) = queries_timed(n, || {
        (0..loops)
            .map(|_| match shadow {
                true => set.iter().filter(|r| single.occluded(r)).count(),
                false => set.iter().filter(|r| single.closest(r).is_some()).count(),
            })
            .sum()
    });
    (ours, (wall, cpu.unwrap_or(wall)))
}

/// Our rays per CPU-second and Embree's single-ray rate on each kind of ray ([`RayKind`]),
/// alternated, medians of `o.repeats`; each timing runs its set often enough to cover 200 000
/// rays, so that small sets (rays inside glass: a few thousand) are timed over tens of
/// milliseconds too (a small set looped stays in cache, for both: the ratios are fair, the
/// rates a little optimistic).
fn rates_by_kind(
    o: &BenchOptions,
    scene: &Scene,
    [closest, shadow]: [&[LoggedRay]; 2],
    single: &EmbreeScene,
) -> Vec<KindRates> {
    let mut rows = Vec::new();
    for kind in RayKind::ALL {
        let from = if kind == RayKind::Shadow {
            shadow
        } else {
            closest
        };
        let set: Vec<LoggedRay> = from
            .iter()
            .filter(|r| RayKind::of(scene, r) == kind)
            .copied()
            .collect();
        if set.is_empty() {
            continue;
        }
        let loops = 200_000usize.div_ceil(set.len());
        let (mut ours, mut embree) = (Vec::new(), Vec::new());
        for _ in 0..o.repeats.max(1) {
            let (a, b) = time_pair(scene, single, &set, kind == RayKind::Shadow, loops);
            ours.push(a.1);
            embree.push(b.1);
        }
        rows.push(KindRates {
            kind,
            rays: set.len(),
            ours: median(ours),
            embree: median(embree),
        });
    }
    rows
}

fn print_kinds(table: &[Row]) {
    println!(
        "\n  by what the ray leaves (ours and Embree's single-ray queries, alternated, M rays per \
         CPU-second; glass: a dielectric material, inside = heading against its normal):"
    );
    println!(
        "  {:<14} {:<32} {:>8} {:>7} {:>8} {:>8} {:>7} {:>10}",
        "scene", "ray", "rays", "share", "ours", "1-ray", "ratio", "our time"
    );
    for (name, _, nc, ns, r) in table {
        // Our time on each kind, in seconds per run of all the rays.
        let time = |k: &KindRates| k.rays as f64 / k.ours;
        let total: f64 = r.kinds.iter().map(time).sum();
        for k in &r.kinds {
            println!(
                "  {:<14} {:<32} {:>8} {:>6.1}% {:>8.2} {:>8.2} {:>7.2} {:>9.1}%",
                name,
                k.kind.label(),
                k.rays,
                100.0 * k.rays as f64 / (nc + ns) as f64,
                k.ours * 1e-6,
                k.embree * 1e-6,
                k.ours / k.embree,
                100.0 * time(k) / total
            );
        }
    }
}

/// Embree's single-ray answers, for traversal_bench.py to compare with its packets':
/// `embree1_t.npy` (closest hit t, inf for a miss; shadow rays 0 when occluded, inf when not)
/// and `embree1_tri.npy` (the closest hit's triangle, u32::MAX for none), in the order of
/// `rays.npy` (closest-hit rays, then shadow rays).
fn export_single_ray_answers(
    dir: &Path,
    embree: &EmbreeScene,
    [closest, shadow]: [&[LoggedRay]; 2],
) -> std::io::Result<()> {
    let mut t = Vec::with_capacity(closest.len() + shadow.len());
    let mut tri = Vec::with_capacity(t.capacity());
    for r in closest {
        let hit = embree.closest(r);
        t.push(hit.map_or(f32::INFINITY, |h| h.0));
        tri.push(hit.map_or(u32::MAX, |h| h.1));
    }
    for r in shadow {
        t.push(if embree.occluded(r) {
            0.0
        } else {
            f32::INFINITY
        });
        tri.push(u32::MAX);
    }
    let n = t.len();
    write_npy(&dir.join("embree1_t.npy"), "<f4", &[n], &f32_bytes(t))?;
    write_npy(&dir.join("embree1_tri.npy"), "<u4", &[n], &u32_bytes(tri))
}

/// "cpu (wall)" in M rays/s, medians over the repeats.
fn cell(runs: &[(f64, f64)]) -> String {
    let wall = median(runs.iter().map(|r| r.0).collect());
    let cpu = median(runs.iter().map(|r| r.1).collect());
    format!("{:.2} ({:.2})", cpu * 1e-6, wall * 1e-6)
}

type Row = (String, usize, usize, usize, Rates);

fn print_rates(table: &[Row]) {
    println!(
        "\n  {:<14} {:>9} {:>8} {:>8}   {:>14} {:>14}   {:>14} {:>14}   {:>14} {:>14}",
        "scene",
        "triangles",
        "closest",
        "shadow",
        "ours closest",
        "ours shadow",
        "llvm closest",
        "llvm shadow",
        "1-ray closest",
        "1-ray shadow"
    );
    for (name, tris, nc, ns, r) in table {
        let variant = |v: &str| {
            r.theirs
                .iter()
                .find(|(n, _)| n == v)
                .map(|(_, q)| [cell(&q[0]), cell(&q[1])])
                .unwrap_or_else(|| ["-".into(), "-".into()])
        };
        let (llvm, single) = (variant("llvm_ad_rgb"), variant("embree_1"));
        println!(
            "  {:<14} {:>9} {:>8} {:>8}   {:>14} {:>14}   {:>14} {:>14}   {:>14} {:>14}",
            name,
            tris,
            nc,
            ns,
            cell(&r.ours[0]),
            cell(&r.ours[1]),
            llvm[0],
            llvm[1],
            single[0],
            single[1]
        );
    }
    println!(
        "  llvm = llvm_ad_rgb: one wavefront of all the rays (Embree's packet queries); 1-ray = \
         Embree's single-ray queries (rtcIntersect1, rtcOccluded1: what scalar_rgb calls, with \
         its build settings) in a loop over every ray, in this process (Mitsuba's \
         libembree3.so loaded at run time: src/cli/embree_single_ray.rs)"
    );
}

fn print_agreement(agreements: &[(String, Value)]) {
    println!(
        "\n  hits, ours against Embree (llvm): closest rays where hit/miss agree, of those both \
         hit where t agrees to 1e-4 relative and the triangle is the same; shadow rays where \
         occluded agrees; disagreements: Embree met the triangle our query skips (self), at an \
         edge or vertex (barycentric < 1e-4), hit points closer than f32 resolves (precision, \
         closest only: 1e-6 of the coordinates), other"
    );
    println!(
        "  {:<14} {:>10} {:>10} {:>10} {:>20}   {:>10} {:>16}",
        "scene", "hit/miss", "t", "triangle", "self/edge/prec/other", "shadow", "self/edge/other"
    );
    let pct = |v: &Value| format!("{:.4}%", 100.0 * v.as_f64().unwrap_or(f64::NAN));
    // Shadow rays have no distance to compare, so no precision class.
    let split = |v: &Value| {
        let precision = v
            .get("disagree_precision")
            .map_or(String::new(), |p| format!("{p}/"));
        format!(
            "{}/{}/{precision}{}",
            v["disagree_self_hit"], v["disagree_at_edge"], v["disagree_other"]
        )
    };
    for (name, a) in agreements {
        let (c, s) = (&a["closest"], &a["shadow"]);
        println!(
            "  {:<14} {:>10} {:>10} {:>10} {:>20}   {:>10} {:>16}",
            name,
            pct(&c["hit_miss_agree"]),
            pct(&c["t_agree_of_both_hit"]),
            pct(&c["same_triangle_of_both_hit"]),
            split(c),
            pct(&s["agree"]),
            split(s)
        );
        for ex in c["examples"]
            .as_array()
            .into_iter()
            .chain(s["examples"].as_array())
            .flatten()
        {
            println!("    {ex}");
        }
        if let Some(m) = a.get("single_ray_matches_llvm") {
            println!("    Embree single-ray against its packets on the same rays: {m}");
        }
    }
}
